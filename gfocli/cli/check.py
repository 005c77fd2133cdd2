"""``gfo check feasibility``: the force and torque margins of every step of a scenario (or, with ``--find``,
the scale of mu, the torque limits or the mass at which the whole trajectory just stays feasible)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

from ..step_ranges import format_ranges
from .common import (
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_STEPS_FAILED,
    SCENARIO,
    echo_json,
    mark_done_and_closed,
    set_option,
    verbosity_of,
)
from .group import GfoGroup
from .progress import Progress

if TYPE_CHECKING:
    from ..analysis.check import FeasibilityReport, MarginOf


@click.group(
    cls=GfoGroup,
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
  gfo check feasibility scenarios/bottle-pouring-n10.yaml -o runs/margins.h5
  gfo check feasibility scenarios/bottle-pouring-n6.yaml --find mu
  gfo check feasibility scenarios/bottle-pouring-n6.yaml --find mass --no-torque-limits --tol 1e-4""",
)
@click.argument("scenario", type=SCENARIO)
@set_option
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object instead of text.")
@click.option("--steps", type=click.IntRange(min=1), metavar="K", help="Check the first K steps only.")
@click.option("--no-torque-limits", is_flag=True, help="Check the friction cones alone.")
@click.option(
    "-o", "--output", type=click.Path(dir_okay=False, path_type=Path),
    help="Also write every step's margins and binding sets to this margins file (a results file without "
    "forces: gfo report draws it) [default: none].",
)
@click.option("--store-problem", is_flag=True,
              help="With -o: also store each step's problem data (G, J, tau_e, h_e, the limits).")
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
    no_torque_limits: bool, output: Path | None, store_problem: bool, find: str | None, tol: float,
) -> None:
    """Force and torque margins of every step of SCENARIO, and what binds them.

    Force margin [N]: how far inside its friction cone every contact can be (normal force beyond what
    friction needs) with every torque limit held. Torque margin [-]: the fraction of each torque limit
    that can be left in reserve with every contact inside its cone. A step is feasible when both are
    > 0. The binding contacts and limits are those that actually stop a margin, most binding first.

    With -o FILE.h5: the margins of every step are also written as a margins file (the margin datasets of
    gfo run --margins, without solving for forces), which gfo report summarises and draws; an interrupted
    check keeps the steps done (partial file).

    With --find mu|torque|mass: the scale of the scenario's friction coefficients (torque limits, mass)
    at which the whole trajectory just stays feasible, by bisection on the margin to --tol.

    Exit status: 0 feasible at every step (with --find: a scale was found), 1 not, 2 bad input,
    130 interrupted.
    """
    from .. import inputs
    from ..analysis.check import check_feasibility

    verbosity = verbosity_of(ctx)
    sc = inputs.load_scenario(scenario, overrides)
    if find is not None and (output is not None or store_problem):
        raise click.UsageError("-o and --store-problem write the margins of a check; --find writes no file")
    if store_problem and output is None:
        raise click.UsageError("--store-problem needs -o FILE.h5")
    if find is not None:
        _find(ctx, sc, find, tol, steps, not no_torque_limits, as_json)
        return
    progress = Progress(verbosity >= 1 and not as_json, f"{sc.name} feasibility")
    try:
        report = check_feasibility(
            sc, steps=steps, torque_limits=not no_torque_limits, on_start=progress.start,
            on_step=lambda k, t, m: progress.step(t), output=output, store_problem=store_problem,
        )
    finally:
        progress.finish()
    if report.interrupted:
        saved = f"; saved them to {report.output} (partial)" if report.output is not None else ""
        click.echo(
            f"gfo: interrupted after {len(report.steps)} of {report.steps_total} steps{saved}", err=True
        )
        ctx.exit(EXIT_INTERRUPTED)
    if as_json:
        echo_json(report.to_json())
    elif verbosity >= 1:
        click.echo(format_feasibility(sc.name, report, per_step=verbosity >= 2))
        if report.output is not None:
            again = " (replaced the earlier results file)" if report.replaced else ""
            click.echo(f"  margins of {report.steps_saved} steps -> {report.output}{again}")
    if report.output is not None:
        mark_done_and_closed()  # the margins file is closed and its lock released
    ctx.exit(EXIT_OK if report.feasible else EXIT_STEPS_FAILED)


def _find(
    ctx: click.Context, sc: Any, kind: str, tol: float, steps: int | None, torque_limits: bool, as_json: bool
) -> None:
    from ..analysis.find import find_scale, format_scale

    verbosity = verbosity_of(ctx)
    progress = Progress(verbosity >= 1 and not as_json, f"{sc.name} --find {kind}")
    try:  # an interruption ends the search: the group exits 130
        result = find_scale(sc, kind, tol=tol, steps=steps, torque_limits=torque_limits,
                            on_start=progress.start, on_step=lambda k, t: progress.step(t))
    finally:
        progress.finish()
    if as_json:
        echo_json(result.to_json())
    elif verbosity >= 1:
        click.echo(format_scale(sc.name, result))
    ctx.exit(EXIT_OK if result.status == "found" or result.status == "every-scale" else EXIT_STEPS_FAILED)


def _margin_text(m: MarginOf, which: str) -> str:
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


def format_feasibility(name: str, report: FeasibilityReport, per_step: bool = False) -> str:
    """The text ``gfo check feasibility`` prints."""
    n = len(report.steps)
    lines = [f"{name}: {report.feasible_steps} of {n} steps feasible"]
    for which, w in (("force", report.worst_force), ("torque", report.worst_torque)):
        if w is None:
            continue
        m: MarginOf = getattr(w, which)
        if m.status in ("unbounded", "no-limits"):
            why = "no torque limit stops an ever harder squeeze" if m.status == "unbounded" else ""
            lines.append(f"  {which} margin: {_margin_text(m, which)}" + (f" ({why})" if why else ""))
            continue
        lines.append(f"  {_MARGIN_WHAT[which]}: worst {_margin_text(m, which)} at t = {w.t:.4g} s (step {w.k})")
        shown = ", ".join(m.binding[:6]) + (f" (+{len(m.binding) - 6} more)" if len(m.binding) > 6 else "")
        lines.append(f"    binding: {shown or 'nothing'}")
    failing = report.failing_ranges
    if failing:
        lines.append(f"  infeasible at t = {format_ranges(failing)}")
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


__all__ = ["check", "feasibility", "format_feasibility"]
