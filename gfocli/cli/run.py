"""``gfo run``: solve every step of a scenario and write the results file; the summary it prints."""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

from ..step_ranges import format_ranges
from ..text import jsonable
from .common import (
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_STEPS_FAILED,
    INITIAL_POINTS,
    METHODS,
    SCENARIO,
    STEP_RULES,
    LazyChoice,
    echo_json,
    json_option,
    mark_done_and_closed,
    set_option,
    verbosity_of,
)
from .progress import Progress

if TYPE_CHECKING:
    from ..model.solve_result import SolveResult
    from ..run import RunStats

#: load sharing of the single-hand split (``--split``)
SPLITS = ("weighted", "plain")

_IMPORTED = time.perf_counter()


def process_start() -> float:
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


@click.command(
    short_help="Solve every step of a scenario; write the results file.",
    epilog="""\b
Examples:
  gfo run scenarios/bottle-pouring-n10.yaml
  gfo run scenarios/bottle-pouring-n10.yaml -o runs/newton.h5 --solver newton --steps 100
  gfo run scenarios/allegro-pinch.yaml --no-torque-limits --no-warm-start
  gfo run scenarios/bottle-pouring-n10.yaml --split weighted --workers 2
  gfo run scenarios/bottle-pouring-n6.yaml --set 'contacts[*].mu=0.6' --set object.mass=0.3 -o mu06.h5""",
)
@click.argument("scenario", type=SCENARIO)
@set_option
@click.option(
    "-o", "--output", type=click.Path(dir_okay=False, path_type=Path),
    help="Results file [default: next to the scenario, SCENARIO with .h5].",
)
@click.option("--solver", "method", type=LazyChoice(METHODS), help="Solver method.")
@click.option("--step-rule", type=LazyChoice(STEP_RULES), help="Gradient-flow step: eq. (24) or (25).")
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
    "--initial-point", type=LazyChoice(INITIAL_POINTS),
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
    "--margins", is_flag=True,
    help="Also store each step's exact force margin [N] and torque margin [-] and what binds them (the numbers "
    "`gfo check feasibility` prints; two conic solves a step); `gfo report` draws them over time.",
)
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
    margins: bool,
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
    from .. import inputs
    from .. import run as run_loop
    from ..model.solve_result import Status

    verbosity = verbosity_of(ctx)
    sc = inputs.load_scenario(scenario, overrides)
    settings = inputs.solver_settings(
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
    out = output if output is not None else run_loop.default_output(scenario)
    options = run_loop.RunOptions(
        output=out, steps=steps, torque_limits=not no_torque_limits, store_problem=not no_store_problem,
        flush_every_steps=flush_every, margins=margins, started=process_start(),
    )
    progress = Progress(verbosity >= 1, sc.name)

    def on_step(k: int, t: float, result: SolveResult | None) -> None:
        progress.step(t, done=k + 1)
        if verbosity >= 2 and result is not None and result.status != Status.OPTIMAL:
            msg = f": {result.message}" if result.message else ""
            click.echo(f"step {k} (t = {t:.4g} s): {Status(result.status).label}{msg}", err=True)

    try:  # the run warms the solver up first (start-up, not step 0)
        notice = None if verbosity < 1 else (lambda line: click.echo(f"gfo: {line}", err=True))
        stats = run_loop.run(sc, settings, options, on_start=progress.start, on_step=on_step, notice=notice)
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
    if verbosity >= 1 and not as_json:
        click.echo(format_run_summary(sc.name, stats))
    mark_done_and_closed()  # the file is closed and its lock released (the run has returned)
    ctx.exit(EXIT_OK if stats.all_optimal else EXIT_STEPS_FAILED)


def format_run_summary(name: str, stats: RunStats) -> str:
    """The few lines ``gfo run`` prints at the end."""
    from ..model.solve_result import Status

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
        lines.append(f"  {status} at t = {format_ranges(ranges)}")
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


def run_summary_json(name: str, stats: RunStats) -> dict[str, Any]:
    """The ``gfo run --json`` document: the run summary as data (times in seconds)."""
    d = jsonable(stats)
    d["not_optimal"] = {k: [list(r) for r in v] for k, v in stats.not_optimal.items()}
    return {"scenario": name, **d, "all_optimal": stats.all_optimal}


__all__ = ["SPLITS", "format_run_summary", "process_start", "run", "run_summary_json"]
