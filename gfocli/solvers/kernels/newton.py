"""Damped Newton on Phi(c) subject to ``G c = h_e`` (eq. 1) on the cluster structure: the exact solver
beyond the paper (:mod:`gfocli.solvers.newton`)."""

from __future__ import annotations

import math

import numpy as np

from .barrier import assemble, coords, fill_blocks, gradient, residuals, value
from .codes import CONVERGED, MAX_ITER, NO_DESCENT, NUMERICAL
from .jit import kernel
from .linalg import factor_all, schur_resolve, schur_step
from .line import BOUNDARY_FRACTION, alpha_max, exact_step, line_slope, line_value

#: the Armijo constant of the backtracking line search
ARMIJO = 1e-4


@kernel
def newton(c, nu, G, h_e, J, tau_e, tau_L, tau_H, lay, tol, rounding_tol, max_iter):
    """Damped Newton on Phi(c) subject to ``G c = h_e`` from a strictly feasible c (in place).

    Each iteration: the cluster blocks of the Hessian (closed form), one Cholesky per cluster, the 6 x 6
    Schur complement of the balance. The gradient is shifted by the current multiplier estimate,
    ``g - G^T nu`` (``nu`` in place, warm-started across steps), so that near the optimum the step is
    computed from a small reduced gradient and not from the difference of two large vectors.
    Stops when the Newton decrement ``lambda = sqrt(dc^T H dc)`` satisfies ``lambda / sqrt(|Phi|) <=
    tol`` (``lambda^2 / 2`` estimates ``Phi - Phi*``).

    Returns (status, iterations, Phi, lambda / sqrt(|Phi|)).
    """
    cones, lim, cl = lay.cones, lay.limits, lay.clusters
    n = cones.pidx.shape[0]
    nm = c.size
    n_act = lim.act_joint.size
    nk, nh = max(cl.kb_ptr[-1], 1), max(cl.hb_ptr[-1], 1)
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
    fill_blocks(J, tau_e, tau_L, tau_H, lim, cl, kblk, r0)
    coords(c, cones, p)
    residuals(c, r0, kblk, cl, t)
    phi = value(p, t, cones, lim)
    if not math.isfinite(phi):
        return NUMERICAL, 0, phi, np.inf
    kkt = np.inf
    blind = 0
    for it in range(max_iter + 1):
        gradient(p, t, cones, lim, kblk, cl, coef, g)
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
            delta = schur_resolve(G, g, r_p, cl, hbuf, X, S_last, dc)
            lam2 = 0.0
            for j in range(nm):
                lam2 -= g[j] * dc[j]
            kkt = math.sqrt(max(lam2, 0.0) / max(abs(phi), 1e-300))
            if kkt <= tol:
                for r in range(6):
                    nu[r] -= delta[r]
        if not kkt <= tol:
            assemble(0, p, t, 0.0, cones, lim, kblk, cl, hbuf)
            if not factor_all(cl, hbuf):
                return NUMERICAL, it, phi, np.inf
            delta = schur_step(G, g, r_p, cl, hbuf, X, dc, S_last)
            lam2 = 0.0
            for j in range(nm):
                lam2 -= g[j] * dc[j]
            for r in range(6):
                nu[r] -= delta[r]
            kkt = math.sqrt(max(lam2, 0.0) / max(abs(phi), 1e-300))
        if not math.isfinite(kkt):
            return NUMERICAL, it, phi, kkt
        # the line search needs the slope of Phi itself: g + G^T nu_old = g_shifted + G^T (nu + delta)
        coords(dc, cones, dp)
        dt[:] = 0.0
        residuals(dc, dt, kblk, cl, dt)
        s0, _ = line_slope(0.0, p, dp, t, dt, cones, lim, np.bool_(False))
        if kkt <= tol:
            # the step is nearly free here and gains the last digits: take it when it is a full one
            if BOUNDARY_FRACTION * alpha_max(p, dp, t, dt, 0.0, 0.0) > 1.0:
                f1 = line_value(1.0, p, dp, t, dt, cones, lim)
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
                f_a = line_value(a, p, dp, t, dt, cones, lim)
                if f_a <= phi + ARMIJO * a * s0:
                    accepted = f_a < phi  # equal: the decrease is below the rounding of Phi
                    break
                a *= 0.5
            if not accepted:
                # Armijo on values fails where the decrease is at the rounding of Phi: the slope-based
                # exact search still finds the minimiser
                a = exact_step(1.0, p, dp, t, dt, cones, lim)
                accepted = a > 0.0 and line_value(a, p, dp, t, dt, cones, lim) < phi
        if not accepted:
            status = CONVERGED if kkt <= rounding_tol else NO_DESCENT
            return status, it, phi, kkt
        for j in range(nm):
            c[j] += a * dc[j]
        coords(c, cones, p)
        residuals(c, r0, kblk, cl, t)
        phi = value(p, t, cones, lim)
        if not math.isfinite(phi):
            return NUMERICAL, it + 1, phi, np.inf
    return MAX_ITER, max_iter, phi, kkt
