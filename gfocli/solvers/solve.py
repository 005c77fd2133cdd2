"""Solve one step: initial point (Section V or a warm start), then the chosen optimiser; checked result."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import replace
from functools import wraps
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from ..exceptions import ProblemError
from ..model.cost import Cost
from ..model.problem import GraspProblem
from ..model.solve_result import Limiting, SolveResult, Status
from . import kernels
from .base import Array
from .gradient_flow import CHECK_EVERY, decomposed_gradient_flow
from .initial_point import find_initial_point, phase_one
from .projection import DecomposedProjector, FlowProjector
from .self_evaluation import self_evaluate
from .settings import ROUNDING_TOL, SolverSettings
from .structure import Structure
from .workspace import WarmArrays, Workspace

T = TypeVar("T")

def _per_settings(fn: Callable[[SolverSettings], T]) -> Callable[[SolverSettings], T]:
    """Cache ``fn(settings)`` by the settings object itself: an ``lru_cache`` would hash the sixteen fields
    of the frozen dataclass at every call, a cost a warm step of a few tens of microseconds notices."""
    cache: dict[int, tuple[SolverSettings, T]] = {}

    @wraps(fn)
    def cached(settings: SolverSettings) -> T:
        hit = cache.get(id(settings))
        if hit is not None and hit[0] is settings:
            return hit[1]
        if len(cache) >= 64:
            cache.clear()
        value = fn(settings)
        cache[id(settings)] = (settings, value)
        return value

    return cached


@_per_settings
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
    if settings.method == "clarabel":  # a conic solver from its own start: no warm start applies
        from .clarabel_socp import solve_clarabel

        return solve_clarabel(problem, tol=settings.tolerance, max_iter=settings.max_iter)
    t0 = time.perf_counter()
    label = solver_label(settings)
    ws = workspace if workspace is not None else Workspace()
    st = ws.structure
    cost: Cost | None = None  # the dense formulation, only for the paper's options that need it

    def dense_cost() -> Cost:
        nonlocal cost
        if cost is None:
            cost = Cost(problem)
        return cost

    init_iters, init_method = 0, "warm"
    # Newton and the flow in c run on the kernels; the flow with the affine decomposition (eq. 28) on the
    # dense formulation
    on_kernels = settings.method == "newton" or not settings.affine_decomposition
    cands = _candidates(c_start, problem.nm)
    if on_kernels and cands.shape[0] and st is not None and ws.serves(problem):
        # the common case: the structure and G^+ of the last step (the same contacts and weights; the
        # active set, the limits, J's pattern and G checked inside the kernel)
        result = _optimise(problem, settings, cands, ws, st, t0, label, 0, "warm")
        if result is not None:
            return result
    st = ws.structure_for(problem)
    G_pinv = ws.G_pinv(problem.G)
    if on_kernels and cands.shape[0]:
        result = _optimise(problem, settings, cands, ws, st, t0, label, 0, "warm")
        if result is not None:
            return result
    c0 = None
    if not on_kernels:
        for cand in cands:
            c_try = problem.rebalance(cand)
            if dense_cost().is_interior(c_try):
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
    start_margin = math.nan  # lambda_min(P) at the initial point found here (phase I's margin)
    if c0 is None:
        if settings.initial_point == "flow":
            try:
                ip = find_initial_point(problem, dense_cost(), FlowProjector(problem, dense_cost()),
                                        max_iter=settings.max_iter_initial)
            except ProblemError as err:
                return _failed(problem, Status.NUMERICAL_ERROR, str(err), t0, label)
        else:
            ip = phase_one(problem, G_pinv @ problem.h_e, ws, _phase_one_cap(problem, st))
        init_iters, init_method = init_iters + ip.iterations, ip.method
        if ip.c is None:
            if not ip.proved:  # neither phase I nor the conic margin could decide: no verdict to give
                return _failed(
                    problem, Status.NUMERICAL_ERROR,
                    f"the initial point could not be decided (best lambda_min(P) = {ip.lambda_min:.3g})",
                    t0, label, lambda_min=ip.lambda_min, iterations_initial=init_iters,
                    info={"initial_point": init_method},
                )
            return _failed(
                problem, Status.INFEASIBLE,
                f"no strictly feasible contact wrenches: best lambda_min(P) = {ip.lambda_min:.3g}",
                t0, label, lambda_min=ip.lambda_min, limiting=ip.limiting, iterations_initial=init_iters,
                info={"initial_point": init_method},
            )
        c0, start_margin = ip.c, float(ip.lambda_min)
    if on_kernels:
        result = _optimise(problem, settings, c0[None, :], ws, st, t0, label, init_iters, init_method)
        if result is None:  # rounding put the start on the boundary
            return _failed(problem, Status.NUMERICAL_ERROR, "the initial point is not strictly feasible", t0,
                           label, iterations_initial=init_iters)
        if result.status == Status.NUMERICAL_ERROR and math.isfinite(start_margin):
            # say how close to the edge of feasibility the step is: a thin margin is the usual cause
            return replace(result, lambda_min=start_margin, message=(
                f"{result.message}, from a start with lambda_min(P) = {start_margin:.3g} (the step is at the "
                "edge of feasibility)" if start_margin < 1e-3 else result.message))
        return result
    it = decomposed_gradient_flow(
        dense_cost(), DecomposedProjector(problem, dense_cost()), c0, step_rule=settings.step_rule,
        tol=settings.tolerance, max_iter=settings.max_iter, dikin_normaliser=settings.dikin_normaliser,
    )
    c = it.c
    c_bal = problem.rebalance(c)
    if dense_cost().is_interior(c_bal):
        c = c_bal
    objective = dense_cost().value(c)
    if not (np.all(np.isfinite(c)) and math.isfinite(objective)):
        return _failed(problem, Status.NUMERICAL_ERROR, "non-finite iterate", t0, label)
    if not it.converged and settings.finish == "newton" and dense_cost().is_interior(c):
        # the flow stopped short of the optimum at a strictly feasible point: Newton finishes the step
        done = _optimise(problem, _newton_finish(settings), c[None, :], ws, ws.structure_for(problem), t0, label,
                         init_iters, init_method)
        if done is not None and done.status == Status.OPTIMAL:
            return replace(done, iterations=it.iterations + done.iterations,
                           message=kernels.MESSAGES[kernels.FINISHED])
    return SolveResult(
        status=Status.OPTIMAL if it.converged else Status.MAX_ITERATIONS,
        c=c,
        tau=problem.torque(c),
        tau_R=problem.residuals(c),
        objective=objective,
        kkt_residual=it.kkt_residual,
        lambda_min=dense_cost().lambda_min(c),
        iterations_initial=init_iters,
        iterations=it.iterations,
        solve_time=time.perf_counter() - t0,
        n_active=problem.n_active,
        solver=label,
        message=it.message,
        info={"initial_point": init_method},
    )


def warm_solve(problem: GraspProblem, settings: SolverSettings, ws: Workspace) -> SolveResult | None:
    """The common step of a sequence, and nothing else: Newton (or the flow, without the affine
    decomposition) from the workspace's history of optima (:func:`kernels.warm_step_newton` or
    :func:`kernels.warm_step_flow`: the prediction,
    then the last optimum) on its structure, in one kernel call that also pushes the new optimum.

    None when this path does not apply (no history, structure or pseudo-inverse yet, other contacts or
    weights, a structure the kernel finds changed, no strictly feasible candidate, a numerical failure),
    with the workspace as it was: :func:`solve` then takes the step from the start, from the same
    candidates, and gives the result this path would have given.
    """
    t0 = time.perf_counter()
    w = _warm_arrays_for(problem, settings, ws)
    if w is None:
        return None
    J = problem.J
    nm, N = J.shape
    out = np.empty(nm + 3 * N)
    call = (WARM_STEP if settings.method == "newton" else WARM_STEP_FLOW).call
    for _ in range(2):  # once more after a refresh of G^+, when G moved away from the cached one's
        used, code, iters, phi, kkt, lam = call(w.config, w.ints, ws.state, problem.G, problem.h_e, J,
                                                problem.tau_e, problem.tau_L, problem.tau_H, problem.active, out)
        if used != kernels.STALE_PINV:
            break
        ws.refresh_pinv(problem.G)
        w = ws.warm_arrays(settings, _warm_options)
        if w is None:
            return None
    if used < 0 or code == kernels.NUMERICAL or not math.isfinite(phi):
        return None
    return SolveResult.of_optimiser(
        _STATUS[code], out[:nm], out[nm:nm + N], out[nm + N:], phi, kkt, lam, iters, time.perf_counter() - t0,
        w.n_active, w.label, kernels.MESSAGES[code], "warm",
    )


def warm_block(template: GraspProblem, settings: SolverSettings, ws: Workspace, steps: tuple[Array, ...],
               start: int, out: Array, stats: Array) -> int:
    """Newton's warm steps ``start, start + 1, ...`` of stacked arrays in one kernel call
    (:func:`kernels.warm_block_newton`), each the step :func:`warm_solve` would take, from the workspace's
    history, which the kernel carries from step to step; the index of the first step it did not take
    (``start`` when this path does not apply), with the workspace as the per-step path leaves it after the
    steps before.

    ``template``: a problem of the structure (its contacts, weights and active set; the limits and J's
    pattern are checked per step inside the kernel); ``steps = (G, h_e, J, tau_e, tau_L, tau_H)``, each
    stacked over the steps (T, ...), C-contiguous float64 and read-only (the types of a problem's
    arrays); ``out`` (T, nm + 3N) and ``stats`` (T, 5), or (T, 6) with each step's cycles, as the kernel fills them.
    """
    if settings.method != "newton":
        return start
    w = _warm_arrays_for(template, settings, ws)
    if w is None:
        return start
    G, h_e, J, tau_e, tau_L, tau_H = steps
    while True:
        stop, used = WARM_BLOCK.call(w.config, w.ints, ws.state, G, h_e, J, tau_e, tau_L, tau_H, template.active,
                                     start, out, stats)
        if used != kernels.STALE_PINV:
            return int(stop)
        # G moved away from the cached pseudo-inverse's: refreshed as warm_solve refreshes it, and the block
        # goes on from that step (once per step: a refreshed G^+ is not stale for its own G)
        ws.refresh_pinv(G[stop])
        w = ws.warm_arrays(settings, _warm_options)
        if w is None:
            return int(stop)
        stop2, used2 = WARM_BLOCK.call(w.config, w.ints, ws.state, G[: stop + 1], h_e, J, tau_e, tau_L, tau_H,
                                       template.active, stop, out, stats)
        if stop2 == stop:  # that step is not a warm step after all: the per-step path takes it
            return int(stop)
        start = stop + 1


def block_step_result(row: Array, stats: Array, nm: int, n_active: int, label: str,
                      solve_time: float) -> SolveResult:
    """The :class:`SolveResult` of a step :func:`warm_block` took, from its ``out`` row (nm + 3N,) and its
    ``stats`` row (5 or 6,): the result :func:`warm_solve` gives for that step (but the solve time, the
    step's share of the block's)."""
    N = (row.size - nm) // 3
    code = int(stats[0])
    return SolveResult.of_optimiser(
        _STATUS[code], row[:nm], row[nm:nm + N], row[nm + N:], float(stats[2]), float(stats[3]), float(stats[4]),
        int(stats[1]), solve_time, n_active, label, kernels.MESSAGES[code], "warm",
    )


def status_of(codes: Array) -> NDArray[np.int8]:
    """The :class:`Status` codes (int8) of warm steps' optimiser codes (``stats[:, 0]`` of
    :func:`warm_block`), as :func:`warm_solve` maps them."""
    table = np.zeros(max(_STATUS) + 1, dtype=np.int8)
    for code, status in _STATUS.items():
        table[code] = int(status)
    return table[codes.astype(np.int64)]


def _warm_arrays_for(problem: GraspProblem, settings: SolverSettings, ws: Workspace) -> WarmArrays | None:
    """The workspace's warm-step arguments for ``problem``: the last step's when they serve it (identity
    checks), else built anew for its structure; None when the warm path does not apply."""
    w = ws.ready(problem, settings)
    if w is None and ws.serves(problem):
        w = ws.warm_arrays(settings, _warm_options)
    return w


class WarmStepCall:
    """How :func:`warm_solve` calls a warm-step kernel (:func:`kernels.warm_step_newton`, or
    :func:`kernels.warm_step_flow`): through numba's dispatch the first time, then its machine code for the
    types of its arguments, which are the same at every call (the workspace's float64 and int64 arrays, the
    problem's C-contiguous read-only ones), without the type dispatch (:func:`kernels.compiled_for`)."""

    def __init__(self, kernel: Callable[..., tuple[Any, ...]] | None = None) -> None:
        self.kernel = kernel if kernel is not None else kernels.warm_step_newton
        self.call: Callable[..., tuple[Any, ...]] = self.first

    def first(self, *args: np.ndarray) -> tuple[Any, ...]:
        """The process's first warm step: through numba's dispatch, which then has the machine code kept
        for the later ones."""
        result = self.kernel(*args)
        self.call = kernels.compiled_for(self.kernel, args) or self.kernel
        return result


#: the warm-step calls of the process: Newton's, the flow's
WARM_STEP = WarmStepCall(kernels.warm_step_newton)
WARM_STEP_FLOW = WarmStepCall(kernels.warm_step_flow)
#: the block kernel's call (:func:`warm_block`)
WARM_BLOCK = WarmStepCall(kernels.warm_block_newton)


def _candidates(c_start: Array | Sequence[Array] | None, nm: int) -> Array:
    """Warm-start candidates as a C-contiguous (k, nm) float array (rows in order of preference)."""
    if c_start is None:
        return np.zeros((0, nm))
    if isinstance(c_start, np.ndarray):
        if not c_start.size:
            return np.zeros((0, nm))
        return np.ascontiguousarray(c_start.reshape(-1, nm), dtype=float)
    rows = [np.asarray(c, dtype=float) for c in c_start if c is not None]
    rows = [r for r in rows if r.shape == (nm,)]
    return np.stack(rows) if rows else np.zeros((0, nm))


@_per_settings
def _newton_finish(settings: SolverSettings) -> SolverSettings:
    """The settings of Newton finishing a step the dense flow stopped short of the optimum."""
    return replace(settings, method="newton", tol=None)


@_per_settings
def _kernel_options(settings: SolverSettings) -> Array:
    """The settings the step kernels read, as one float array (not to be written). Writable, as the
    options a warm step's kernel takes out of its config are: a read-only one would have numba compile the
    step kernel a second time for that type (and the step inside the warm-step kernel a third)."""
    opts = kernels.options(settings.method != "newton", settings.tolerance, ROUNDING_TOL, settings.max_iter,
                           settings.step_rule == "dikin", settings.dikin_normaliser == "paper", CHECK_EVERY,
                           settings.finish == "newton")
    return opts.copy()


def _warm_options(settings: SolverSettings) -> tuple[Array, bool, str]:
    """What :meth:`Workspace.warm_arrays` builds a warm step's arrays from."""
    return _kernel_options(settings), settings.predictor, solver_label(settings)


_STATUS = {
    kernels.CONVERGED: Status.OPTIMAL,
    kernels.FINISHED: Status.OPTIMAL,
    kernels.MAX_ITER: Status.MAX_ITERATIONS,
    kernels.NO_DESCENT: Status.MAX_ITERATIONS,
}


def _optimise(
    problem: GraspProblem, settings: SolverSettings, cands: Array, ws: Workspace, st: Structure,
    t0: float, label: str, init_iters: int, init_method: str,
) -> SolveResult | None:
    """Newton or the flow from the first strictly feasible candidate, on the kernels; None when no
    candidate is strictly feasible, or when ``st`` does not apply to the problem (the full path's kernel
    call; a sequence's warm steps take :func:`warm_solve`)."""
    nm = cands.shape[1]
    N = problem.J.shape[1]
    out = np.empty(nm + 3 * N)
    nu = ws.nu.copy()
    ints, floats = st.packed
    G = problem.G
    G0, G_pinv = ws.pinv_pair or ws.pinv_of(G)
    opts = _kernel_options(settings)
    step = kernels.solve_newton if settings.method == "newton" else kernels.solve_flow
    for _ in range(2):
        used, code, iters, phi, kkt, lam = step(
            opts, cands, nu, G, problem.h_e, G_pinv, G0, problem.J, problem.tau_e, problem.tau_L,
            problem.tau_H, problem.active, ints, floats, out,
        )
        if used != kernels.STALE_PINV:
            break
        ws.refresh_pinv(G)
        G0, G_pinv = ws.pinv_of(G)
    if used < 0:
        return None
    if code == kernels.NUMERICAL or not math.isfinite(phi):
        return _failed(problem, Status.NUMERICAL_ERROR, kernels.MESSAGES[kernels.NUMERICAL], t0, label,
                       iterations_initial=init_iters)
    if code == kernels.CONVERGED and settings.method == "newton":
        ws.nu = nu
    return SolveResult.of_optimiser(
        _STATUS[code], out[:nm], out[nm:nm + N], out[nm + N:], phi, kkt, lam, iters, time.perf_counter() - t0,
        st.act_joint.size, label, kernels.MESSAGES[code], init_method, iterations_initial=init_iters,
    )


def _phase_one_cap(problem: GraspProblem, st: Structure) -> float:
    """Phase I's cap on the margin: a tenth of :func:`.initial_point.force_scale` (the median unloaded barrier
    optimum ``sqrt(w_bF mu / w_pf)`` or the load per contact), without the dense cost, and in Python floats:
    ``np.median`` of ten numbers costs a cold step more than the rest of this (the same value: a median is
    the middle of the sorted values, or the mean of the middle two)."""
    roots = sorted(math.sqrt(b / f) for b, f in zip(st.w_b.tolist(), st.w_pf.tolist(), strict=True))
    k = len(roots) // 2
    unloaded = roots[k] if len(roots) % 2 else (roots[k - 1] + roots[k]) / 2
    return 0.1 * max(unloaded, float(np.linalg.norm(problem.h_e[:3])) / problem.n)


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
    return SolveResult.no_solution(
        status, problem.nm, problem.N, n_active=problem.n_active, solver=label, message=message,
        solve_time=time.perf_counter() - t0, lambda_min=lambda_min, limiting=limiting,
        iterations_initial=iterations_initial, info=info,
    )
