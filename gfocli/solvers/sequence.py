"""Solving the steps of a trajectory in order: warm starts and the dynamic torque-constraint selection
carried from one step to the next (Section VI-B, VI-C)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from ..model.problem import GraspProblem
from ..model.solve_result import SolveResult
from .base import Array
from .settings import SolverSettings
from .solve import solve, warm_block, warm_solve
from .workspace import Workspace


def select_constraints(
    residuals: Array, tau_range: Array, sigma_tau: float, hysteresis: float, previous: NDArray[np.bool_] | None
) -> NDArray[np.bool_]:
    """Active torque constraints for the next step from this step's residuals (Section VI-B).

    For each joint only the nearer limit can be active, and only when it is close enough:
    ``p = 1 - 2 tau_R,near / tau_r`` in [0, 1] (0 at mid-range, 1 at the limit) must reach ``sigma_tau``.
    ``sigma_tau = 0`` keeps the nearer limit of every joint (half of the 2N), ``sigma_tau = 1`` none but
    limits already reached. A constraint active at the previous step stays active until ``p`` falls below
    ``sigma_tau - hysteresis`` (no chattering).
    """
    N = tau_range.size
    lower, upper = residuals[:N], residuals[N:]
    near_lower = lower <= upper
    near = np.where(near_lower, lower, upper)
    with np.errstate(invalid="ignore", divide="ignore"):
        p = np.clip(1.0 - 2.0 * near / tau_range, 0.0, 1.0)
    finite = np.isfinite(tau_range)
    on = finite & (p >= sigma_tau) if sigma_tau < 1 else finite & (near <= 0)
    active = np.concatenate([on & near_lower, on & ~near_lower])
    if previous is not None:
        keep = finite & (p >= sigma_tau - hysteresis)
        active |= previous & np.concatenate([keep & near_lower, keep & ~near_lower])
    return active


class SequenceSolver:
    """Solves consecutive steps, carrying warm starts and the active torque constraints.

    - Warm start (``warm_start``): the start of step j is the linear prediction ``2 c_{j-1} - c_{j-2}``
      of the optimum's motion when both previous steps were feasible (``predictor``), else ``c_{j-1}``,
      else the self-evaluation walk of eqs. (29)-(33) from step j-1 (``self_evaluation``), else the
      initial-point flow (27). The prediction matters for the gradient flows: they converge linearly and
      at 1 kHz the optimum moves mostly along their slow directions, which the prediction follows.
      Every candidate is checked for strict feasibility before use (:func:`gfocli.solvers.solve`).
    - Dynamic constraint selection (``sigma_tau``): the active set of step j comes from the residuals
      of step j-1 (:func:`select_constraints`); the first step has every constraint active. After each
      solve every limit is checked; with ``resolve_violations`` a violated inactive limit is activated
      and the step solved again (``result.info["resolves"]`` counts these).
    """

    def __init__(self, settings: SolverSettings):
        self.settings = settings
        self._active: NDArray[np.bool_] | None = None
        self._previous: GraspProblem | None = None
        #: structure, G^+, balance multiplier and the last optima, reused from step to step
        self.workspace = Workspace()
        on_kernels = settings.method == "newton" or (
            settings.method == "gradient-flow" and not settings.affine_decomposition
        )
        #: whether warm steps may take :func:`warm_solve`: no constraint selection, a method on the kernels
        self._warm_path = settings.warm_start and settings.sigma_tau is None and on_kernels

    @property
    def takes_blocks(self) -> bool:
        """Whether :meth:`solve_block` can take steps: Newton's warm path (warm starts, no constraint
        selection)."""
        return self._warm_path and self.settings.method == "newton"

    def reset(self) -> None:
        """Forget the previous steps (the next step starts from the initial point, all limits active)."""
        self.workspace.forget()
        self._active = None
        self._previous = None

    def candidates(self) -> Array:
        """Warm-start candidates for the next step, best first, as rows of a (k, nm) array."""
        history = self.workspace.history()
        if not self.settings.warm_start or not history:
            return np.zeros((0, 0))
        last = history[-1]
        if len(history) >= 2 and self.settings.predictor:
            return np.stack([2.0 * last - history[-2], last])
        return last[None, :]

    def solve_block(self, template: GraspProblem, steps: tuple[Array, ...], start: int, out: Array,
                    stats: Array) -> int:
        """Take steps ``start, start + 1, ...`` of stacked arrays as :meth:`solve` would take them by its
        warm path, in one compiled call (:func:`~gfocli.solvers.solve.warm_block`: Newton, no constraint
        selection); the index of the first step not taken, which :meth:`solve` then takes (``start`` when
        the path does not apply: another method, ``sigma_tau`` set, no history yet).

        ``template``: a problem of these contacts and weights (the last one :meth:`solve` took); it stands
        for the block's last step as the previous problem, which only the flow's self-evaluation reads.
        """
        if not self._warm_path:
            return start
        stop = warm_block(template, self.settings, self.workspace, steps, start, out, stats)
        if stop > start:
            self._previous = template
        return stop

    def solve(self, problem: GraspProblem) -> SolveResult:
        if self._warm_path and self.workspace.has_history:
            # the common step: one kernel call from the history (the full path below gives the same
            # result; this one skips what a warm step of an unchanged structure does not need)
            result = warm_solve(problem, self.settings, self.workspace)
            if result is not None:
                self._previous = problem
                return result
        s = self.settings
        sigma = s.sigma_tau
        selecting = sigma is not None and problem.n_active > 0
        if selecting and self._active is not None and self._active.shape == problem.active.shape:
            problem = problem.with_active(self._active & problem.active)
        previous = None
        if s.warm_start and self.workspace.has_history and self._previous is not None:
            previous = (self._previous, self.workspace.history()[-1])
        result = solve(problem, s, self.candidates(), previous, self.workspace)
        resolves = 0
        while selecting and s.resolve_violations and result.feasible:
            limited = np.concatenate([np.isfinite(problem.tau_L), np.isfinite(problem.tau_H)])
            violated = limited & ~problem.active & ~(result.tau_R > 0)
            if not np.any(violated):
                break
            problem = problem.with_active(problem.active | violated)
            result = solve(problem, s, [result.c, *self.candidates()], previous, self.workspace)
            resolves += 1
        if selecting:
            result = replace(result, info={**result.info, "resolves": resolves})
        if result.feasible and result.c.shape == (problem.nm,):
            self.workspace.push(result.c)
            self._previous = problem
            if selecting:
                self._active = select_constraints(
                    result.tau_R, problem.tau_range, float(sigma or 0.0), s.hysteresis, problem.active
                )
        else:
            self.reset()
        return result
