"""The compiled arithmetic of one robot state's grasp problem (:mod:`gfocli.build.state`): from pinocchio's
world joint Jacobians and the contact frames' placements, the contact frames, J (eq. 4) and G (eq. 1).

The formulas of the block path of ``gfo run`` (:meth:`gfocli.build.builder.ProblemBuilder._block_at`, the
readable form and the test oracle), written out as loops over the contacts and their chains, each sum in
the order and with the fused multiply-adds (:func:`fma`) of the NumPy/BLAS product it replaces: the same
numbers bitwise (tested on four scenarios). IEEE arithmetic (``error_model="numpy"``): never an
exception.

The structure is data, packed once per scenario by :func:`pack`:

- ``ints`` (n, 6 + r_max + c_max): per contact its normal's kind (:data:`AXIS`, :data:`OBJECT`,
  :data:`POINT`), 1 for a soft finger, its first row in J (column in G), the number of pinocchio velocity
  rows of its chain and of the hand-joint columns of J they reach, r_max, then those rows and columns
  (each padded to r_max, c_max);
- ``floats`` (n, 6 + r_max c_max): its offset on the robot frame [m], its normal's vector (axis, object
  direction or object point [m]), then the couplings of its chain (rows x columns, padded).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numba.core import types
from numba.extending import intrinsic
from numpy.typing import NDArray

#: a normal along a robot-frame axis, fixed in the object frame, towards an object-frame point
AXIS, OBJECT, POINT = 0, 1, 2
#: what :func:`contact_problem` returns: every entry finite; a non-finite entry (else: the index of a
#: contact whose point is on its normal's target point)
OK, NOT_FINITE = -1, -2
#: below this norm the projected x axis is degenerate (the builder's ``_TANGENT_EPS``)
TANGENT_EPS = 1e-6
#: a contact point closer than this to its normal's target point has no normal [m]
POINT_EPS = 1e-12


Ints = NDArray[np.int64]
Floats = NDArray[np.float64]


def pack(kinds: Ints, sfc: NDArray[np.bool_], first_rows: Ints, offsets: Floats, vectors: Floats,
         chains: tuple[tuple[Ints, Ints, Floats], ...]) -> tuple[Ints, Floats]:
    """``(ints, floats)`` of :func:`contact_problem` from per contact its normal's kind, soft finger or not,
    first row in J, offset (3,), normal vector (3,) and chain (velocity rows, hand-joint columns, the
    couplings between them (rows, columns))."""
    n = len(chains)
    r_max = max([1] + [rows.size for rows, _, _ in chains])
    c_max = max([1] + [cols.size for _, cols, _ in chains])
    ints = np.zeros((n, 6 + r_max + c_max), dtype=np.int64)
    floats = np.zeros((n, 6 + r_max * c_max))
    for i, (rows, cols, S) in enumerate(chains):
        ints[i, :6] = kinds[i], int(sfc[i]), first_rows[i], rows.size, cols.size, r_max
        ints[i, 6 : 6 + rows.size] = rows
        ints[i, 6 + r_max : 6 + r_max + cols.size] = cols
        floats[i, :3] = offsets[i]
        floats[i, 3:6] = vectors[i]
        block = np.zeros((r_max, c_max))
        block[: rows.size, : cols.size] = S
        floats[i, 6:] = block.ravel()
    return ints, floats


@intrinsic
def fma(typingctx, a, b, c):  # type: ignore[no-untyped-def]  # pragma: no cover
    """``a b + c`` rounded once (LLVM's ``llvm.fma``): how BLAS's kernels accumulate a product."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        return builder.fma(*args)

    return sig, codegen


@njit(cache=True, error_model="numpy")
def _gemv3(a0, a1, a2, x0, x1, x2):  # type: ignore[no-untyped-def]  # pragma: no cover
    """A row of a (3, 3) matrix times a 3-vector as NumPy's matrix-vector product sums it (BLAS gemv)."""
    return fma(a2, x2, fma(a0, x0, a1 * x1))


@njit(cache=True, error_model="numpy")
def _gemm3(a0, a1, a2, x0, x1, x2):  # type: ignore[no-untyped-def]  # pragma: no cover
    """A row times a column of length 3 as NumPy's matrix product sums it (BLAS gemm: in order)."""
    return fma(a2, x2, fma(a1, x1, a0 * x0))


@njit(cache=True, error_model="numpy")
def contact_block(Jw, H, R_o, p_o, tau_all, S_cols, ints, floats, G, J, tau_e, points, frames, codes):  # type: ignore[no-untyped-def]  # noqa: E501
    """:func:`contact_problem` of B states at once (``gfo run``'s blocks of steps): each argument but
    ``S_cols``, ``ints`` and ``floats`` stacked along a first axis of length B (``G``, ``J`` zero on entry);
    ``codes`` (B,) int64 gets each state's return value."""
    for b in range(Jw.shape[0]):
        codes[b] = contact_problem(Jw[b], H[b], R_o[b], p_o[b], tau_all[b], S_cols, ints, floats, G[b], J[b],
                                   tau_e[b], points[b], frames[b])


@njit(cache=True, error_model="numpy")
def contact_problem(Jw, H, R_o, p_o, tau_all, S_cols, ints, floats, G, J, tau_e, points, frames):  # type: ignore[no-untyped-def]  # noqa: E501
    """G (6, nm) and J (nm, N), zero on entry, and tau_e (N,) of one state: ``Jw`` (6, nv) pinocchio's
    world joint Jacobians (linear velocity at the world origin, then angular), ``H`` (n, 4, 4) the contact
    frames' placements, ``R_o`` (3, 3), ``p_o`` (3,) the object pose, ``tau_all`` (nv,) pinocchio's RNEA
    torques and ``S_cols`` (nv, N) the couplings of the hand joints; the contact points (n, 3) [m] and
    frames (n, 3, 3) in the world go to ``points`` and ``frames``. Returns :data:`OK`,
    :data:`NOT_FINITE`, or the contact whose point is on its normal's target point (the nearest one).

    ``tau_e = S_cols^T tau_all`` is summed as BLAS's gemm sums ``gfo run``'s blocks of steps (in order,
    fused): the run's tau_e bitwise (the block path's one-step product, a gemv, differs in the last bits)."""
    for j in range(S_cols.shape[1]):
        acc = 0.0
        for k in range(S_cols.shape[0]):
            acc = fma(tau_all[k], S_cols[k, j], acc)
        tau_e[j] = acc
    n = H.shape[0]
    r_max = ints[0, 5]
    c_max = ints.shape[1] - 6 - r_max
    Jl = np.empty((3, c_max))
    Ja = np.empty((3, c_max))
    Jp = np.empty((3, c_max))
    nearest = -1
    nearest_norm = np.inf
    for i in range(n):
        kind, sfc, o, n_rows, n_cols = ints[i, 0], ints[i, 1], ints[i, 2], ints[i, 3], ints[i, 4]
        point, frame = points[i], frames[i]
        u0, u1, u2 = floats[i, 0], floats[i, 1], floats[i, 2]
        for a in range(3):  # the contact point p_f + R_f offset
            point[a] = H[i, a, 3] + _gemv3(H[i, a, 0], H[i, a, 1], H[i, a, 2], u0, u1, u2)
        v0, v1, v2 = floats[i, 3], floats[i, 4], floats[i, 5]
        if kind == AXIS:  # the inward normal z: R_f v, R_o v, or towards p_o + R_o v
            z0 = _gemv3(H[i, 0, 0], H[i, 0, 1], H[i, 0, 2], v0, v1, v2)
            z1 = _gemv3(H[i, 1, 0], H[i, 1, 1], H[i, 1, 2], v0, v1, v2)
            z2 = _gemv3(H[i, 2, 0], H[i, 2, 1], H[i, 2, 2], v0, v1, v2)
        else:
            z0 = _gemv3(R_o[0, 0], R_o[0, 1], R_o[0, 2], v0, v1, v2)
            z1 = _gemv3(R_o[1, 0], R_o[1, 1], R_o[1, 2], v0, v1, v2)
            z2 = _gemv3(R_o[2, 0], R_o[2, 1], R_o[2, 2], v0, v1, v2)
            if kind == POINT:
                z0 = p_o[0] + z0 - point[0]
                z1 = p_o[1] + z1 - point[1]
                z2 = p_o[2] + z2 - point[2]
                norm = math.sqrt(z0 * z0 + z1 * z1 + z2 * z2)
                if norm < nearest_norm:
                    nearest_norm = norm
                    if norm < POINT_EPS:
                        nearest = i
                if norm < POINT_EPS:
                    norm = 1.0
                z0, z1, z2 = z0 / norm, z1 / norm, z2 / norm
        # the tangent x: a hint axis projected on the tangent plane (the builder's _frames says which)
        if kind == AXIS:
            h0, h1, h2 = H[i, 0, 0], H[i, 1, 0], H[i, 2, 0]
            f0, f1, f2 = H[i, 0, 1], H[i, 1, 1], H[i, 2, 1]
        else:
            h0, h1, h2 = R_o[0, 2], R_o[1, 2], R_o[2, 2]
            f0, f1, f2 = R_o[0, 0], R_o[1, 0], R_o[2, 0]
        d = h0 * z0 + h1 * z1 + h2 * z2
        x0, x1, x2 = h0 - d * z0, h1 - d * z1, h2 - d * z2
        nx = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
        if nx < TANGENT_EPS:
            d = f0 * z0 + f1 * z1 + f2 * z2
            x0, x1, x2 = f0 - d * z0, f1 - d * z1, f2 - d * z2
            nx = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
        x0, x1, x2 = x0 / nx, x1 / nx, x2 / nx
        frame[0, 0], frame[1, 0], frame[2, 0] = x0, x1, x2
        frame[0, 1], frame[1, 1], frame[2, 1] = z1 * x2 - z2 * x1, z2 * x0 - z0 * x2, z0 * x1 - z1 * x0
        frame[0, 2], frame[1, 2], frame[2, 2] = z0, z1, z2
        p0, p1, p2 = point[0], point[1], point[2]
        # J, rows of contact i: R_c^T (J_O - S(p) J_w) of its chain, and z^T J_w for a soft finger
        for c in range(n_cols):
            for a in range(3):
                lin = 0.0
                ang = 0.0
                for k in range(n_rows):
                    s = floats[i, 6 + k * c_max + c]
                    row = ints[i, 6 + k]
                    lin = fma(Jw[a, row], s, lin)
                    ang = fma(Jw[3 + a, row], s, ang)
                Jl[a, c] = lin
                Ja[a, c] = ang
            Jp[0, c] = Jl[0, c] - fma(p1, Ja[2, c], -p2 * Ja[1, c])  # rows of S(p) J_w (a zero term each)
            Jp[1, c] = Jl[1, c] - fma(-p0, Ja[2, c], p2 * Ja[0, c])
            Jp[2, c] = Jl[2, c] - fma(p0, Ja[1, c], -p1 * Ja[0, c])
            col = ints[i, 6 + r_max + c]
            for a in range(3):
                J[o + a, col] = _gemm3(frame[0, a], frame[1, a], frame[2, a], Jp[0, c], Jp[1, c], Jp[2, c])
            if sfc:
                J[o + 3, col] = z0 * Ja[0, c] + z1 * Ja[1, c] + z2 * Ja[2, c]  # NumPy's strided row: in order
        # G, columns of contact i: [R; S(r) R] with r = R_o^T (p - p_o), R = R_o^T R_c; [0; R e_z] (soft)
        e0, e1, e2 = p0 - p_o[0], p1 - p_o[1], p2 - p_o[2]
        r0 = _gemm3(R_o[0, 0], R_o[1, 0], R_o[2, 0], e0, e1, e2)
        r1 = _gemm3(R_o[0, 1], R_o[1, 1], R_o[2, 1], e0, e1, e2)
        r2 = _gemm3(R_o[0, 2], R_o[1, 2], R_o[2, 2], e0, e1, e2)
        for j in range(3):
            R0 = _gemm3(R_o[0, 0], R_o[1, 0], R_o[2, 0], frame[0, j], frame[1, j], frame[2, j])
            R1 = _gemm3(R_o[0, 1], R_o[1, 1], R_o[2, 1], frame[0, j], frame[1, j], frame[2, j])
            R2 = _gemm3(R_o[0, 2], R_o[1, 2], R_o[2, 2], frame[0, j], frame[1, j], frame[2, j])
            G[0, o + j], G[1, o + j], G[2, o + j] = R0, R1, R2
            G[3, o + j] = fma(r1, R2, -r2 * R1)
            G[4, o + j] = fma(-r0, R2, r2 * R0)
            G[5, o + j] = fma(r0, R1, -r1 * R0)
            if sfc and j == 2:
                G[3, o + 3], G[4, o + 3], G[5, o + 3] = R0, R1, R2
    if nearest >= 0:
        return nearest
    total = 0.0  # NaN when an entry is NaN or infinite
    for a in range(G.shape[0]):
        for b in range(G.shape[1]):
            total += G[a, b] * 0.0
    for a in range(J.shape[0]):
        for b in range(J.shape[1]):
            total += J[a, b] * 0.0
    for a in range(tau_e.shape[0]):
        total += tau_e[a] * 0.0
    return OK if total == 0.0 else NOT_FINITE


def compile_block() -> None:
    """Compile (or load) :func:`contact_block` alone, with the argument types of ``gfo run``'s blocks
    (:meth:`gfocli.build.builder.ProblemBuilder._compiled_block`), on a one-step block of one point contact:
    what the warm-up's helper process does on a first run."""
    ints, floats = pack(np.array([AXIS], dtype=np.int64), np.zeros(1, dtype=bool), np.zeros(1, dtype=np.int64),
                        np.zeros((1, 3)), np.array([[0.0, 0.0, 1.0]]),
                        ((np.zeros(1, dtype=np.int64), np.zeros(1, dtype=np.int64), np.ones((1, 1))),))
    H = np.empty((1, 1, 4, 4))
    H[0, 0] = np.eye(4)
    R_o, p_o = np.eye(3)[None].copy(), np.zeros((1, 3))
    for a in (R_o, p_o):
        a.setflags(write=False)
    codes = np.empty(1, dtype=np.int64)
    contact_block(np.zeros((1, 6, 1)), H, R_o, p_o, np.zeros((1, 1)), np.zeros((1, 1)), ints, floats,
                  np.zeros((1, 6, 3)), np.zeros((1, 3, 1)), np.empty((1, 1)), np.empty((1, 1, 3)),
                  np.empty((1, 1, 3, 3)), codes)
    if codes[0] != OK:
        raise RuntimeError(f"the one-contact block returned {codes[0]}, expected {OK}")

