"""``gfo bench table1``'s second table: Section VII-B of the paper, the flops of forming the projectors Q
(eq. 23) and Qbar (eq. 28) once, counted, beside the paper's numbers and gfocli's own reduced projector."""

from __future__ import annotations

#: Section VII-B: Mflop of Q (eq. 23) and Qbar (eq. 28), n = 10, N = 30
PAPER_MFLOP = {"Q": 3.54, "Qbar": 3.02, "Qbar-constant-G": 3.01}


def _matmul(a: int, b: int, c: int) -> float:
    """(a x b)(b x c): 2abc."""
    return 2.0 * a * b * c


def _cholesky(p: int) -> float:
    return p**3 / 3.0


def _cho_solve(p: int, k: int) -> float:
    """Two triangular solves with k right-hand sides: 2 p^2 k."""
    return 2.0 * p * p * k


def _gram_projector(rows: int, cols: int) -> dict[str, float]:
    """``I - W A^T (A W A^T)^-1 A`` for A (rows x cols), W diagonal: the count of each operation."""
    return {
        "W A^T": float(rows * cols),
        "A (W A^T)": _matmul(rows, cols, rows),
        "Cholesky": _cholesky(rows),
        "(A W A^T)^-1 A": _cho_solve(rows, cols),
        "(W A^T)(...)": _matmul(cols, rows, cols),
        "I - ...": float(cols * cols),
    }


def flop_counts(n: int = 10, N: int = 30, m: int = 3) -> dict[str, dict[str, float]]:
    """Flops of forming each projector once, every torque constraint active (2N of them).

    Convention (standard dense counts, no use of symmetry or sparsity): product (a x b)(b x c) 2abc;
    diagonal scaling of an a x b matrix ab; Cholesky of p x p p^3/3; a Cholesky solve with k right-hand
    sides 2 p^2 k; adding or subtracting a p x q matrix pq. The inverse of a Gram matrix is a Cholesky
    factorisation and a solve (the code uses a symmetric eigendecomposition for rank safety, which costs
    more; it is counted as Cholesky here).

    - ``Q`` (eq. 23): ``I - M A^T (A M A^T)^-1 A``, A (6 + 2N) x (nm + 2N);
    - ``Qbar`` (eq. 28) as :func:`gfocli.solvers.projection.decomposed_Qbar` forms it:
      ``(I - G# G)`` (6 x nm Gram), the full ``I - A_tau# A_tau`` with A_tau 2N x (nm + 2N), then the
      product with its first nm rows; ``Qbar-constant-G`` without the ``(I - G# G)`` part;
    - ``FlowProjector`` (this implementation's reduced projector, nm x nm):
      ``K = J[:, active] sign``, ``H = M_G^-1 + K K^T``, Cholesky of H, ``H^-1 G^T`` and ``H^-1`` by
      Cholesky solves, the 6 x 6 Gram, ``Pi = H^-1 - H^-1 G^T (G H^-1 G^T)^-1 G H^-1``, symmetrised.
    Returns ``{matrix: {operation: flops, ..., "total": flops}}``.
    """
    nm, a = n * m, 2 * N
    q = nm + a
    Q = _gram_projector(6 + a, q)
    grasp = {f"G: {k}": v for k, v in _gram_projector(6, nm).items()}
    tau = {f"A_tau: {k}": v for k, v in _gram_projector(a, q).items()}
    final = {"(I - G# G) Q_tau[:nm]": _matmul(nm, nm, q)}
    flow = {
        "K = J[:, act] sign": float(nm * a),
        "K K^T": _matmul(nm, a, nm),
        "H = M_G^-1 + K K^T": float(nm),
        "Cholesky H": _cholesky(nm),
        "H^-1 G^T": _cho_solve(nm, 6),
        "H^-1": _cho_solve(nm, nm),
        "G (H^-1 G^T)": _matmul(6, nm, 6),
        "Cholesky 6x6": _cholesky(6),
        "(.)^-1 (H^-1 G^T)^T": _cho_solve(6, nm),
        "(H^-1 G^T)(...)": _matmul(nm, 6, nm),
        "H^-1 - ...": float(nm * nm),
        "symmetrise": 2.0 * nm * nm,
    }
    out = {
        "Q": Q,
        "Qbar": {**grasp, **tau, **final},
        "Qbar-constant-G": {**tau, **final},
        "FlowProjector": flow,
    }
    for parts in out.values():
        parts["total"] = sum(parts.values())
    return out


def format_flops(n: int = 10, N: int = 30, m: int = 3) -> str:
    """The flop table beside the paper's Section VII-B."""
    counts = flop_counts(n, N, m)
    q = counts["Q"]["total"]
    labels = {
        "Q": "Q, eq. (23), A (6+2N) x (nm+2N)",
        "Qbar": "Qbar, eq. (28), G varying",
        "Qbar-constant-G": "Qbar, eq. (28), G constant",
        "FlowProjector": "FlowProjector Pi (nm x nm)",
    }
    lines = [
        f"Flops of forming one projector, n = {n} (m = {m}), N = {N}, all 2N torque constraints active",
        f"  {'matrix':<36}{'Mflop':>8}{'vs Q':>7}  |{'paper':>7}{'vs Q':>7}",
    ]
    for key, label in labels.items():
        total = counts[key]["total"]
        paper = PAPER_MFLOP.get(key)
        paper_txt = "-" if paper is None else f"{paper:.2f}"
        paper_ratio = "-" if paper is None else f"{paper / PAPER_MFLOP['Q']:.3f}"
        lines.append(f"  {label:<36}{total / 1e6:>8.3f}{total / q:>7.3f}  |{paper_txt:>7}{paper_ratio:>7}")
    lines.append(
        "  counting: (a x b)(b x c) = 2abc; Cholesky p^3/3; Cholesky solve with k right-hand sides 2p^2 k;"
        " diagonal scaling\n  and matrix sums one flop per entry; no symmetry or sparsity used"
        " (gfocli.bench.flops.flop_counts lists every term)."
    )
    return "\n".join(lines)


__all__ = ["PAPER_MFLOP", "flop_counts", "format_flops"]
