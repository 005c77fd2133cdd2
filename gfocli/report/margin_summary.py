"""The margins in a report's summary: of a file that stores them (``gfo run --margins``, or a margins file
of ``gfo check feasibility -o``), the steps that are feasible, the worst force and torque margin with their
time and binding set, and (for a margins file) the intervals of infeasible steps."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..results import ResultsFile
from .intervals import Interval, describe_intervals, intervals


@dataclass(frozen=True)
class WorstMargin:
    """The smallest force or torque margin of a file (NaN, a step without one, first; unbounded last)."""

    which: str
    margin: float
    status: str
    step: int
    t: float
    binding: str

    def describe(self) -> str:
        unit = " N" if self.which == "force" else " of each limit"
        if self.status in ("unbounded", "no-limits"):
            value = "unbounded" if self.status == "unbounded" else "none (no torque limits)"
            return f"{value} at every step"
        value = f"none ({self.status})" if math.isnan(self.margin) else f"{self.margin:.4g}{unit}"
        return f"{value} at t = {self.t:.4g} s (step {self.step}); binding: {self.binding}"


@dataclass(frozen=True)
class MarginSummary:
    """The margins of a file: ``steps``, ``feasible_steps`` (both margins > 0, an unbounded one counts as
    > 0, as ``gfo check feasibility``), the worst of each margin and the intervals of infeasible steps
    (each with its worst force margin [N] and what binds it there)."""

    steps: int
    feasible_steps: int
    force: WorstMargin | None
    torque: WorstMargin | None
    infeasible: tuple[Interval, ...]


def _worst(r: ResultsFile, which: str) -> WorstMargin | None:
    values = np.asarray(r.force_margin if which == "force" else r.torque_margin, dtype=np.float64)
    if values.size == 0:
        return None
    k = int(np.argmin(np.where(np.isnan(values), -np.inf, values)))  # the first of the smallest
    return WorstMargin(which, float(values[k]), r.margin_status(which)[k], k, float(r.time[k]),
                       r.margin_binding(k, which))


def summarise_margins(r: ResultsFile) -> MarginSummary | None:
    """The margins of ``r``; None when it stores none."""
    if not r.has_margins:
        return None
    force, torque = (np.asarray(a, dtype=np.float64) for a in (r.force_margin, r.torque_margin))
    feasible = (force > 0) & (torque > 0)  # unbounded: inf; none: NaN, which is not > 0
    infeasible = intervals("infeasible", ~feasible, np.asarray(r.time, dtype=float), force,
                           lambda k: r.margin_binding(k, "force"))
    return MarginSummary(int(force.size), int(np.count_nonzero(feasible)), _worst(r, "force"), _worst(r, "torque"),
                         infeasible)


def margin_rows(m: MarginSummary, *, intervals_too: bool, shown: int) -> list[tuple[str, Any]]:
    """(quantity, value) rows of the summary: feasible steps, the worst margins and, with
    ``intervals_too``, the infeasible intervals (``shown`` of them, then ``(+k more)``)."""
    rows: list[tuple[str, Any]] = [("feasible steps (exact margins)", f"{m.feasible_steps} of {m.steps}")]
    for w, label in ((m.force, "worst force margin [N]"), (m.torque, "worst torque margin [-]")):
        if w is not None:
            rows.append((label, w.describe()))
    if intervals_too and m.infeasible:
        rows.append(("infeasible steps (exact margins)", describe_intervals(m.infeasible, shown)))
    return rows


__all__ = ["MarginSummary", "WorstMargin", "margin_rows", "summarise_margins"]
