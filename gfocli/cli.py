"""The ``gfo`` command line: a thin click layer over :mod:`gfocli.pipeline` and :mod:`gfocli.report`.

Exit codes: 0 success; 1 some step infeasible or not converged (``run``) or not feasible (``check``);
2 bad input (any :class:`~gfocli.exceptions.GfoError`, click's usage errors, an output that cannot be
written); 3 internal error; 130 interrupted (Ctrl-C, SIGTERM). Errors are one line on stderr; ``--debug``
shows the traceback.

Conventions every command follows (``docs/cli.md``), so that a new command gets them by being added to
the group: ``-q/-v/--debug`` before or after the subcommand (:class:`_GfoGroup` adds them to every
subcommand); a command that prints a result takes ``--json`` (:data:`json_option`) and prints one JSON
document with :func:`echo_json`; a command that writes takes ``-o/--output``.
"""

from __future__ import annotations

import collections
import dataclasses
import errno
import json
import math
import os
import signal
import sys
import threading
import time
import warnings
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import click

from . import pipeline
from .exceptions import GfoError
from .model.solve_result import SolveResult, Status


class _SolverNames(Sequence[str]):
    """A tuple of :mod:`gfocli.solvers` names, read on first use: ``gfo --help`` and the commands that
    solve nothing do not import the solvers (and scipy.linalg with them)."""

    def __init__(self, name: str):
        self._name = name
        self._items: tuple[str, ...] | None = None

    def _load(self) -> tuple[str, ...]:
        if self._items is None:
            from . import solvers

            self._items = tuple(getattr(solvers, self._name))
        return self._items

    def __getitem__(self, i: Any) -> Any:
        return self._load()[i]

    def __len__(self) -> int:
        return len(self._load())

    def __repr__(self) -> str:
        return repr(self._load())


class _LazyChoice(click.Choice):
    """A :class:`click.Choice` over :class:`_SolverNames`, resolved when an option is parsed or shown."""

    def __init__(self, names: _SolverNames):
        super().__init__(())
        self._names = names

    @property  # type: ignore[override]
    def choices(self) -> tuple[str, ...]:
        return tuple(self._names)

    @choices.setter
    def choices(self, value: Any) -> None:  # click's __init__ sets it; the names are read lazily instead
        pass


#: solver methods and gradient-flow step rules (``gfocli.solvers.METHODS``, ``STEP_RULES``), read lazily
METHODS = _SolverNames("METHODS")
STEP_RULES = _SolverNames("STEP_RULES")
INITIAL_POINTS = _SolverNames("INITIAL_POINTS")

#: load sharing of the single-hand split (``--split``)
SPLITS = ("weighted", "plain")
#: ``gfo report --format`` and ``gfo export --format`` (kept here: listing them imports nothing heavy)
FIGURE_FORMATS = ("png", "svg", "pdf")
EXPORT_FORMATS = ("csv", "parquet")

EXIT_OK = 0
EXIT_STEPS_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_INTERNAL = 3
EXIT_INTERRUPTED = pipeline.EXIT_INTERRUPTED

_IMPORTED = time.perf_counter()


def _process_start() -> float:
    """The ``time.perf_counter()`` reading at this process's start (Linux ``/proc``, 10 ms resolution;
    elsewhere the import of this module): ``gfo run``'s wall time and start-up count from there."""
    try:
        with open("/proc/self/stat") as fh:
            fields = fh.read().rsplit(")", 1)[1].split()
        with open("/proc/uptime") as fh:
            uptime = float(fh.read().split()[0])
        age = uptime - int(fields[19]) / os.sysconf("SC_CLK_TCK")  # field 22, starttime [clock ticks]
    except (OSError, ValueError, IndexError):
        return _IMPORTED
    return min(_IMPORTED, time.perf_counter() - max(0.0, age))


@dataclass
class _Config:
    """The global options; ``-q/-v/--debug`` given before and after the subcommand add up."""

    verbose: int = 0
    quiet: bool = False
    debug: bool = False

    @property
    def verbosity(self) -> int:
        """0 quiet, 1 normal, 2+ verbose."""
        return 0 if self.quiet else 1 + self.verbose


def _config(ctx: click.Context) -> _Config:
    obj = ctx.find_object(_Config)
    return obj if obj is not None else _Config()


def _global_option(ctx: click.Context, param: click.Parameter, value: Any) -> None:
    """Callback of ``-q/-v/--debug`` on a subcommand: adds to the group's settings."""
    cfg = ctx.find_object(_Config)
    if cfg is None:
        cfg = ctx.ensure_object(_Config)
    if param.name == "verbose":
        cfg.verbose += int(value or 0)
    elif param.name == "quiet":
        cfg.quiet |= bool(value)
    elif param.name == "debug":
        cfg.debug |= bool(value)


def _global_options() -> list[click.Option]:
    """``-v``, ``-q``, ``--debug`` as options of a subcommand (same meaning as on ``gfo`` itself)."""
    kw: dict[str, Any] = {"expose_value": False, "callback": _global_option}
    return [
        click.Option(["-v", "--verbose"], count=True, help="More output (repeat for more).", **kw),
        click.Option(["-q", "--quiet"], is_flag=True, help="No progress bar and no summary; errors only.", **kw),
        click.Option(["--debug"], is_flag=True, help="Show the full traceback of an error.", **kw),
    ]


#: ``--json`` of a command that prints a result: one JSON document on stdout instead of the text
json_option = click.option(
    "--json", "as_json", is_flag=True, help="Print the result as one JSON document on stdout (docs/cli.md)."
)


def jsonable(obj: Any) -> Any:
    """Plain JSON values: NaN and infinities become null, paths and other objects their text, dataclasses
    and tuples dicts and lists, numpy scalars and arrays Python numbers and lists."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        obj = dataclasses.asdict(obj)
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple | set | frozenset):
        return [jsonable(v) for v in obj]
    if hasattr(obj, "tolist") and not isinstance(obj, str | bytes):  # numpy arrays and scalars
        return jsonable(obj.tolist())
    if isinstance(obj, bool) or obj is None or isinstance(obj, int | str):
        return obj
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    return str(obj)


def echo_json(obj: Any) -> None:
    """Print one JSON document on stdout (the ``--json`` convention: non-finite numbers as null)."""
    click.echo(json.dumps(jsonable(obj), indent=2, allow_nan=False))


#: errno values of an output (or input) path the user can fix: exit 2 with one line, not an internal error
_PATH_ERRNOS = {
    errno.EACCES, errno.EPERM, errno.EROFS, errno.ENOSPC, errno.ENOENT, errno.ENOTDIR, errno.EISDIR,
    errno.EEXIST, errno.EDQUOT, errno.ENAMETOOLONG,
}


def _one_line(err: BaseException) -> str:
    text = " ".join(line.strip() for line in str(err).splitlines() if line.strip())
    return text or type(err).__name__


@contextmanager
def _interrupt_once() -> Iterator[None]:
    """SIGINT and SIGTERM raise KeyboardInterrupt (exit 130) once; after that, or after a run that was
    interrupted, further signals are ignored: a double Ctrl-C still exits 130 with the file saved."""
    pipeline.Interrupts.seen = False
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: Any) -> None:
        if pipeline.Interrupts.seen:
            return
        pipeline.Interrupts.seen = True
        raise KeyboardInterrupt(f"signal {signum}")

    old = {s: signal.signal(s, handler) for s in pipeline.Interrupts.SIGNALS}
    try:
        yield
    finally:
        for s, h in old.items():
            if signal.getsignal(s) is handler:
                signal.signal(s, h)


def _show_warnings(caught: list[warnings.WarningMessage]) -> None:
    seen: set[str] = set()
    for w in caught:
        text = f"gfo: warning: {w.category.__name__}: {_one_line(w.message)}"  # type: ignore[arg-type]
        if text not in seen:
            seen.add(text)
            click.echo(text, err=True)


class _GfoGroup(click.Group):
    """The top-level group: turns errors into one line on stderr and an exit code (once, for every
    subcommand), and gives every subcommand (and sub-subcommand) the options ``-q/-v/--debug``."""

    group_class = type  # subgroups (``gfo check``, ``gfo bench``) are _GfoGroups too

    def add_command(self, cmd: click.Command, name: str | None = None) -> None:
        have = {opt for p in cmd.params for opt in getattr(p, "opts", ())}
        cmd.params.extend(o for o in _global_options() if not have.intersection(o.opts))
        super().add_command(cmd, name)

    def invoke(self, ctx: click.Context) -> Any:
        # Python warnings (numpy, scipy, h5py) are held back: after a bad input the error line says
        # what is wrong and they are dropped; after a command that went through they are shown once each
        with warnings.catch_warnings(record=True) as caught, _interrupt_once():
            try:
                result = self._invoke(ctx)
            except BaseException as err:
                if isinstance(err, click.exceptions.Exit) and err.exit_code in (EXIT_OK, EXIT_STEPS_FAILED):
                    _show_warnings(caught)
                if isinstance(err, click.exceptions.Exit) and err.exit_code == EXIT_INTERRUPTED:
                    pipeline.ignore_interrupts()  # exit 130, whatever signal comes next
                raise
        _show_warnings(caught)
        return result

    def _invoke(self, ctx: click.Context) -> Any:
        try:
            return super().invoke(ctx)
        except (click.exceptions.Exit, click.exceptions.Abort, click.ClickException):
            raise
        except GfoError as err:
            if _config(ctx).debug or ctx.params.get("debug"):
                raise
            click.echo(f"gfo: error: {_one_line(err)}", err=True)
            ctx.exit(EXIT_BAD_INPUT)
        except OSError as err:
            if _config(ctx).debug or ctx.params.get("debug"):
                raise
            if err.errno in _PATH_ERRNOS and err.filename:  # a path the user gave or can fix
                click.echo(f"gfo: error: {err.filename}: {err.strerror or _one_line(err)}", err=True)
                ctx.exit(EXIT_BAD_INPUT)
            _internal(err)
            ctx.exit(EXIT_INTERNAL)
        except KeyboardInterrupt:
            pipeline.ignore_interrupts()
            if _config(ctx).debug or ctx.params.get("debug"):
                raise
            click.echo("gfo: interrupted", err=True)
            ctx.exit(EXIT_INTERRUPTED)
        except Exception as err:
            if _config(ctx).debug or ctx.params.get("debug"):
                raise
            _internal(err)
            ctx.exit(EXIT_INTERNAL)


def _internal(err: BaseException) -> None:
    click.echo(
        f"gfo: internal error: {type(err).__name__}: {_one_line(err)}; run with --debug for the traceback",
        err=True,
    )


@click.group(
    cls=_GfoGroup,
    context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100},
    epilog="""\b
Examples:
  gfo check feasibility scenarios/bottle-pouring-n10.yaml
  gfo run scenarios/bottle-pouring-n10.yaml
  gfo report scenarios/bottle-pouring-n10.h5
  gfo export scenarios/bottle-pouring-n10.h5 --format csv""",
)
@click.option(
    "--version", is_flag=True, expose_value=False, is_eager=True, help="Show the version and exit.",
    callback=lambda ctx, param, value: _version(ctx, value),
)
@click.option("-v", "--verbose", count=True, help="More output (repeat for more).")
@click.option("-q", "--quiet", is_flag=True, help="No progress bar and no summary; errors only.")
@click.option("--debug", is_flag=True, help="Show the full traceback of an error.")
@click.pass_context
def cli(ctx: click.Context, verbose: int, quiet: bool, debug: bool) -> None:
    """Grasping force optimisation for multi-arm robots with multifingered hands.

    Computes the contact wrenches of every time step of a scenario's trajectory (Lippiello, Siciliano,
    Villani, IEEE T-RO 2013), writes them to an HDF5 results file and reports on them.
    """
    ctx.obj = _Config(verbose=verbose, quiet=quiet, debug=debug)


def _version(ctx: click.Context, value: bool) -> None:
    """``gfo --version`` (the version is looked up only then)."""
    if not value or ctx.resilient_parsing:
        return
    from . import __version__

    click.echo(f"gfo {__version__}")
    ctx.exit()


#: set by a command whose work is done and on disk (``gfo run``): :func:`main` may then end the process
#: without the interpreter's teardown
_DONE_AND_CLOSED = False


def main() -> None:
    """Console-script entry point (``gfo``).

    After ``gfo run`` (results file closed, lock released, summary printed) the process ends with
    ``os._exit`` once stdout and stderr are flushed: the interpreter's teardown of numba, llvmlite and
    pinocchio costs about 0.2 s and does nothing a finished run needs. Any other command, an error, or an
    interruption exits the normal way.
    """
    try:
        cli(prog_name="gfo")
    except SystemExit as done:
        if not _DONE_AND_CLOSED or not isinstance(done.code, int | None):
            raise
        code = done.code or 0
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):  # a closed pipe: nothing left to say
                pass
        os._exit(code)


# -- progress --------------------------------------------------------------------------------------------
class Eta:
    """Time left, from the rate over a moving window of the last steps; None until it means something
    (at least ``min_steps`` steps over at least ``min_seconds``), so the first steps (the robot model,
    the compilation, a cold cache) do not make a 44-minute estimate of a 20-second run."""

    def __init__(self, total: int, window: float = 5.0, min_steps: int = 10, min_seconds: float = 1.0):
        self.total = total
        self.window = window
        self.min_steps = min_steps
        self.min_seconds = min_seconds
        self._marks: collections.deque[tuple[float, int]] = collections.deque()
        self._first: float | None = None

    def update(self, done: int, now: float | None = None) -> float | None:
        """Record ``done`` steps at ``now`` [s, monotonic]; return the seconds left or None."""
        now = time.monotonic() if now is None else now
        if self._first is None:
            self._first = now
        marks = self._marks
        marks.append((now, done))
        while len(marks) > 2 and now - marks[1][0] >= self.window:
            marks.popleft()
        (t0, k0), (t1, k1) = marks[0], marks[-1]
        if k1 - k0 < self.min_steps or t1 - t0 <= 0 or now - self._first < self.min_seconds:
            return None
        return max(0.0, (self.total - done) * (t1 - t0) / (k1 - k0))


def _eta_text(seconds: float | None) -> str:
    if seconds is None:
        return ""
    s = int(round(seconds))
    return f", ETA {s // 3600:d}:{s // 60 % 60:02d}:{s % 60:02d}" if s >= 3600 else f", ETA {s // 60:d}:{s % 60:02d}"


class _Progress:
    """A progress bar on stderr, only when stderr is a terminal and not quiet; its ETA is :class:`Eta`'s."""

    def __init__(self, enabled: bool, label: str):
        self.enabled = enabled and sys.stderr.isatty()
        self.label = label
        self._bar: Any = None
        self._eta: Eta | None = None
        self._done = 0

    def start(self, total: int) -> None:
        if not self.enabled or total <= 0:
            return
        self._eta = Eta(total)
        self._done = 0
        self._bar = click.progressbar(
            length=total, label=self.label, file=sys.stderr, show_pos=True, show_eta=False,
            item_show_func=lambda item: None if item is None else item,
        )
        self._bar.__enter__()

    def step(self, t: float) -> None:
        if self._bar is not None and self._eta is not None:
            self._done += 1
            left = self._eta.update(self._done)
            self._bar.update(1, current_item=f"t = {t:.3f} s{_eta_text(left)}")

    def finish(self) -> None:
        if self._bar is not None:
            bar, self._bar = self._bar, None
            bar.__exit__(None, None, None)


# -- gfo run ---------------------------------------------------------------------------------------------
_SCENARIO = click.Path(path_type=Path)

_SET_OPTION = click.option(
    "--set", "overrides", multiple=True, metavar="KEY=VALUE",
    help='Override a scenario key before validation (repeatable): contacts[*].mu=0.6, object.mass=0.8, '
    'torque_limits.joints[".*_thumb_j."]=0.4, steps=500 (docs/scenario.md, "Overrides").',
)


@cli.command(
    short_help="Solve every step of a scenario; write the results file.",
    epilog="""\b
Examples:
  gfo run scenarios/bottle-pouring-n10.yaml
  gfo run scenarios/bottle-pouring-n10.yaml -o runs/newton.h5 --solver newton --steps 100
  gfo run scenarios/allegro-pinch.yaml --no-torque-limits --no-warm-start
  gfo run scenarios/bottle-pouring-n10.yaml --split weighted --workers 2
  gfo run scenarios/bottle-pouring-n6.yaml --set 'contacts[*].mu=0.6' --set object.mass=0.3 -o mu06.h5""",
)
@click.argument("scenario", type=_SCENARIO)
@_SET_OPTION
@click.option(
    "-o", "--output", type=click.Path(dir_okay=False, path_type=Path),
    help="Results file [default: next to the scenario, SCENARIO with .h5].",
)
@click.option("--solver", "method", type=_LazyChoice(METHODS), help="Solver method.")
@click.option("--step-rule", type=_LazyChoice(STEP_RULES), help="Gradient-flow step: eq. (24) or (25).")
@click.option("--tol", type=click.FloatRange(min=0, min_open=True), help="Stopping tolerance [-].")
@click.option("--max-iter", type=click.IntRange(min=1), help="Iteration cap per step.")
@click.option(
    "--sigma-tau", type=click.FloatRange(0.0, 1.0),
    help="Threshold of the dynamic torque-constraint selection (Section VI-B).",
)
@click.option(
    "--hysteresis", type=click.FloatRange(0.0, 1.0, max_open=True),
    help="Width of the hysteresis band of the constraint selection [-].",
)
@click.option(
    "--no-resolve", is_flag=True,
    help="With --sigma-tau: do not re-solve a step whose deactivated limit is violated (the paper's raw behaviour).",
)
@click.option("--no-warm-start", is_flag=True, help="Start every step from the initial point (phase I or eq. 27).")
@click.option(
    "--initial-point", type=_LazyChoice(INITIAL_POINTS),
    help="Start without a warm start: phase-I Newton on the margin problem, or the paper's flow (27).",
)
@click.option(
    "--no-self-evaluation", is_flag=True,
    help="Without the self-evaluation walk (29)-(33) when the previous solution is not feasible.",
)
@click.option("--no-predictor", is_flag=True, help="Warm-start from the previous solution, not its linear prediction.")
@click.option(
    "--affine-decomposition", is_flag=True,
    help="Gradient flows iterate on c with Qbar, eq. (28), instead of Q, eq. (23).",
)
@click.option(
    "--split", type=click.Choice(SPLITS),
    help="Solve each hand separately for its share of the load (Section VI-D): weighted (eqs. 34-35) or "
    "plain pseudo-inverse load sharing.",
)
@click.option(
    "--workers", type=click.IntRange(min=1), metavar="K",
    help="With --split: solve the hands at the same time in up to K worker processes (one per hand at most).",
)
@click.option("--no-torque-limits", is_flag=True, help="Solve with every torque constraint inactive.")
@click.option("--steps", type=click.IntRange(min=1), metavar="K", help="Solve the first K steps only.")
@click.option("--no-store-problem", is_flag=True, help="Do not store G, J, tau_e, h_e and the geometry per step.")
@click.option(
    "--flush-every", type=click.IntRange(min=1), default=1000, show_default=True, metavar="STEPS",
    help="Put completed steps on disk at least every STEPS steps (and every 5 s).",
)
@json_option
@click.pass_context
def run(
    ctx: click.Context,
    scenario: Path,
    overrides: tuple[str, ...],
    output: Path | None,
    method: str | None,
    step_rule: str | None,
    tol: float | None,
    max_iter: int | None,
    sigma_tau: float | None,
    hysteresis: float | None,
    no_resolve: bool,
    no_warm_start: bool,
    initial_point: str | None,
    no_self_evaluation: bool,
    no_predictor: bool,
    affine_decomposition: bool,
    split: str | None,
    workers: int | None,
    no_torque_limits: bool,
    steps: int | None,
    no_store_problem: bool,
    flush_every: int,
    as_json: bool,
) -> None:
    """Solve every step of SCENARIO's trajectory and write the results file.

    Each step is warm-started from the last feasible one. Infeasible or unconverged steps are recorded
    with their status and the run goes on. The options override the scenario's solver block. An
    interrupted run (Ctrl-C, SIGTERM) leaves a readable file with every completed step.

    Exit status: 0 every step optimal, 1 some step infeasible or not converged, 2 bad input,
    130 interrupted.
    """
    cfg = _config(ctx)
    sc = pipeline.load_scenario(scenario, overrides)
    settings = pipeline.solver_settings(
        sc, method=method, step_rule=step_rule, tol=tol, max_iter=max_iter, sigma_tau=sigma_tau,
        warm_start=False if no_warm_start else None, initial_point=initial_point, split=split, workers=workers,
        hysteresis=hysteresis,
        resolve_violations=False if no_resolve else None,
        self_evaluation=False if no_self_evaluation else None, predictor=False if no_predictor else None,
        affine_decomposition=True if affine_decomposition else None,
    )
    if settings.workers > 1 and not settings.split:
        raise click.UsageError(
            f"--workers {settings.workers} needs --split (or split: in the scenario's solver block)"
        )
    out = output if output is not None else pipeline.default_output(scenario)
    options = pipeline.RunOptions(
        output=out, steps=steps, torque_limits=not no_torque_limits, store_problem=not no_store_problem,
        flush_every_steps=flush_every, started=_process_start(),
    )
    progress = _Progress(cfg.verbosity >= 1, sc.name)

    def on_step(k: int, t: float, result: SolveResult) -> None:
        progress.step(t)
        if cfg.verbosity >= 2 and result.status != Status.OPTIMAL:
            msg = f": {result.message}" if result.message else ""
            click.echo(f"step {k} (t = {t:.4g} s): {Status(result.status).label}{msg}", err=True)

    from .solvers import warm_up

    warm_up(settings.method)  # the kernels' compilation (first run) or cache load is start-up, not step 0
    try:
        stats = pipeline.run(sc, settings, options, on_start=progress.start, on_step=on_step)
    finally:
        progress.finish()
    for warning in stats.warnings:
        click.echo(f"gfo: warning: {warning}", err=True)
    if as_json:
        echo_json(run_summary_json(sc.name, stats))
    if stats.interrupted:
        click.echo(
            f"gfo: interrupted: saved {stats.steps_done} of {stats.steps_total} steps to {stats.output} "
            "(partial)",
            err=True,
        )
        ctx.exit(EXIT_INTERRUPTED)
    if cfg.verbosity >= 1 and not as_json:
        click.echo(format_run_summary(sc.name, stats))
    global _DONE_AND_CLOSED
    _DONE_AND_CLOSED = True  # the file is closed and its lock released (pipeline.run has returned)
    ctx.exit(EXIT_OK if stats.all_optimal else EXIT_STEPS_FAILED)


def format_run_summary(name: str, stats: pipeline.RunStats) -> str:
    """The few lines ``gfo run`` prints at the end."""
    order = [s.label for s in Status]
    counts = ", ".join(
        f"{stats.status_counts[s]} {s}" for s in sorted(stats.status_counts, key=order.index)
    )
    lines = [
        f"{name}: {stats.steps_done} steps solved with {stats.solver} -> {stats.output}"
        + (" (replaced the earlier results file)" if stats.replaced else ""),
        f"  status: {counts or 'no steps'}",
    ]
    for status in sorted(stats.not_optimal, key=order.index):
        ranges = stats.not_optimal[status]
        lines.append(f"  {status} at t = {pipeline.format_ranges(ranges)}")
    startup = f"start-up {stats.startup_time:.2f} s, " if stats.startup_time > 0 else ""
    lines.append(
        f"  time: {stats.wall_time:.2f} s ({startup}building problems {stats.build_time:.2f} s, "
        f"solving {stats.solve_time:.2f} s, writing {stats.write_time:.2f} s, other {stats.other_time:.2f} s)"
    )
    rtf = stats.real_time_factor
    if rtf == rtf:  # not NaN
        lines.append(
            f"  real-time factor: {rtf:.3g} ({stats.trajectory_time:.4g} s of trajectory in "
            f"{stats.wall_time:.2f} s)"
        )
    return "\n".join(lines)


def run_summary_json(name: str, stats: pipeline.RunStats) -> dict[str, Any]:
    """The ``gfo run --json`` document: the run summary as data (times in seconds)."""
    d = jsonable(stats)
    d["not_optimal"] = {k: [list(r) for r in v] for k, v in stats.not_optimal.items()}
    return {"scenario": name, **d, "all_optimal": stats.all_optimal}


# -- gfo check -------------------------------------------------------------------------------------------
@cli.group(
    epilog="""\b
Examples:
  gfo check feasibility scenarios/bottle-pouring-n10.yaml
  gfo check feasibility scenarios/bottle-pouring-n10.yaml --json --steps 50""",
)
def check() -> None:
    """Check a scenario before running it."""


@check.command(
    "feasibility",
    short_help="Force and torque margins of every step, and what binds them.",
    epilog="""\b
Examples:
  gfo check feasibility scenarios/bottle-pouring-n10.yaml
  gfo check feasibility scenarios/allegro-pinch.yaml --json > margins.json
  gfo check feasibility scenarios/bottle-pouring-n6.yaml --find mu
  gfo check feasibility scenarios/bottle-pouring-n6.yaml --find mass --no-torque-limits --tol 1e-4""",
)
@click.argument("scenario", type=_SCENARIO)
@_SET_OPTION
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object instead of text.")
@click.option("--steps", type=click.IntRange(min=1), metavar="K", help="Check the first K steps only.")
@click.option("--no-torque-limits", is_flag=True, help="Check the friction cones alone.")
@click.option(
    "--find", "find", type=click.Choice(("mu", "torque", "mass")),
    help="Find the smallest uniform scale of the friction coefficients (of the torque limits; the largest "
    "of the object mass) with every step feasible, and the step that decides it.",
)
@click.option(
    "--tol", type=click.FloatRange(0, 1, min_open=True, max_open=True), default=1e-3, show_default=True,
    help="With --find: relative tolerance of the scale.",
)
@click.pass_context
def feasibility(
    ctx: click.Context, scenario: Path, overrides: tuple[str, ...], as_json: bool, steps: int | None,
    no_torque_limits: bool, find: str | None, tol: float,
) -> None:
    """Force and torque margins of every step of SCENARIO, and what binds them.

    Force margin [N]: how far inside its friction cone every contact can be (normal force beyond what
    friction needs) with every torque limit held. Torque margin [-]: the fraction of each torque limit
    that can be left in reserve with every contact inside its cone. A step is feasible when both are
    > 0. The binding contacts and limits are those that actually stop a margin, most binding first.

    With --find mu|torque|mass: the scale of the scenario's friction coefficients (torque limits, mass)
    at which the whole trajectory just stays feasible, by bisection on the margin to --tol.

    Exit status: 0 feasible at every step (with --find: a scale was found), 1 not, 2 bad input,
    130 interrupted.
    """
    cfg = _config(ctx)
    sc = pipeline.load_scenario(scenario, overrides)
    if find is not None:
        _find(ctx, sc, find, tol, steps, not no_torque_limits, as_json)
        return
    progress = _Progress(cfg.verbosity >= 1 and not as_json, f"{sc.name} feasibility")
    try:
        report = pipeline.check_feasibility(
            sc, steps=steps, torque_limits=not no_torque_limits, on_start=progress.start,
            on_step=lambda k, t, m: progress.step(t),
        )
    finally:
        progress.finish()
    if report.interrupted:
        click.echo(
            f"gfo: interrupted after {len(report.steps)} of {report.steps_total} steps", err=True
        )
        ctx.exit(EXIT_INTERRUPTED)
    if as_json:
        click.echo(json.dumps(report.to_json(), indent=2, allow_nan=False))
    elif cfg.verbosity >= 1:
        click.echo(format_feasibility(sc.name, report, per_step=cfg.verbosity >= 2))
    ctx.exit(EXIT_OK if report.feasible else EXIT_STEPS_FAILED)


def _find(
    ctx: click.Context, sc: Any, kind: str, tol: float, steps: int | None, torque_limits: bool, as_json: bool
) -> None:
    from .analysis.find import find_scale, format_scale

    cfg = _config(ctx)
    progress = _Progress(cfg.verbosity >= 1 and not as_json, f"{sc.name} --find {kind}")
    try:
        with pipeline.Interrupts():
            result = find_scale(sc, kind, tol=tol, steps=steps, torque_limits=torque_limits,
                                on_start=progress.start, on_step=lambda k, t: progress.step(t))
    finally:
        progress.finish()
    if as_json:
        echo_json(result.to_json())
    elif cfg.verbosity >= 1:
        click.echo(format_scale(sc.name, result))
    ctx.exit(EXIT_OK if result.status == "found" or result.status == "every-scale" else EXIT_STEPS_FAILED)


def _margin_text(m: pipeline.MarginOf, which: str) -> str:
    if m.status == "unbounded":
        return "unbounded"
    if m.status == "no-limits":
        return "none (no torque limits)"
    if m.status.startswith("solver") or math.isnan(m.margin):
        return f"none ({m.status})"
    return f"{m.margin:.4g} N" if which == "force" else f"{m.margin:.4g} of each limit"


_MARGIN_WHAT = {
    "force": "force margin (how far inside the friction cones, within the torque limits)",
    "torque": "torque margin (fraction of each torque limit left, inside the friction cones)",
}


def format_feasibility(name: str, report: pipeline.FeasibilityReport, per_step: bool = False) -> str:
    """The text ``gfo check feasibility`` prints."""
    n = len(report.steps)
    lines = [f"{name}: {report.feasible_steps} of {n} steps feasible"]
    for which, w in (("force", report.worst_force), ("torque", report.worst_torque)):
        if w is None:
            continue
        m: pipeline.MarginOf = getattr(w, which)
        if m.status in ("unbounded", "no-limits"):
            why = "no torque limit stops an ever harder squeeze" if m.status == "unbounded" else ""
            lines.append(f"  {which} margin: {_margin_text(m, which)}" + (f" ({why})" if why else ""))
            continue
        lines.append(f"  {_MARGIN_WHAT[which]}: worst {_margin_text(m, which)} at t = {w.t:.4g} s (step {w.k})")
        shown = ", ".join(m.binding[:6]) + (f" (+{len(m.binding) - 6} more)" if len(m.binding) > 6 else "")
        lines.append(f"    binding: {shown or 'nothing'}")
    failing = report.failing_ranges
    if failing:
        lines.append(f"  infeasible at t = {pipeline.format_ranges(failing)}")
    if per_step:
        lines.append(f"  {'step':>6} {'t [s]':>10} {'force [N]':>12} {'torque [-]':>12}  binding (force; torque)")
        for s in report.steps:
            f, q = s.force, s.torque
            cells = [
                "unbounded" if f.status == "unbounded" else f"{f.margin:.4g}",
                "-" if q.status == "no-limits" else "unbounded" if q.status == "unbounded" else f"{q.margin:.4g}",
            ]
            lines.append(
                f"  {s.k:>6} {s.t:>10.4g} {cells[0]:>12} {cells[1]:>12}  "
                f"{', '.join(f.binding) or '-'}; {', '.join(q.binding) or '-'}"
            )
    return "\n".join(lines)


# -- gfo sweep -------------------------------------------------------------------------------------------
@cli.command(
    short_help="Run scenario variants (a grid of --set overrides) on Dask; tabulate them.",
    epilog="""\b
Examples:
  gfo sweep sweeps/mu-mass.yaml
  gfo sweep sweeps/mu-mass.yaml -o runs/mu-mass --workers 4
  gfo sweep sweeps/mu-mass.yaml --scheduler tcp://10.0.0.5:8786
  gfo report runs/mu-mass""",
)
@click.argument("sweep_file", metavar="SWEEP", type=click.Path(dir_okay=False, path_type=Path))
@click.option(
    "-o", "--output", "out_dir", type=click.Path(file_okay=False, path_type=Path),
    help="Folder of the results files and summary [default: next to SWEEP, named after it].",
)
@click.option(
    "--scheduler", metavar="ADDRESS",
    help="An existing Dask scheduler (tcp://host:8786) whose workers have gfocli installed and see the same "
    "files [default: a local cluster].",
)
@click.option(
    "--workers", type=click.IntRange(min=1), metavar="K",
    help="Worker processes of the local cluster [default: one per CPU].",
)
@click.pass_context
def sweep(
    ctx: click.Context, sweep_file: Path, out_dir: Path | None, scheduler: str | None, workers: int | None
) -> None:
    """Run every variant of SWEEP (docs/sweeps.md) on dask.distributed, one results file each.

    Each variant is the sweep's base scenario with its overrides, run like `gfo run`. A variant whose
    results file is complete is skipped (rerun to resume); an invalid or failed variant is recorded with
    its error and the sweep goes on. Writes DIR/summary.csv (and summary.parquet with pyarrow), one row
    per variant; `gfo report DIR` draws it.

    Exit status: 0 every variant complete, 1 some variant invalid or failed, 2 bad input, 130 interrupted.
    """
    from .sweep import load_sweep
    from .sweep.runner import import_distributed, run_sweep

    cfg = _config(ctx)
    if scheduler is not None and workers is not None:
        raise click.UsageError("--workers sizes the local cluster: it cannot be used with --scheduler")
    spec = load_sweep(sweep_file)
    import_distributed()  # the install hint before any work
    bar: list[Any] = []

    def on_cluster(dashboard: str, n: int) -> None:
        if cfg.verbosity >= 2:
            where = scheduler or "local cluster"
            board = dashboard or "none (pip install bokeh)"
            click.echo(f"dask: {where}, {n} workers, dashboard: {board}", err=True)

    def on_start(total: int) -> None:
        if cfg.verbosity >= 1 and sys.stderr.isatty():
            bar.append(click.progressbar(length=total, label=f"{spec.path.stem}: variants", file=sys.stderr,
                                         show_pos=True, show_eta=True))
            bar[0].__enter__()

    def on_row(row: dict[str, Any]) -> None:
        if bar:
            bar[0].update(1)
        if cfg.verbosity >= 2 and row.get("state") != "ran":
            click.echo(f"{row['variant']}: {row['state']}: {row.get('error') or ''}", err=True)

    try:
        outcome = run_sweep(spec, out_dir, scheduler=scheduler, workers=workers, on_start=on_start,
                            on_row=on_row, on_cluster=on_cluster)
    finally:
        if bar:
            bar[0].__exit__(None, None, None)
    if cfg.verbosity >= 1:
        order = ("ran", "skipped", "invalid", "failed", "interrupted", "pending")
        counts = ", ".join(f"{outcome.counts[k]} {k}" for k in order if outcome.counts.get(k))
        click.echo(f"{spec.path.name}: {len(outcome.rows)} variants: {counts}")
        for row in outcome.rows:
            if row["state"] in ("invalid", "failed"):
                click.echo(f"  {row['variant']}: {row['state']}: {row.get('error')}")
        click.echo(f"summary: {outcome.summary_csv}")
        if outcome.summary_parquet is not None:
            click.echo(f"summary: {outcome.summary_parquet}")
    if outcome.interrupted:
        click.echo("gfo: interrupted: the finished variants are kept; run the sweep again to resume", err=True)
        ctx.exit(EXIT_INTERRUPTED)
    ctx.exit(EXIT_OK if outcome.all_complete else EXIT_STEPS_FAILED)


# -- gfo bench -------------------------------------------------------------------------------------------
@cli.group(
    epilog="""\b
Examples:
  gfo bench table1 --steps 500
  gfo bench table1 --solver newton --scenario n6 --steps 2000 --json table1.json
  gfo bench solvers --scenario n10 --random 10,20,40""",
)
def bench() -> None:
    """Re-measure the paper's timings on this machine."""


def _bench_json_options(f: Any) -> Any:
    """``--json [FILE]`` (the rows as JSON on stdout; with FILE, to FILE) and ``-o/--output FILE``: the
    convention of every ``gfo bench`` command (docs/cli.md)."""
    f = click.option(
        "-o", "--output", "json_path", type=click.Path(dir_okay=False, path_type=Path),
        help="Write the rows as JSON to this file.",
    )(f)
    return click.option(
        "--json", "json_arg", is_flag=False, flag_value="-", default=None, metavar="[FILE]",
        help="Print the rows as JSON on stdout (with FILE: write them there, the same as -o FILE).",
    )(f)


def _bench_json_target(json_arg: str | None, json_path: Path | None) -> tuple[bool, Path | None]:
    """(print JSON on stdout, file to write the rows to) from ``--json [FILE]`` and ``-o FILE``."""
    if json_arg not in (None, "-"):  # the older form --json FILE
        if json_path is not None:
            raise click.UsageError("give the JSON file once: -o FILE (or --json FILE)")
        return False, Path(str(json_arg))
    return json_arg == "-", json_path


@bench.command(
    "table1",
    short_help="Time per step of every Table I case on the case studies; flops of Q and Qbar.",
    epilog="""\b
Examples:
  gfo bench table1 --steps 500 --json /tmp/table1.json
  gfo bench table1 --solver newton --scenario n6""",
)
@click.option(
    "--steps", type=click.IntRange(min=1), default=1000, show_default=True, metavar="K",
    help="Solve the first K steps of each trajectory.",
)
@_bench_json_options
@click.option(
    "--solver", "method", type=_LazyChoice(METHODS), default="gradient-flow", show_default=True,
    help="gradient-flow: the paper's flow with Dikin steps (eq. 25); newton: the exact solver.",
)
@click.option(
    "--scenario", "which", type=click.Choice(("n10", "n6", "both")), default="both", show_default=True,
    help="Case study: n = 10 or n = 6 contacts.",
)
@click.option(
    "--scenario-dir", type=click.Path(file_okay=False, exists=True, path_type=Path),
    help="Folder with bottle-pouring-n10.yaml and -n6.yaml [default: the repository's scenarios/].",
)
@click.pass_context
def table1(
    ctx: click.Context, steps: int, json_arg: str | None, json_path: Path | None, method: str, which: str,
    scenario_dir: Path | None,
) -> None:
    """Table I re-measured: mean and median solve time per step of each case, beside the paper.

    Each case study's problems are built once; every case (all constraints, sigma_tau = 0, 0.5, 0.8, no
    torque constraints, no warm start, the weighted single-hand split with one and with two worker
    processes) solves the same steps, and only the solves are timed. Also prints the flops of forming Q
    (eq. 23), Qbar (eq. 28) and gfocli's reduced projector for n = 10, N = 30 (Section VII-B).
    """
    from . import bench as _bench

    cfg = _config(ctx)
    as_json, json_path = _bench_json_target(json_arg, json_path)
    scenarios = ("n10", "n6") if which == "both" else (which,)

    def on_case(row: _bench.CaseRow) -> None:
        if cfg.verbosity >= 1:
            click.echo(
                f"  {row.scenario} {row.case}: mean {row.mean_ms:.3f} ms, median {row.median_ms:.3f} ms "
                f"({row.steps} steps)",
                err=True,
            )

    rows = _bench.table1(
        steps=steps, method=method, scenarios=scenarios, scenario_dir=scenario_dir, on_case=on_case
    )
    if json_path is not None:
        json_path.write_text(json.dumps([r.to_json() for r in rows], indent=2, allow_nan=False) + "\n")
    if as_json:
        echo_json([r.to_json() for r in rows])
    elif cfg.verbosity >= 1:
        click.echo(_bench.format_table(rows))
        click.echo()
        click.echo(_bench.format_flops())
        if json_path is not None:
            click.echo(f"rows: {json_path}")


@bench.command(
    "run",
    short_help="Whole gfo run of each case study against the bare pinocchio pass over its steps.",
    epilog="""\b
Examples:
  gfo bench run --solver newton
  gfo bench run --scenario n6 --steps 2000 --json run.json""",
)
@click.option(
    "--steps", type=click.IntRange(min=2), metavar="K", help="The first K steps [default: all, 10001]."
)
@_bench_json_options
@click.option(
    "--solver", "method", type=_LazyChoice(METHODS),
    help="Solver method of the runs [default: the scenario's, as gfo run].",
)
@click.option(
    "--scenario", "which", type=click.Choice(("n10", "n6", "both")), default="both", show_default=True,
    help="Case study: n = 10 or n = 6 contacts.",
)
@click.option(
    "--repeat", type=click.IntRange(min=1), default=3, show_default=True,
    help="Time the kinematics pass and the run this many times each, interleaved; keep the best of each.",
)
@click.option(
    "--scenario-dir", type=click.Path(file_okay=False, exists=True, path_type=Path),
    help="Folder with bottle-pouring-n10.yaml and -n6.yaml [default: the repository's scenarios/].",
)
@click.pass_context
def bench_run(
    ctx: click.Context, steps: int | None, json_arg: str | None, json_path: Path | None, method: str | None,
    which: str, repeat: int, scenario_dir: Path | None,
) -> None:
    """Time the whole run of each case study and the floor of its kinematics, in one benchmark run.

    The run is `gfo run SCENARIO` in a child process (problem stored, results to a temporary file),
    timed from its start to its exit, start-up included; its own split (start-up, build, solve, write,
    other) comes from the results file. The floor is a bare pinocchio pass over the same steps in this
    process: forward kinematics, frame placements, joint Jacobians, the frame Jacobian of every contact
    and RNEA per step, nothing else. Prints both and their ratio, and the start-up floor: a child process
    that only imports what every run imports and loads the warm kernel from its cache (`python -m
    gfocli.startup_floor`); with the kinematics it is the least a run can take.
    """
    from . import bench as _bench

    cfg = _config(ctx)
    as_json, json_path = _bench_json_target(json_arg, json_path)
    scenarios = ("n10", "n6") if which == "both" else (which,)

    def on_row(row: _bench.RunRow) -> None:
        if cfg.verbosity >= 1 and not as_json:
            click.echo(
                f"  {row.scenario}: run {row.run_s:.2f} s, kinematics {row.kinematics_s:.3f} s, ratio "
                f"{row.ratio:.2f}, start-up floor {row.startup_floor_s:.2f} s ({row.steps} steps)",
                err=True,
            )

    rows = _bench.run_bench(
        steps=steps, method=method, scenarios=scenarios, scenario_dir=scenario_dir, repeat=repeat, on_row=on_row
    )
    if json_path is not None:
        json_path.write_text(json.dumps([r.to_json() for r in rows], indent=2, allow_nan=False) + "\n")
    if as_json:
        echo_json([r.to_json() for r in rows])
    elif cfg.verbosity >= 1:
        click.echo(_bench.format_run_table(rows))
        if json_path is not None:
            click.echo(f"rows: {json_path}")


def _sizes(ctx: click.Context, param: click.Parameter, value: str) -> tuple[int, ...]:
    """``--random 6,10,20``: even contact counts >= 4; ``none`` (or empty) for no random grasps."""
    if value.strip().lower() in ("", "none"):
        return ()
    try:
        sizes = tuple(int(v) for v in value.split(","))
    except ValueError:
        raise click.BadParameter(f"expected comma-separated integers, got {value!r}") from None
    bad = [n for n in sizes if n < 4 or n % 2]
    if bad:
        raise click.BadParameter(f"contact counts must be even and >= 4 (two hands), got {bad[0]}")
    return sizes


@bench.command(
    "solvers",
    short_help="Per-step time of newton, gradient-flow and clarabel on the same steps, cold and warm.",
    epilog="""\b
Examples:
  gfo bench solvers --scenario n10 --random none
  gfo bench solvers --scenario none --random 10,20,40,80 --random-steps 30 --json solvers.json""",
)
@click.option(
    "--scenario", "which", type=click.Choice(("n10", "n6", "both", "none")), default="both", show_default=True,
    help="Case study: n = 10 or n = 6 contacts, both, or none.",
)
@click.option(
    "--random", "sizes", default="6,10,20,40,80", show_default=True, callback=_sizes, metavar="N,N,...",
    help="Contact counts of the random bottle grasps (N = 3n joints), or none.",
)
@click.option(
    "--steps", type=click.IntRange(min=1), default=200, show_default=True, metavar="K",
    help="Steps of each case study.",
)
@click.option(
    "--random-steps", type=click.IntRange(min=1), default=50, show_default=True, metavar="K",
    help="Steps of each random grasp (its load turns 1 mrad per step).",
)
@click.option(
    "--cold-steps", type=click.IntRange(min=1), default=10, show_default=True, metavar="K",
    help="Cold solves on K of each scenario's steps, evenly spaced (warm solves on every step).",
)
@click.option(
    "--infeasible-repeats", type=click.IntRange(min=0), default=3, show_default=True, metavar="R",
    help="Solves of the infeasible step per method (0: none).",
)
@click.option(
    "--blas-threads", type=click.IntRange(min=0), default=1, show_default=True, metavar="T",
    help="Limit BLAS threads while timing (needs threadpoolctl: pip install 'gfocli[bench]'); 0: leave them.",
)
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the random grasps.")
@_bench_json_options
@click.option(
    "--scenario-dir", type=click.Path(file_okay=False, exists=True, path_type=Path),
    help="Folder with bottle-pouring-n10.yaml and -n6.yaml [default: the repository's scenarios/].",
)
@click.pass_context
def solvers(
    ctx: click.Context, which: str, sizes: tuple[int, ...], steps: int, random_steps: int, cold_steps: int,
    infeasible_repeats: int, blas_threads: int, seed: int, json_arg: str | None, json_path: Path | None,
    scenario_dir: Path | None,
) -> None:
    """Newton, the paper's gradient flow (Dikin) and Clarabel (the SOCP form of eq. 18) on the same steps.

    At each step every method solves in turn (one process), cold (a fresh solve) and warm (its own
    sequence solver with its own warm start); process CPU time and wall time around each solve. Prints
    the rows, each method's median over Clarabel's (same start), and the log-log slope of warm Newton
    time against n over the random grasps. Also times an infeasible step (a load scaled up) cold.
    """
    from . import bench as _bench

    cfg = _config(ctx)
    as_json, json_path = _bench_json_target(json_arg, json_path)
    scenarios = {"both": ("n10", "n6"), "none": ()}.get(which, (which,))
    if not scenarios and not sizes:
        raise click.UsageError("nothing to measure: --scenario none and --random none")
    threads = blas_threads or None
    if threads is not None and cfg.verbosity >= 1:
        try:
            import threadpoolctl  # noqa: F401
        except ImportError:
            click.echo(
                "gfo: note: threadpoolctl is not installed, BLAS threads are not limited "
                "(pip install 'gfocli[bench]', or set OPENBLAS_NUM_THREADS)",
                err=True,
            )

    def on_rows(rows: list[_bench.SolverRow]) -> None:
        if cfg.verbosity >= 1 and not as_json:
            r = rows[0]
            click.echo(f"  {r.scenario} n = {r.n}: done", err=True)

    rows = _bench.solver_benchmark(
        scenarios=scenarios, random_sizes=sizes, steps=steps, random_steps=random_steps, cold_steps=cold_steps,
        infeasible_repeats=infeasible_repeats, seed=seed, blas_threads=threads, scenario_dir=scenario_dir,
        on_rows=on_rows,
    )
    if json_path is not None:
        json_path.write_text(json.dumps([r.to_json() for r in rows], indent=2, allow_nan=False) + "\n")
    if as_json:
        echo_json([r.to_json() for r in rows])
    elif cfg.verbosity >= 1:
        click.echo(_bench.format_solver_table(rows))
        if json_path is not None:
            click.echo(f"rows: {json_path}")


# -- gfo report ------------------------------------------------------------------------------------------
@cli.command(
    short_help="Summarise results files; write figures and an HTML report.",
    epilog="""\b
Examples:
  gfo report scenarios/bottle-pouring-n10.h5
  gfo report runs/euler.h5 runs/dikin.h5 --label Euler --label Dikin --out runs/compare
  gfo report runs/mu-mass          # a folder written by gfo sweep""",
)
@click.argument("results", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option(
    "-o", "--output", "--out", "out_dir", type=click.Path(file_okay=False, path_type=Path),
    help="Folder for the figures and the HTML report [default: <first results stem>-report/ beside it].",
)
@click.option(
    "--format", "fmt", type=click.Choice(FIGURE_FORMATS), default="png", show_default=True,
    help="File format of the figures (the HTML report embeds them either way).",
)
@json_option
@click.option(
    "--label", "labels", multiple=True, metavar="NAME",
    help="Name of each results file in the report, once per file, in order.",
)
@click.pass_context
def report(
    ctx: click.Context, results: tuple[Path, ...], out_dir: Path | None, fmt: str, as_json: bool,
    labels: tuple[str, ...],
) -> None:
    """Summarise one or more results files and write figures and an HTML report; or draw a sweep folder.

    Given a folder written by `gfo sweep`, draws its summary.csv (a heatmap over two swept keys, lines over
    one) and writes an HTML page linking each variant's own report (made when missing).

    Prints a summary of each file (a partial file from an interrupted run says so), writes the figures
    and one HTML report comparing the files to --out, and prints their paths.
    """
    from .results import open_results

    cfg = _config(ctx)
    if len(results) == 1 and results[0].is_dir():
        from .report.sweep import make_sweep_report

        if labels:
            raise click.UsageError("--label names results files; a sweep folder's variants are named already")
        made_sweep = make_sweep_report(results[0], out_dir)
        if cfg.verbosity >= 1:
            for fig in made_sweep.figures:
                click.echo(f"figure: {fig}")
            click.echo(f"report: {made_sweep.html}")
        return
    if labels and len(labels) != len(results):
        raise click.UsageError(f"got {len(labels)} --label for {len(results)} results files")
    for path in results:  # every file readable before any figure is drawn
        open_results(path).close()
    from .report import format_summary, make_report

    out = out_dir if out_dir is not None else pipeline.default_report_dir(results[0])
    try:
        made = make_report(list(results), out, labels=list(labels) if labels else None, fmt=fmt)
    except OSError as err:  # a read-only or missing folder, a full disk: the user's to fix
        raise GfoError(
            f"{err.filename or out}: cannot write the report: {err.strerror or _one_line(err)}"
        ) from err
    if as_json:
        echo_json({"summaries": [s.to_dict() for s in made.summaries], "figures": made.figures,
                   "html": made.html, "notes": made.notes})
    elif cfg.verbosity >= 1:
        for summary in made.summaries:
            click.echo(format_summary(summary))
            click.echo()
        for fig in made.figures:
            click.echo(f"figure: {fig}")
        for note in made.notes:
            click.echo(f"note: {note}")
        click.echo(f"report: {made.html}")


# -- gfo export ------------------------------------------------------------------------------------------
@cli.command(
    short_help="Per-step table of a results file as CSV or Parquet.",
    epilog="""\b
Examples:
  gfo export scenarios/bottle-pouring-n10.h5
  gfo export runs/newton.h5 --format parquet -o tables/newton.parquet""",
)
@click.argument("results", type=click.Path(path_type=Path))
@click.option(
    "--format", "fmt", type=click.Choice(EXPORT_FORMATS), default="csv", show_default=True,
    help="CSV (no extra needed) or Apache Parquet (the extra gfocli[parquet]).",
)
@click.option(
    "-o", "--output", type=click.Path(dir_okay=False, path_type=Path),
    help="File to write [default: RESULTS with .csv or .parquet].",
)
@click.option("--force", is_flag=True, help="Overwrite an existing output file.")
@json_option
@click.pass_context
def export(ctx: click.Context, results: Path, fmt: str, output: Path | None, force: bool, as_json: bool) -> None:
    """Write the per-step table of RESULTS: one row per step, one column per entry of every per-step
    quantity (contact wrenches, joint torques, residuals, limits, status, solve time...), each header
    with its unit ("joint_torque:right_index_j1 [N m]"). The problem matrices (G, J) are left out.
    Parquet needs pyarrow: pip install 'gfocli[parquet]'.
    """
    from .results import open_results
    from .results.export import default_export_path
    from .results.export import export as _export

    cfg = _config(ctx)
    out = output if output is not None else default_export_path(results, fmt)
    with open_results(results) as r:
        path, rows, columns = _export(r, out, fmt, force=force)
        partial = r.partial
    if as_json:
        echo_json({"output": path, "format": fmt, "rows": rows, "columns": columns, "partial": partial})
    elif cfg.verbosity >= 1:
        note = " (partial results)" if partial else ""
        click.echo(f"{results}: {rows} steps x {columns} columns -> {path}{note}")


# -- gfo view --------------------------------------------------------------------------------------------
@cli.command(
    short_help="The grasp in 3D over the trajectory: one offline HTML file.",
    epilog="""\b
Examples:
  gfo view scenarios/bottle-pouring-n6.h5 -o pouring.html --every 20
  gfo view scenarios/allegro-pinch.yaml --time 0.5""",
)
@click.argument("source", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option(
    "-o", "--output", type=click.Path(dir_okay=False, path_type=Path),
    help="HTML file to write [default: SOURCE's stem + '-view.html' beside it].",
)
@click.option("--every", type=click.IntRange(min=1), metavar="K",
              help="Results: show every K-th step [default: at most 400 frames].")
@click.option("--step", type=click.IntRange(min=0), metavar="K", help="Scenario: the step to show [default: 0].")
@click.option("--time", "time_", type=float, metavar="T", help="Scenario: the step nearest to time T [s].")
@click.option("--scenario", "scenario_file", type=click.Path(exists=True, dir_okay=False, path_type=Path),
              help="Results: load the robot from this scenario file, not from the one stored in the file.")
@click.pass_context
def view(
    ctx: click.Context, source: Path, output: Path | None, every: int | None, step: int | None,
    time_: float | None, scenario_file: Path | None,
) -> None:
    """Write the grasp of SOURCE in 3D as one self-contained HTML file (no network needed to open it).

    SOURCE is a results file (RESULTS.h5: the robot, the object, contact points, friction cones and force
    arrows over the trajectory, with play/pause and a time slider) or a scenario (SCENARIO.yaml: one step's
    contact geometry before any run, chosen with --step or --time).
    """
    from .view import view_results, view_scenario
    from .view.output import check_output, is_results_file

    results = is_results_file(source)
    if results and (step is not None or time_ is not None):
        raise click.UsageError("--step and --time are for a scenario; for a results file use --every")
    if not results and (every is not None or scenario_file is not None):
        raise click.UsageError("--every and --scenario are for a results file; for a scenario use --step or --time")
    if step is not None and time_ is not None:
        raise click.UsageError("give --step or --time, not both")
    if output is None:
        tag = "" if results else (f"-t{time_:g}" if time_ is not None else f"-step{step or 0}")
        output = source.with_name(f"{source.stem}{tag}-view.html")
    check_output(output, source)
    if results:
        out = view_results(source, output, every=every, scenario=scenario_file)
    else:
        out = view_scenario(source, output, step=step, time=time_)
    if _config(ctx).verbosity >= 1:
        click.echo(f"view: {out} ({out.stat().st_size / 1e6:.1f} MB)")


if __name__ == "__main__":
    main()
