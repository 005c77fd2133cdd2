"""Phase I: the largest margin ``max s: P(c) - s I > 0, G c = h_e`` by a barrier Newton on the cluster
structure (Section V's problem, ``max lambda_min(P)``, solved exactly): a strictly feasible start for the
optimiser, or a proof that the step has none (:mod:`gfocli.solvers.initial_point`)."""

from __future__ import annotations

import math

import numpy as np

from .barrier import assemble, coords, fill_blocks, k_times, lambda_min, residuals
from .codes import FEASIBLE, INFEASIBLE, UNDECIDED
from .jit import kernel
from .linalg import factor_all, rebalance, rebalance_drift, small_solve
from .line import BOUNDARY_FRACTION, alpha_max
from .newton import ARMIJO


@kernel
def phase_one(c, G, h_e, G_pinv, J, tau_e, tau_L, tau_H, lay, s_cap, rtol, max_newton):
    """Phase I: maximise s subject to ``P(c) - s I > 0``, ``G c = h_e``, ``s < s_cap`` (Section V's
    problem, ``max lambda_min(P)``, solved exactly) by a barrier method on the same kernels.

    Centres ``f_t(c, s) = -t s - sum log det(F_i - s I) - sum log(t_k - s) - log(s_cap - s)`` by Newton
    (the (c, s) Hessian is the P-metric at the shifted point, cluster block diagonal plus a border in s;
    the balance and s are eliminated by a 7 x 7 Schur complement), then
    raises t. At a centre ``s`` is within ``nu_b / t`` of the optimum ``s*`` (``nu_b`` the barrier's
    parameter; a point with Newton decrement lambda adds a term in lambda), so:

    - ``s > 0`` and ``s >= nu_b / t`` (or ``s >= s_cap / 2``): a strictly feasible, well centred c:
      FEASIBLE;
    - at a centred point, ``s + nu_b / t <= 0``: no strictly feasible c exists; refined until ``nu_b / t <=
      rtol max(1, |s|)``, s is the margin: INFEASIBLE;
    - otherwise (no centre reached: a line search that failed, ``max_newton`` Newton steps, a value
      that is not finite): UNDECIDED (the caller asks the conic solver).

    ``c`` (in) is a point on the balance (``G^+ h_e``; it is first moved onto it by ``G_pinv``, the
    pseudo-inverse of a G within 1e-9 of this one); (out) the last centre. Steps keep ``G dc = 0``, and
    a point that has drifted off ``G c = h_e`` by more than 1e-10 (relative) is moved back onto it.
    Returns (verdict, s, iterations).
    """
    cones, lim, cl = lay.cones, lay.limits, lay.clusters
    pidx, pscale, ct_cluster, ct_local = cones.pidx, cones.pscale, cl.ct_cluster, cl.ct_local
    cl_ptr, cl_rows, hb_ptr = cl.cl_ptr, cl.cl_rows, cl.hb_ptr
    n = pidx.shape[0]
    nm = c.size
    n_act = lim.act_joint.size
    p = np.empty((n, 4))
    dp = np.empty((n, 4))
    t = np.empty(n_act)
    dt = np.empty(n_act)
    r0 = np.empty(n_act)
    kblk = np.empty(max(cl.kb_ptr[-1], 1))
    hbuf = np.empty(max(hb_ptr[-1], 1))
    g = np.zeros(nm)
    h = np.zeros(nm)  # d^2 f / dc ds
    coef = np.empty(n_act)
    coef2 = np.empty(n_act)
    Xg = np.empty((nm, 8))
    B = np.empty((nm, 8))  # [G^T | h | g] by cluster row
    S = np.empty((7, 7))
    Sg = np.empty(6)
    dc = np.empty(nm)
    fill_blocks(J, tau_e, tau_L, tau_H, lim, cl, kblk, r0)
    rebalance(c, G, G_pinv, h_e)  # a start off the balance (by rounding, or a caller's point) would stay off it
    coords(c, cones, p)
    residuals(c, r0, kblk, cl, t)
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
        # -- centring for this tb; only a centred point bounds the margin from above
        centred = False
        decrement = 0.0
        for _ in range(60):
            total += 1
            if not _shifted_interior(p, t, s, z_cap, s_cap):  # the barrier's logarithms need it
                return UNDECIDED, min(lambda_min(p, t), s_cap), total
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
            k_times(coef, kblk, cl, g)
            k_times(coef2, kblk, cl, h)
            assemble(1, p, t, s, cones, lim, kblk, cl, hbuf)
            for i in range(n):
                C = ct_cluster[i]
                m = cl_ptr[C + 1] - cl_ptr[C]
                lz = ct_local[i, 0]
                hbuf[hb_ptr[C] + lz * m + lz] += (pscale[i, 0] / (z_cap - p[i, 0])) ** 2
            if not factor_all(cl, hbuf):
                return UNDECIDED, s, total
            # the balance multiplier nu and ds by the Schur complement of the c block: X = H^-1 [G^T | h | g]
            # per cluster
            Shg = 0.0
            for C in range(cl_ptr.size - 1):
                lo, hi = cl_ptr[C], cl_ptr[C + 1]
                m = hi - lo
                off = hb_ptr[C]
                for a in range(m):  # B = [G^T | h | g], the cluster's rows
                    row = cl_rows[lo + a]
                    for q in range(6):
                        B[lo + a, q] = G[q, row]
                    B[lo + a, 6] = h[row]
                    B[lo + a, 7] = g[row]
                for q in range(8):  # X = H_C^-1 B, column by column (:func:`.linalg.cho_solve`, inlined)
                    for i in range(m):
                        acc = B[lo + i, q]
                        for k in range(i):
                            acc -= hbuf[off + i * m + k] * Xg[lo + k, q]
                        Xg[lo + i, q] = acc / hbuf[off + i * m + i]
                    for i in range(m - 1, -1, -1):
                        acc = Xg[lo + i, q]
                        for k in range(i + 1, m):
                            acc -= hbuf[off + k * m + i] * Xg[lo + k, q]
                        Xg[lo + i, q] = acc / hbuf[off + i * m + i]
            # S = [G^T | h]^T X, Sg and Shg over the rows in cluster order: each entry the same terms summed in
            # the same order as cluster by cluster, eight independent sums at a time (in registers: twice
            # as fast as accumulating in S)
            for r in range(7):
                a0 = a1 = a2 = a3 = a4 = a5 = a6 = a7 = 0.0
                for q in range(nm):
                    v = B[q, r]
                    a0 += v * Xg[q, 0]
                    a1 += v * Xg[q, 1]
                    a2 += v * Xg[q, 2]
                    a3 += v * Xg[q, 3]
                    a4 += v * Xg[q, 4]
                    a5 += v * Xg[q, 5]
                    a6 += v * Xg[q, 6]
                    a7 += v * Xg[q, 7]
                S[r, 0] = a0
                S[r, 1] = a1
                S[r, 2] = a2
                S[r, 3] = a3
                S[r, 4] = a4
                S[r, 5] = a5
                S[r, 6] = a6
                if r < 6:
                    Sg[r] = a7
                else:
                    Shg = a7
            # unknowns x = (nu (6), ds): dc = -X_g - X_G nu - X_h ds
            # G dc = 0 (the point is on the balance):  -S_GG nu - S_Gh ds = Sg
            # h.dc + hss ds = -gs:                      -S_hG nu + (hss - S_hh) ds = -gs + Shg
            # symmetric indefinite 7 x 7, LU (least squares where G has rank < 6). Eliminating ds first
            # (a 6 x 6 PSD complement) is exact in theory but not in floating point: near the centre the
            # s-curvature left after c, hss - S_hh, is tiny, the rank-one term it divides swamps the rest,
            # and the margin came out 2e-4 (relative) short.
            A = np.empty((7, 7))
            rhs = np.empty(7)
            for r in range(7):
                for q in range(7):
                    A[r, q] = -0.5 * (S[r, q] + S[q, r])
            A[6, 6] += hss
            for r in range(6):
                rhs[r] = Sg[r]
            rhs[6] = -gs + Shg
            sol = small_solve(A, rhs)
            if not np.all(np.isfinite(sol)):
                return UNDECIDED, min(lambda_min(p, t), s_cap), total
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
                centred = True
                decrement = math.sqrt(max(lam2, 0.0))
                break
            # backtracking on f_t inside the shifted cones
            coords(dc, cones, dp)
            dt[:] = 0.0
            residuals(dc, dt, kblk, cl, dt)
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
            # the step keeps G c = h_e to rounding; a drift that builds up over the steps is removed (a point
            # moved at every step by rounding would make f_t's values noisy where t is large)
            rebalance_drift(c, G, G_pinv, h_e, 1e-10)
            coords(c, cones, p)
            residuals(c, r0, kblk, cl, t)
            lam = lambda_min(p, t)
            if lam >= 0.5 * s_cap:
                return FEASIBLE, min(lam, s_cap), total
            # the line search kept the shifted point interior as c + a dc; the point recomputed from c may
            # sit a rounding error outside (where the margin is all but 0): lower s, a free variable, until
            # it is strictly inside again
            s = _back_inside(p, t, s, lam, z_cap, s_cap)
            if not math.isfinite(s):
                return UNDECIDED, min(lam, s_cap), total
            if total >= max_newton:
                break
        # -- verdict at this centre; s is the true lambda_min lower bound of the point itself
        s_true = min(lambda_min(p, t), s_cap)
        # at a point with Newton decrement lambda < 1 the margin is within (nu + (lambda + sqrt(nu)) lambda /
        # (1 - lambda)) / t of its optimum (self-concordant barrier of parameter nu)
        gap = (nu_b + (decrement + math.sqrt(nu_b)) * decrement / (1.0 - decrement)) / tb
        if s_true > 0.0 and (s_true >= gap or s_true >= 0.5 * s_cap):
            return FEASIBLE, s_true, total
        if not centred:  # a line search that failed, or the centring's cap: no bound, no proof
            return UNDECIDED, s_true, total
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


@kernel
def _shifted_interior(p, t, s, z_cap, s_cap):
    """Whether every logarithm of the phase-I barrier at (c, s) has a positive argument, computed as the
    barrier computes them: ``det(F_i - s I)``, ``z_i - s``, ``z_cap - z_i``, ``t_k - s``, ``s_cap - s``."""
    if not s_cap - s > 0.0:
        return False
    for i in range(p.shape[0]):
        z = p[i, 0] - s
        if not (z > 0.0 and z * z - (p[i, 1] ** 2 + p[i, 2] ** 2 + p[i, 3] ** 2) > 0.0
                and z_cap - p[i, 0] > 0.0):
            return False
    for k in range(t.size):
        if not t[k] - s > 0.0:
            return False
    return True


@kernel
def _back_inside(p, t, s, lam, z_cap, s_cap):
    """``s``, or the largest ``s`` below both it and the point's own margin ``lam`` by a growing multiple of
    the rounding of the blocks, at which the point is strictly inside the shifted cones and limits; NaN
    when none is found (a force cap reached, or values that are not finite)."""
    if _shifted_interior(p, t, s, z_cap, s_cap):
        return s
    size = 1.0
    for i in range(p.shape[0]):
        size = max(size, abs(p[i, 0]))
    for k in range(t.size):
        size = max(size, abs(t[k]))
    step = 4e-16 * size
    for _ in range(40):
        trial = min(s, lam) - step
        if _shifted_interior(p, t, trial, z_cap, s_cap):
            return trial
        step *= 4.0
    return np.nan
