"""Solve one step: initial point (Section V or a warm start), then the chosen optimiser; checked result."""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from ..cost import Cost
from ..exceptions import ProblemError
from ..problem import GraspProblem
from ..result import Limiting, SolveResult, Status
from . import kernels
from .base import Array, Iterate
from .gradient_flow import decomposed_gradient_flow, gradient_flow
from .initial_point import find_initial_point, phase_one
from .newton import newton
from .projection import DecomposedProjector, FlowProjector
from .self_evaluation import self_evaluate
from .settings import SolverSettings
from .structure import Workspace


def solver_label(settings: SolverSettings) -> str:
    """Short name of the configured optimiser, e.g. ``gradient-flow/dikin`` or ``newton``."""
    return f"gradient-flow/{settings.step_rule}" if settings.method == "gradient-flow" else settings.method


def solve(
    problem: GraspProblem,
    settings: SolverSettings | None = None,
    c_start: Array | Sequence[Array] | None = None,
    previous: tuple[GraspProblem, Array] | None = None,
    workspace: Workspace | None = None,
) -> SolveResult:
    """Optimal contact wrenches of one step (eqs. 18-27), or an infeasible verdict.

    Args:
        problem: the step.
        settings: solver settings (method, step rule, tolerances).
        c_start: a previous solution to warm-start from, or several candidates in order of preference;
            the first that, moved onto ``G c = h_e``, is strictly feasible is used.
        previous: the previous step's problem and optimum; for the gradient flow, when no candidate is
            strictly feasible the self-evaluation of eqs. (29)-(33) walks from it
            (``settings.self_evaluation``).
        workspace: what consecutive steps reuse (structure, ``G^+``, the balance multiplier); a
            :class:`~gfocli.solvers.sequence.SequenceSolver` passes its own. Default: a fresh one.

    Without a usable start, the initial point is the phase-I Newton (``settings.initial_point =
    "phase-one"``), which also decides infeasibility, or the paper's flow (27) (``"flow"``).
    """
    settings = settings or SolverSettings()
    t0 = time.perf_counter()
    label = solver_label(settings)
    ws = workspace if workspace is not None else Workspace()
    st = ws.structure_for(problem)
    G_pinv = ws.G_pinv(problem.G)
    cost: Cost | None = None  # the dense formulation, only for the paper's options that need it

    def dense_cost() -> Cost:
        nonlocal cost
        if cost is None:
            cost = Cost(problem)
        return cost

    init_iters, init_method = 0, "warm"
    c0 = None
    candidates = [] if c_start is None else [c_start] if isinstance(c_start, np.ndarray) else list(c_start)
    for cand in candidates:
        if cand is None or not np.all(np.isfinite(cand)):
            continue
        c_try = np.array(cand, dtype=float)
        lam = kernels.start_point_packed(c_try, problem.G, problem.h_e, G_pinv, problem.J, problem.tau_e,
                                         problem.tau_L, problem.tau_H, *st.packed)
        if lam > 0:
            c0 = c_try
            break
    flow_method = settings.method == "gradient-flow"
    if c0 is None and previous is not None and settings.self_evaluation and flow_method:
        se = self_evaluate(
            problem, previous[0], previous[1], settings.method, settings.step_rule, settings.max_iter_initial
        )
        init_iters += se.iterations
        if se.c is not None:
            c0, init_method = se.c, "self-evaluation"
    if c0 is None:
        if settings.initial_point == "flow":
            try:
                ip = find_initial_point(problem, dense_cost(), FlowProjector(problem, dense_cost()),
                                        max_iter=settings.max_iter_initial)
            except ProblemError as err:
                return _failed(problem, Status.NUMERICAL_ERROR, str(err), t0, label)
        else:
            unloaded = float(np.median(np.sqrt(st.w_b / st.w_pf)))  # force_scale, without the dense cost
            s_cap = 0.1 * max(unloaded, float(np.linalg.norm(problem.h_e[:3])) / problem.n)
            ip = phase_one(problem, G_pinv @ problem.h_e, ws, s_cap)
        init_iters, init_method = init_iters + ip.iterations, ip.method
        if ip.c is None:
            return _failed(
                problem, Status.INFEASIBLE,
                f"no strictly feasible contact wrenches: best lambda_min(P) = {ip.lambda_min:.3g}",
                t0, label, lambda_min=ip.lambda_min, limiting=ip.limiting, iterations_initial=init_iters,
                info={"initial_point": init_method},
            )
        c0 = ip.c

    if settings.method == "newton":
        it: Iterate = newton(problem, c0, tol=settings.tolerance, max_iter=settings.max_iter, workspace=ws)
    elif settings.affine_decomposition:
        it = decomposed_gradient_flow(
            dense_cost(), DecomposedProjector(problem, dense_cost()), c0, step_rule=settings.step_rule,
            tol=settings.tolerance, max_iter=settings.max_iter, dikin_normaliser=settings.dikin_normaliser,
        )
        c_bal = problem.rebalance(it.c)
        if dense_cost().is_interior(c_bal):
            it = replace(it, c=c_bal, objective=dense_cost().value(c_bal))
    else:
        it = gradient_flow(
            problem, c0, step_rule=settings.step_rule, tol=settings.tolerance, max_iter=settings.max_iter,
            dikin_normaliser=settings.dikin_normaliser, workspace=ws,
        )
    c = it.c
    if it.numerical_error or not (np.all(np.isfinite(c)) and math.isfinite(it.objective)):
        return _failed(problem, Status.NUMERICAL_ERROR, it.message or "non-finite iterate", t0, label)
    status = Status.OPTIMAL if it.converged else Status.MAX_ITERATIONS
    tau = problem.J.T @ c + problem.tau_e
    tau_R = np.concatenate([tau - problem.tau_L, problem.tau_H - tau])
    lam = kernels.lambda_min_packed(c, problem.J, problem.tau_e, problem.tau_L, problem.tau_H, *st.packed)
    return SolveResult(
        status=status,
        c=c,
        tau=tau,
        tau_R=tau_R,
        objective=it.objective,
        kkt_residual=it.kkt_residual,
        lambda_min=float(lam),
        iterations_initial=init_iters,
        iterations=it.iterations,
        solve_time=time.perf_counter() - t0,
        n_active=st.act_joint.size,
        solver=label,
        message=it.message,
        info={"initial_point": init_method},
    )


def _failed(
    problem: GraspProblem,
    status: Status,
    message: str,
    t0: float,
    label: str,
    lambda_min: float = math.nan,
    limiting: Limiting | None = None,
    iterations_initial: int = 0,
    info: dict | None = None,
) -> SolveResult:
    nan_c = np.full(problem.nm, np.nan)
    return SolveResult(
        status=status,
        c=nan_c,
        tau=np.full(problem.N, np.nan),
        tau_R=np.full(2 * problem.N, np.nan),
        objective=math.nan,
        kkt_residual=math.nan,
        lambda_min=lambda_min,
        iterations_initial=iterations_initial,
        iterations=0,
        solve_time=time.perf_counter() - t0,
        n_active=problem.n_active,
        solver=label,
        limiting=limiting or Limiting(),
        message=message,
        info=info or {},
    )
