"""The initial point: the monotone minimum-eigenvalue flow of Section V (eqs. 26-27).

Start from ``c'_0 = G^+ h_e``, which satisfies eq. (14) with the residuals of eq. (10); while
``lambda_min(P) <= 0`` step ``xi(P_{k+1}) = xi(P_k) + beta_k Q xi(v v^T)`` with ``v`` the unit eigenvector
of the smallest eigenvalue of ``P`` (it lives in one block) and ``beta_k`` from a line search maximising
``lambda_min``. In c, ``Q xi(v v^T)`` is ``Pi grad_c lambda_block`` (see :mod:`.projection`).

The flow is a projected sub-gradient ascent of a non-smooth concave function and can stall when two
blocks trade places as the minimum; when it stalls or hits its iteration cap, the exact feasibility
margin (:mod:`gfocli.analysis.feasibility`) decides: it either gives a strictly feasible point or certifies that
none exists.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..analysis.feasibility import Margin, binding, feasibility_margin
from ..model.contacts import pauli
from ..model.cost import Cost
from ..model.problem import GraspProblem
from ..model.solve_result import Limiting
from . import kernels
from .projection import DecomposedProjector, FlowProjector
from .structure import Structure
from .workspace import Workspace

Array = NDArray[np.float64]

_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0


@dataclass(frozen=True)
class InitialPoint:
    """Outcome of the initial-point search: ``c`` strictly feasible, or None with the best lambda_min;
    ``proved``: whether that None is a proof that the step has no strictly feasible point (phase I at a
    centred point, or the conic margin solved) rather than a search that could not decide."""

    c: Array | None
    lambda_min: float
    iterations: int
    method: str  # "flow" (eq. 27), "margin" (exact SOCP fallback), "warm" (previous step)
    limiting: Limiting
    proved: bool = True


def lambda_min_along(p: Array, dp: Array, t: Array, dt: Array, beta: float) -> float:
    """``lambda_min(P(c + beta d))`` from the blocks' Pauli coordinates and the torque residuals."""
    lam = float(np.min(pauli.eig_min(p + beta * dp)))
    if t.size:
        lam = min(lam, float(np.min(t + beta * dt)))
    return lam


def maximise_lambda_min(
    p: Array, dp: Array, t: Array, dt: Array, cap: float = math.inf, iters: int = 40
) -> tuple[float, float]:
    """Line search for beta maximising the concave ``min(lambda_min(P + beta D), cap)``.

    The maximiser is bracketed by doubling, then found by golden section; when ``cap`` is reached on
    the way up, the smallest beta reaching it is returned (bisection on the increasing side), so an
    unbounded margin (no active torque limit) does not run away.
    """

    def f(beta: float) -> float:
        return lambda_min_along(p, dp, t, dt, beta)

    f0 = f(0.0)
    scale_d = max(float(np.max(np.abs(dp), initial=0.0)), float(np.max(np.abs(dt), initial=0.0)))
    if scale_d == 0:
        return 0.0, f0
    hi = max(abs(f0), 1e-9) / scale_d
    lo, f_hi = 0.0, f(hi)
    for _ in range(200):
        if f_hi >= cap:
            a, b = lo, hi  # f(a) < cap <= f(b): first crossing by bisection
            for _ in range(60):
                mid = 0.5 * (a + b)
                if f(mid) >= cap:
                    b = mid
                else:
                    a = mid
            return b, f(b)
        f_next = f(2.0 * hi)
        if f_next <= f_hi:
            break
        lo, hi, f_hi = hi, 2.0 * hi, f_next
    a, b = lo, 2.0 * hi
    x1 = b - _GOLDEN * (b - a)
    x2 = a + _GOLDEN * (b - a)
    f1, f2 = f(x1), f(x2)
    for _ in range(iters):
        if f1 < f2:
            a, x1, f1 = x1, x2, f2
            x2 = a + _GOLDEN * (b - a)
            f2 = f(x2)
        else:
            b, x2, f2 = x2, x1, f1
            x1 = b - _GOLDEN * (b - a)
            f1 = f(x1)
    beta, fb = (x1, f1) if f1 >= f2 else (x2, f2)
    return (beta, fb) if fb > f0 else (0.0, f0)


def force_scale(problem: GraspProblem, cost: Cost) -> float:
    """A natural size of the contact forces [N]: the unloaded barrier optimum ``sqrt(w_bF mu / w_pf)``
    or the load per contact, whichever is larger. The initial-point flow aims at a margin of a fraction
    of it, enough to start the optimiser well inside the feasible set."""
    unloaded = float(np.median(np.sqrt(cost.w_bF_mu / cost.w_pf)))
    load = float(np.linalg.norm(problem.h_e[:3])) / problem.n
    return max(unloaded, load)


def minimum_eigen_flow(
    problem: GraspProblem,
    cost: Cost,
    projector: FlowProjector | DecomposedProjector,
    c0: Array | None = None,
    max_iter: int = 200,
    target: float = 0.0,
    cap: float | None = None,
) -> tuple[Array, float, int]:
    """Eq. (27) from ``c0`` (default ``G^+ h_e``) until ``lambda_min(P) > target`` or a stall.

    Each line search maximises ``lambda_min`` up to ``cap`` (default: a tenth of :func:`force_scale`).

    Returns the last point, its lambda_min and the iteration count.
    """
    c = problem.G_pinv @ problem.h_e if c0 is None else np.array(c0, dtype=float)
    cs = problem.contacts
    lam = cost.lambda_min(c)
    if cap is None:
        cap = 0.1 * force_scale(problem, cost)
    k = 0
    stall = 0
    metric = cs.metric()
    while k < max_iter and lam <= target:
        p, t = cost.split(c)
        d = _ascent_direction(cs, cost, projector, p, t, metric)
        if d is None:
            break
        beta, lam_new = maximise_lambda_min(p, cs.to_pauli(d), t, cost.K.T @ d, cap=cap)
        k += 1
        if beta == 0.0 or lam_new <= lam + 1e-12 * max(1.0, abs(lam)):
            stall += 1
            if stall >= 3:
                break
            continue
        stall = 0
        c = c + beta * d
        lam = lam_new
    return c, lam, k


#: blocks within this fraction of |lambda_min| (or 1e-9) of the minimum count as tied
TIE = 1e-4


def _ascent_direction(cs, cost: Cost, projector, p: Array, t: Array, metric: Array) -> Array | None:
    """``Q xi(v v^T)`` of eq. (27), made an ascent direction of ``lambda_min`` where blocks tie.

    With one minimal block this is the paper's direction: ``v`` the eigenvector of the smallest
    eigenvalue, ``xi(v v^T)`` = ``M_G grad_c lambda`` for a cone block (``grad_p = (1, -u/|u|)``) or
    ``e_j`` for a torque residual. After a line search two or more blocks are usually tied at the
    minimum, and the eigenvector of one of them then lowers another: the flow stalls. gfocli then
    combines the tied blocks' directions ``d_b`` with weights ``w`` on the simplex that maximise the
    smallest rate of increase ``min_a (R w)_a``, ``R_ab = grad lambda_a . d_b`` (a small LP): the
    steepest ascent direction of the minimum (for a single block, the paper's direction).
    """
    lam_cones = pauli.eig_min(p)
    values = np.concatenate([lam_cones, t])
    lam = float(values.min())
    tied = np.flatnonzero(values <= lam + TIE * abs(lam) + 1e-9)
    n = cs.n
    directions = []
    for b in tied:  # a handful of tied blocks, not every contact
        xi_v = np.zeros(cs.nm + t.size)
        if b >= n:
            xi_v[cs.nm + (b - n)] = 1.0
        else:
            g = np.zeros((n, 4))
            g[b] = 2.0 * pauli.min_eigvec_projector(p[b : b + 1])[0]
            xi_v[: cs.nm] = metric * cs.pauli_direction_to_c(g)
        directions.append(projector.project_xi(xi_v))
    D = np.stack(directions, axis=1)  # (nm, k)
    if not np.any(D):
        return None
    if len(tied) == 1:
        return D[:, 0]
    # rates of increase R[a, b] of tied block a along direction b
    R = np.empty((len(tied), len(tied)))
    for j in range(len(tied)):
        dpj = cs.to_pauli(D[:, j])
        dtj = cost.K.T @ D[:, j]
        for i, a in enumerate(tied):
            if a >= n:
                R[i, j] = dtj[a - n]
            else:
                u = p[a, 1:]
                nu = np.linalg.norm(u)
                grad = np.concatenate([[1.0], -u / nu if nu > 0 else np.zeros(3)])
                R[i, j] = dpj[a] @ grad
    from scipy.optimize import linprog

    k = len(tied)
    # maximise s subject to R w >= s, sum w = 1, w >= 0; variables (w, s)
    res = linprog(
        c=np.concatenate([np.zeros(k), [-1.0]]),
        A_ub=np.hstack([-R, np.ones((k, 1))]),
        b_ub=np.zeros(k),
        A_eq=np.concatenate([np.ones(k), [0.0]])[None, :],
        b_eq=[1.0],
        bounds=[(0, None)] * k + [(None, None)],
        method="highs",
    )
    if not res.success or res.x[-1] <= 0:
        return D[:, int(np.argmin(values[tied]))]  # no common ascent: the paper's single-block step
    return D @ res.x[:k]


def find_initial_point(
    problem: GraspProblem,
    cost: Cost,
    projector: FlowProjector | DecomposedProjector,
    max_iter: int = 200,
    use_margin_fallback: bool = True,
) -> InitialPoint:
    """A strictly feasible ``c``: the flow of eq. (27), then the exact margin if the flow stalls."""
    c, lam, k = minimum_eigen_flow(problem, cost, projector, max_iter=max_iter)
    if lam > 0:
        return InitialPoint(c, lam, k, "flow", Limiting())
    limiting_flow = binding(cost, c, lam, 1e-3)
    if not use_margin_fallback:
        return InitialPoint(None, lam, k, "flow", limiting_flow, proved=False)  # a stalled flow proves nothing
    # the exact margin, capped at the flow's own target so that an unbounded margin (no active torque
    # limit) gives a moderate squeeze rather than a huge one
    cap = 0.1 * force_scale(problem, cost)
    m = feasibility_margin(problem, cap=cap)
    if m.c is not None and m.margin > 0:
        lam_m = cost.lambda_min(m.c)
        if lam_m > 0:
            return InitialPoint(m.c, lam_m, k, "margin", Limiting())
    best = m.margin if (m.c is not None and math.isfinite(m.margin)) else lam
    return InitialPoint(None, best, k, "margin", m.limiting if m.c is not None else limiting_flow,
                        proved=_proved(m))


def phase_one(
    problem: GraspProblem,
    c_start: Array,
    workspace: Workspace,
    s_cap: float,
    rtol: float = 1e-6,
    max_newton: int = 400,
) -> InitialPoint:
    """A strictly feasible, well-centred ``c`` or an infeasibility verdict, from the phase-I barrier
    Newton on the margin problem ``max s: P(c) - s I > 0, G c = h_e`` (:func:`kernels.phase_one`).

    ``c_start`` must satisfy the balance (``G^+ h_e`` does). An infeasible verdict carries the margin
    (``max lambda_min(P) <= 0``, to ``rtol``) and the binding contacts and constraints; when the barrier
    method cannot decide (a margin within rounding of 0, a force cap that binds) the exact conic margin
    (:func:`gfocli.analysis.feasibility.feasibility_margin`) decides, as for the flow (27).
    """
    st = workspace.structure_for(problem)
    c = np.array(c_start, dtype=float)
    ints, floats = st.packed
    verdict, s, iters = kernels.phase_one_packed(
        c, problem.G, problem.h_e, workspace.G_pinv(problem.G), problem.J, problem.tau_e, problem.tau_L,
        problem.tau_H, ints, floats, float(s_cap), float(rtol), int(max_newton),
    )
    if verdict == kernels.FEASIBLE and s > 0:
        return InitialPoint(c, float(s), int(iters), "phase-one", Limiting())
    if verdict == kernels.INFEASIBLE:
        return InitialPoint(None, float(s), int(iters), "phase-one", _binding(problem, st, c, float(s), 1e-4))
    cost = Cost(problem)
    m = feasibility_margin(problem, cap=s_cap)
    if m.c is not None and m.margin > 0:
        lam = cost.lambda_min(m.c)
        if lam > 0:
            return InitialPoint(m.c, lam, int(iters), "margin", Limiting())
    best = m.margin if (m.c is not None and math.isfinite(m.margin)) else float(s)
    return InitialPoint(None, best, int(iters), "margin", m.limiting, proved=_proved(m))


def _binding(problem: GraspProblem, st: Structure, c: Array, level: float, tol: float) -> Limiting:
    """:func:`gfocli.analysis.feasibility.binding` from the structure, without the dense :class:`Cost`
    (whose construction cost a cold infeasible step a tenth of its time): the same values, computed the
    same way (the Pauli coordinates of ``c``, ``K^T c + r0`` of the active constraints), in fewer calls."""
    p = c[st.pidx] * st.pscale  # an unused slot (index -1, scale 0) gives +-0: its square is 0 all the same
    u = p[:, 1:]
    eig = p[:, 0] - np.sqrt(np.add.reduce(u * u, axis=1))  # np.linalg.norm(u, axis=1), as pauli.eig_min
    r0 = np.concatenate((problem.tau_e - problem.tau_L, problem.tau_H - problem.tau_e))[problem.active]
    t = (problem.J[:, st.act_joint] * st.act_sign).T @ c + r0
    eps = tol * max(1.0, abs(level))
    return Limiting(contacts=tuple(np.flatnonzero(eig <= level + eps).tolist()),
                    constraints=tuple(np.flatnonzero(problem.active)[t <= level + eps].tolist()))


def _proved(m: Margin) -> bool:
    """Whether the conic margin proves that no strictly feasible point exists: solved with a margin <= 0,
    or the balance itself infeasible (Clarabel's certificate); not when Clarabel could not decide."""
    return m.status == "balance-infeasible" or (m.status == "solved" and m.margin <= 0)
