"""A block of consecutive steps of a run, stacked: what the results writer stores of them.

``gfo run`` solves its steps in blocks (the builder's block of problems, the solver's compiled block of
warm steps) and hands the writer each block whole (:meth:`~gfocli.results.writer.ResultsWriter.write_block`);
a caller with single steps uses :meth:`~gfocli.results.writer.ResultsWriter.write_step`, whose steps are
stacked into a :class:`StepRows` (:meth:`StepRows.of_steps`). Either way one function,
:func:`fill_run_rows`, puts the rows into the writer's buffers and derives what the file stores besides
(the hands' wrenches and shares, eqs. (35)-(36), the contacts' drift and gap, ``joint/hand``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..analysis.contact_gap import GapTracker
from ..analysis.drift import DriftTracker, contact_geometry_block
from ..analysis.hands import hand_load_shares, hand_wrenches, joint_hands_from_rows, torque_margin_shares
from ..model.contacts import ContactSet
from ..model.geometry import StepGeometry, force_world
from ..model.problem import GraspProblem
from ..model.solve_result import Limiting, SolveResult, Status
from .rows import fill_margins, fill_problem, margin_arrays, problem_arrays, stacked

Array = NDArray[np.float64]


@dataclass(frozen=True)
class RowsGeometry:
    """The world geometry of B steps (:class:`~gfocli.model.geometry.StepGeometry`, stacked)."""

    q: Array  # (B, nq) [rad or m]
    contact_position: Array  # (B, n, 3) [m]
    contact_frame: Array  # (B, n, 3, 3)
    object_position: Array  # (B, 3) [m]
    object_rotation: Array  # (B, 3, 3)

    @classmethod
    def of_steps(cls, steps: Sequence[StepGeometry]) -> RowsGeometry:
        return cls(*(stacked([getattr(g, f.name) for g in steps]) for f in fields(cls)))

    def __getitem__(self, rows: slice) -> RowsGeometry:
        return RowsGeometry(*(getattr(self, f.name)[rows] for f in fields(self)))


@dataclass(frozen=True)
class StepRows:
    """B consecutive steps, each array stacked along a first axis of length B.

    The problem: ``G`` (B, 6, nm), ``J`` (B, nm, N), ``h_e`` (B, 6), ``tau_e``, ``tau_L``, ``tau_H`` (B, N),
    ``active`` (B, 2N). The solution: ``c`` (B, nm), ``tau`` (B, N), ``tau_R`` (B, 2N), NaN on a step without
    one; ``status`` (B,) int8 (:class:`~gfocli.model.solve_result.Status`), ``objective``, ``kkt_residual``,
    ``lambda_min``, ``solve_time`` [s] (B,) float, ``iterations``, ``iterations_initial``, ``n_active`` (B,)
    int. ``limiting``: row -> what binds that (infeasible) step, for the rows where something does.
    ``geometry``: the world geometry (files that store it); ``drift`` (B, n, 2) with ``drift_given`` (B,)
    telling which rows hold one (the others are the drift tracker's); ``margins``: the ``margin/`` rows
    (files that store them).
    """

    times: Array
    G: Array
    J: Array
    h_e: Array
    tau_e: Array
    tau_L: Array
    tau_H: Array
    active: NDArray[np.bool_]
    c: Array
    tau: Array
    tau_R: Array
    status: NDArray[np.int8]
    objective: Array
    kkt_residual: Array
    lambda_min: Array
    solve_time: Array
    iterations: NDArray[np.int64]
    iterations_initial: NDArray[np.int64]
    n_active: NDArray[np.int64]
    limiting: Mapping[int, Limiting]
    geometry: RowsGeometry | None = None
    drift: Array | None = None
    drift_given: NDArray[np.bool_] | None = None
    margins: Mapping[str, NDArray[Any]] | None = None

    @property
    def steps(self) -> int:
        """Number of steps B."""
        return int(self.times.size)

    @classmethod
    def of_steps(cls, steps: Sequence[tuple[float, GraspProblem, SolveResult, StepGeometry | None,
                                            Array | None, dict[str, Any] | None]]) -> StepRows:
        """The rows of steps as :meth:`~gfocli.results.writer.ResultsWriter.write_step` keeps them
        (time, problem, result, geometry, drift, margins), stacked."""
        times, problems, results, geometries, drifts, margins = zip(*steps, strict=True)
        given = np.array([d is not None for d in drifts])
        drift = None
        if given.any():
            first = next(d for d in drifts if d is not None)
            drift = np.full((len(steps), *np.shape(first)), np.nan)
            drift[given] = stacked([d for d in drifts if d is not None])
        return cls(
            times=np.asarray(times, dtype=float),
            **problem_arrays(problems),
            **{name: stacked([getattr(r, name) for r in results]) for name in ("c", "tau", "tau_R")},
            status=np.fromiter((int(r.status) for r in results), dtype=np.int8, count=len(steps)),
            **{name: np.array([getattr(r, name) for r in results], dtype=float)
               for name in ("objective", "kkt_residual", "lambda_min", "solve_time")},
            **{name: np.array([getattr(r, name) for r in results], dtype=np.int64)
               for name in ("iterations", "iterations_initial", "n_active")},
            limiting={k: r.limiting for k, r in enumerate(results) if r.limiting.contacts or r.limiting.constraints},
            geometry=None if geometries[0] is None else RowsGeometry.of_steps(geometries),
            drift=drift,
            drift_given=given if drift is not None else None,
            margins=None if margins[0] is None else margin_arrays(margins),
        )

    def __getitem__(self, rows: slice) -> StepRows:
        """The rows ``rows`` (a slice of steps ``a:b``)."""
        start, stop, _ = rows.indices(self.steps)
        limiting = {k - start: v for k, v in self.limiting.items() if start <= k < stop}
        arrays = {f.name: getattr(self, f.name)[rows] for f in fields(self)
                  if isinstance(getattr(self, f.name), np.ndarray)}
        return replace(
            self, **arrays, limiting=limiting,
            geometry=None if self.geometry is None else self.geometry[rows],
            margins=None if self.margins is None else {k: v[rows] for k, v in self.margins.items()},
        )


@dataclass(frozen=True)
class RowContext:
    """What :func:`fill_run_rows` needs of the writer: the contacts, where each entry of c goes in a row of
    ``contact/wrench``, the hands' rows and joints, the trackers."""

    contacts: ContactSet
    wrench_index: NDArray[np.int64]
    hand_rows: Any
    by_name: NDArray[np.bool_]
    store_problem: bool
    store_geometry: bool
    store_margins: bool
    drift_tracker: DriftTracker | None
    gap_tracker: GapTracker | None


def fill_run_rows(b: dict[str, NDArray[Any]], at: int, rows: StepRows, ctx: RowContext) -> NDArray[np.bool_]:
    """Put ``rows`` into the writer's buffers ``b`` at rows ``at, at + 1, ...`` with what the file derives
    from them; returns the joints each hand moved over the rows (M, N), for ``joint/hand``."""
    B = rows.steps
    s = slice(at, at + B)
    if ctx.store_margins:
        if rows.margins is None:
            raise ValueError("this file stores the margins; the rows have none")
        fill_margins(b, s, rows.margins)
    b["time"][s] = rows.times
    G, J = rows.G, rows.J
    # contact/drift: as given with the step, else the tracker's (from G), else NaN
    given = rows.drift_given if rows.drift_given is not None else np.zeros(B, dtype=bool)
    drift = b["contact/drift"][s]
    if given.any():
        drift[given] = rows.drift[given]
    untracked = ~given
    every = bool(untracked.all())  # the run's case: no copy of G, and the contacts' geometry read from G once
    shared = (contact_geometry_block(G, ctx.contacts.offsets)
              if every and ctx.drift_tracker is not None and ctx.gap_tracker is not None else None)
    if ctx.drift_tracker is not None and untracked.any():
        drift[untracked] = ctx.drift_tracker.update_block(
            rows.times[untracked], G if every else G[untracked], ctx.contacts.offsets, shared
        )
    else:
        drift[untracked] = np.nan
    if ctx.gap_tracker is not None:
        b["contact/gap"][s], b["contact/normal_angle"][s] = ctx.gap_tracker.update_block(
            rows.times, G, ctx.contacts.offsets, shared)
    c, tau, tau_R = rows.c, rows.tau, rows.tau_R
    infeasible = rows.status == Status.INFEASIBLE
    if infeasible.any():  # never made-up numbers for a step without a solution
        c, tau, tau_R = (np.where(infeasible[:, None], np.nan, a) for a in (c, tau, tau_R))
    b["contact/wrench"][s].reshape(B, -1)[:, ctx.wrench_index] = c
    b["joint/torque"][s] = tau
    b["joint/residual"][s] = tau_R
    fill_problem(b, s, tau_L=rows.tau_L, tau_H=rows.tau_H, active=rows.active, G=G, J=J, tau_e=rows.tau_e,
                 h_e=rows.h_e, store_problem=ctx.store_problem)
    if ctx.store_geometry:
        g = rows.geometry
        if g is None:
            raise ValueError("this file stores the geometry; the rows have none")
        b["robot/q"][s] = g.q
        b["contact/position_world"][s] = g.contact_position
        b["contact/frame_world"][s] = g.contact_frame
        b["contact/force_world"][s] = force_world(g.contact_frame, b["contact/wrench"][s])
        b["object/position"][s] = g.object_position
        b["object/rotation"][s] = g.object_rotation
    b["solver/status"][s] = rows.status
    for name in ("objective", "iterations", "iterations_initial", "solve_time", "kkt_residual", "lambda_min"):
        b[f"solver/{name}"][s] = getattr(rows, name)
    b["solver/active_constraints"][s] = rows.n_active
    hands = joint_hands_from_rows(J, ctx.hand_rows, ctx.by_name)  # (B, M, N)
    b["hand/torque_margin_share"][s] = torque_margin_shares(tau_R, hands)  # eq. (35)
    wrenches = hand_wrenches(G, c, ctx.hand_rows)  # (B, M, 6); NaN on infeasible steps
    b["hand/wrench"][s] = wrenches
    b["hand/load_share"][s] = hand_load_shares(wrenches)
    binding_c, binding_j = b["contact/binding"][s], b["joint/binding"][s]
    binding_c[:] = False
    binding_j[:] = False
    for k, lim in rows.limiting.items():  # what binds an infeasible step (nothing on a solved one)
        if lim.contacts:
            binding_c[k, list(lim.contacts)] = True
        if lim.constraints:
            binding_j[k, list(lim.constraints)] = True
    return hands.any(axis=0)


__all__ = ["RowContext", "RowsGeometry", "StepRows", "fill_run_rows"]
