"""The run loop behind ``gfo run`` and ``gfo check feasibility``: scenario -> problems -> solver -> results.

No click here: the CLI (:mod:`gfocli.cli`) parses options, shows progress and prints; this module does the
work and returns plain data (:class:`RunStats`, :class:`FeasibilityReport`).

Interruption: :func:`run` turns SIGTERM into :class:`KeyboardInterrupt` while it runs, so Ctrl-C and
``kill`` both end the loop the same way: the results writer is closed as partial with every completed step
(``steps_done``) and :func:`run` returns with ``RunStats.interrupted`` set.
"""

from __future__ import annotations

import math
import signal
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from numpy.typing import NDArray

from .model.solve_result import Limiting, SolveResult, Status

if TYPE_CHECKING:
    from .analysis.feasibility import LoadMargins
    from .model.contacts import ContactSet
    from .model.problem import GraspProblem
    from .scenario import Scenario
    from .solvers import SolverSettings

Array = NDArray[np.float64]

#: exit code of an interrupted run (128 + SIGINT), as shells report it
EXIT_INTERRUPTED = 130


class Builder(Protocol):
    """What the pipeline needs from :class:`gfocli.build.builder.ProblemBuilder` (tests pass stand-ins)."""

    @property
    def times(self) -> Array: ...

    @property
    def steps(self) -> int: ...

    @property
    def contact_set(self) -> ContactSet: ...

    @property
    def joint_names(self) -> tuple[str, ...]: ...

    def problem(self, k: int) -> GraspProblem: ...


# -- inputs ----------------------------------------------------------------------------------------------
def load_scenario(path: str | Path, overrides: Sequence[Any] = ()) -> Scenario:
    """Read and validate a scenario file (raises :class:`~gfocli.exceptions.ScenarioError`), with
    ``--set KEY=VALUE`` overrides applied before validation (:mod:`gfocli.scenario.overrides`)."""
    from . import scenario as _scenario

    if overrides:
        return _scenario.Scenario.load(path, overrides)
    loader = getattr(_scenario, "load_scenario", None)
    if loader is not None:
        return loader(path)
    return _scenario.Scenario.load(path)


def make_builder(scenario: Scenario) -> Builder:
    """The per-step problem builder of a scenario (loads the robot model: the slow part of building)."""
    from .build.builder import ProblemBuilder

    return ProblemBuilder(scenario)


def solver_settings(scenario: Scenario, **overrides: Any) -> SolverSettings:
    """The scenario's solver settings with the CLI's overrides (None: keep the scenario's value).

    An unset tolerance follows the method in force (``SolverSettings.tolerance``). Every override goes
    through the same type and range checks as the scenario's block (SolverError naming the option).
    """
    from .solvers.settings import FIELDS

    for name, value in overrides.items():
        if value is not None and name in FIELDS:
            FIELDS[name].check("--" + name.replace("_", "-"), value)
    return scenario.solver.updated(**overrides)


def default_output(scenario_path: str | Path) -> Path:
    """Results file next to the scenario, named after it: ``scenarios/x.yaml`` -> ``scenarios/x.h5``."""
    return Path(scenario_path).with_suffix(".h5")


def default_report_dir(results_path: str | Path) -> Path:
    """Report folder next to the (first) results file: ``runs/x.h5`` -> ``runs/x-report/``."""
    p = Path(results_path)
    return p.with_name(f"{p.stem}-report")


def scenario_inputs(scenario: Scenario) -> tuple[Path, ...]:
    """The files a run reads (scenario, trajectory, wrench table, URDF): never overwritten by it."""
    files = [scenario.path, scenario.trajectory.file, scenario.wrench.table, scenario.robot.urdf]
    return tuple(Path(p) for p in files if p is not None and str(p) != "<scenario>")


def step_count(builder: Builder, steps: int | None) -> int:
    """Steps to process: the builder's, capped at ``steps`` (the first K)."""
    total = int(builder.steps)
    return total if steps is None else max(0, min(int(steps), total))


# -- step ranges -----------------------------------------------------------------------------------------
def index_ranges(indices: Sequence[int]) -> list[tuple[int, int]]:
    """Runs of consecutive step indices, ``[0, 1, 2, 5, 7, 8] -> [(0, 2), (5, 5), (7, 8)]``."""
    out: list[tuple[int, int]] = []
    for k in sorted(int(i) for i in indices):
        if out and k == out[-1][1] + 1:
            out[-1] = (out[-1][0], k)
        else:
            out.append((k, k))
    return out


def time_ranges(times: Sequence[float] | Array, indices: Sequence[int]) -> list[tuple[float, float]]:
    """Time intervals ``(t_first, t_last)`` [s] of the runs of consecutive steps in ``indices``."""
    t = np.asarray(times, dtype=float)
    return [(float(t[a]), float(t[b])) for a, b in index_ranges(indices)]


def format_ranges(ranges: Sequence[tuple[float, float]], limit: int = 8) -> str:
    """``t = 0.1-0.35, 0.8 s`` style text; at most ``limit`` ranges, then ``(+N more)``."""
    parts = [f"{a:.4g}" if a == b else f"{a:.4g}-{b:.4g}" for a, b in ranges[:limit]]
    text = ", ".join(parts) + " s"
    if len(ranges) > limit:
        text += f" (+{len(ranges) - limit} more ranges)"
    return text


# -- signals ---------------------------------------------------------------------------------------------
class Interrupts:
    """SIGINT and SIGTERM both raise :class:`KeyboardInterrupt`, except inside :meth:`deferred` blocks,
    where the signal waits until the block ends (main thread only; elsewhere a no-op).

    The results writer must not be cut in the middle of a flush: it would write a half-reset buffer on
    close. Writes therefore run in a deferred block, and the interrupt lands between two steps.
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.pending: int | None = None
        self.fired = False
        self._depth = 0
        self._old: dict[int, Any] = {}

    #: set once any Interrupts block has been interrupted in this process (the CLI's own handler reads it)
    seen = False

    def _handler(self, signum: int, frame: FrameType | None) -> None:
        if self.fired:
            return  # a second Ctrl-C must not cut short the saving of what the first one stopped
        if self._depth:
            self.pending = signum
        else:
            self.fired = Interrupts.seen = True
            raise KeyboardInterrupt(f"signal {signum}")

    def __enter__(self) -> Interrupts:
        if threading.current_thread() is threading.main_thread():
            self._old = {s: signal.signal(s, self._handler) for s in self.SIGNALS}
        return self

    def deferred(self, raise_pending: bool = True) -> _Deferred:
        """Hold signals in the block; then raise KeyboardInterrupt if one came (and ``raise_pending``)."""
        return _Deferred(self, raise_pending)

    def _leave(self, raise_pending: bool) -> None:
        """End a deferred block (the pending signal raised only when ``raise_pending``)."""
        self._depth -= 1
        if self._depth == 0 and self.pending is not None and raise_pending:
            signum, self.pending = self.pending, None
            self.fired = Interrupts.seen = True
            raise KeyboardInterrupt(f"signal {signum}")

    def __exit__(self, *exc: object) -> None:
        if self.pending is not None:
            Interrupts.seen = True
        for s, handler in self._old.items():
            signal.signal(s, handler)
        self._old = {}


class _Deferred:
    """The context of :meth:`Interrupts.deferred` (a class, not a generator: a run enters one a step)."""

    __slots__ = ("_interrupts", "_raise")

    def __init__(self, interrupts: Interrupts, raise_pending: bool):
        self._interrupts = interrupts
        self._raise = raise_pending

    def __enter__(self) -> None:
        self._interrupts._depth += 1

    def __exit__(self, exc_type: type[BaseException] | None, *exc: object) -> None:
        # the block's own exception goes on as it is; a signal held during a clean block is raised now
        self._interrupts._leave(self._raise and exc_type is None)


def ignore_interrupts() -> None:
    """SIGINT and SIGTERM ignored from now on (main thread only), for a process on its way out after an
    interruption: a second signal must not kill it (Python resets its own handlers to the default at
    exit, which a late second Ctrl-C would die of, rc -2); the exit code stays 130."""
    if threading.current_thread() is threading.main_thread():
        for s in Interrupts.SIGNALS:
            signal.signal(s, signal.SIG_IGN)


# -- gfo run ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class RunOptions:
    """What ``gfo run`` sets besides the solver settings.

    Args:
        output: results file to write.
        steps: process only the first ``steps`` steps (None: all).
        torque_limits: False solves with every torque constraint inactive (friction cones only).
        store_problem: store G, J, tau_e, h_e per step in the results file.
        flush_every_steps, flush_every_seconds: how often the writer puts completed steps on disk.
        started: ``time.perf_counter()`` when the work began (the CLI's start-up, before its imports and
            the scenario's loading): the run's wall time counts from there. None: from :func:`run`'s start.
    """

    output: Path
    steps: int | None = None
    torque_limits: bool = True
    store_problem: bool = True
    flush_every_steps: int = 1000
    flush_every_seconds: float = 5.0
    started: float | None = None


@dataclass(frozen=True)
class RunStats:
    """What a run did.

    Args:
        output: the results file.
        solver: solver label stored in the file (``gradient-flow/dikin``, ``newton``).
        steps_total: steps the run set out to solve.
        steps_done: steps solved and saved (``steps_total`` unless interrupted).
        status_counts: status label -> number of steps, over the saved steps.
        not_optimal: status label -> time ranges ``(t0, t1)`` [s] of the steps with that status, for every
            status but optimal.
        not_optimal_steps: indices of the saved steps that are not optimal.
        interrupted: the run was stopped by SIGINT/SIGTERM; the file is partial.
        build_time: wall time spent building problems (scenario, robot model, kinematics) [s].
        solve_time: wall time in the solver [s].
        write_time: wall time writing the results file [s].
        wall_time: total wall time of the run [s]: from ``RunOptions.started`` when given (start-up
            included), else from the start of :func:`run`.
        startup_time: wall time from ``RunOptions.started`` to the start of :func:`run` (imports, reading
            the scenario) [s]; 0 without ``started``.
        trajectory_time: trajectory time the saved steps cover, ``t_last - t_first`` [s].
        replaced: the output replaced an earlier gfocli results file.
        warnings: what the user should look at (a contact drifting on the object, :mod:`gfocli.analysis.drift`).
    """

    output: Path
    solver: str
    steps_total: int
    steps_done: int
    status_counts: dict[str, int]
    not_optimal: dict[str, list[tuple[float, float]]]
    not_optimal_steps: tuple[int, ...]
    interrupted: bool
    build_time: float
    solve_time: float
    write_time: float
    wall_time: float
    startup_time: float = 0.0
    trajectory_time: float = 0.0
    replaced: bool = False
    warnings: tuple[str, ...] = ()

    @property
    def all_optimal(self) -> bool:
        """Every saved step optimal, and every planned step saved."""
        return not self.not_optimal_steps and self.steps_done == self.steps_total

    @property
    def other_time(self) -> float:
        """Wall time not in start-up, building, solving or writing (progress display, bookkeeping) [s]."""
        return max(
            0.0, self.wall_time - self.startup_time - self.build_time - self.solve_time - self.write_time
        )

    @property
    def real_time_factor(self) -> float:
        """Trajectory seconds solved per wall second (> 1: faster than real time); NaN for no time."""
        return self.trajectory_time / self.wall_time if self.wall_time > 0 and self.steps_done > 1 else math.nan

    def timing(self) -> dict[str, float]:
        """The time split as stored in the results file's root attributes (``docs/results.md``)."""
        return {
            "time_wall": self.wall_time, "time_startup": self.startup_time, "time_build": self.build_time,
            "time_solve": self.solve_time, "time_write": self.write_time, "time_other": self.other_time,
            "trajectory_time": self.trajectory_time, "real_time_factor": self.real_time_factor,
        }


StepCallback = Callable[[int, float, SolveResult], None]


def run(
    scenario: Scenario,
    settings: SolverSettings,
    options: RunOptions,
    *,
    on_step: StepCallback | None = None,
    on_start: Callable[[int], None] | None = None,
    builder: Builder | None = None,
) -> RunStats:
    """Solve every step of ``scenario`` and write the results file as it goes.

    Each step is warm-started from the last feasible step's wrenches when ``settings.warm_start``.
    Infeasible and unconverged steps are recorded with their status; the run goes on.

    Args:
        scenario: the validated scenario (its text is stored in the file).
        settings: solver settings (the scenario's, with the CLI's overrides).
        options: output file, step cap, torque limits, storage.
        on_step: called after each saved step with ``(k, t, result)`` (progress display).
        on_start: called once with the number of steps, before the first solve.
        builder: the problem builder; default :func:`make_builder` (``scenario``).

    Returns:
        The run's :class:`RunStats`; ``interrupted`` is set when SIGINT/SIGTERM stopped it, in which case
        the file holds every completed step and is marked partial.
    """
    from .analysis.drift import DriftTracker
    from .results import ResultsWriter, check_output
    from .solvers.sequence import SequenceSolver
    from .solvers.split import SplitSolver, step_solver_label

    t_start = time.perf_counter()
    started = t_start if options.started is None else min(options.started, t_start)
    startup = t_start - started
    build = solve_t = write = 0.0
    label = step_solver_label(settings)
    counts: dict[str, int] = {}
    bad: dict[str, list[int]] = {}
    statuses: list[Status] = []
    interrupted = False
    check_output(options.output, scenario_inputs(scenario))  # before the slow part; again under the lock
    with Interrupts() as interrupts:
        t0 = time.perf_counter()
        try:
            if builder is None:
                builder = make_builder(scenario)
            total = step_count(builder, options.steps)
            times = np.asarray(builder.times, dtype=float)
            contacts = builder.contact_set
            joint_names = tuple(builder.joint_names)
            # the world geometry of each step (for ``gfo view``), from builders that give it
            geometry = getattr(builder, "geometry", None) if options.store_problem else None
            geometry_joints = getattr(builder, "robot_joint_names", None) if geometry is not None else None
            if geometry_joints is None:
                geometry = None
        except KeyboardInterrupt:
            return RunStats(options.output, label, 0, 0, {}, {}, (), True,
                            time.perf_counter() - t0, 0.0, 0.0, time.perf_counter() - started, startup)
        build += time.perf_counter() - t0

        writer = None
        sequence = SplitSolver(settings) if settings.split else SequenceSolver(settings)
        drifts = DriftTracker(tuple(contacts.names))
        try:
            if isinstance(sequence, SplitSolver):  # before a results file is made
                sequence.check_contacts(contacts)
            t0 = time.perf_counter()
            with interrupts.deferred():
                writer = ResultsWriter(
                    options.output,
                    scenario_text=scenario.text,
                    solver_name=label,
                    contacts=contacts,
                    joint_names=joint_names,
                    steps_total=total,
                    store_problem=options.store_problem,
                    flush_every_steps=options.flush_every_steps,
                    flush_every_seconds=options.flush_every_seconds,
                    inputs=scenario_inputs(scenario),
                    robot_joint_names=geometry_joints,
                    scenario_path=getattr(scenario, "path", None),
                    drift_tracker=drifts,
                )
            write += time.perf_counter() - t0
            if on_start is not None:
                on_start(total)
            for k in range(total):
                t0 = time.perf_counter()
                problem = builder.problem(k)
                geo = None if geometry is None else geometry(k)
                if not options.torque_limits:
                    problem = problem.without_torque_limits()
                t1 = time.perf_counter()
                result = sequence.solve(problem)
                t2 = time.perf_counter()
                build += t1 - t0
                solve_t += t2 - t1
                with interrupts.deferred():  # a step is written whole, and a flush is never cut short
                    try:  # the contacts' drift: by the writer's drift tracker, a block at a time
                        writer.write_step(k, float(times[k]), problem, result, geometry=geo)
                    except OSError as err:  # full disk, file size limit, I/O error
                        raise _write_failed(writer, total, err) from err
                    statuses.append(Status(result.status))
                    write += time.perf_counter() - t2
                if on_step is not None:
                    on_step(k, float(times[k]), result)
        except KeyboardInterrupt:
            interrupted = True
        except BaseException:
            if writer is not None:
                with interrupts.deferred(raise_pending=False):
                    _close_quietly(writer)
            raise
        finally:
            if isinstance(sequence, SplitSolver):  # its worker processes
                sequence.close()
        if writer is None:  # interrupted while the file was being created
            return RunStats(options.output, label, total, 0, {}, {}, (), True,
                            build, 0.0, write, time.perf_counter() - started, startup)
        t0 = time.perf_counter()
        with interrupts.deferred(raise_pending=False):
            try:
                writer.flush()  # the last steps; then the time split, which this flush is part of
                write += time.perf_counter() - t0
                done = writer.steps_written
                span = float(times[done - 1] - times[0]) if done else 0.0
                partial = RunStats(options.output, label, total, done, {}, {}, (), interrupted, build, solve_t,
                                   write, time.perf_counter() - started, startup, span)
                t1 = time.perf_counter()
                writer.record_timing(partial.timing())
                writer.close(complete=not interrupted)
            except OSError as err:  # full disk at the last flush
                raise _write_failed(writer, total, err) from err
        write += time.perf_counter() - t1
        done = writer.steps_flushed
        del statuses[done:]

    for k, status in enumerate(statuses):
        counts[status.label] = counts.get(status.label, 0) + 1
        if status != Status.OPTIMAL:
            bad.setdefault(status.label, []).append(k)
    not_optimal = {s: time_ranges(times, ks) for s, ks in bad.items()}
    bad_steps = tuple(sorted(k for ks in bad.values() for k in ks))
    return RunStats(
        output=Path(options.output),
        solver=label,
        steps_total=total,
        steps_done=done,
        status_counts=counts,
        not_optimal=not_optimal,
        not_optimal_steps=bad_steps,
        interrupted=interrupted,
        build_time=build,
        solve_time=solve_t,
        write_time=write,
        wall_time=time.perf_counter() - started,
        startup_time=startup,
        trajectory_time=float(times[done - 1] - times[0]) if done else 0.0,
        replaced=bool(getattr(writer, "replaced", False)),
        warnings=tuple(w for w in (drifts.warning(),) if w),
    )


def _write_failed(writer: Any, total: int, err: OSError) -> Exception:
    """The one-line error of a results file that could not be written: how many steps it keeps."""
    from .exceptions import ResultsFileError

    saved = writer.abandon()
    why = err.strerror or " ".join(str(err).split()) or type(err).__name__
    return ResultsFileError(
        f"{writer.path}: cannot write the results ({why}); saved {saved} of {total} steps (partial file)"
    )


def _close_quietly(writer: Any) -> None:
    try:
        writer.close(complete=False)
    except Exception:  # the original error matters more than a failed close
        pass


# -- gfo check feasibility -------------------------------------------------------------------------------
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
    from .analysis.feasibility import load_margins

    t_start = time.perf_counter()
    out: list[StepMargin] = []
    interrupted = False
    total = 0
    with Interrupts():
        try:
            if builder is None:
                builder = make_builder(scenario)
            total = step_count(builder, steps)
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


__all__ = [
    "EXIT_INTERRUPTED", "Builder", "FeasibilityReport", "Interrupts", "MarginOf", "RunOptions", "RunStats",
    "StepMargin", "ignore_interrupts", "scenario_inputs",
    "binding_names", "check_feasibility", "default_output", "default_report_dir", "format_ranges",
    "index_ranges", "load_scenario", "make_builder", "solver_settings", "run", "step_count",
    "time_ranges",
]
