"""``gfo bench``: re-measure the paper's timings on this machine (:mod:`gfocli.bench`): ``table1`` (Table I
and the flops of Section VII-B), ``run`` (the whole run against its kinematics), ``solvers``,
``latency`` (the online API per call) and ``contacts`` (the contacts' gap check against building a step).

Every command prints its rows as a table, or as one JSON document on stdout with ``--json``, and writes
them as JSON to ``-o FILE`` (docs/cli.md).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

from ..text import install_hint, write_json
from .common import METHODS, LazyChoice, echo_json, json_option, verbosity_of
from .group import GfoGroup

if TYPE_CHECKING:
    from ..bench.latency import LatencyRow
    from ..bench.run import RunRow
    from ..bench.solvers import SolverRow
    from ..bench.table1 import CaseRow

#: the case studies of ``--scenario``
CASE_STUDIES = {"n10": ("n10",), "n6": ("n6",), "both": ("n10", "n6")}

_SCENARIO_DIR = click.option(
    "--scenario-dir", type=click.Path(file_okay=False, exists=True, path_type=Path),
    help="Folder with bottle-pouring-n10.yaml and -n6.yaml [default: the repository's scenarios/].",
)


@click.group(
    cls=GfoGroup,
    epilog="""\b
Examples:
  gfo bench table1 --steps 500
  gfo bench table1 --solver newton --scenario n6 --steps 2000 -o table1.json
  gfo bench solvers --scenario n10 --random 10,20,40
  gfo bench latency --scenario n10""",
)
def bench() -> None:
    """Re-measure the paper's timings on this machine."""


def _output_option(f: Any) -> Any:
    """``-o/--output FILE``: the rows as JSON to FILE (as well as the table, or ``--json``'s document)."""
    return click.option(
        "-o", "--output", type=click.Path(dir_okay=False, path_type=Path), help="Write the rows as JSON to this file.",
    )(f)


def _emit(ctx: click.Context, rows: Sequence[Any], as_json: bool, output: Path | None, *tables: str) -> None:
    """The rows to ``output`` (JSON), then on stdout: as JSON with ``as_json``, else the tables (each
    followed by an empty line but the last) and where the rows went."""
    if output is not None:
        write_json(output, list(rows))
    if as_json:
        echo_json(list(rows))
    elif verbosity_of(ctx) >= 1:
        for i, table in enumerate(tables):
            if i:
                click.echo()
            click.echo(table)
        if output is not None:
            click.echo(f"rows: {output}")


@bench.command(
    "table1",
    short_help="Time per step of every Table I case on the case studies; flops of Q and Qbar.",
    epilog="""\b
Examples:
  gfo bench table1 --steps 500 -o /tmp/table1.json
  gfo bench table1 --solver newton --scenario n6""",
)
@click.option(
    "--steps", type=click.IntRange(min=1), default=1000, show_default=True, metavar="K",
    help="Solve the first K steps of each trajectory.",
)
@json_option
@_output_option
@click.option(
    "--solver", "method", type=LazyChoice(METHODS), default="gradient-flow", show_default=True,
    help="gradient-flow: the paper's flow with Dikin steps (eq. 25); newton: the exact solver.",
)
@click.option(
    "--scenario", "which", type=click.Choice(("n10", "n6", "both")), default="both", show_default=True,
    help="Case study: n = 10 or n = 6 contacts.",
)
@_SCENARIO_DIR
@click.pass_context
def table1(
    ctx: click.Context, steps: int, as_json: bool, output: Path | None, method: str, which: str,
    scenario_dir: Path | None,
) -> None:
    """Table I re-measured: mean and median solve time per step of each case, beside the paper.

    Each case study's problems are built once; every case (all constraints, sigma_tau = 0, 0.5, 0.8, no
    torque constraints, no warm start, the weighted single-hand split with one and with two worker
    processes) solves the same steps, and only the solves are timed. Also prints the flops of forming Q
    (eq. 23), Qbar (eq. 28) and gfocli's reduced projector for n = 10, N = 30 (Section VII-B).
    """
    from ..bench.flops import format_flops
    from ..bench.table1 import format_table
    from ..bench.table1 import table1 as measure

    verbosity = verbosity_of(ctx)

    def on_case(row: CaseRow) -> None:
        if verbosity >= 1:
            click.echo(
                f"  {row.scenario} {row.case}: mean {row.mean_ms:.3f} ms, median {row.median_ms:.3f} ms "
                f"({row.steps} steps)",
                err=True,
            )

    rows = measure(steps=steps, method=method, scenarios=CASE_STUDIES[which], scenario_dir=scenario_dir,
                   on_case=on_case)
    _emit(ctx, rows, as_json, output, format_table(rows), format_flops())


@bench.command(
    "run",
    short_help="Whole gfo run of each case study against the bare pinocchio pass over its steps.",
    epilog="""\b
Examples:
  gfo bench run --solver newton
  gfo bench run --scenario n6 --steps 2000 -o run.json""",
)
@click.option(
    "--steps", type=click.IntRange(min=2), metavar="K", help="The first K steps [default: all, 10001]."
)
@json_option
@_output_option
@click.option(
    "--solver", "method", type=LazyChoice(METHODS),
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
@_SCENARIO_DIR
@click.pass_context
def bench_run(
    ctx: click.Context, steps: int | None, as_json: bool, output: Path | None, method: str | None,
    which: str, repeat: int, scenario_dir: Path | None,
) -> None:
    """Time the whole run of each case study and the floor of its kinematics, in one benchmark run.

    The run is `gfo run SCENARIO` in a child process (problem stored, results to a temporary file),
    timed from its start to its exit, start-up included; its own split (start-up, build, solve, write,
    other) comes from the results file. The floor is a bare pinocchio pass over the same steps in this
    process: forward kinematics, frame placements, joint Jacobians, the frame Jacobian of every contact
    and RNEA per step, nothing else. Prints both and their ratio, and the start-up floor: a child process
    that only imports what every run imports and loads the warm kernel from its cache (`python -m
    gfocli.bench.startup_floor`); with the kinematics it is the least a run can take.
    """
    from ..bench.run import format_run_table, run_bench

    verbosity = verbosity_of(ctx)

    def on_row(row: RunRow) -> None:
        if verbosity >= 1 and not as_json:
            click.echo(
                f"  {row.scenario}: run {row.run_s:.2f} s, kinematics {row.kinematics_s:.3f} s, ratio "
                f"{row.ratio:.2f}, start-up floor {row.startup_floor_s:.2f} s ({row.steps} steps)",
                err=True,
            )

    rows = run_bench(steps=steps, method=method, scenarios=CASE_STUDIES[which], scenario_dir=scenario_dir,
                     repeat=repeat, on_row=on_row)
    _emit(ctx, rows, as_json, output, format_run_table(rows))


@bench.command(
    "contacts",
    short_help="Per-step cost of the contacts' gap check against building the step and the drift check.",
    epilog="""\b
Examples:
  gfo bench contacts --steps 2000
  gfo bench contacts --scenario n6 -o contacts.json""",
)
@click.option("--steps", type=click.IntRange(min=2), metavar="K", help="The first K steps [default: all, 10001].")
@json_option
@_output_option
@click.option(
    "--scenario", "which", type=click.Choice(("n10", "n6", "both")), default="both", show_default=True,
    help="Case study: n = 10 or n = 6 contacts.",
)
@click.option("--repeat", type=click.IntRange(min=1), default=3, show_default=True,
              help="Time each part this many times; keep the best.")
@_SCENARIO_DIR
@click.pass_context
def contacts(
    ctx: click.Context, steps: int | None, as_json: bool, output: Path | None, which: str, repeat: int,
    scenario_dir: Path | None,
) -> None:
    """Time, per step, the check of the contacts against the object's shape (contact/gap,
    contact/normal_angle) and the drift check, in blocks of steps as the results writer runs them, against
    building the step's problem, in one process; prints the ratios and the largest gap and normal angle."""
    from ..bench.contact_gap import format_gap_table, gap_bench

    rows = gap_bench(CASE_STUDIES[which], steps, repeat, scenario_dir)
    _emit(ctx, rows, as_json, output, format_gap_table(rows))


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

#: ``--scenario`` of the commands that also time random grasps (``none``: the case studies left out)
_case_studies_or_none = click.option(
    "--scenario", "which", type=click.Choice(("n10", "n6", "both", "none")), default="both", show_default=True,
    help="Case study: n = 10 or n = 6 contacts, both, or none.",
)
#: ``--blas-threads`` of the commands that time solves
_blas_threads = click.option(
    "--blas-threads", type=click.IntRange(min=0), default=1, show_default=True, metavar="T",
    help="Limit BLAS threads while timing (needs threadpoolctl: pip install 'gfocli[bench]'); 0: leave them.",
)


@bench.command(
    "solvers",
    short_help="Per-step time of newton, gradient-flow and clarabel on the same steps, cold and warm.",
    epilog="""\b
Examples:
  gfo bench solvers --scenario n10 --random none
  gfo bench solvers --scenario none --random 10,20,40,80 --random-steps 30 -o solvers.json""",
)
@_case_studies_or_none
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
@_blas_threads
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the random grasps.")
@json_option
@_output_option
@_SCENARIO_DIR
@click.pass_context
def solvers(
    ctx: click.Context, which: str, sizes: tuple[int, ...], steps: int, random_steps: int, cold_steps: int,
    infeasible_repeats: int, blas_threads: int, seed: int, as_json: bool, output: Path | None,
    scenario_dir: Path | None,
) -> None:
    """Newton, the paper's gradient flow (Dikin) and Clarabel (the SOCP form of eq. 18) on the same steps.

    At each step every method solves in turn (one process), cold (a fresh solve) and warm (its own
    sequence solver with its own warm start); process CPU time and wall time around each solve. Prints
    the rows, each method's median over Clarabel's (same start), and the log-log slope of warm Newton
    time against n over the random grasps. Also times an infeasible step (a load scaled up) cold.
    """
    from ..bench.solvers import format_solver_table, solver_benchmark

    verbosity = verbosity_of(ctx)
    scenarios = CASE_STUDIES.get(which, ())
    if not scenarios and not sizes:
        raise click.UsageError("nothing to measure: --scenario none and --random none")
    threads = blas_threads or None
    if threads is not None and verbosity >= 1:
        try:
            import threadpoolctl  # noqa: F401
        except ImportError:
            click.echo(
                "gfo: note: threadpoolctl is not installed, BLAS threads are not limited "
                f"({install_hint('bench')}, or set OPENBLAS_NUM_THREADS)",
                err=True,
            )

    def on_rows(rows: list[SolverRow]) -> None:
        if verbosity >= 1 and not as_json:
            r = rows[0]
            click.echo(f"  {r.scenario} n = {r.n}: done", err=True)

    rows = solver_benchmark(
        scenarios=scenarios, random_sizes=sizes, steps=steps, random_steps=random_steps, cold_steps=cold_steps,
        infeasible_repeats=infeasible_repeats, seed=seed, blas_threads=threads, scenario_dir=scenario_dir,
        on_rows=on_rows,
    )
    _emit(ctx, rows, as_json, output, format_solver_table(rows))


def _random_n(ctx: click.Context, param: click.Parameter, value: str) -> int | None:
    """``--random 10``: an even contact count >= 4; ``none`` for no random grasp."""
    if value.strip().lower() in ("", "none"):
        return None
    try:
        n = int(value)
    except ValueError:
        raise click.BadParameter(f"expected an integer or none, got {value!r}") from None
    if n < 4 or n % 2:
        raise click.BadParameter(f"the contact count must be even and >= 4 (two hands), got {n}")
    return n


@bench.command(
    "latency",
    short_help="CPU time per call of the online API (GraspOptimizer.solve): p50, p99, max.",
    epilog="""\b
Examples:
  gfo bench latency
  gfo bench latency --scenario n10 --random none --steps 5000 -o latency.json
  gfo bench latency --scenario n10 --no-states""",
)
@_case_studies_or_none
@click.option(
    "--random", "random_n", default="10", show_default=True, callback=_random_n, metavar="N",
    help="Contact count of the random bottle grasp (N = 3n joints), or none.",
)
@click.option(
    "--steps", type=click.IntRange(min=2), default=1000, show_default=True, metavar="K",
    help="Steps of each case study (calls timed: K - 1); at most its steps (a note on stderr says so).",
)
@click.option(
    "--random-steps", type=click.IntRange(min=2), default=1000, show_default=True, metavar="K",
    help="Steps of the random grasp (its load turns 1 mrad per step).",
)
@_blas_threads
@click.option(
    "--states/--no-states", default=True, show_default=True,
    help="Also time each case study from its robot states (rows <case>-state): problem(q, qd, qdd, ...) and "
         "the solve per call.",
)
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the random grasp.")
@json_option
@_output_option
@_SCENARIO_DIR
@click.pass_context
def latency(
    ctx: click.Context, which: str, random_n: int | None, steps: int, random_steps: int, blas_threads: int,
    states: bool, seed: int, as_json: bool, output: Path | None, scenario_dir: Path | None,
) -> None:
    """Per-call CPU time of the online API, warm, as a control loop calls it.

    One gfocli.GraspOptimizer per scenario solves its steps in order from arrays built beforehand (G, J,
    h_e, tau_e); process CPU time around each call, the first (cold) call apart. In the same process the
    per-step path of gfo run (SequenceSolver) solves the same steps: its median, the ratio, and whether the
    answers agree (statuses equal, the largest relative force difference). The <case>-state rows time a
    control loop that brings the robot's state: gfocli.problem_from_scenario(...).problem(q, qd, qdd,
    h_e=..., object_pose=...) and the solve of that problem, per call.
    """
    from ..bench.latency import format_latency_table, latency_benchmark

    verbosity = verbosity_of(ctx)
    scenarios = CASE_STUDIES.get(which, ())
    if not scenarios and random_n is None:
        raise click.UsageError("nothing to measure: --scenario none and --random none")

    def on_row(row: LatencyRow) -> None:
        if verbosity >= 1 and not as_json:
            click.echo(f"  {row.scenario} n = {row.n}: p50 {row.p50_us:.1f} us, p99 {row.p99_us:.1f} us", err=True)

    rows = latency_benchmark(
        scenarios=scenarios, states=states, random_n=random_n, steps=steps, random_steps=random_steps, seed=seed,
        blas_threads=blas_threads or None, scenario_dir=scenario_dir, on_row=on_row,
        on_note=lambda note: click.echo(f"gfo: note: {note}", err=True),
    )
    _emit(ctx, rows, as_json, output, format_latency_table(rows))


__all__ = ["bench", "bench_run", "latency", "solvers", "table1"]
