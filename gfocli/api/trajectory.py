"""The batch API: the optimal grasping forces of a whole trajectory of one grasp from stacked arrays.

:func:`solve_trajectory` gives the per-step path's answers (a :class:`~.optimizer.GraspOptimizer` called
step after step) at a fraction of its cost per step: the common steps, warm steps of an unchanged
structure, are taken in blocks by one compiled call each
(:meth:`~gfocli.solvers.sequence.SequenceSolver.solve_block`, the warm starts chained inside the kernel);
a step the block cannot take (the first, a cold start after an infeasible step, no strictly feasible
warm start, a structure that changed, a numerical failure) goes back to Python, to the optimizer, and
the next block starts after it (a G that moved from the cached pseudo-inverse's is refreshed inside
:func:`~gfocli.solvers.solve.warm_block` and the block goes on).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..exceptions import ProblemError
from ..model.contacts import ContactSet
from ..model.problem import Weights
from ..model.solve_result import Status
from ..solvers.settings import SolverSettings
from ..solvers.solve import status_of
from .optimizer import GraspOptimizer

Array = NDArray[np.float64]


@dataclass(frozen=True)
class TrajectorySolution:
    """The steps of :func:`solve_trajectory`, stacked (T steps, nm = the length of c, N joints).

    An infeasible step has NaN forces, torques and objective, and its feasibility margin in
    :attr:`margin` (as :attr:`gfocli.Solution.margin`); every other step's margin is NaN.
    """

    #: contact wrenches c (T, nm) [N, N m], eq. (1), each contact's in its frame (as ``Solution.forces``)
    forces: Array
    #: actuator torques ``tau = J^T c + tau_e`` (T, N) [N m], eq. (4)
    torques: Array
    #: residual torques ``[tau - tau_L; tau_H - tau]`` (T, 2N) [N m], eq. (10)
    residuals: Array
    #: status codes (T,) int8 as a results file stores them: 0 optimal, 1 max-iterations, 2 infeasible,
    #: 3 numerical-error (:class:`~gfocli.model.solve_result.Status`)
    status: NDArray[np.int8]
    #: the cost Phi of eq. (18) (T,)
    objective: Array
    #: iterations of each step (T,), initial point and optimisation (as ``Solution.iterations``)
    iterations: NDArray[np.int64]
    #: the feasibility margin of each infeasible step (T,) (NaN on the others)
    margin: Array
    #: the KKT residual of each step (T,)
    kkt_residual: Array
    #: the steps the compiled block did not take, solved one by one by the per-step path (T,) bool
    per_step: NDArray[np.bool_]

    @property
    def steps(self) -> int:
        """Number of steps T."""
        return int(self.status.size)

    @property
    def ok(self) -> NDArray[np.bool_]:
        """Which steps are optimal (T,)."""
        return self.status == Status.OPTIMAL

    def __repr__(self) -> str:
        counts = {Status(int(s)).label: int(n) for s, n in zip(*np.unique(self.status, return_counts=True),
                                                                strict=True)}
        per = ", ".join(f"{n} {label}" for label, n in counts.items())
        return f"TrajectorySolution({self.steps} steps: {per}; {int(self.per_step.sum())} by the per-step path)"


def solve_trajectory(
    contacts: ContactSet | Sequence[Mapping[str, Any]],
    G: ArrayLike,
    J: ArrayLike,
    h_e: ArrayLike,
    tau_e: ArrayLike,
    tau_lower: ArrayLike,
    tau_upper: ArrayLike,
    *,
    weights: Weights | Mapping[str, Any] | None = None,
    method: str = "newton",
    joint_names: Sequence[str] = (),
    settings: SolverSettings | None = None,
    **options: Any,
) -> TrajectorySolution:
    """The optimal grasping forces of T consecutive steps of one grasp, each warm-started from the last.

    The answers of a :class:`~.optimizer.GraspOptimizer` made with the same arguments and called once per
    step (the same status; forces within rounding, 1e-12 relative), in less time a step: runs of warm
    steps are taken in one compiled call each (Newton without ``sigma_tau``; with another method or a
    constraint selection every step takes the per-step path).

    Args:
        contacts: the n contacts, as :class:`~.optimizer.GraspOptimizer` takes them.
        G: grasp maps (T, 6, nm), eq. (1).
        J: hand Jacobians (T, nm, N) of the torque-limited joints, eq. (4).
        h_e: object wrenches (T, 6) [N, N m].
        tau_e: external joint torques (T, N) [N m], eq. (4).
        tau_lower, tau_upper: torque limits [N m], eq. (5): scalars, (N,) for every step or (T, N) per
            step; infinite where a joint is unlimited.
        weights, method, joint_names, settings, options: as :class:`~.optimizer.GraspOptimizer` takes them.

    Returns:
        A :class:`TrajectorySolution` of stacked arrays.

    Raises:
        ProblemError: arrays of inconsistent shapes, non-finite entries, bad limits; one line naming the
            argument (and the step).
        SolverError: a bad setting.
    """
    opt = GraspOptimizer(contacts, weights=weights, method=method, joint_names=joint_names, settings=settings,
                         **options)
    Gs, Js, hs, ts = _stacked(opt.nm, G, J, h_e, tau_e)
    T, N = ts.shape
    lo, hi = (_limits(name, v, T, N) for name, v in (("tau_lower", tau_lower), ("tau_upper", tau_upper)))
    nm = opt.nm
    out = np.full((T, nm + 3 * N), np.nan)
    stats = np.full((T, 5), np.nan)
    status = np.zeros(T, dtype=np.int8)
    margin = np.full(T, np.nan)
    iterations = np.zeros(T, dtype=np.int64)
    per_step = np.zeros(T, dtype=np.bool_)
    steps = (Gs, hs, Js, ts, lo, hi)
    sequence = opt._sequence
    k = 0
    while k < T:
        try:
            sol = opt.solve(Gs[k], Js[k], hs[k], ts[k], lo[k], hi[k])
        except ProblemError as err:
            raise ProblemError(f"solve_trajectory: step {k}: {err}") from None
        r = sol.result
        for a, b, v in ((0, nm, r.c), (nm, nm + N, r.tau), (nm + N, nm + 3 * N, r.tau_R)):
            out[k, a:b] = v if np.shape(v) == (b - a,) else np.nan  # a numerical failure may have none
        stats[k, 2:] = r.objective, r.kkt_residual, r.lambda_min
        status[k], iterations[k], per_step[k] = int(r.status), sol.iterations, True
        margin[k] = sol.margin
        k += 1
        if k < T and opt._template is not None:
            stop = sequence.solve_block(opt._template, steps, k, out, stats)
            if stop > k:
                status[k:stop] = status_of(stats[k:stop, 0])
                iterations[k:stop] = stats[k:stop, 1].astype(np.int64)
            k = stop
    return TrajectorySolution(
        forces=out[:, :nm], torques=out[:, nm:nm + N], residuals=out[:, nm + N:], status=status,
        objective=stats[:, 2], iterations=iterations, margin=margin, kkt_residual=stats[:, 3], per_step=per_step,
    )


def _stacked(nm: int, G: ArrayLike, J: ArrayLike, h_e: ArrayLike, tau_e: ArrayLike) -> tuple[Array, ...]:
    """The per-step arrays as read-only C-contiguous float64 copies of consistent shapes (the types of a
    problem's arrays, which the compiled block takes), finite."""
    arrays = []
    for name, v in (("G", G), ("J", J), ("h_e", h_e), ("tau_e", tau_e)):
        try:
            a = np.array(v, dtype=float, order="C")
        except (TypeError, ValueError) as err:
            raise ProblemError(f"solve_trajectory: {name}: expected an array of numbers ({err})") from None
        arrays.append(a)
    Gs, Js, hs, ts = arrays
    if Gs.ndim != 3 or Gs.shape[1:] != (6, nm) or Gs.shape[0] == 0:
        raise ProblemError(f"solve_trajectory: G has shape {Gs.shape}, expected (T, 6, {nm}) with T >= 1 for these "
                           "contacts")
    T = Gs.shape[0]
    if Js.ndim != 3 or Js.shape[:2] != (T, nm):
        raise ProblemError(f"solve_trajectory: J has shape {Js.shape}, expected ({T}, {nm}, N)")
    N = Js.shape[2]
    for name, a, shape in (("h_e", hs, (T, 6)), ("tau_e", ts, (T, N))):
        if a.shape != shape:
            raise ProblemError(f"solve_trajectory: {name} has shape {a.shape}, expected {shape}")
    for name, a in zip(("G", "J", "h_e", "tau_e"), arrays, strict=True):
        bad = np.flatnonzero(~np.isfinite(a))
        if bad.size:
            at = [int(i) for i in np.unravel_index(int(bad[0]), a.shape)]
            raise ProblemError(f"solve_trajectory: {name} has {bad.size} non-finite entries ({name}{at} = "
                               f"{a.flat[bad[0]]}, step {at[0]}); expected finite numbers")
        a.setflags(write=False)
    return Gs, Js, hs, ts


def _limits(name: str, value: ArrayLike, T: int, N: int) -> Array:
    """Torque limits as a read-only (T, N) float64 array: a scalar, (N,) or (T, N)."""
    try:
        v = np.array(value, dtype=float)
    except (TypeError, ValueError) as err:
        raise ProblemError(f"solve_trajectory: {name}: expected numbers [N m] ({err})") from None
    if v.shape not in ((), (N,), (T, N)):
        raise ProblemError(f"solve_trajectory: {name} has shape {v.shape}, expected a scalar, ({N},) or ({T}, {N})")
    if np.any(np.isnan(v)):
        raise ProblemError(f"solve_trajectory: {name} has NaN entries; expected numbers [N m] (inf: no limit)")
    out = np.ascontiguousarray(np.broadcast_to(v, (T, N)), dtype=float).copy()
    out.setflags(write=False)
    return out


__all__ = ["TrajectorySolution", "solve_trajectory"]
