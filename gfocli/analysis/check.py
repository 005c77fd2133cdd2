"""The feasibility check of a whole trajectory behind ``gfo check feasibility``: the force and torque margins
(:func:`gfocli.analysis.feasibility.load_margins`) of every step, named, and what they add up to.

No click here: the CLI (:mod:`gfocli.cli.check`) shows progress and prints; :func:`check_feasibility`
returns a :class:`FeasibilityReport`. An interruption (Ctrl-C, SIGTERM: :mod:`gfocli.interrupts`) ends
the check with the steps checked so far.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import inputs
from ..interrupts import interruptible
from ..model.solve_result import Limiting
from ..step_ranges import time_ranges

if TYPE_CHECKING:
    from ..inputs import Builder
    from ..scenario import Scenario
    from .feasibility import LoadMargins


@dataclass(frozen=True)
class MarginOf:
    """One margin of a step (:class:`gfocli.analysis.feasibility.LoadMargin`, with names).

    Args:
        margin: the force margin [N] or the torque margin [fraction of each limit]; ``inf`` when
            ``status`` is ``unbounded`` (or ``no-limits`` for the torque margin), NaN when the step has
            none (``status`` says why).
        status: ``solved``, ``unbounded``, ``no-limits``, ``torque-infeasible``, ``cone-infeasible``,
            ``balance-infeasible`` or ``solver: ...``.
        binding: the contacts and torque limits that actually limit it, most binding first
            (``contact tip_1``, ``joint j3 (upper limit)``).
    """

    margin: float
    status: str
    binding: tuple[str, ...] = ()

    def to_json(self) -> dict[str, Any]:
        return {"margin": _finite_or_none(self.margin), "status": self.status, "binding": list(self.binding)}


@dataclass(frozen=True)
class StepMargin:
    """The margins of one step: k, its index; t, its time [s]; ``force`` [N] and ``torque`` [-]; the step
    is feasible when both are > 0 (an unbounded one counts as > 0)."""

    k: int
    t: float
    force: MarginOf
    torque: MarginOf

    @property
    def feasible(self) -> bool:
        return all(m.status in ("unbounded", "no-limits") or m.margin > 0 for m in (self.force, self.torque))


def _worst(steps: Sequence[StepMargin], which: str) -> StepMargin | None:
    """The step of the smallest margin (a step without one, NaN, first; unbounded ones last)."""
    if not steps:
        return None

    def key(s: StepMargin) -> tuple[float, int]:
        m = getattr(s, which).margin
        return (-math.inf if math.isnan(m) else m, s.k)

    return min(steps, key=key)


@dataclass(frozen=True)
class FeasibilityReport:
    """Margins of every checked step, with the derived summary."""

    steps: tuple[StepMargin, ...]
    steps_total: int
    interrupted: bool = False
    time: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def feasible_steps(self) -> int:
        return sum(s.feasible for s in self.steps)

    @property
    def feasible(self) -> bool:
        return self.feasible_steps == len(self.steps) and not self.interrupted

    @property
    def worst_force(self) -> StepMargin | None:
        return _worst(self.steps, "force")

    @property
    def worst_torque(self) -> StepMargin | None:
        return _worst(self.steps, "torque")

    @property
    def failing_ranges(self) -> list[tuple[float, float]]:
        ts = [s.t for s in self.steps]
        return time_ranges(ts, [i for i, s in enumerate(self.steps) if not s.feasible])

    def to_json(self) -> dict[str, Any]:
        """The ``--json`` object; non-finite margins are ``null`` (their ``status`` says why)."""
        worst: dict[str, Any] = {}
        for which in ("force", "torque"):
            w = _worst(self.steps, which)
            worst[which] = None if w is None else {"step": w.k, "t": w.t} | getattr(w, which).to_json()
        return {
            "steps": len(self.steps),
            "feasible_steps": self.feasible_steps,
            "feasible": self.feasible,
            "worst": worst,
            "failing_ranges": [[a, b] for a, b in self.failing_ranges],
            "per_step": [
                {"t": s.t, "feasible": s.feasible, "force": s.force.to_json(), "torque": s.torque.to_json()}
                for s in self.steps
            ],
        }


def _finite_or_none(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def binding_names(
    limiting: Limiting, contact_names: tuple[str, ...], joint_names: tuple[str, ...], N: int
) -> tuple[str, ...]:
    """One label per binding contact or torque limit (:meth:`Limiting.describe`, item by item)."""
    items = [Limiting(contacts=(i,)) for i in limiting.contacts]
    items += [Limiting(constraints=(k,)) for k in limiting.constraints]
    return tuple(item.describe(contact_names, joint_names, N) for item in items)


MarginCallback = Callable[[int, float, "LoadMargins"], None]


def check_feasibility(
    scenario: Scenario,
    *,
    steps: int | None = None,
    torque_limits: bool = True,
    on_step: MarginCallback | None = None,
    on_start: Callable[[int], None] | None = None,
    builder: Builder | None = None,
) -> FeasibilityReport:
    """The force and torque margins (:func:`gfocli.analysis.feasibility.load_margins`) of every step.

    An interruption (Ctrl-C, SIGTERM) returns the steps checked so far with ``interrupted`` set.
    """
    from .feasibility import load_margins

    t_start = time.perf_counter()
    out: list[StepMargin] = []
    interrupted = False
    total = 0
    with interruptible():
        try:
            if builder is None:
                builder = inputs.make_builder(scenario)
            total = inputs.step_count(builder, steps)
            times = np.asarray(builder.times, dtype=float)
            names = tuple(builder.contact_set.names)
            joints = tuple(builder.joint_names)
            if on_start is not None:
                on_start(total)
            for k in range(total):
                problem = builder.problem(k)
                if not torque_limits:
                    problem = problem.without_torque_limits()
                m = load_margins(problem)
                jn, N = joints or problem.joint_names, problem.N
                force, torque = (
                    MarginOf(float(lm.margin), lm.status, tuple(b.describe(names, jn, N) for b in lm.binding))
                    for lm in (m.force, m.torque)
                )
                out.append(StepMargin(k, float(times[k]), force, torque))
                if on_step is not None:
                    on_step(k, float(times[k]), m)
        except KeyboardInterrupt:
            interrupted = True
    return FeasibilityReport(tuple(out), total, interrupted, time.perf_counter() - t_start)


__all__ = ["FeasibilityReport", "MarginCallback", "MarginOf", "StepMargin", "binding_names", "check_feasibility"]
