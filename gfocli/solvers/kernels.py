"""Compiled kernels of the per-step solve: Phi (eq. 18), its derivatives, and the structured Newton, flow
and phase-I loops, on packed arrays.

Everything here is a pure function of contiguous float64/int64 arrays, compiled by numba with
``cache=True`` (a second process pays no compilation). The Python classes around it
(:mod:`.structure`) pack a :class:`~gfocli.model.problem.GraspProblem` once per step and unpack the result;
the readable dense formulation (:mod:`gfocli.model.cost`) is the oracle every kernel is tested against.

Layout (see :class:`.structure.Structure`):

- Contacts: ``pidx (n, 4)``: index in c of each Pauli coordinate ``(z, u1, u2, u3)`` (-1: unused, the
  fourth of a PCWF contact), ``pscale (n, 4)``: ``p = pscale * c[pidx]`` (eqs. 7-8); ``w_pf (n,)``,
  ``w_b = w_bF mu (n,)``.
- Active torque constraints (eqs. 9-10): ``act_joint``, ``act_sign`` (+1 lower, -1 upper limit), so the
  residual is ``t_k = sign_k (J^T c + tau_e)_j - sign_k tau_lim`` ``= (K^T c + r0)_k``; ``w_pt``,
  ``wr = w_bT tau_r``.
- Clusters: contacts that share an active torque-limited joint (a finger, or a hand when joints are
  shared). The Hessian of Phi in c is block diagonal by cluster: the per-contact cone blocks plus
  ``K_C diag(D) K_C^T``. Cluster C owns the rows ``cl_rows[cl_ptr[C]:cl_ptr[C+1]]`` of c (its contacts'
  entries, contact by contact) and the active constraints ``cl_cons[con_ptr[C]:con_ptr[C+1]]``; its block
  ``K_C`` is stored row-major at ``kblk[kb_ptr[C]:]``, its Hessian block at ``hbuf[hb_ptr[C]:]``.
  ``ct_cluster[i]`` and ``ct_local[i, slot]`` place contact i's Pauli slots in its cluster's rows.
  Active constraints that no contact moves (their J column is zero) belong to no cluster: constants.
- The balance ``G c = h_e`` (eq. 1) is eliminated with a 6 x 6 Schur complement ``S = sum_C G_C H_C^-1
  G_C^T``: the cost of an iteration is linear in the number of contacts for bounded cluster size.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# status codes returned by the loops
CONVERGED = 0
MAX_ITER = 1
NO_DESCENT = 2
NUMERICAL = 3
# phase-I verdicts
FEASIBLE = 0
INFEASIBLE = 1
UNDECIDED = 2

BOUNDARY_FRACTION = 0.99
ARMIJO = 1e-4


# ----------------------------------------------------------------------------------------------- packing
@njit(cache=True)
def fill_blocks(J, tau_e, tau_L, tau_H, act_joint, act_sign, cl_ptr, cl_rows, con_ptr, cl_cons, kb_ptr,
                kblk, r0):
    """``K_C`` blocks of every cluster from J, and ``r0`` of every active constraint (eqs. 9-10)."""
    for k in range(act_joint.size):
        j = act_joint[k]
        r0[k] = tau_e[j] - tau_L[j] if act_sign[k] > 0 else tau_H[j] - tau_e[j]
    for C in range(cl_ptr.size - 1):
        r_lo, r_hi = cl_ptr[C], cl_ptr[C + 1]
        k_lo, k_hi = con_ptr[C], con_ptr[C + 1]
        a_C = k_hi - k_lo
        off = kb_ptr[C]
        for a in range(r_hi - r_lo):
            row = cl_rows[r_lo + a]
            for b in range(a_C):
                k = cl_cons[k_lo + b]
                kblk[off + a * a_C + b] = act_sign[k] * J[row, act_joint[k]]


# ------------------------------------------------------------------------------------------ evaluation
@njit(cache=True)
def coords(c, pidx, pscale, p):
    """Pauli coordinates ``p (n, 4)`` of the cone blocks F_i(c_i) (eqs. 7-8)."""
    for i in range(pidx.shape[0]):
        for s in range(4):
            k = pidx[i, s]
            p[i, s] = pscale[i, s] * c[k] if k >= 0 else 0.0


@njit(cache=True)
def residuals(c, r0, kblk, cl_ptr, cl_rows, con_ptr, cl_cons, kb_ptr, t):
    """Active torque residuals ``t = K^T c + r0`` (eq. 10), cluster by cluster."""
    t[:] = r0
    for C in range(cl_ptr.size - 1):
        r_lo, r_hi = cl_ptr[C], cl_ptr[C + 1]
        k_lo, k_hi = con_ptr[C], con_ptr[C + 1]
        a_C = k_hi - k_lo
        off = kb_ptr[C]
        for a in range(r_hi - r_lo):
            ca = c[cl_rows[r_lo + a]]
            for b in range(a_C):
                t[cl_cons[k_lo + b]] += kblk[off + a * a_C + b] * ca


@njit(cache=True)
def k_times(v, kblk, cl_ptr, cl_rows, con_ptr, cl_cons, kb_ptr, out):
    """``out += K v`` for a vector v over the active constraints."""
    for C in range(cl_ptr.size - 1):
        r_lo, r_hi = cl_ptr[C], cl_ptr[C + 1]
        k_lo, k_hi = con_ptr[C], con_ptr[C + 1]
        a_C = k_hi - k_lo
        off = kb_ptr[C]
        for a in range(r_hi - r_lo):
            acc = 0.0
            for b in range(a_C):
                acc += kblk[off + a * a_C + b] * v[cl_cons[k_lo + b]]
            out[cl_rows[r_lo + a]] += acc


@njit(cache=True)
def interior(p, t):
    """Whether P > 0: every cone strictly (z > |u|) and every active residual > 0 (eq. 11)."""
    for i in range(p.shape[0]):
        z = p[i, 0]
        if not (z > 0.0 and z * z - (p[i, 1] ** 2 + p[i, 2] ** 2 + p[i, 3] ** 2) > 0.0):
            return False
    for k in range(t.size):
        if not t[k] > 0.0:
            return False
    return True


@njit(cache=True)
def lambda_min(p, t):
    """Smallest eigenvalue of P: ``min(z_i - |u_i|, t_k)`` (mixed units, N and N m)."""
    lam = np.inf
    for i in range(p.shape[0]):
        lam = min(lam, p[i, 0] - math.sqrt(p[i, 1] ** 2 + p[i, 2] ** 2 + p[i, 3] ** 2))
    for k in range(t.size):
        lam = min(lam, t[k])
    return lam


@njit(cache=True)
def value(p, t, w_pf, w_b, w_pt, wr):
    """``Phi = sum 2 w_pf z + 2 w_b z / det + sum w_pt t + wr / t`` (eqs. 18-20); inf outside."""
    phi = 0.0
    for i in range(p.shape[0]):
        z = p[i, 0]
        d = z * z - (p[i, 1] ** 2 + p[i, 2] ** 2 + p[i, 3] ** 2)
        if not (z > 0.0 and d > 0.0):
            return np.inf
        phi += 2.0 * w_pf[i] * z + 2.0 * w_b[i] * z / d
    for k in range(t.size):
        if not t[k] > 0.0:
            return np.inf
        phi += w_pt[k] * t[k] + wr[k] / t[k]
    return phi


@njit(cache=True)
def gradient(p, t, pidx, pscale, w_pf, w_b, w_pt, wr, kblk, cl_ptr, cl_rows, con_ptr, cl_cons, kb_ptr,
             coef, g):
    """``grad_c Phi`` (nm,); ``coef`` (n_act,) is workspace (``w_pt - wr / t^2`` on return)."""
    g[:] = 0.0
    for i in range(p.shape[0]):
        z = p[i, 0]
        s = p[i, 1] ** 2 + p[i, 2] ** 2 + p[i, 3] ** 2
        d = z * z - s
        d2 = d * d
        gz = 2.0 * w_pf[i] - 2.0 * w_b[i] * (z * z + s) / d2
        gu = 4.0 * w_b[i] * z / d2
        g[pidx[i, 0]] += pscale[i, 0] * gz
        for sl in range(1, 4):
            k = pidx[i, sl]
            if k >= 0:
                g[k] += pscale[i, sl] * gu * p[i, sl]
    for k in range(t.size):
        coef[k] = w_pt[k] - wr[k] / (t[k] * t[k])
    k_times(coef, kblk, cl_ptr, cl_rows, con_ptr, cl_cons, kb_ptr, g)


# ------------------------------------------------------------------------------------------ Hessians
@njit(cache=True)
def assemble(mode, p, t, shift, w_b, wr, pscale, ct_cluster, ct_local, kblk, cl_ptr, con_ptr, cl_cons,
             kb_ptr, hb_ptr, hbuf):
    """Cluster Hessian blocks into ``hbuf``.

    mode 0: the Hessian of Phi: per cone block (Pauli coordinates, ``w = w_b``) ``H_zz = 4 w z (z^2 +
    3 s) / d^3``, ``H_zu = -4 w (3 z^2 + s) u / d^3``, ``H_uu = 4 w z (I / d^2 + 4 u u^T / d^3)``, and
    ``K diag(2 wr / t^3) K^T``.
    mode 1: the P-metric (Hessian of ``-log det P``) at ``P - shift I``: ``4 v v^T / d^2 - diag(2, -2,
    -2, -2) / d`` with ``v = (z - shift, -u)``, and ``K diag(1 / (t - shift)^2) K^T``.
    """
    hbuf[:] = 0.0
    Hp = np.empty((4, 4))
    for i in range(p.shape[0]):
        z = p[i, 0] - shift
        u1, u2, u3 = p[i, 1], p[i, 2], p[i, 3]
        s = u1 * u1 + u2 * u2 + u3 * u3
        d = z * z - s
        if mode == 0:
            w = w_b[i]
            d3 = d * d * d
            Hp[0, 0] = 4.0 * w * z * (z * z + 3.0 * s) / d3
            hzu = -4.0 * w * (3.0 * z * z + s) / d3
            Hp[0, 1] = Hp[1, 0] = hzu * u1
            Hp[0, 2] = Hp[2, 0] = hzu * u2
            Hp[0, 3] = Hp[3, 0] = hzu * u3
            a = 4.0 * w * z / (d * d)
            bb = 16.0 * w * z / d3
            u = (u1, u2, u3)
            for r in range(3):
                for q in range(3):
                    Hp[r + 1, q + 1] = bb * u[r] * u[q]
                Hp[r + 1, r + 1] += a
        else:
            v = (z, -u1, -u2, -u3)
            dd = d * d
            for r in range(4):
                for q in range(4):
                    Hp[r, q] = 4.0 * v[r] * v[q] / dd
            Hp[0, 0] -= 2.0 / d
            for r in range(1, 4):
                Hp[r, r] += 2.0 / d
        C = ct_cluster[i]
        m = cl_ptr[C + 1] - cl_ptr[C]
        off = hb_ptr[C]
        for r in range(4):
            lr = ct_local[i, r]
            if lr < 0:
                continue
            for q in range(4):
                lq = ct_local[i, q]
                if lq < 0:
                    continue
                hbuf[off + lr * m + lq] += pscale[i, r] * pscale[i, q] * Hp[r, q]
    for C in range(cl_ptr.size - 1):
        m = cl_ptr[C + 1] - cl_ptr[C]
        k_lo, k_hi = con_ptr[C], con_ptr[C + 1]
        a_C = k_hi - k_lo
        koff = kb_ptr[C]
        off = hb_ptr[C]
        for b in range(a_C):
            k = cl_cons[k_lo + b]
            tk = t[k] - shift
            D = 2.0 * wr[k] / (tk * tk * tk) if mode == 0 else 1.0 / (tk * tk)
            for r in range(m):
                kr = kblk[koff + r * a_C + b] * D
                if kr == 0.0:
                    continue
                for q in range(m):
                    hbuf[off + r * m + q] += kr * kblk[koff + q * a_C + b]


@njit(cache=True)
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


@njit(cache=True)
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


@njit(cache=True)
def block_solve(v, cl_ptr, cl_rows, hb_ptr, hbuf, out):
    """``out = H^-1 v`` for the factored cluster blocks of H (block diagonal: each cluster's rows of v
    gathered, solved with its factor, scattered back); ``out`` may be ``v``."""
    col = np.empty(max(64, c_max(cl_ptr)))
    for C in range(cl_ptr.size - 1):
        lo, hi = cl_ptr[C], cl_ptr[C + 1]
        m = hi - lo
        for a in range(m):
            col[a] = v[cl_rows[lo + a]]
        cho_solve(hbuf, hb_ptr[C], m, col)
        for a in range(m):
            out[cl_rows[lo + a]] = col[a]


@njit(cache=True)
def factor_all(cl_ptr, hb_ptr, hbuf):
    for C in range(cl_ptr.size - 1):
        if not cholesky(hbuf, hb_ptr[C], cl_ptr[C + 1] - cl_ptr[C]):
            return False
    return True


@njit(cache=True)
def psd_solve6(S, y):
    """``S^+ y`` for a symmetric PSD ``S`` (6 x 6 or 7 x 7): Cholesky, or the eigen pseudo-inverse when
    S is singular (a grasp map of rank < 6 that still balances the load)."""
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
    w, V = np.linalg.eigh(S)
    top = max(w[-1], 1e-300)
    x = np.zeros(n)
    for k in range(n):
        if w[k] > 1e-12 * top:
            coef = 0.0
            for i in range(n):
                coef += V[i, k] * y[i]
            coef /= w[k]
            for i in range(n):
                x[i] += coef * V[i, k]
    return x


@njit(cache=True)
def schur_step(G, rhs, r_p, cl_ptr, cl_rows, hb_ptr, hbuf, X, dc, S_out):
    """Solve ``H dc + G^T delta = -rhs``, ``G dc = r_p`` with the factored cluster blocks of H.

    ``X`` (nm, 7) is workspace: per cluster ``H_C^-1 [G_C^T | rhs_C]``; ``S_out`` (6, 6) receives the
    Schur complement ``S = G H^-1 G^T``. Both serve :func:`schur_resolve` for another right-hand side.
    Returns delta (6,).
    """
    buf = np.zeros(42 + max(64, c_max(cl_ptr)))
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
    return _schur_finish(y, r_p, S_out, cl_ptr, cl_rows, X, dc)


@njit(cache=True)
def schur_resolve(G, rhs, r_p, cl_ptr, cl_rows, hb_ptr, hbuf, X, S, dc):
    """:func:`schur_step` for a new right-hand side with the same factorisation: ``X[:, :6] = H^-1 G^T``
    and ``S`` are those of the last :func:`schur_step`; only ``H^-1 rhs`` is solved."""
    y = np.zeros(6)
    block_solve(rhs, cl_ptr, cl_rows, hb_ptr, hbuf, dc)  # dc as workspace: H^-1 rhs
    for C in range(cl_ptr.size - 1):
        lo = cl_ptr[C]
        for a in range(cl_ptr[C + 1] - lo):
            row = cl_rows[lo + a]
            X[lo + a, 6] = dc[row]
            for r in range(6):
                y[r] += G[r, row] * dc[row]
    return _schur_finish(y, r_p, S, cl_ptr, cl_rows, X, dc)


@njit(cache=True)
def _schur_finish(y, r_p, S, cl_ptr, cl_rows, X, dc):
    """``delta = S^+ (-y - r_p)``, ``dc = -(X_rhs + X_G delta)``."""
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


@njit(cache=True)
def small_solve(A, b):
    """``A x = b`` for a small dense A by Gaussian elimination with partial pivoting; the least-squares
    solution when a pivot vanishes (a rank-deficient A)."""
    n = b.size
    M = A.copy()
    x = b.copy()
    scale = 0.0
    for i in range(n):
        for j in range(n):
            scale = max(scale, abs(M[i, j]))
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


# ---------------------------------------------------------------------------------------- line search
@njit(cache=True)
def step_to_boundary(z, dz, u1, u2, u3, du1, du2, du3):
    """Largest a with ``z(a) > |u(a)|`` on ``[0, a)`` for one block (closed form; inf if never left)."""
    d = z * z - (u1 * u1 + u2 * u2 + u3 * u3)
    b = z * dz - (u1 * du1 + u2 * du2 + u3 * du3)
    c = dz * dz - (du1 * du1 + du2 * du2 + du3 * du3)
    best = np.inf
    disc = b * b - c * d
    if disc >= 0.0:
        sq = math.sqrt(disc)
        qq = -(b + math.copysign(sq, b))
        if qq != 0.0:
            r1 = d / qq
            if r1 > 0.0:
                best = min(best, r1)
        if c != 0.0:
            r2 = qq / c
            if r2 > 0.0 and math.isfinite(r2):
                best = min(best, r2)
        elif b != 0.0:
            r2 = -d / (2.0 * b)
            if r2 > 0.0:
                best = min(best, r2)
    if dz < 0.0:
        best = min(best, -z / dz)
    return best


@njit(cache=True)
def alpha_max(p, dp, t, dt, shift, dshift):
    """Largest a keeping ``P(c + a dc) - (shift + a dshift) I > 0``."""
    a = np.inf
    for i in range(p.shape[0]):
        a = min(a, step_to_boundary(p[i, 0] - shift, dp[i, 0] - dshift, p[i, 1], p[i, 2], p[i, 3],
                                    dp[i, 1], dp[i, 2], dp[i, 3]))
    for k in range(t.size):
        rate = dt[k] - dshift
        if rate < 0.0:
            a = min(a, -(t[k] - shift) / rate)
    return a


@njit(cache=True)
def line_value(a, p, dp, t, dt, w_pf, w_b, w_pt, wr):
    phi = 0.0
    for i in range(p.shape[0]):
        z = p[i, 0] + a * dp[i, 0]
        u1 = p[i, 1] + a * dp[i, 1]
        u2 = p[i, 2] + a * dp[i, 2]
        u3 = p[i, 3] + a * dp[i, 3]
        d = z * z - (u1 * u1 + u2 * u2 + u3 * u3)
        if not (z > 0.0 and d > 0.0):
            return np.inf
        phi += 2.0 * w_pf[i] * z + 2.0 * w_b[i] * z / d
    for k in range(t.size):
        tk = t[k] + a * dt[k]
        if not tk > 0.0:
            return np.inf
        phi += w_pt[k] * tk + wr[k] / tk
    return phi


@njit(cache=True)
def line_slope(a, p, dp, t, dt, w_pf, w_b, w_pt, wr, want_curv):
    """``phi'(a)`` and (if ``want_curv``) ``phi''(a)`` along the line, in closed form per block."""
    s1 = 0.0
    s2 = 0.0
    for i in range(p.shape[0]):
        z, dz = p[i, 0], dp[i, 0]
        d0 = z * z - (p[i, 1] ** 2 + p[i, 2] ** 2 + p[i, 3] ** 2)
        b = z * dz - (p[i, 1] * dp[i, 1] + p[i, 2] * dp[i, 2] + p[i, 3] * dp[i, 3])
        e = dz * dz - (dp[i, 1] ** 2 + dp[i, 2] ** 2 + dp[i, 3] ** 2)
        Z = z + a * dz
        D = d0 + a * (2.0 * b + a * e)
        D1 = 2.0 * (b + a * e)
        Nn = dz * D - Z * D1
        w2 = 2.0 * w_b[i]
        s1 += 2.0 * w_pf[i] * dz + w2 * Nn / (D * D)
        if want_curv:
            s2 += w2 * (-2.0 * e * Z * D - 2.0 * Nn * D1) / (D * D * D)
    for k in range(t.size):
        tk = t[k] + a * dt[k]
        s1 += w_pt[k] * dt[k] - wr[k] * dt[k] / (tk * tk)
        if want_curv:
            s2 += 2.0 * wr[k] * dt[k] * dt[k] / (tk * tk * tk)
    return s1, s2


@njit(cache=True)
def minimise_on_interval(a_hi, p, dp, t, dt, w_pf, w_b, w_pt, wr, rtol):
    """Minimiser of the convex line function on ``[0, a_hi]``: safeguarded Newton on its slope."""
    s0, _ = line_slope(0.0, p, dp, t, dt, w_pf, w_b, w_pt, wr, False)
    if not s0 < 0.0:
        return 0.0
    s_hi, _ = line_slope(a_hi, p, dp, t, dt, w_pf, w_b, w_pt, wr, False)
    if s_hi <= 0.0:
        return a_hi
    lo, hi = 0.0, a_hi
    a = a_hi * (-s0) / (s_hi - s0)
    for _ in range(50):
        s, curv = line_slope(a, p, dp, t, dt, w_pf, w_b, w_pt, wr, True)
        if abs(s) <= rtol * -s0:
            return a
        if s > 0.0:
            hi = a
        else:
            lo = a
        if hi - lo <= 1e-12 * hi:
            break
        a_new = a - s / curv if (curv > 0.0 and math.isfinite(curv)) else 0.5 * (lo + hi)
        a = a_new if lo < a_new < hi else 0.5 * (lo + hi)
    return lo if lo > 0.0 else 0.5 * hi


@njit(cache=True)
def exact_step(cap, p, dp, t, dt, w_pf, w_b, w_pt, wr):
    """Bounded exact line search: argmin on ``[0, min(cap, 0.99 a_max)]`` (bracket grown if unbounded)."""
    hi = min(cap, BOUNDARY_FRACTION * alpha_max(p, dp, t, dt, 0.0, 0.0))
    if not math.isfinite(hi):
        hi = 1.0
        for _ in range(200):
            s, _ = line_slope(hi, p, dp, t, dt, w_pf, w_b, w_pt, wr, False)
            if s > 0.0:
                break
            hi *= 2.0
    return minimise_on_interval(hi, p, dp, t, dt, w_pf, w_b, w_pt, wr, 1e-3)


# -------------------------------------------------------------------------------------------- Newton
@njit(cache=True)
def newton(c, nu, G, h_e, J, tau_e, tau_L, tau_H,
           pidx, pscale, w_pf, w_b, act_joint, act_sign, w_pt, wr,
           cl_ptr, cl_rows, con_ptr, cl_cons, kb_ptr, hb_ptr, ct_cluster, ct_local,
           tol, rounding_tol, max_iter):
    """Damped Newton on Phi(c) subject to ``G c = h_e`` from a strictly feasible c (in place).

    Each iteration: the cluster blocks of the Hessian (closed form), one Cholesky per cluster, the 6 x 6
    Schur complement of the balance. The gradient is shifted by the current multiplier estimate,
    ``g - G^T nu`` (``nu`` in place, warm-started across steps), so that near the optimum the step is
    computed from a small reduced gradient and not from the difference of two large vectors.
    Stops when the Newton decrement ``lambda = sqrt(dc^T H dc)`` satisfies ``lambda / sqrt(|Phi|) <=
    tol`` (``lambda^2 / 2`` estimates ``Phi - Phi*``).

    Returns (status, iterations, Phi, lambda / sqrt(|Phi|)).
    """
    n = pidx.shape[0]
    nm = c.size
    n_act = act_joint.size
    nk, nh = max(kb_ptr[-1], 1), max(hb_ptr[-1], 1)
    # every work array a view of one allocation (a call allocates once: the step is short, and a cold
    # allocator is not)
    buf = np.empty(8 * n + 4 * n_act + nk + nh + 9 * nm + 42)
    o = 0
    p = buf[o:o + 4 * n].reshape((n, 4))
    o += 4 * n
    dp = buf[o:o + 4 * n].reshape((n, 4))
    o += 4 * n
    t = buf[o:o + n_act]
    o += n_act
    dt = buf[o:o + n_act]
    o += n_act
    dt[:] = 0.0
    r0 = buf[o:o + n_act]
    o += n_act
    coef = buf[o:o + n_act]
    o += n_act
    kblk = buf[o:o + nk]
    o += nk
    hbuf = buf[o:o + nh]
    o += nh
    g = buf[o:o + nm]
    o += nm
    dc = buf[o:o + nm]
    o += nm
    X = buf[o:o + 7 * nm].reshape((nm, 7))
    o += 7 * nm
    S_last = buf[o:o + 36].reshape((6, 6))
    o += 36
    # steps stay on G dc = 0: the start is on the balance (moved there by G^+, which also leaves alone
    # any part of h_e outside the range of a rank-deficient G)
    r_p = buf[o:o + 6]
    r_p[:] = 0.0
    fill_blocks(J, tau_e, tau_L, tau_H, act_joint, act_sign, cl_ptr, cl_rows, con_ptr, cl_cons, kb_ptr,
                kblk, r0)
    coords(c, pidx, pscale, p)
    residuals(c, r0, kblk, cl_ptr, cl_rows, con_ptr, cl_cons, kb_ptr, t)
    phi = value(p, t, w_pf, w_b, w_pt, wr)
    if not math.isfinite(phi):
        return NUMERICAL, 0, phi, np.inf
    kkt = np.inf
    blind = 0
    for it in range(max_iter + 1):
        gradient(p, t, pidx, pscale, w_pf, w_b, w_pt, wr, kblk, cl_ptr, cl_rows, con_ptr, cl_cons, kb_ptr,
                 coef, g)
        for j in range(nm):
            acc = 0.0
            for r in range(6):
                acc += G[r, j] * nu[r]
            g[j] -= acc
        kkt = np.inf
        if it > 0:
            # first the decrement in the metric of the last factorisation, a KKT residual that reuses it:
            # it equals the Newton decrement up to the relative change of H over the step just taken,
            # and a step that has converged then costs no factorisation
            delta = schur_resolve(G, g, r_p, cl_ptr, cl_rows, hb_ptr, hbuf, X, S_last, dc)
            lam2 = 0.0
            for j in range(nm):
                lam2 -= g[j] * dc[j]
            kkt = math.sqrt(max(lam2, 0.0) / max(abs(phi), 1e-300))
            if kkt <= tol:
                for r in range(6):
                    nu[r] -= delta[r]
        if not kkt <= tol:
            assemble(0, p, t, 0.0, w_b, wr, pscale, ct_cluster, ct_local, kblk, cl_ptr, con_ptr, cl_cons,
                     kb_ptr, hb_ptr, hbuf)
            if not factor_all(cl_ptr, hb_ptr, hbuf):
                return NUMERICAL, it, phi, np.inf
            delta = schur_step(G, g, r_p, cl_ptr, cl_rows, hb_ptr, hbuf, X, dc, S_last)
            lam2 = 0.0
            for j in range(nm):
                lam2 -= g[j] * dc[j]
            for r in range(6):
                nu[r] -= delta[r]
            kkt = math.sqrt(max(lam2, 0.0) / max(abs(phi), 1e-300))
        if not math.isfinite(kkt):
            return NUMERICAL, it, phi, kkt
        # the line search needs the slope of Phi itself: g + G^T nu_old = g_shifted + G^T (nu + delta)
        coords(dc, pidx, pscale, dp)
        dt[:] = 0.0
        residuals(dc, dt, kblk, cl_ptr, cl_rows, con_ptr, cl_cons, kb_ptr, dt)
        s0, _ = line_slope(0.0, p, dp, t, dt, w_pf, w_b, w_pt, wr, False)
        if kkt <= tol:
            # the step is nearly free here and gains the last digits: take it when it is a full one
            if BOUNDARY_FRACTION * alpha_max(p, dp, t, dt, 0.0, 0.0) > 1.0:
                f1 = line_value(1.0, p, dp, t, dt, w_pf, w_b, w_pt, wr)
                if f1 <= phi:
                    for j in range(nm):
                        c[j] += dc[j]
                    phi = f1
            return CONVERGED, it, phi, kkt
        if it == max_iter:
            break
        a = min(1.0, BOUNDARY_FRACTION * alpha_max(p, dp, t, dt, 0.0, 0.0))
        accepted = False
        if kkt <= 1e-6 and a == 1.0 and blind < 3:
            # inside the quadratic region Phi - Phi* ~ lambda^2 / 2 is below the rounding of Phi once
            # kkt < 1e-8, so no value test can tell a good step: a full Newton step is one (the next
            # decrement, computed from gradients, shows it)
            accepted = True
            blind += 1
        elif s0 < 0.0:
            for _ in range(30):
                f_a = line_value(a, p, dp, t, dt, w_pf, w_b, w_pt, wr)
                if f_a <= phi + ARMIJO * a * s0:
                    accepted = f_a < phi  # equal: the decrease is below the rounding of Phi
                    break
                a *= 0.5
            if not accepted:
                # Armijo on values fails where the decrease is at the rounding of Phi: the slope-based
                # exact search still finds the minimiser
                a = exact_step(1.0, p, dp, t, dt, w_pf, w_b, w_pt, wr)
                accepted = a > 0.0 and line_value(a, p, dp, t, dt, w_pf, w_b, w_pt, wr) < phi
        if not accepted:
            status = CONVERGED if kkt <= rounding_tol else NO_DESCENT
            return status, it, phi, kkt
        for j in range(nm):
            c[j] += a * dc[j]
        coords(c, pidx, pscale, p)
        residuals(c, r0, kblk, cl_ptr, cl_rows, con_ptr, cl_cons, kb_ptr, t)
        phi = value(p, t, w_pf, w_b, w_pt, wr)
        if not math.isfinite(phi):
            return NUMERICAL, it + 1, phi, np.inf
    return MAX_ITER, max_iter, phi, kkt


# ------------------------------------------------------------------------------------------- phase I
@njit(cache=True)
def phase_one(c, G, h_e, J, tau_e, tau_L, tau_H,
              pidx, pscale, act_joint, act_sign,
              cl_ptr, cl_rows, con_ptr, cl_cons, kb_ptr, hb_ptr, ct_cluster, ct_local,
              s_cap, rtol, max_newton):
    """Phase I: maximise s subject to ``P(c) - s I > 0``, ``G c = h_e``, ``s < s_cap`` (Section V's
    problem, ``max lambda_min(P)``, solved exactly) by a barrier method on the same kernels.

    Centres ``f_t(c, s) = -t s - sum log det(F_i - s I) - sum log(t_k - s) - log(s_cap - s)`` by Newton
    (the (c, s) Hessian is the P-metric at the shifted point, cluster block diagonal plus a border in s;
    the balance and s are eliminated by a 7 x 7 Schur complement), then raises t. At a centre ``s`` is
    within ``nu_b / t`` of the optimum ``s*`` (``nu_b`` the barrier's parameter), so:

    - ``s > 0`` and ``s >= nu_b / t`` (or ``s >= s_cap / 2``): a strictly feasible, well centred c:
      FEASIBLE;
    - ``s + nu_b / t <= 0``: no strictly feasible c exists; refined until ``nu_b / t <= rtol max(1,
      |s|)``, s is the margin: INFEASIBLE;
    - otherwise after ``max_newton`` Newton steps: UNDECIDED (the caller asks the conic solver).

    ``c`` (in) is any point on the balance (``G^+ h_e``); (out) the last centre; steps keep ``G dc = 0``.
    Returns (verdict, s, iterations).
    """
    n = pidx.shape[0]
    nm = c.size
    n_act = act_joint.size
    p = np.empty((n, 4))
    dp = np.empty((n, 4))
    t = np.empty(n_act)
    dt = np.empty(n_act)
    r0 = np.empty(n_act)
    kblk = np.empty(max(kb_ptr[-1], 1))
    hbuf = np.empty(max(hb_ptr[-1], 1))
    g = np.zeros(nm)
    h = np.zeros(nm)  # d^2 f / dc ds
    coef = np.empty(n_act)
    coef2 = np.empty(n_act)
    Xg = np.empty((nm, 8))
    dc = np.empty(nm)
    col = np.empty(max(64, nm))
    dummy = np.empty(0)
    fill_blocks(J, tau_e, tau_L, tau_H, act_joint, act_sign, cl_ptr, cl_rows, con_ptr, cl_cons, kb_ptr,
                kblk, r0)
    coords(c, pidx, pscale, p)
    residuals(c, r0, kblk, cl_ptr, cl_rows, con_ptr, cl_cons, kb_ptr, t)
    lam = lambda_min(p, t)
    scale = max(1e-6, s_cap)
    s = min(lam, s_cap) - max(abs(lam), scale)
    # a cap on each normal force keeps the centre finite where internal forces are not bounded by any
    # torque limit (no limits, or a contact no limited joint moves); at an infeasible verdict it must
    # not bind, else the verdict is left to the conic solver
    z_cap = 0.0
    for i in range(n):
        z_cap = max(z_cap, abs(p[i, 0]), math.sqrt(p[i, 1] ** 2 + p[i, 2] ** 2 + p[i, 3] ** 2))
    for r in range(3):
        z_cap = max(z_cap, abs(h_e[r]))
    z_cap = 100.0 * max(z_cap, scale)
    nu_b = 3.0 * n + n_act + 1.0
    tb = 10.0 * nu_b / max(abs(s), scale)
    total = 0
    while total < max_newton:
        # -- centring for this tb
        for _ in range(60):
            total += 1
            # gradient and Hessian of f_t in (c, s)
            g[:] = 0.0
            h[:] = 0.0
            gs = -tb + 1.0 / (s_cap - s)
            hss = 1.0 / ((s_cap - s) ** 2)
            f0 = -tb * s - math.log(s_cap - s)
            for i in range(n):
                z = p[i, 0] - s
                d = z * z - (p[i, 1] ** 2 + p[i, 2] ** 2 + p[i, 3] ** 2)
                f0 -= math.log(d)
                # -log d: d/dz = -2 z / d, d/du = 2 u / d; s enters as -z
                zc = z_cap - p[i, 0]
                f0 -= math.log(zc)
                g[pidx[i, 0]] += pscale[i, 0] * (-2.0 * z / d + 1.0 / zc)
                gs += 2.0 * z / d
                hzz = 4.0 * z * z / (d * d) - 2.0 / d
                hss += hzz
                h[pidx[i, 0]] -= pscale[i, 0] * hzz
                for sl in range(1, 4):
                    k = pidx[i, sl]
                    if k >= 0:
                        g[k] += pscale[i, sl] * 2.0 * p[i, sl] / d
                        hzu = -4.0 * z * p[i, sl] / (d * d)
                        h[k] -= pscale[i, sl] * hzu
            for k in range(n_act):
                r = t[k] - s
                f0 -= math.log(r)
                coef[k] = -1.0 / r
                coef2[k] = -1.0 / (r * r)
                gs += 1.0 / r
                hss += 1.0 / (r * r)
            k_times(coef, kblk, cl_ptr, cl_rows, con_ptr, cl_cons, kb_ptr, g)
            k_times(coef2, kblk, cl_ptr, cl_rows, con_ptr, cl_cons, kb_ptr, h)
            assemble(1, p, t, s, dummy, dummy, pscale, ct_cluster, ct_local, kblk, cl_ptr, con_ptr,
                     cl_cons, kb_ptr, hb_ptr, hbuf)
            for i in range(n):
                C = ct_cluster[i]
                m = cl_ptr[C + 1] - cl_ptr[C]
                lz = ct_local[i, 0]
                hbuf[hb_ptr[C] + lz * m + lz] += (pscale[i, 0] / (z_cap - p[i, 0])) ** 2
            if not factor_all(cl_ptr, hb_ptr, hbuf):
                return UNDECIDED, s, total
            # Schur complement in (nu, ds): X = H^-1 [G^T | h | g] per cluster
            S = np.zeros((7, 7))
            rhs = np.zeros(7)
            Sg = np.zeros(6)
            Shg = 0.0
            for C in range(cl_ptr.size - 1):
                lo, hi = cl_ptr[C], cl_ptr[C + 1]
                m = hi - lo
                for q in range(8):
                    for a in range(m):
                        row = cl_rows[lo + a]
                        col[a] = G[q, row] if q < 6 else (h[row] if q == 6 else g[row])
                    cho_solve(hbuf, hb_ptr[C], m, col)
                    for a in range(m):
                        Xg[lo + a, q] = col[a]
                for a in range(m):
                    row = cl_rows[lo + a]
                    for r in range(7):
                        vr = G[r, row] if r < 6 else h[row]
                        for q in range(7):
                            S[r, q] += vr * Xg[lo + a, q]
                        if r < 6:
                            Sg[r] += vr * Xg[lo + a, 7]
                        else:
                            Shg += vr * Xg[lo + a, 7]
            # unknowns x = (nu (6), ds): dc = -X_g - X_G nu - X_h ds
            # G dc = r_p:        -S_GG nu - S_Gh ds = r_p + Sg
            # h.dc + hss ds = -gs: -S_hG nu + (hss - S_hh) ds = -gs + Shg
            A = np.empty((7, 7))
            for r in range(7):
                for q in range(7):
                    A[r, q] = -S[r, q]
            A[6, 6] += hss
            for r in range(6):
                rhs[r] = Sg[r]  # steps on G dc = 0 (the start is on the balance)
            rhs[6] = -gs + Shg
            # symmetric indefinite 7 x 7 (singular when G has rank < 6): LU, else least squares
            sol = small_solve(A, rhs)
            ds = sol[6]
            lam2 = 0.0
            for C in range(cl_ptr.size - 1):
                lo, hi = cl_ptr[C], cl_ptr[C + 1]
                for a in range(hi - lo):
                    acc = Xg[lo + a, 7] + Xg[lo + a, 6] * ds
                    for q in range(6):
                        acc += Xg[lo + a, q] * sol[q]
                    dc[cl_rows[lo + a]] = -acc
            for j in range(nm):
                lam2 -= g[j] * dc[j]
            lam2 -= gs * ds
            if lam2 <= 1e-9:
                break
            # backtracking on f_t inside the shifted cones
            coords(dc, pidx, pscale, dp)
            dt[:] = 0.0
            residuals(dc, dt, kblk, cl_ptr, cl_rows, con_ptr, cl_cons, kb_ptr, dt)
            a = alpha_max(p, dp, t, dt, s, ds)
            if ds > 0.0:
                a = min(a, (s_cap - s) / ds)
            for i in range(n):
                if dp[i, 0] > 0.0:
                    a = min(a, (z_cap - p[i, 0]) / dp[i, 0])
            a = min(1.0, BOUNDARY_FRACTION * a)
            slope = -lam2
            ok = False
            for _ in range(40):
                f1 = -tb * (s + a * ds)
                cap_gap = s_cap - (s + a * ds)
                valid = cap_gap > 0.0
                if valid:
                    f1 -= math.log(cap_gap)
                    for i in range(n):
                        zc = z_cap - p[i, 0] - a * dp[i, 0]
                        if not zc > 0.0:
                            valid = False
                            break
                        f1 -= math.log(zc)
                        zz = p[i, 0] + a * dp[i, 0] - s - a * ds
                        dd = zz * zz - ((p[i, 1] + a * dp[i, 1]) ** 2 + (p[i, 2] + a * dp[i, 2]) ** 2
                                        + (p[i, 3] + a * dp[i, 3]) ** 2)
                        if not (zz > 0.0 and dd > 0.0):
                            valid = False
                            break
                        f1 -= math.log(dd)
                if valid:
                    for k in range(n_act):
                        rr = t[k] + a * dt[k] - s - a * ds
                        if not rr > 0.0:
                            valid = False
                            break
                        f1 -= math.log(rr)
                if valid and f1 <= f0 + ARMIJO * a * slope:
                    ok = True
                    break
                a *= 0.5
            if not ok:
                break
            for j in range(nm):
                c[j] += a * dc[j]
            s += a * ds
            coords(c, pidx, pscale, p)
            residuals(c, r0, kblk, cl_ptr, cl_rows, con_ptr, cl_cons, kb_ptr, t)
            if lambda_min(p, t) >= 0.5 * s_cap:
                return FEASIBLE, min(lambda_min(p, t), s_cap), total
            if total >= max_newton:
                break
        # -- verdict at this centre; s is the true lambda_min lower bound of the point itself
        s_true = min(lambda_min(p, t), s_cap)
        gap = nu_b / tb
        if s_true > 0.0 and (s_true >= gap or s_true >= 0.5 * s_cap):
            return FEASIBLE, s_true, total
        if s_true + gap <= 0.0:
            if gap <= rtol * max(1.0, abs(s_true)):
                for i in range(n):
                    if z_cap - p[i, 0] < 0.01 * z_cap:
                        return UNDECIDED, s_true, total  # the force cap binds: not a proof
                return INFEASIBLE, s_true, total
            tb *= 100.0  # proved infeasible: only the margin's digits are left to refine
        else:
            tb *= 20.0
    return UNDECIDED, min(lambda_min(p, t), s_cap), total


# -------------------------------------------------------------------------- the paper's flow (23)-(25)
@njit(cache=True)
def flow_metric(G, inv_metric, kblk, cl_ptr, cl_rows, con_ptr, kb_ptr, hb_ptr, hbuf, X0):
    """Factor ``H0 = M_G^-1 + K K^T`` by cluster and its Schur complement ``S0 = G H0^-1 G^T``: the
    constant metric of the flow (eq. 23 in c, :mod:`gfocli.solvers.projection`). Returns S0 (6, 6)."""
    hbuf[:] = 0.0
    for C in range(cl_ptr.size - 1):
        lo, hi = cl_ptr[C], cl_ptr[C + 1]
        m = hi - lo
        a_C = con_ptr[C + 1] - con_ptr[C]
        off = hb_ptr[C]
        koff = kb_ptr[C]
        for r in range(m):
            hbuf[off + r * m + r] = inv_metric[cl_rows[lo + r]]
            for q in range(m):
                acc = 0.0
                for b in range(a_C):
                    acc += kblk[koff + r * a_C + b] * kblk[koff + q * a_C + b]
                hbuf[off + r * m + q] += acc
    S = np.zeros((6, 6))
    if not factor_all(cl_ptr, hb_ptr, hbuf):
        S[0, 0] = np.nan
        return S
    col = np.empty(max(64, c_max(cl_ptr)))
    for C in range(cl_ptr.size - 1):
        lo, hi = cl_ptr[C], cl_ptr[C + 1]
        m = hi - lo
        for q in range(6):
            for a in range(m):
                col[a] = G[q, cl_rows[lo + a]]
            cho_solve(hbuf, hb_ptr[C], m, col)
            for a in range(m):
                X0[lo + a, q] = col[a]
        for a in range(m):
            row = cl_rows[lo + a]
            for r in range(6):
                for q in range(6):
                    S[r, q] += G[r, row] * X0[lo + a, q]
    return 0.5 * (S + S.T)


@njit(cache=True)
def c_max(cl_ptr):
    m = 0
    for C in range(cl_ptr.size - 1):
        m = max(m, cl_ptr[C + 1] - cl_ptr[C])
    return m


@njit(cache=True)
def flow_project(r, G, S0, cl_ptr, cl_rows, hb_ptr, hbuf, X0, out):
    """``out = Pi r``, ``Pi = H0^-1 - H0^-1 G^T S0^-1 G H0^-1`` (the c-part of eq. 23's Q)."""
    w = np.zeros(6)
    block_solve(r, cl_ptr, cl_rows, hb_ptr, hbuf, out)
    for C in range(cl_ptr.size - 1):
        for a in range(cl_ptr[C + 1] - cl_ptr[C]):
            row = cl_rows[cl_ptr[C] + a]
            for q in range(6):
                w[q] += G[q, row] * out[row]
    v = psd_solve6(S0, w)
    for C in range(cl_ptr.size - 1):
        lo, hi = cl_ptr[C], cl_ptr[C + 1]
        for a in range(hi - lo):
            acc = 0.0
            for q in range(6):
                acc += X0[lo + a, q] * v[q]
            out[cl_rows[lo + a]] -= acc


@njit(cache=True)
def pmetric_kkt(p, t, g, phi, G, pscale, ct_cluster, ct_local, kblk, cl_ptr, cl_rows, con_ptr, cl_cons,
                kb_ptr, hb_ptr, hbuf, X):
    """The flow's stopping measure: the projected gradient in the P-metric relative to Phi.

    With ``Hp`` the Hessian of ``-log det P(c)`` (cluster blocks), ``nu`` the Hp^-1-weighted least-squares
    multiplier and ``w = g - G^T nu``: ``sqrt(w^T Hp^-1 w) / |Phi|``.
    """
    nm = g.size
    dummy = np.empty(0)
    assemble(1, p, t, 0.0, dummy, dummy, pscale, ct_cluster, ct_local, kblk, cl_ptr, con_ptr, cl_cons,
             kb_ptr, hb_ptr, hbuf)
    if not factor_all(cl_ptr, hb_ptr, hbuf):
        return np.inf
    zero = np.zeros(6)
    w = np.empty(nm)
    tmp = np.empty(nm)
    delta = schur_step(G, g, zero, cl_ptr, cl_rows, hb_ptr, hbuf, X, tmp, np.empty((6, 6)))  # delta = -nu
    for j in range(nm):
        acc = g[j]
        for r in range(6):
            acc += G[r, j] * delta[r]
        w[j] = acc
    block_solve(w, cl_ptr, cl_rows, hb_ptr, hbuf, tmp)  # tmp = Hp^-1 w
    q = 0.0
    for C in range(cl_ptr.size - 1):
        for a in range(cl_ptr[C + 1] - cl_ptr[C]):
            row = cl_rows[cl_ptr[C] + a]
            q += w[row] * tmp[row]
    return math.sqrt(max(q, 0.0)) / max(abs(phi), 1e-300)


@njit(cache=True)
def p_metric_norm(p, dp, t, dt):
    """``||D||_P = sqrt(tr(P^-1 D P^-1 D))``: per 2x2 block with ``A = F^-1``, ``B = dF`` in Pauli
    coordinates ``tr(ABAB) = 2 [(a0 b0 + a.b)^2 + |a0 b + b0 a|^2 - |a x b|^2]``; torques ``(dt / t)^2``."""
    acc = 0.0
    for i in range(p.shape[0]):
        z = p[i, 0]
        d = z * z - (p[i, 1] ** 2 + p[i, 2] ** 2 + p[i, 3] ** 2)
        a0 = z / d
        a1, a2, a3 = -p[i, 1] / d, -p[i, 2] / d, -p[i, 3] / d
        b0, b1, b2, b3 = dp[i, 0], dp[i, 1], dp[i, 2], dp[i, 3]
        scal = a0 * b0 + a1 * b1 + a2 * b2 + a3 * b3
        v1, v2, v3 = a0 * b1 + b0 * a1, a0 * b2 + b0 * a2, a0 * b3 + b0 * a3
        x1, x2, x3 = a2 * b3 - a3 * b2, a3 * b1 - a1 * b3, a1 * b2 - a2 * b1
        acc += 2.0 * (scal * scal + v1 * v1 + v2 * v2 + v3 * v3 - (x1 * x1 + x2 * x2 + x3 * x3))
    for k in range(t.size):
        acc += (dt[k] / t[k]) ** 2
    return math.sqrt(max(acc, 0.0))


@njit(cache=True)
def x_norm(p, t, w_pf, w_b, w_pt, wr):
    """``||X(P)||_P`` with ``X = P^-1 W_b P^-1 - W_p`` (the paper's Dikin normaliser, eq. 25)."""
    acc = 0.0
    for i in range(p.shape[0]):
        r = math.sqrt(p[i, 1] ** 2 + p[i, 2] ** 2 + p[i, 3] ** 2)
        for lam in (p[i, 0] - r, p[i, 0] + r):
            acc += ((w_b[i] / (lam * lam) - w_pf[i]) / lam) ** 2
    for k in range(t.size):
        acc += ((wr[k] / (t[k] * t[k]) - w_pt[k]) / t[k]) ** 2
    return math.sqrt(acc)


@njit(cache=True)
def flow(c, G, h_e, G_pinv, J, tau_e, tau_L, tau_H, inv_metric,
         pidx, pscale, w_pf, w_b, act_joint, act_sign, w_pt, wr,
         cl_ptr, cl_rows, con_ptr, cl_cons, kb_ptr, hb_ptr, ct_cluster, ct_local,
         dikin, paper_normaliser, tol, rounding_tol, max_iter, check_every):
    """The paper's projected gradient flow from a strictly feasible c (in place): Euler steps (eq. 24)
    with a bounded exact line search, or Dikin-type steps (eq. 25, with the sign that goes downhill)
    normalised by the P-norm of the step (default) or ``||X||_P`` (``paper_normaliser``).

    The direction is ``Pi (-grad Phi)`` (the c-part of ``Q xi(X)``, :mod:`gfocli.solvers.projection`),
    made exactly balance-preserving by ``d -= G^+ G d``; each new point is moved back onto ``G c = h_e``
    when that keeps it interior. Stops when the P-metric KKT residual (:func:`pmetric_kkt`, every
    ``check_every`` iterations) is below tol.

    Returns (status, iterations, Phi, kkt).
    """
    n = pidx.shape[0]
    nm = c.size
    n_act = act_joint.size
    p = np.empty((n, 4))
    dp = np.empty((n, 4))
    t = np.empty(n_act)
    dt = np.empty(n_act)
    r0 = np.empty(n_act)
    coef = np.empty(n_act)
    kblk = np.empty(max(kb_ptr[-1], 1))
    hbuf0 = np.empty(max(hb_ptr[-1], 1))
    hbuf = np.empty(max(hb_ptr[-1], 1))
    X0 = np.empty((nm, 6))
    X = np.empty((nm, 7))
    g = np.empty(nm)
    r = np.empty(nm)
    d = np.empty(nm)
    c_new = np.empty(nm)
    fill_blocks(J, tau_e, tau_L, tau_H, act_joint, act_sign, cl_ptr, cl_rows, con_ptr, cl_cons, kb_ptr,
                kblk, r0)
    S0 = flow_metric(G, inv_metric, kblk, cl_ptr, cl_rows, con_ptr, kb_ptr, hb_ptr, hbuf0, X0)
    if not math.isfinite(S0[0, 0]):
        return NUMERICAL, 0, np.nan, np.inf
    coords(c, pidx, pscale, p)
    residuals(c, r0, kblk, cl_ptr, cl_rows, con_ptr, cl_cons, kb_ptr, t)
    phi = value(p, t, w_pf, w_b, w_pt, wr)
    if not math.isfinite(phi):
        return NUMERICAL, 0, phi, np.inf
    kkt = np.inf
    for k in range(max_iter + 1):
        gradient(p, t, pidx, pscale, w_pf, w_b, w_pt, wr, kblk, cl_ptr, cl_rows, con_ptr, cl_cons, kb_ptr,
                 coef, g)
        for j in range(nm):
            r[j] = -g[j]
        flow_project(r, G, S0, cl_ptr, cl_rows, hb_ptr, hbuf0, X0, d)
        _project_balance(d, G, G_pinv)
        slope = 0.0
        for j in range(nm):
            slope += g[j] * d[j]
        floor = not slope < -1e-15 * max(abs(phi), 1.0)
        if k % check_every == 0 or k == max_iter or floor:
            kkt = pmetric_kkt(p, t, g, phi, G, pscale, ct_cluster, ct_local, kblk, cl_ptr, cl_rows, con_ptr,
                              cl_cons, kb_ptr, hb_ptr, hbuf, X)
            if kkt <= tol:
                return CONVERGED, k, phi, kkt
            if floor:
                return (CONVERGED if kkt <= max(tol, rounding_tol) else NO_DESCENT), k, phi, kkt
        if k == max_iter:
            break
        coords(d, pidx, pscale, dp)
        dt[:] = 0.0
        residuals(d, dt, kblk, cl_ptr, cl_rows, con_ptr, cl_cons, kb_ptr, dt)
        if dikin:
            nx = x_norm(p, t, w_pf, w_b, w_pt, wr) if paper_normaliser else p_metric_norm(p, dp, t, dt)
            for j in range(nm):
                d[j] /= nx
            for i in range(n):
                for sl in range(4):
                    dp[i, sl] /= nx
            for kk in range(n_act):
                dt[kk] /= nx
            a = exact_step(1.0, p, dp, t, dt, w_pf, w_b, w_pt, wr)
        else:
            a = exact_step(np.inf, p, dp, t, dt, w_pf, w_b, w_pt, wr)
        for j in range(nm):
            c_new[j] = c[j] + a * d[j]
        phi_new = _rebalanced_value(c_new, G, h_e, G_pinv, pidx, pscale, r0, kblk, cl_ptr, cl_rows, con_ptr,
                                    cl_cons, kb_ptr, w_pf, w_b, w_pt, wr, p, t)
        if a <= 0.0 or not phi_new <= phi:
            coords(c, pidx, pscale, p)
            residuals(c, r0, kblk, cl_ptr, cl_rows, con_ptr, cl_cons, kb_ptr, t)
            kkt = pmetric_kkt(p, t, g, phi, G, pscale, ct_cluster, ct_local, kblk, cl_ptr, cl_rows, con_ptr,
                              cl_cons, kb_ptr, hb_ptr, hbuf, X)
            return (CONVERGED if kkt <= max(tol, rounding_tol) else NO_DESCENT), k, phi, kkt
        c[:] = c_new
        phi = phi_new
    return MAX_ITER, max_iter, phi, kkt


@njit(cache=True)
def _project_balance(d, G, G_pinv):
    """``d -= G^+ G d``: a direction exactly on ``G d = 0`` (to rounding)."""
    _add_pinv(d, G, G_pinv, np.zeros(6))


@njit(cache=True)
def _rebalance(c, G, G_pinv, h_e):
    """``c += G^+ (h_e - G c)``: the nearest point on the balance ``G c = h_e`` (eq. 1)."""
    _add_pinv(c, G, G_pinv, h_e)


@njit(cache=True)
def _add_pinv(x, G, G_pinv, b):
    nm = x.size
    e = np.empty(6)
    for r in range(6):
        acc = b[r]
        for j in range(nm):
            acc -= G[r, j] * x[j]
        e[r] = acc
    for j in range(nm):
        acc = 0.0
        for r in range(6):
            acc += G_pinv[j, r] * e[r]
        x[j] += acc


@njit(cache=True)
def _rebalanced_value(c_new, G, h_e, G_pinv, pidx, pscale, r0, kblk, cl_ptr, cl_rows, con_ptr, cl_cons,
                      kb_ptr, w_pf, w_b, w_pt, wr, p, t):
    """Move ``c_new`` back onto ``G c = h_e`` when that keeps it interior; leave p, t at the point; Phi."""
    c_bal = c_new.copy()
    _rebalance(c_bal, G, G_pinv, h_e)
    coords(c_bal, pidx, pscale, p)
    residuals(c_bal, r0, kblk, cl_ptr, cl_rows, con_ptr, cl_cons, kb_ptr, t)
    if interior(p, t):
        c_new[:] = c_bal
    else:
        coords(c_new, pidx, pscale, p)
        residuals(c_new, r0, kblk, cl_ptr, cl_rows, con_ptr, cl_cons, kb_ptr, t)
    return value(p, t, w_pf, w_b, w_pt, wr)


# -------------------------------------------------------------------------------------- start points
@njit(cache=True)
def start_point(c, G, h_e, G_pinv, J, tau_e, tau_L, tau_H, pidx, pscale, act_joint, act_sign):
    """Move ``c`` onto ``G c = h_e`` (in place) and return ``lambda_min(P(c))`` there (> 0: strictly
    feasible). The residuals come straight from J's active columns (no cluster layout needed)."""
    _rebalance(c, G, G_pinv, h_e)
    return point_lambda_min(c, J, tau_e, tau_L, tau_H, pidx, pscale, act_joint, act_sign)


@njit(cache=True)
def point_lambda_min(c, J, tau_e, tau_L, tau_H, pidx, pscale, act_joint, act_sign):
    """``lambda_min(P(c))`` over the cones and the active torque residuals (eq. 11)."""
    lam = np.inf
    for i in range(pidx.shape[0]):
        v = np.zeros(4)
        for s in range(4):
            k = pidx[i, s]
            if k >= 0:
                v[s] = pscale[i, s] * c[k]
        lam = min(lam, v[0] - math.sqrt(v[1] ** 2 + v[2] ** 2 + v[3] ** 2))
    for k in range(act_joint.size):
        j = act_joint[k]
        tau = tau_e[j]
        for r in range(c.size):
            tau += J[r, j] * c[r]
        res = tau - tau_L[j] if act_sign[k] > 0 else tau_H[j] - tau
        lam = min(lam, res)
    return lam


# ------------------------------------------------------------------------------- packed entry points
# A numba call costs about 0.2 us per argument to dispatch; the structure travels as one int64 and one
# float64 array (:meth:`gfocli.solvers.structure.Structure.packed`), unpacked into views here.
@njit(cache=True)
def unpack(ints, floats):
    """Views of the structure arrays in the packed ``ints`` / ``floats`` (layout: ``Structure.packed``)."""
    n, n_act, nc, nm = ints[0], ints[1], ints[2], ints[3]
    o = 4
    pidx = ints[o:o + 4 * n].reshape((n, 4))
    o += 4 * n
    act_joint = ints[o:o + n_act]
    o += n_act
    cl_ptr = ints[o:o + nc + 1]
    o += nc + 1
    cl_rows = ints[o:o + nm]
    o += nm
    con_ptr = ints[o:o + nc + 1]
    o += nc + 1
    n_cons = con_ptr[nc]
    cl_cons = ints[o:o + n_cons]
    o += n_cons
    kb_ptr = ints[o:o + nc + 1]
    o += nc + 1
    hb_ptr = ints[o:o + nc + 1]
    o += nc + 1
    ct_cluster = ints[o:o + n]
    o += n
    ct_local = ints[o:o + 4 * n].reshape((n, 4))
    f = 0
    pscale = floats[f:f + 4 * n].reshape((n, 4))
    f += 4 * n
    w_pf = floats[f:f + n]
    f += n
    w_b = floats[f:f + n]
    f += n
    act_sign = floats[f:f + n_act]
    f += n_act
    w_pt = floats[f:f + n_act]
    f += n_act
    wr = floats[f:f + n_act]
    f += n_act
    inv_metric = floats[f:f + nm]
    return (pidx, pscale, w_pf, w_b, act_joint, act_sign, w_pt, wr, inv_metric, cl_ptr, cl_rows, con_ptr,
            cl_cons, kb_ptr, hb_ptr, ct_cluster, ct_local)


@njit(cache=True)
def newton_packed(c, nu, G, h_e, J, tau_e, tau_L, tau_H, ints, floats, tol, rounding_tol, max_iter):
    """:func:`newton` on the packed structure."""
    (pidx, pscale, w_pf, w_b, act_joint, act_sign, w_pt, wr, _inv_metric, cl_ptr, cl_rows, con_ptr, cl_cons,
     kb_ptr, hb_ptr, ct_cluster, ct_local) = unpack(ints, floats)
    return newton(c, nu, G, h_e, J, tau_e, tau_L, tau_H, pidx, pscale, w_pf, w_b, act_joint, act_sign, w_pt,
                  wr, cl_ptr, cl_rows, con_ptr, cl_cons, kb_ptr, hb_ptr, ct_cluster, ct_local, tol,
                  rounding_tol, max_iter)


@njit(cache=True)
def flow_packed(c, G, h_e, G_pinv, J, tau_e, tau_L, tau_H, ints, floats, dikin, paper_normaliser, tol,
                rounding_tol, max_iter, check_every):
    """:func:`flow` on the packed structure."""
    (pidx, pscale, w_pf, w_b, act_joint, act_sign, w_pt, wr, inv_metric, cl_ptr, cl_rows, con_ptr, cl_cons,
     kb_ptr, hb_ptr, ct_cluster, ct_local) = unpack(ints, floats)
    return flow(c, G, h_e, G_pinv, J, tau_e, tau_L, tau_H, inv_metric, pidx, pscale, w_pf, w_b, act_joint,
                act_sign, w_pt, wr, cl_ptr, cl_rows, con_ptr, cl_cons, kb_ptr, hb_ptr, ct_cluster, ct_local,
                dikin, paper_normaliser, tol, rounding_tol, max_iter, check_every)


@njit(cache=True)
def phase_one_packed(c, G, h_e, J, tau_e, tau_L, tau_H, ints, floats, s_cap, rtol, max_newton):
    """:func:`phase_one` on the packed structure."""
    (pidx, pscale, _w_pf, _w_b, act_joint, act_sign, _w_pt, _wr, _inv_metric, cl_ptr, cl_rows, con_ptr,
     cl_cons, kb_ptr, hb_ptr, ct_cluster, ct_local) = unpack(ints, floats)
    return phase_one(c, G, h_e, J, tau_e, tau_L, tau_H, pidx, pscale, act_joint, act_sign, cl_ptr, cl_rows,
                     con_ptr, cl_cons, kb_ptr, hb_ptr, ct_cluster, ct_local, s_cap, rtol, max_newton)


@njit(cache=True)
def start_point_packed(c, G, h_e, G_pinv, J, tau_e, tau_L, tau_H, ints, floats):
    """:func:`start_point` on the packed structure."""
    (pidx, pscale, _w_pf, _w_b, act_joint, act_sign, _w_pt, _wr, _inv_metric, _cl_ptr, _cl_rows, _con_ptr,
     _cl_cons, _kb_ptr, _hb_ptr, _ct_cluster, _ct_local) = unpack(ints, floats)
    return start_point(c, G, h_e, G_pinv, J, tau_e, tau_L, tau_H, pidx, pscale, act_joint, act_sign)


@njit(cache=True)
def lambda_min_packed(c, J, tau_e, tau_L, tau_H, ints, floats):
    """:func:`point_lambda_min` on the packed structure."""
    (pidx, pscale, _w_pf, _w_b, act_joint, act_sign, _w_pt, _wr, _inv_metric, _cl_ptr, _cl_rows, _con_ptr,
     _cl_cons, _kb_ptr, _hb_ptr, _ct_cluster, _ct_local) = unpack(ints, floats)
    return point_lambda_min(c, J, tau_e, tau_L, tau_H, pidx, pscale, act_joint, act_sign)


@njit(cache=True)
def solve_packed(opts, cands, nu, G, h_e, G_pinv, G0, J, tau_e, tau_L, tau_H, active, ints, floats, outside,
                 out):
    """One step from its warm-start candidates, in one call: the first candidate that, moved onto the
    balance, is strictly feasible starts Newton (``method`` 0) or the flow (1); then the torques
    ``tau = J^T c + tau_e`` (eq. 4, over J's column pattern) and all 2N residuals (eq. 10).

    First it checks that the structure still applies (the same active set and limits, J zero in the
    ``outside`` runs ``[a0, b0, a1, b1, ...]`` of ``J.ravel()``; else returns -2) and that ``G_pinv``,
    the pseudo-inverse of ``G0``, serves this G (within 1e-9 relative; else -3).

    ``opts = [method (0 Newton, 1 flow), tol, rounding_tol, max_iter, dikin, paper_normaliser,
    check_every]``; ``out = [c (nm), tau (N), tau_R (2N)]``, filled when a candidate was used.

    Returns (candidate index, or -1 when none is strictly feasible, status, iterations, Phi, kkt,
    lambda_min).
    """
    (pidx, pscale, w_pf, w_b, act_joint, act_sign, w_pt, wr, inv_metric, cl_ptr, cl_rows, con_ptr, cl_cons,
     kb_ptr, hb_ptr, ct_cluster, ct_local) = unpack(ints, floats)
    jcol_ptr, jcol_rows, st_active, st_tau_L, st_tau_H = unpack_columns(ints, floats)
    method, tol, rounding_tol = int(opts[0]), opts[1], opts[2]
    max_iter, dikin, paper_normaliser, check_every = int(opts[3]), opts[4] != 0.0, opts[5] != 0.0, int(opts[6])
    N = tau_e.size
    nm_ = cands.shape[1]
    c_out = out[:nm_]
    tau_out = out[nm_:nm_ + N]
    tauR_out = out[nm_ + N:]
    for j in range(N):
        if tau_L[j] != st_tau_L[j] or tau_H[j] != st_tau_H[j]:
            return -2, NUMERICAL, 0, np.nan, np.inf, np.nan
    for k in range(2 * N):
        if active[k] != (st_active[k] != 0):
            return -2, NUMERICAL, 0, np.nan, np.inf, np.nan
    J_flat = J.ravel()
    for q in range(0, outside.size, 2):
        for e in range(outside[q], outside[q + 1]):
            if J_flat[e] != 0.0:
                return -2, NUMERICAL, 0, np.nan, np.inf, np.nan
    g_max = 0.0
    g_diff = 0.0
    for r in range(6):
        for j in range(G.shape[1]):
            g_max = max(g_max, abs(G0[r, j]))
            g_diff = max(g_diff, abs(G0[r, j] - G[r, j]))
    if not g_diff <= 1e-9 * g_max:
        return -3, NUMERICAL, 0, np.nan, np.inf, np.nan
    n, n_act = pidx.shape[0], act_joint.size
    nk = max(kb_ptr[-1], 1)
    buf = np.empty(nk + 2 * n_act + 4 * n)
    kblk = buf[:nk]
    r0 = buf[nk:nk + n_act]
    t = buf[nk + n_act:nk + 2 * n_act]
    p = buf[nk + 2 * n_act:].reshape((n, 4))
    fill_blocks(J, tau_e, tau_L, tau_H, act_joint, act_sign, cl_ptr, cl_rows, con_ptr, cl_cons, kb_ptr, kblk,
                r0)
    used = -1
    for k in range(cands.shape[0]):
        ok = True
        for j in range(cands.shape[1]):
            c_out[j] = cands[k, j]
            if not math.isfinite(c_out[j]):
                ok = False
        if not ok:
            continue
        _rebalance(c_out, G, G_pinv, h_e)
        coords(c_out, pidx, pscale, p)
        residuals(c_out, r0, kblk, cl_ptr, cl_rows, con_ptr, cl_cons, kb_ptr, t)
        if interior(p, t):
            used = k
            break
    if used < 0:
        return -1, NUMERICAL, 0, np.nan, np.inf, np.nan
    if method == 0:
        status, iters, phi, kkt = newton(c_out, nu, G, h_e, J, tau_e, tau_L, tau_H, pidx, pscale, w_pf, w_b,
                                         act_joint, act_sign, w_pt, wr, cl_ptr, cl_rows, con_ptr, cl_cons,
                                         kb_ptr, hb_ptr, ct_cluster, ct_local, tol, rounding_tol, max_iter)
    else:
        status, iters, phi, kkt = flow(c_out, G, h_e, G_pinv, J, tau_e, tau_L, tau_H, inv_metric, pidx, pscale,
                                       w_pf, w_b, act_joint, act_sign, w_pt, wr, cl_ptr, cl_rows, con_ptr,
                                       cl_cons, kb_ptr, hb_ptr, ct_cluster, ct_local, dikin, paper_normaliser,
                                       tol, rounding_tol, max_iter, check_every)
    torques(c_out, J, tau_e, tau_L, tau_H, jcol_ptr, jcol_rows, tau_out, tauR_out)
    coords(c_out, pidx, pscale, p)
    residuals(c_out, r0, kblk, cl_ptr, cl_rows, con_ptr, cl_cons, kb_ptr, t)
    return used, status, iters, phi, kkt, lambda_min(p, t)


@njit(cache=True)
def torques(c, J, tau_e, tau_L, tau_H, jcol_ptr, jcol_rows, tau_out, tauR_out):
    """``tau = J^T c + tau_e`` over J's column pattern, and ``tau_R = [tau - tau_L; tau_H - tau]``."""
    N = tau_e.size
    for j in range(N):
        acc = tau_e[j]
        for q in range(jcol_ptr[j], jcol_ptr[j + 1]):
            r = jcol_rows[q]
            acc += J[r, j] * c[r]
        tau_out[j] = acc
        tauR_out[j] = acc - tau_L[j]
        tauR_out[N + j] = tau_H[j] - acc


@njit(cache=True)
def unpack_columns(ints, floats):
    """J's column pattern (``jcol_ptr`` (N+1), ``jcol_rows``), the active mask (2N) and the limits the
    structure was built for, stored after the structure in ``ints`` and ``floats``."""
    n, n_act, nc, nm = ints[0], ints[1], ints[2], ints[3]
    n_cons = 0
    o = 4 + 4 * n + n_act
    o_con = o + (nc + 1) + nm
    n_cons = ints[o_con + nc]
    o = o_con + (nc + 1) + n_cons + 2 * (nc + 1) + n + 4 * n
    N = ints[o]
    jcol_ptr = ints[o + 1:o + 2 + N]
    o_rows = o + 2 + N
    jcol_rows = ints[o_rows:o_rows + jcol_ptr[N]]
    o_act = o_rows + jcol_ptr[N]
    st_active = ints[o_act:o_act + 2 * N]
    f = 6 * n + 3 * n_act + nm
    return jcol_ptr, jcol_rows, st_active, floats[f:f + N], floats[f + N:f + 2 * N]


# ------------------------------------------------------------------------------------------ a warm step
#: entries of ``opts`` (:func:`solve_packed`) and of the head of ``cfg`` (:func:`warm_step`)
N_OPTS = 7
#: the head of a warm step's ``cfg``: ``opts``, then the predictor flag and the length of ``floats``
CFG_HEAD = N_OPTS + 2
#: the head of a sequence's ``state``: the balance multiplier (6), then how many past optima follow
STATE_HEAD = 7


@njit(cache=True)
def warm_step(cfg, ints_all, state, G, h_e, J, tau_e, tau_L, tau_H, active, out):
    """One step of a sequence from its own history, in one call with few arguments (a call's cost grows
    with their number; this is the whole of a warm step, so it counts).

    - ``cfg = [opts (N_OPTS) | predictor | len(floats) | floats | G0 (6 nm) | G0^+ (nm 6)]``: the
      settings, the structure's floats and the cached pseudo-inverse (:func:`solve_packed`'s arguments);
    - ``ints_all = [len(ints) | ints | outside runs]``;
    - ``state = [nu (6) | h | c_{j-1} (nm) | c_{j-2} (nm)]``, ``h`` (0, 1, 2) past optima: the
      candidates are the prediction ``2 c_{j-1} - c_{j-2}`` (with ``predictor`` and h = 2), then
      ``c_{j-1}``. A step that ends with an optimum (or the iteration cap) pushes it into the history; a
      Newton step that converged stores its multiplier. Otherwise ``state`` is left as it was, so that
      the caller can take the step again by another path.

    Returns :func:`solve_packed`'s tuple (-1 also when the history is empty).
    """
    nm = G.shape[1]
    nf = int(cfg[N_OPTS + 1])
    opts = cfg[:N_OPTS]
    floats = cfg[CFG_HEAD:CFG_HEAD + nf]
    o = CFG_HEAD + nf
    G0 = cfg[o:o + 6 * nm].reshape((6, nm))
    G_pinv = cfg[o + 6 * nm:o + 12 * nm].reshape((nm, 6))
    ni = ints_all[0]
    ints = ints_all[1:1 + ni]
    outside = ints_all[1 + ni:]
    h = int(state[6])
    if h == 0 or state.size != STATE_HEAD + 2 * nm:
        return -1, NUMERICAL, 0, np.nan, np.inf, np.nan
    last = state[STATE_HEAD:STATE_HEAD + nm]
    prev = state[STATE_HEAD + nm:STATE_HEAD + 2 * nm]
    if h >= 2 and cfg[N_OPTS] != 0.0:
        cands = np.empty((2, nm))
        for j in range(nm):
            cands[0, j] = 2.0 * last[j] - prev[j]
            cands[1, j] = last[j]
    else:
        cands = np.empty((1, nm))
        for j in range(nm):
            cands[0, j] = last[j]
    nu = state[:6].copy()
    used, status, iters, phi, kkt, lam = solve_packed(
        opts, cands, nu, G, h_e, G_pinv, G0, J, tau_e, tau_L, tau_H, active, ints, floats, outside, out
    )
    if used >= 0 and status != NUMERICAL and math.isfinite(phi):
        for j in range(nm):
            prev[j] = last[j]
            last[j] = out[j]
        state[6] = min(h + 1, 2)
        if status == CONVERGED and int(opts[0]) == 0:
            for r in range(6):
                state[r] = nu[r]
    return used, status, iters, phi, kkt, lam


def compiled_for(kernel, args):
    """The machine code ``kernel`` (a numba dispatcher) has for the types of ``args``, as a callable that
    takes the same arguments without numba's per-call type dispatch; None when there is none yet (the
    kernel has not been called with these types) or numba does not expose it.

    numba types every argument of every call (``typeof``) to pick the compiled version. For the warm step,
    called at every step with the same types (the workspace's own arrays, and a problem's, which
    :class:`~gfocli.model.problem.GraspProblem` keeps C-contiguous, float64 or bool, read-only), that is a
    quarter of the call when the caches are cold (measured, docs/performance.md). The caller must pass
    arguments of exactly these types: the compiled code does not check them."""
    import numba

    try:
        cres = kernel.overloads.get(tuple(numba.typeof(a) for a in args))
        return None if cres is None else cres.entry_point
    except (AttributeError, TypeError, ValueError):  # another numba's internals: the dispatcher stays
        return None
