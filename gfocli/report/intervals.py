"""Runs of consecutive steps that share a verdict (infeasible, numerical-error), as the report's summary
lists them: :class:`Interval`, each with the worst margin over it and what binds there."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class Interval:
    """Consecutive steps that are not solved with the same status (``infeasible``, ``numerical-error``):
    steps ``first..last`` (times ``t0..t1`` [s]), the worst feasibility margin over them (``margin`` [N]:
    the phase-I lambda_min of a run, the exact force margin of a margins file; NaN when none was computed)
    at ``worst``, and what binds there."""

    status: str
    first: int
    last: int
    t0: float
    t1: float
    margin: float
    worst: int
    binding: str

    @property
    def steps(self) -> int:
        return self.last - self.first + 1

    def describe(self) -> str:
        span = (f"t = {self.t0:.4g} s (step {self.first})" if self.first == self.last
                else f"t = {self.t0:.4g}-{self.t1:.4g} s (steps {self.first}-{self.last})")
        margin = "" if not np.isfinite(self.margin) else f", worst margin {self.margin:.4g} N at step {self.worst}"
        return f"{span}{margin}, binding: {self.binding}"


def intervals(
    status: str, mask: NDArray[np.bool_], time: NDArray[np.float64], margin: NDArray[np.float64],
    binding: Callable[[int], str],
) -> tuple[Interval, ...]:
    """The runs of consecutive steps where ``mask`` holds, labelled ``status``, each with its smallest
    finite ``margin`` (the first step when none is finite) and ``binding`` (k) there."""
    at = np.flatnonzero(mask)
    if at.size == 0:
        return ()
    breaks = np.flatnonzero(np.diff(at) > 1)
    starts, ends = np.concatenate([[0], breaks + 1]), np.concatenate([breaks, [at.size - 1]])
    out = []
    for a, b in zip(starts, ends, strict=True):
        steps = at[a: b + 1]
        m = margin[steps]
        worst = int(steps[np.nanargmin(m)]) if np.isfinite(m).any() else int(steps[0])
        out.append(Interval(status, int(steps[0]), int(steps[-1]), float(time[steps[0]]),
                            float(time[steps[-1]]), float(margin[worst]), worst, binding(worst)))
    return tuple(out)


def describe_intervals(found: tuple[Interval, ...] | list[Interval], shown: int) -> str:
    """``12 steps in 2 intervals: <the first shown intervals>; (+k more)``, as the summary lists them."""
    n = len(found)
    parts = [i.describe() for i in found[:shown]] + ([f"(+{n - shown} more)"] if n > shown else [])
    return f"{sum(i.steps for i in found)} steps in {n} interval{'s' if n > 1 else ''}: " + "; ".join(parts)


__all__ = ["Interval", "describe_intervals", "intervals"]
