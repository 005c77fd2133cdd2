"""The run loop behind ``gfo run`` and every variant of ``gfo sweep``: scenario -> problems -> solver -> results.

No click here: the CLI (:mod:`gfocli.cli`) parses options, shows progress and prints; :func:`run` does the
work and returns plain data (:class:`RunStats`).

Start-up: :func:`run` warms the solver's compiled kernels up (:func:`gfocli.solvers.warm_up`: their
compilation on a first run, their load from numba's cache otherwise) before the first step, so that the
first step's solve time is the step's; the warm-up counts as start-up.

Interruption: :func:`run` keeps gfocli's one policy (:mod:`gfocli.interrupts`) while it runs, so Ctrl-C
and ``kill`` (SIGTERM) both end the loop the same way, from the CLI or from Python: the results writer is
closed as partial with every completed step (``steps_done``) and :func:`run` returns with
``RunStats.interrupted`` set.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from . import inputs
from .interrupts import deferred, interruptible
from .model.solve_result import SolveResult, Status
from .step_ranges import time_ranges
from .text import one_line

if TYPE_CHECKING:
    from .inputs import Builder
    from .scenario import Scenario
    from .solvers import SolverSettings


def default_output(scenario_path: str | Path) -> Path:
    """Results file next to the scenario, named after it: ``scenarios/x.yaml`` -> ``scenarios/x.h5``."""
    return Path(scenario_path).with_suffix(".h5")


@dataclass(frozen=True)
class RunOptions:
    """What ``gfo run`` sets besides the solver settings.

    Args:
        output: results file to write.
        steps: process only the first ``steps`` steps (None: all).
        torque_limits: False solves with every torque constraint inactive (friction cones only).
        store_problem: store G, J, tau_e, h_e per step in the results file.
        flush_every_steps, flush_every_seconds: how often the writer puts completed steps on disk.
        margins: also compute and store each step's exact force and torque margins and what binds them
            (:func:`gfocli.analysis.feasibility.load_margins`, two conic solves a step, counted in the
            solve time), as ``gfo check feasibility`` reports them.
        started: ``time.perf_counter()`` when the work began (the CLI's start-up, before its imports and
            the scenario's loading): the run's wall time counts from there. None: from the call of :func:`run`.
    """

    output: Path
    steps: int | None = None
    torque_limits: bool = True
    store_problem: bool = True
    flush_every_steps: int = 1000
    flush_every_seconds: float = 5.0
    margins: bool = False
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
        startup_time: wall time from ``RunOptions.started`` (without it, from the call of :func:`run`) to
            the first problem's building: imports, reading the scenario, the solver's warm-up [s].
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


#: called with ``(k, t, result)`` after each step solved one by one and each step of a compiled block that
#: did not end optimal, and with ``(k, t, None)`` at the last step of each compiled block (progress)
StepCallback = Callable[[int, float, SolveResult | None], None]


def run(
    scenario: Scenario,
    settings: SolverSettings,
    options: RunOptions,
    *,
    on_step: StepCallback | None = None,
    on_start: Callable[[int], None] | None = None,
    builder: Builder | None = None,
    notice: Callable[[str], None] | None = None,
) -> RunStats:
    """Solve every step of ``scenario`` and write the results file as it goes.

    Each step is warm-started from the last feasible step's wrenches when ``settings.warm_start``.
    Infeasible and unconverged steps are recorded with their status; the run goes on.

    Args:
        scenario: the validated scenario (its text is stored in the file).
        settings: solver settings (the scenario's, with the CLI's overrides).
        options: output file, step cap, torque limits, storage.
        on_step: progress: :data:`StepCallback`.
        on_start: called once with the number of steps, before the first solve.
        builder: the problem builder; default :func:`gfocli.inputs.make_builder` (``scenario``).
        notice: called with a line for the user while the kernels compile (:func:`gfocli.solvers.warm_up`).

    Returns:
        The run's :class:`RunStats`; ``interrupted`` is set when SIGINT/SIGTERM stopped it, in which case
        the file holds every completed step and is marked partial. A signal during the warm-up, before any
        problem is built, raises :class:`KeyboardInterrupt` (nothing has been done to report).
    """
    from .analysis.drift import DriftTracker
    from .results import ResultsWriter, check_output
    from .solvers import warm_up
    from .solvers.sequence import SequenceSolver
    from .solvers.split import SplitSolver, step_solver_label

    called = time.perf_counter()
    started = called if options.started is None else min(options.started, called)
    build = solve_t = write = 0.0
    label = step_solver_label(settings)
    counts: dict[str, int] = {}
    bad: dict[str, list[int]] = {}
    statuses: list[NDArray[np.int8]] = []  # the status codes of the steps written, a block at a time
    interrupted = False
    check_output(options.output, inputs.scenario_inputs(scenario))  # before the slow part; again under the lock
    with interruptible():
        # the kernels' compilation (first run) or cache load is start-up, not step 0; the blocks' geometry
        # compiles in the helper of a first run
        warm_up(settings.method, notice, also=("gfocli.build.state_kernel:compile_block",))
        t0 = time.perf_counter()
        startup = t0 - started
        try:
            if builder is None:  # (a builder the caller gives is left as it is)
                builder = inputs.make_builder(scenario)
                if settings.method != "clarabel" and hasattr(builder, "compiled_geometry"):
                    builder.compiled_geometry = True  # numba is loaded: the blocks' geometry compiled too
            total = inputs.step_count(builder, options.steps)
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
        gaps = _gap_tracker(scenario, tuple(contacts.names))
        for placed in getattr(builder, "placements", ()):  # the contacts placed from geometry (at: surface)
            if notice is not None:
                notice(placed.line())
        try:
            if isinstance(sequence, SplitSolver):  # before a results file is made
                sequence.check_contacts(contacts)
            t0 = time.perf_counter()
            with deferred():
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
                    inputs=inputs.scenario_inputs(scenario),
                    robot_joint_names=geometry_joints,
                    scenario_path=getattr(scenario, "path", None),
                    drift_tracker=drifts,
                    gap_tracker=gaps,
                    friction_reserve=[c.friction_reserve for c in scenario.contacts],
                    true_friction=([c.mu for c in scenario.contacts], [c.mu_t for c in scenario.contacts]),
                    joint_types=getattr(builder, "joint_types", None),
                    robot_joint_types=getattr(builder, "robot_joint_types", None),
                    margins=options.margins,
                )
            write += time.perf_counter() - t0
            if on_start is not None:
                on_start(total)
            if options.margins:  # imported once, not at each step
                from .analysis.feasibility import load_margins
                from .analysis.margins import margin_rows
            runner = _block_runner(builder, sequence, label, options, geometry is not None)
            k = 0
            while k < total:
                if runner is not None:  # the common case: a block of steps at a time (gfocli.run_blocks)
                    # a block is solved and written whole (128 steps at most: milliseconds), so a signal
                    # lands after it, with every step it solved saved; a flush is never cut short
                    with deferred():
                        done = runner.solve(k, total, on_step)
                        build += done.build_time
                        solve_t += done.solve_time
                        if done.rows is not None:
                            t2 = time.perf_counter()
                            try:
                                writer.write_block(k, done.rows, runner.weights)
                            except OSError as err:  # full disk, file size limit, I/O error
                                raise _write_failed(writer, total, err) from err
                            statuses.append(done.rows.status)
                            k += done.rows.steps
                            write += time.perf_counter() - t2
                        if done.error is not None:  # inside: a signal held meanwhile does not replace it
                            raise done.error
                    if done.interrupted:
                        raise KeyboardInterrupt
                    continue
                t0 = time.perf_counter()
                problem = builder.problem(k)
                geo = None if geometry is None else geometry(k)
                if not options.torque_limits:
                    problem = problem.without_torque_limits()
                t1 = time.perf_counter()
                result = sequence.solve(problem)
                margins = (margin_rows(load_margins(problem), contacts.n, len(joint_names)) if options.margins
                           else None)
                t2 = time.perf_counter()
                build += t1 - t0
                solve_t += t2 - t1
                with deferred():  # a step is written whole, and a flush is never cut short
                    try:  # the contacts' drift: by the writer's drift tracker, a block at a time
                        writer.write_step(k, float(times[k]), problem, result, geometry=geo, margins=margins)
                    except OSError as err:  # full disk, file size limit, I/O error
                        raise _write_failed(writer, total, err) from err
                    statuses.append(np.array([int(result.status)], dtype=np.int8))
                    write += time.perf_counter() - t2
                if on_step is not None:
                    on_step(k, float(times[k]), result)
                k += 1
        except KeyboardInterrupt:
            interrupted = True
        except BaseException:
            if writer is not None:
                with deferred(raise_pending=False):
                    _close_quietly(writer)
            raise
        finally:
            if isinstance(sequence, SplitSolver):  # its worker processes
                sequence.close()
        if writer is None:  # interrupted while the file was being created
            return RunStats(options.output, label, total, 0, {}, {}, (), True,
                            build, 0.0, write, time.perf_counter() - started, startup)
        t0 = time.perf_counter()
        with deferred(raise_pending=False):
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

    codes = np.concatenate(statuses)[:done] if statuses else np.zeros(0, dtype=np.int8)
    for code, count in zip(*np.unique(codes, return_counts=True), strict=True):
        counts[Status(int(code)).label] = int(count)
        if code != Status.OPTIMAL:
            bad[Status(int(code)).label] = [int(k) for k in np.flatnonzero(codes == code)]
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
        warnings=tuple(w for w in (gaps.warning() if gaps is not None else None, drifts.warning()) if w),
    )


def _block_runner(builder: Any, sequence: Any, label: str, options: RunOptions, geometry: bool) -> Any:
    """The block path of the run (:mod:`gfocli.run_blocks`) where it applies: a builder of blocks
    (:class:`~gfocli.build.builder.ProblemBuilder`), one sequence solver (not split across processes) that
    takes blocks of warm steps (Newton with warm starts, no ``sigma_tau``), no exact margins per step
    (their conic solves take a problem each); None otherwise (the loop goes step by step)."""
    from .solvers.sequence import SequenceSolver

    if (options.margins or not hasattr(builder, "block") or type(sequence) is not SequenceSolver
            or not sequence.takes_blocks):  # the other methods solve each step by itself: step by step
        return None
    from .run_blocks import BlockRunner

    return BlockRunner(builder, sequence, label, torque_limits=options.torque_limits, geometry=geometry,
                       max_steps=max(1, options.flush_every_steps // 2))


def _gap_tracker(scenario: Scenario, names: tuple[str, ...]) -> Any:
    """The contacts' gap tracker (:mod:`gfocli.analysis.contact_gap`) where the object has a shape, else None."""
    shape = getattr(getattr(scenario, "object", None), "shape", None)
    if shape is None:
        return None
    from .analysis.contact_gap import GapTracker
    from .build.object_shape import ObjectGeometry

    return GapTracker(names, ObjectGeometry(shape), float(scenario.contact_tolerance))


def _write_failed(writer: Any, total: int, err: OSError) -> Exception:
    """The one-line error of a results file that could not be written: how many steps it keeps."""
    from .exceptions import ResultsFileError

    saved = writer.abandon()
    why = err.strerror or one_line(err)
    return ResultsFileError(
        f"{writer.path}: cannot write the results ({why}); saved {saved} of {total} steps (partial file)"
    )


def _close_quietly(writer: Any) -> None:
    try:
        writer.close(complete=False)
    except Exception:  # the original error matters more than a failed close
        pass


__all__ = ["RunOptions", "RunStats", "StepCallback", "default_output", "run"]
