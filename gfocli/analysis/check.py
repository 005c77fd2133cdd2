"""The feasibility check of a whole trajectory behind ``gfo check feasibility``: the force and torque margins
(:func:`gfocli.analysis.feasibility.load_margins`) of every step, named, and what they add up to.

No click here: the CLI (:mod:`gfocli.cli.check`) shows progress and prints; :func:`check_feasibility`
returns a :class:`FeasibilityReport`. An interruption (Ctrl-C, SIGTERM: :mod:`gfocli.interrupts`) ends
the check with the steps checked so far.

With an ``output``, the margins of every step are also written as a margins file
(:mod:`gfocli.results.margins_file`: the results writer with ``forces=False``), under the output policy of
``gfo run`` (never over an input or a foreign file, one writer at a time); an interruption leaves it partial
with every completed step, as a run's.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import inputs
from ..interrupts import deferred, interruptible
from ..model.solve_result import Limiting
from ..step_ranges import time_ranges

if TYPE_CHECKING:
    from ..inputs import Builder
    from ..results import ResultsWriter
    from ..scenario import Scenario
    from .feasibility import LoadMargins

#: the root attribute ``solver`` of a margins file: what computed its numbers
MARGINS_SOLVER = "load-margins/clarabel"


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
    #: the margins file written (``output``), None without one; ``replaced``: it replaced an earlier
    #: results file; ``steps_saved``: the steps it holds
    output: Path | None = None
    replaced: bool = False
    steps_saved: int = 0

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
        out = {} if self.output is None else {"output": str(self.output)}
        return out | {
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
    output: str | Path | None = None,
    store_problem: bool = False,
    flush_every_steps: int = 1000,
    flush_every_seconds: float = 5.0,
) -> FeasibilityReport:
    """The force and torque margins (:func:`gfocli.analysis.feasibility.load_margins`) of every step.

    With ``output``, they are also written, step by step, as a margins file (module docstring; with
    ``store_problem``, the problem data of every step too). ResultsFileError for an output the policy
    refuses (before any step is checked) or that cannot be written.

    An interruption (Ctrl-C, SIGTERM) returns the steps checked so far with ``interrupted`` set (the
    margins file holds them, marked partial).
    """
    from .feasibility import load_margins
    from .margins import margin_rows

    t_start = time.perf_counter()
    out: list[StepMargin] = []
    interrupted = False
    total = 0
    writer: ResultsWriter | None = None
    if output is not None:
        from ..results import check_output

        check_output(output, inputs.scenario_inputs(scenario))  # before the slow part; again under the lock
    spent = {"build": 0.0, "solve": 0.0, "write": 0.0}
    with interruptible():
        try:
            t0 = time.perf_counter()
            if builder is None:
                builder = inputs.make_builder(scenario)
            total = inputs.step_count(builder, steps)
            times = np.asarray(builder.times, dtype=float)
            names = tuple(builder.contact_set.names)
            joints = tuple(builder.joint_names)
            spent["build"] += time.perf_counter() - t0
            if output is not None:
                t0 = time.perf_counter()
                with deferred():
                    writer = _margins_writer(scenario, builder, Path(output), total, store_problem,
                                             flush_every_steps, flush_every_seconds)
                spent["write"] += time.perf_counter() - t0
            if on_start is not None:
                on_start(total)
            for k in range(total):
                t0 = time.perf_counter()
                problem = builder.problem(k)
                if not torque_limits:
                    problem = problem.without_torque_limits()
                t1 = time.perf_counter()
                m = load_margins(problem)
                t2 = time.perf_counter()
                spent["build"] += t1 - t0
                spent["solve"] += t2 - t1
                jn, N = joints or problem.joint_names, problem.N
                force, torque = (
                    MarginOf(float(lm.margin), lm.status, tuple(b.describe(names, jn, N) for b in lm.binding))
                    for lm in (m.force, m.torque)
                )
                if writer is not None:
                    t2 = time.perf_counter()  # the binding names above are the check's, not the file's
                    with deferred():  # a step is written whole, and a flush is never cut short
                        try:
                            writer.write_step(k, float(times[k]), problem, None,
                                              margins=margin_rows(m, len(names), problem.N))
                        except OSError as err:  # full disk, file size limit, I/O error
                            raise _write_failed(writer, total, err) from err
                    spent["write"] += time.perf_counter() - t2
                out.append(StepMargin(k, float(times[k]), force, torque))
                if on_step is not None:
                    on_step(k, float(times[k]), m)
        except KeyboardInterrupt:
            interrupted = True
        except BaseException:
            if writer is not None:
                with deferred(raise_pending=False):
                    writer.abandon()
            raise
        saved = 0
        if writer is not None:
            with deferred(raise_pending=False):
                saved = _close(writer, total, interrupted, spent, time.perf_counter() - t_start,
                               times[: len(out)] if out else np.zeros(0))
            del out[saved:]
    return FeasibilityReport(tuple(out), total, interrupted, time.perf_counter() - t_start,
                             output=None if writer is None else writer.path,
                             replaced=bool(getattr(writer, "replaced", False)), steps_saved=saved)


def _margins_writer(
    scenario: Scenario, builder: Builder, output: Path, total: int, store_problem: bool, flush_every_steps: int,
    flush_every_seconds: float,
) -> ResultsWriter:
    """The results writer of a margins file (``forces=False``) for ``total`` steps."""
    from ..results import ResultsWriter

    return ResultsWriter(
        output, scenario_text=scenario.text, solver_name=MARGINS_SOLVER, contacts=builder.contact_set,
        joint_names=tuple(builder.joint_names), steps_total=total, store_problem=store_problem,
        flush_every_steps=flush_every_steps, flush_every_seconds=flush_every_seconds,
        inputs=inputs.scenario_inputs(scenario), scenario_path=getattr(scenario, "path", None),
        friction_reserve=[c.friction_reserve for c in scenario.contacts],
        true_friction=([c.mu for c in scenario.contacts], [c.mu_t for c in scenario.contacts]),
        joint_types=getattr(builder, "joint_types", None), forces=False,
    )


def _close(writer: ResultsWriter, total: int, interrupted: bool, spent: dict[str, float], wall: float,
           times: Any) -> int:
    """Flush the last steps, store the time split and close (partial when ``interrupted``); returns the
    steps on disk."""
    try:
        t0 = time.perf_counter()
        writer.flush()
        spent["write"] += time.perf_counter() - t0
        done = writer.steps_flushed
        span = float(times[done - 1] - times[0]) if done else 0.0
        other = max(0.0, wall - sum(spent.values()))
        writer.record_timing({
            "time_wall": wall, "time_build": spent["build"], "time_solve": spent["solve"],
            "time_write": spent["write"], "time_other": other, "trajectory_time": span,
            "real_time_factor": span / wall if wall > 0 and done > 1 else math.nan,
        })
        writer.close(complete=not interrupted)
    except OSError as err:  # full disk at the last flush
        raise _write_failed(writer, total, err) from err
    return done


def _write_failed(writer: ResultsWriter, total: int, err: OSError) -> Exception:
    """The one-line error of a margins file that could not be written: how many steps it keeps."""
    from ..exceptions import ResultsFileError
    from ..text import one_line

    saved = writer.abandon()
    why = err.strerror or one_line(err)
    return ResultsFileError(
        f"{writer.path}: cannot write the margins ({why}); saved {saved} of {total} steps (partial file)"
    )


__all__ = [
    "MARGINS_SOLVER", "FeasibilityReport", "MarginCallback", "MarginOf", "StepMargin", "binding_names",
    "check_feasibility",
]
