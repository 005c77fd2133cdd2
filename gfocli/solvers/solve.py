"""Solve one step: initial point (Section V or a warm start), then the chosen optimiser; checked result."""

from __future__ import annotations

import math
import time
from collections.abc import Sequence

import numpy as np

from ..cost import Cost
from ..exceptions import ProblemError
from ..problem import GraspProblem
from ..result import Limiting, SolveResult, Status
from .base import Array, Iterate
from .gradient_flow import gradient_flow
from .initial_point import find_initial_point
from .newton import newton
from .projection import DecomposedProjector, FlowProjector
from .self_evaluation import self_evaluate
from .settings import SolverSettings


def solver_label(settings: SolverSettings) -> str:
    """Short name of the configured optimiser, e.g. ``gradient-flow/dikin`` or ``newton``."""
    return f"gradient-flow/{settings.step_rule}" if settings.method == "gradient-flow" else settings.method


def solve(
    problem: GraspProblem,
    settings: SolverSettings | None = None,
    c_start: Array | Sequence[Array] | None = None,
    previous: tuple[GraspProblem, Array] | None = None,
) -> SolveResult:
    """Optimal contact wrenches of one step (eqs. 18-27), or an infeasible verdict.

    Args:
        problem: the step.
        settings: solver settings (method, step rule, tolerances).
        c_start: a previous solution to warm-start from, or several candidates in order of preference;
            the first that, moved onto ``G c = h_e``, is strictly feasible is used.
        previous: the previous step's problem and optimum; when no candidate is strictly feasible the
            self-evaluation of eqs. (29)-(33) walks from it (``settings.self_evaluation``). When that
            fails too, the initial-point flow (27) runs.
    """
    settings = settings or SolverSettings()
    if settings.method == "clarabel":  # a conic solver from its own start: no warm start applies
        from .clarabel_socp import solve_clarabel

        return solve_clarabel(problem, tol=settings.tolerance, max_iter=settings.max_iter)
    t0 = time.perf_counter()
    label = solver_label(settings)
    cost = Cost(problem)
    projector: FlowProjector | DecomposedProjector | None = None

    def flow_projector() -> FlowProjector | DecomposedProjector:  # for the flows and the initial point
        nonlocal projector
        if projector is None:
            kind = DecomposedProjector if settings.affine_decomposition else FlowProjector
            projector = kind(problem, cost)
        return projector

    init_iters, init_method = 0, "warm"
    c0 = None
    candidates = [] if c_start is None else [c_start] if isinstance(c_start, np.ndarray) else list(c_start)
    for cand in candidates:
        if cand is None or not np.all(np.isfinite(cand)):
            continue
        c_try = problem.rebalance(np.asarray(cand, dtype=float))
        if cost.is_interior(c_try):
            c0 = c_try
            break
    if c0 is None and previous is not None and settings.self_evaluation:
        se = self_evaluate(
            problem, previous[0], previous[1], settings.method, settings.step_rule, settings.max_iter_initial
        )
        init_iters += se.iterations
        if se.c is not None:
            c0, init_method = se.c, "self-evaluation"
    if c0 is None:
        try:
            ip = find_initial_point(problem, cost, flow_projector(), max_iter=settings.max_iter_initial)
        except ProblemError as err:
            return _failed(problem, Status.NUMERICAL_ERROR, str(err), t0, label)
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
        it: Iterate = newton(problem, cost, c0, tol=settings.tolerance, max_iter=settings.max_iter)
    else:
        it = gradient_flow(
            cost, flow_projector(), c0, step_rule=settings.step_rule, tol=settings.tolerance,
            max_iter=settings.max_iter, dikin_normaliser=settings.dikin_normaliser,
        )
    c = it.c
    c_bal = problem.rebalance(c)
    if cost.is_interior(c_bal):
        c = c_bal
    objective = cost.value(c)
    if not (np.all(np.isfinite(c)) and math.isfinite(objective)):
        return _failed(problem, Status.NUMERICAL_ERROR, "non-finite iterate", t0, label)
    status = Status.OPTIMAL if it.converged else Status.MAX_ITERATIONS
    return SolveResult(
        status=status,
        c=c,
        tau=problem.torque(c),
        tau_R=problem.residuals(c),
        objective=objective,
        kkt_residual=it.kkt_residual,
        lambda_min=cost.lambda_min(c),
        iterations_initial=init_iters,
        iterations=it.iterations,
        solve_time=time.perf_counter() - t0,
        n_active=problem.n_active,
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
