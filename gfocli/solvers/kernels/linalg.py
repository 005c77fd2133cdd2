"""The linear algebra of a step on the cluster structure: Cholesky factors of the cluster blocks, the
6 x 6 Schur complement of the balance ``G c = h_e`` (eq. 1), small dense solves, and the moves onto the
balance with a cached pseudo-inverse of G."""

from __future__ import annotations

import math

import numpy as np

from .jit import kernel


@kernel
def copy_into(dst, src):
    """``dst[:] = src`` in a loop: numba's slice assignment from an array compiles, with it, the formatting
    of its shape-mismatch message (f-strings, ``str.join``): 2-3 s of a first run's compile for a copy."""
    for k in range(dst.size):
        dst[k] = src[k]


@kernel
def all_finite(v):
    """``np.all(np.isfinite(v))`` for a vector, in a loop (no ufunc machinery to compile)."""
    for k in range(v.size):
        if not math.isfinite(v[k]):
            return False
    return True


@kernel
def cholesky(hbuf, off, m):
    """In-place lower Cholesky factor of the m x m block at ``hbuf[off:]``; False if not PD."""
    for j in range(m):
        s = hbuf[off + j * m + j]
        for k in range(j):
            s -= hbuf[off + j * m + k] ** 2
        if not s > 0.0:
            return False
        ljj = math.sqrt(s)
        hbuf[off + j * m + j] = ljj
        for i in range(j + 1, m):
            s = hbuf[off + i * m + j]
            for k in range(j):
                s -= hbuf[off + i * m + k] * hbuf[off + j * m + k]
            hbuf[off + i * m + j] = s / ljj
    return True


@kernel
def cho_solve(hbuf, off, m, x):
    """Solve ``L L^T y = x`` in place for the factor at ``hbuf[off:]``."""
    for i in range(m):
        s = x[i]
        for k in range(i):
            s -= hbuf[off + i * m + k] * x[k]
        x[i] = s / hbuf[off + i * m + i]
    for i in range(m - 1, -1, -1):
        s = x[i]
        for k in range(i + 1, m):
            s -= hbuf[off + k * m + i] * x[k]
        x[i] = s / hbuf[off + i * m + i]


@kernel
def largest_cluster(cl):
    """Rows of the largest cluster (the length of a gather buffer)."""
    cl_ptr = cl.cl_ptr
    m = 0
    for C in range(cl_ptr.size - 1):
        m = max(m, cl_ptr[C + 1] - cl_ptr[C])
    return m


@kernel
def block_solve(v, cl, hbuf, out):
    """``out = H^-1 v`` for the factored cluster blocks of H (block diagonal: each cluster's rows of v
    gathered, solved with its factor, scattered back); ``out`` may be ``v``."""
    cl_ptr, cl_rows, hb_ptr = cl.cl_ptr, cl.cl_rows, cl.hb_ptr
    col = np.empty(max(64, largest_cluster(cl)))
    for C in range(cl_ptr.size - 1):
        lo, hi = cl_ptr[C], cl_ptr[C + 1]
        m = hi - lo
        for a in range(m):
            col[a] = v[cl_rows[lo + a]]
        cho_solve(hbuf, hb_ptr[C], m, col)
        for a in range(m):
            out[cl_rows[lo + a]] = col[a]


@kernel
def factor_all(cl, hbuf):
    """Factor every cluster block of ``hbuf`` in place; False when one is not positive definite."""
    cl_ptr, hb_ptr = cl.cl_ptr, cl.hb_ptr
    for C in range(cl_ptr.size - 1):
        if not cholesky(hbuf, hb_ptr[C], cl_ptr[C + 1] - cl_ptr[C]):
            return False
    return True


@kernel
def psd_solve6(S, y):
    """``S^+ y`` for a symmetric PSD ``S`` (6 x 6 or 7 x 7): Cholesky, or the eigen pseudo-inverse when
    S is singular (a grasp map of rank < 6 that still balances the load). NaN when S is not finite."""
    n = S.shape[0]
    L = S.copy()
    ok = True
    scale = 0.0
    for i in range(n):
        scale = max(scale, abs(S[i, i]))
    for j in range(n):
        s = L[j, j]
        for k in range(j):
            s -= L[j, k] ** 2
        if not s > 1e-13 * scale:
            ok = False
            break
        L[j, j] = math.sqrt(s)
        for i in range(j + 1, n):
            s = L[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / L[j, j]
    if ok:
        x = y.copy()
        for i in range(n):
            s = x[i]
            for k in range(i):
                s -= L[i, k] * x[k]
            x[i] = s / L[i, i]
        for i in range(n - 1, -1, -1):
            s = x[i]
            for k in range(i + 1, n):
                s -= L[k, i] * x[k]
            x[i] = s / L[i, i]
        return x
    x = np.zeros(n)
    if not (math.isfinite(scale) and all_finite(S.ravel())):  # eigh refuses non-finite input
        x[:] = np.nan
        return x
    w, V = np.linalg.eigh(S)
    top = max(w[-1], 1e-300)
    for k in range(n):
        if w[k] > 1e-12 * top:
            coef = 0.0
            for i in range(n):
                coef += V[i, k] * y[i]
            coef /= w[k]
            for i in range(n):
                x[i] += coef * V[i, k]
    return x


@kernel
def schur_step(G, rhs, r_p, cl, hbuf, X, dc, S_out):
    """Solve ``H dc + G^T delta = -rhs``, ``G dc = r_p`` with the factored cluster blocks of H.

    ``X`` (nm, 7) is workspace: per cluster ``H_C^-1 [G_C^T | rhs_C]``; ``S_out`` (6, 6) receives the
    Schur complement ``S = G H^-1 G^T``. Both serve :func:`schur_resolve` for another right-hand side.
    Returns delta (6,).
    """
    cl_ptr, cl_rows, hb_ptr = cl.cl_ptr, cl.cl_rows, cl.hb_ptr
    buf = np.zeros(42 + max(64, largest_cluster(cl)))
    S = buf[:36].reshape((6, 6))
    y = buf[36:42]
    col = buf[42:]
    for C in range(cl_ptr.size - 1):
        lo, hi = cl_ptr[C], cl_ptr[C + 1]
        m = hi - lo
        for q in range(7):
            for a in range(m):
                row = cl_rows[lo + a]
                col[a] = G[q, row] if q < 6 else rhs[row]
            cho_solve(hbuf, hb_ptr[C], m, col)
            for a in range(m):
                X[lo + a, q] = col[a]
        for a in range(m):
            row = cl_rows[lo + a]
            for r in range(6):
                gra = G[r, row]
                for q in range(6):
                    S[r, q] += gra * X[lo + a, q]
                y[r] += gra * X[lo + a, 6]
    for r in range(6):
        for q in range(6):
            S_out[r, q] = 0.5 * (S[r, q] + S[q, r])
    return _schur_finish(y, r_p, S_out, cl, X, dc)


@kernel
def schur_resolve(G, rhs, r_p, cl, hbuf, X, S, dc):
    """:func:`schur_step` for a new right-hand side with the same factorisation: ``X[:, :6] = H^-1 G^T``
    and ``S`` are those of the last :func:`schur_step`; only ``H^-1 rhs`` is solved."""
    cl_ptr, cl_rows = cl.cl_ptr, cl.cl_rows
    y = np.zeros(6)
    block_solve(rhs, cl, hbuf, dc)  # dc as workspace: H^-1 rhs
    for C in range(cl_ptr.size - 1):
        lo = cl_ptr[C]
        for a in range(cl_ptr[C + 1] - lo):
            row = cl_rows[lo + a]
            X[lo + a, 6] = dc[row]
            for r in range(6):
                y[r] += G[r, row] * dc[row]
    return _schur_finish(y, r_p, S, cl, X, dc)


@kernel
def _schur_finish(y, r_p, S, cl, X, dc):
    """``delta = S^+ (-y - r_p)``, ``dc = -(X_rhs + X_G delta)``."""
    cl_ptr, cl_rows = cl.cl_ptr, cl.cl_rows
    b = np.empty(6)
    for r in range(6):
        b[r] = -y[r] - r_p[r]
    delta = psd_solve6(S, b)
    for C in range(cl_ptr.size - 1):
        lo, hi = cl_ptr[C], cl_ptr[C + 1]
        for a in range(hi - lo):
            acc = X[lo + a, 6]
            for q in range(6):
                acc += X[lo + a, q] * delta[q]
            dc[cl_rows[lo + a]] = -acc
    return delta


@kernel
def small_solve(A, b):
    """``A x = b`` for a small dense A by Gaussian elimination with partial pivoting; the least-squares
    solution when a pivot vanishes (a rank-deficient A); NaN when A or b is not finite."""
    n = b.size
    M = A.copy()
    x = b.copy()
    scale = 0.0
    for i in range(n):
        for j in range(n):
            scale = max(scale, abs(M[i, j]))
    # lstsq refuses non-finite input (and raises: a NaN in A escapes ``max`` and the pivot test)
    if not (math.isfinite(scale) and all_finite(b) and all_finite(M.ravel())):
        x[:] = np.nan
        return x
    for k in range(n):
        piv = k
        for i in range(k + 1, n):
            if abs(M[i, k]) > abs(M[piv, k]):
                piv = i
        if not abs(M[piv, k]) > 1e-13 * scale:
            return np.linalg.lstsq(A, b)[0]
        if piv != k:
            for j in range(n):
                M[k, j], M[piv, j] = M[piv, j], M[k, j]
            x[k], x[piv] = x[piv], x[k]
        for i in range(k + 1, n):
            f = M[i, k] / M[k, k]
            if f != 0.0:
                for j in range(k, n):
                    M[i, j] -= f * M[k, j]
                x[i] -= f * x[k]
    for i in range(n - 1, -1, -1):
        acc = x[i]
        for j in range(i + 1, n):
            acc -= M[i, j] * x[j]
        x[i] = acc / M[i, i]
    return x


# ---------------------------------------------------------------------------------------- the balance
@kernel
def add_pinv(x, G, G_pinv, b):
    """``x += G^+ (b - G x)``."""
    e = np.empty(6)
    balance_residual(x, G, b, e)
    add_pinv_of(x, G_pinv, e)


@kernel
def balance_residual(x, G, b, e):
    """``e = b - G x`` (6,)."""
    for r in range(6):
        acc = b[r]
        for j in range(x.size):
            acc -= G[r, j] * x[j]
        e[r] = acc


@kernel
def add_pinv_of(x, G_pinv, e):
    """``x += G^+ e``."""
    for j in range(x.size):
        acc = 0.0
        for r in range(6):
            acc += G_pinv[j, r] * e[r]
        x[j] += acc


@kernel
def project_balance(d, G, G_pinv):
    """``d -= G^+ G d``: a direction exactly on ``G d = 0`` (to rounding)."""
    add_pinv(d, G, G_pinv, np.zeros(6))


@kernel
def rebalance(c, G, G_pinv, h_e):
    """``c += G^+ (h_e - G c)``: the nearest point on the balance ``G c = h_e`` (eq. 1)."""
    add_pinv(c, G, G_pinv, h_e)


@kernel
def rebalance_drift(c, G, G_pinv, h_e, rtol):
    """:func:`rebalance` only when ``c`` has drifted off the balance by more than ``rtol max(1, |h_e|)``
    (a point within rounding of it is left as it is, so that a barrier's values are not perturbed at
    every step); returns whether it moved ``c``."""
    e = np.empty(6)
    balance_residual(c, G, h_e, e)
    scale = 1.0
    worst = 0.0
    for r in range(6):
        scale = max(scale, abs(h_e[r]))
        worst = max(worst, abs(e[r]))
    if worst <= rtol * scale:
        return False
    add_pinv_of(c, G_pinv, e)  # the residual just computed: not computed again
    return True
