"""The paper's projected gradient flow on the cluster structure: the constant metric of eq. (23) in c,
its projection, Euler (eq. 24) and Dikin-type (eq. 25) steps, and the flow's stopping measure
(:mod:`gfocli.solvers.gradient_flow`)."""

from __future__ import annotations

import math

import numpy as np

from .barrier import assemble, coords, fill_blocks, gradient, interior, residuals, value
from .codes import CONVERGED, MAX_ITER, NO_DESCENT, NUMERICAL
from .jit import kernel
from .linalg import (
    block_solve,
    cho_solve,
    copy_into,
    factor_all,
    largest_cluster,
    project_balance,
    psd_solve6,
    rebalance,
    schur_step,
)
from .line import exact_step


@kernel
def flow_metric(G, inv_metric, kblk, cl, hbuf, X0):
    """Factor ``H0 = M_G^-1 + K K^T`` by cluster and its Schur complement ``S0 = G H0^-1 G^T``: the
    constant metric of the flow (eq. 23 in c, :mod:`gfocli.solvers.projection`). Returns S0 (6, 6)."""
    cl_ptr, cl_rows, con_ptr, kb_ptr, hb_ptr = cl.cl_ptr, cl.cl_rows, cl.con_ptr, cl.kb_ptr, cl.hb_ptr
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
    if not factor_all(cl, hbuf):
        S[0, 0] = np.nan
        return S
    col = np.empty(max(64, largest_cluster(cl)))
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
    for r in range(6):
        for q in range(r + 1, 6):
            S[r, q] = S[q, r] = 0.5 * (S[r, q] + S[q, r])
    return S


@kernel
def flow_project(r, G, S0, cl, hbuf, X0, out):
    """``out = Pi r``, ``Pi = H0^-1 - H0^-1 G^T S0^-1 G H0^-1`` (the c-part of eq. 23's Q)."""
    cl_ptr, cl_rows = cl.cl_ptr, cl.cl_rows
    w = np.zeros(6)
    block_solve(r, cl, hbuf, out)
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


@kernel
def pmetric_kkt(p, t, g, phi, G, cones, lim, kblk, cl, hbuf, X):
    """The flow's stopping measure: the projected gradient in the P-metric relative to Phi.

    With ``Hp`` the Hessian of ``-log det P(c)`` (cluster blocks), ``nu`` the Hp^-1-weighted least-squares
    multiplier and ``w = g - G^T nu``: ``sqrt(w^T Hp^-1 w) / |Phi|``.
    """
    cl_ptr, cl_rows = cl.cl_ptr, cl.cl_rows
    nm = g.size
    assemble(1, p, t, 0.0, cones, lim, kblk, cl, hbuf)
    if not factor_all(cl, hbuf):
        return np.inf
    zero = np.zeros(6)
    w = np.empty(nm)
    tmp = np.empty(nm)
    delta = schur_step(G, g, zero, cl, hbuf, X, tmp, np.empty((6, 6)))  # delta = -nu
    for j in range(nm):
        acc = g[j]
        for r in range(6):
            acc += G[r, j] * delta[r]
        w[j] = acc
    block_solve(w, cl, hbuf, tmp)  # tmp = Hp^-1 w
    q = 0.0
    for C in range(cl_ptr.size - 1):
        for a in range(cl_ptr[C + 1] - cl_ptr[C]):
            row = cl_rows[cl_ptr[C] + a]
            q += w[row] * tmp[row]
    return math.sqrt(max(q, 0.0)) / max(abs(phi), 1e-300)


@kernel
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


@kernel
def x_norm(p, t, cones, lim):
    """``||X(P)||_P`` with ``X = P^-1 W_b P^-1 - W_p`` (the paper's Dikin normaliser, eq. 25)."""
    w_pf, w_b, w_pt, wr = cones.w_pf, cones.w_b, lim.w_pt, lim.wr
    acc = 0.0
    for i in range(p.shape[0]):
        r = math.sqrt(p[i, 1] ** 2 + p[i, 2] ** 2 + p[i, 3] ** 2)
        for lam in (p[i, 0] - r, p[i, 0] + r):
            acc += ((w_b[i] / (lam * lam) - w_pf[i]) / lam) ** 2
    for k in range(t.size):
        acc += ((wr[k] / (t[k] * t[k]) - w_pt[k]) / t[k]) ** 2
    return math.sqrt(acc)


@kernel
def flow(c, G, h_e, G_pinv, J, tau_e, tau_L, tau_H, lay, dikin, paper_normaliser, tol, rounding_tol, max_iter,
         check_every):
    """The paper's projected gradient flow from a strictly feasible c (in place): Euler steps (eq. 24)
    with a bounded exact line search, or Dikin-type steps (eq. 25, with the sign that goes downhill)
    normalised by the P-norm of the step (default) or ``||X||_P`` (``paper_normaliser``).

    The direction is ``Pi (-grad Phi)`` (the c-part of ``Q xi(X)``, :mod:`gfocli.solvers.projection`),
    made exactly balance-preserving by ``d -= G^+ G d``; each new point is moved back onto ``G c = h_e``
    when that keeps it interior. Stops when the P-metric KKT residual (:func:`pmetric_kkt`, every
    ``check_every`` iterations) is below tol.

    Returns (status, iterations, Phi, kkt).
    """
    cones, lim, cl = lay.cones, lay.limits, lay.clusters
    n = cones.pidx.shape[0]
    nm = c.size
    n_act = lim.act_joint.size
    p = np.empty((n, 4))
    dp = np.empty((n, 4))
    t = np.empty(n_act)
    dt = np.empty(n_act)
    r0 = np.empty(n_act)
    coef = np.empty(n_act)
    kblk = np.empty(max(cl.kb_ptr[-1], 1))
    hbuf0 = np.empty(max(cl.hb_ptr[-1], 1))
    hbuf = np.empty(max(cl.hb_ptr[-1], 1))
    X0 = np.empty((nm, 6))
    X = np.empty((nm, 7))
    g = np.empty(nm)
    r = np.empty(nm)
    d = np.empty(nm)
    c_new = np.empty(nm)
    fill_blocks(J, tau_e, tau_L, tau_H, lim, cl, kblk, r0)
    S0 = flow_metric(G, lay.inv_metric, kblk, cl, hbuf0, X0)
    if not math.isfinite(S0[0, 0]):
        return NUMERICAL, 0, np.nan, np.inf
    coords(c, cones, p)
    residuals(c, r0, kblk, cl, t)
    phi = value(p, t, cones, lim)
    if not math.isfinite(phi):
        return NUMERICAL, 0, phi, np.inf
    kkt = np.inf
    for k in range(max_iter + 1):
        gradient(p, t, cones, lim, kblk, cl, coef, g)
        for j in range(nm):
            r[j] = -g[j]
        flow_project(r, G, S0, cl, hbuf0, X0, d)
        project_balance(d, G, G_pinv)
        slope = 0.0
        for j in range(nm):
            slope += g[j] * d[j]
        floor = not slope < -1e-15 * max(abs(phi), 1.0)
        if k % check_every == 0 or k == max_iter or floor:
            kkt = pmetric_kkt(p, t, g, phi, G, cones, lim, kblk, cl, hbuf, X)
            if kkt <= tol:
                return CONVERGED, k, phi, kkt
            if floor:
                return (CONVERGED if kkt <= max(tol, rounding_tol) else NO_DESCENT), k, phi, kkt
        if k == max_iter:
            break
        coords(d, cones, dp)
        dt[:] = 0.0
        residuals(d, dt, kblk, cl, dt)
        if dikin:
            nx = x_norm(p, t, cones, lim) if paper_normaliser else p_metric_norm(p, dp, t, dt)
            for j in range(nm):
                d[j] /= nx
            for i in range(n):
                for sl in range(4):
                    dp[i, sl] /= nx
            for kk in range(n_act):
                dt[kk] /= nx
            a = exact_step(1.0, p, dp, t, dt, cones, lim)
        else:
            a = exact_step(np.inf, p, dp, t, dt, cones, lim)
        for j in range(nm):
            c_new[j] = c[j] + a * d[j]
        phi_new = _rebalanced_value(c_new, G, h_e, G_pinv, cones, lim, cl, r0, kblk, p, t)
        if a <= 0.0 or not phi_new <= phi:
            coords(c, cones, p)
            residuals(c, r0, kblk, cl, t)
            kkt = pmetric_kkt(p, t, g, phi, G, cones, lim, kblk, cl, hbuf, X)
            return (CONVERGED if kkt <= max(tol, rounding_tol) else NO_DESCENT), k, phi, kkt
        copy_into(c, c_new)
        phi = phi_new
    return MAX_ITER, max_iter, phi, kkt


@kernel
def _rebalanced_value(c_new, G, h_e, G_pinv, cones, lim, cl, r0, kblk, p, t):
    """Move ``c_new`` back onto ``G c = h_e`` when that keeps it interior; leave p, t at the point; Phi."""
    c_bal = c_new.copy()
    rebalance(c_bal, G, G_pinv, h_e)
    coords(c_bal, cones, p)
    residuals(c_bal, r0, kblk, cl, t)
    if interior(p, t):
        copy_into(c_new, c_bal)
    else:
        coords(c_new, cones, p)
        residuals(c_new, r0, kblk, cl, t)
    return value(p, t, cones, lim)
