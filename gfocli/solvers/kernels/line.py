"""Line searches along ``c + a dc``: the closed-form distance to the boundary of P > 0, Phi and its slope
and curvature along the line, and the bounded exact line search of the paper's flow (eqs. 24-25)."""

from __future__ import annotations

import math

import numpy as np

from .jit import kernel

#: the fraction of the distance to the boundary a step may take
BOUNDARY_FRACTION = 0.99


@kernel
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


@kernel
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


@kernel
def line_value(a, p, dp, t, dt, cones, lim):
    """Phi at ``c + a dc``; inf outside P > 0."""
    w_pf, w_b, w_pt, wr = cones.w_pf, cones.w_b, lim.w_pt, lim.wr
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


@kernel
def line_slope(a, p, dp, t, dt, cones, lim, want_curv):
    """``phi'(a)`` and (if ``want_curv``) ``phi''(a)`` along the line, in closed form per block (at an
    interior point: ``a`` below the distance to the boundary).

    Callers pass ``want_curv`` as ``np.bool_(...)``: numba types a constant ``True`` / ``False`` argument as
    its literal value and would compile this kernel once for each."""
    w_pf, w_b, w_pt, wr = cones.w_pf, cones.w_b, lim.w_pt, lim.wr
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


@kernel
def minimise_on_interval(a_hi, p, dp, t, dt, cones, lim, rtol):
    """Minimiser of the convex line function on ``[0, a_hi]``: safeguarded Newton on its slope."""
    s0, _ = line_slope(0.0, p, dp, t, dt, cones, lim, np.bool_(False))
    if not s0 < 0.0:
        return 0.0
    s_hi, _ = line_slope(a_hi, p, dp, t, dt, cones, lim, np.bool_(False))
    if s_hi <= 0.0:
        return a_hi
    lo, hi = 0.0, a_hi
    a = a_hi * (-s0) / (s_hi - s0)
    for _ in range(50):
        s, curv = line_slope(a, p, dp, t, dt, cones, lim, np.bool_(True))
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


@kernel
def exact_step(cap, p, dp, t, dt, cones, lim):
    """Bounded exact line search: argmin on ``[0, min(cap, 0.99 a_max)]`` (bracket grown if unbounded)."""
    hi = min(cap, BOUNDARY_FRACTION * alpha_max(p, dp, t, dt, 0.0, 0.0))
    if not math.isfinite(hi):
        hi = 1.0
        for _ in range(200):
            s, _ = line_slope(hi, p, dp, t, dt, cones, lim, np.bool_(False))
            if s > 0.0:
                break
            hi *= 2.0
    return minimise_on_interval(hi, p, dp, t, dt, cones, lim, 1e-3)
