"""Bounded line searches on the convex restriction ``phi(a) = Phi(c + a d)``; never a non-PD point."""

from __future__ import annotations

import math

from ..model.cost import LineFunction

#: fraction of the distance to the boundary of the feasible set a step may take
BOUNDARY_FRACTION = 0.99


def minimise_on_interval(line: LineFunction, a_hi: float, rtol: float = 1e-3, max_iter: int = 50) -> float:
    """Minimiser of the convex ``phi`` on ``[0, a_hi]`` (``a_hi`` inside the feasible set).

    ``phi'`` is increasing; its root is bracketed and found by Newton steps safeguarded by bisection,
    to ``|phi'(a)| <= rtol |phi'(0)|`` (an exact line search to three digits of the slope). Returns 0
    when ``phi'(0) >= 0`` (no descent).
    """
    s0 = line.slope(0.0)
    if not s0 < 0:
        return 0.0
    s_hi = line.slope(a_hi)
    if s_hi <= 0:
        return a_hi
    lo, hi = 0.0, a_hi
    # secant guess from the two end slopes, then safeguarded Newton
    a = a_hi * (-s0) / (s_hi - s0)
    for _ in range(max_iter):
        s = line.slope(a)
        if abs(s) <= rtol * -s0:
            return a
        if s > 0:
            hi = a
        else:
            lo = a
        if hi - lo <= 1e-12 * hi:
            break
        curv = line.curvature(a)
        a_new = a - s / curv if curv > 0 and math.isfinite(curv) else 0.5 * (lo + hi)
        a = a_new if lo < a_new < hi else 0.5 * (lo + hi)
    return lo if lo > 0 else 0.5 * hi


def exact_step(line: LineFunction, cap: float = math.inf) -> float:
    """Step of a bounded exact line search: ``argmin phi`` on ``[0, min(cap, 0.99 a_max)]``.

    When the ray never leaves the feasible set and ``cap`` is infinite, the bracket is grown by doubling.
    """
    a_max = line.alpha_max()
    hi = min(cap, BOUNDARY_FRACTION * a_max)
    if math.isinf(hi):
        hi = 1.0
        for _ in range(200):
            if line.slope(hi) > 0:
                break
            hi *= 2.0
    return minimise_on_interval(line, hi)
