"""The commands that read results files: ``gfo report`` (summaries, figures, an HTML report; or a sweep
folder's), ``gfo export`` (the per-step table as CSV or Parquet) and ``gfo view`` (the grasp in 3D, from a
results file or a scenario)."""

from __future__ import annotations

from pathlib import Path

import click

from .common import echo_json, json_option, verbosity_of

#: ``gfo report --format`` and ``gfo export --format`` (kept here: listing them imports nothing heavy)
FIGURE_FORMATS = ("png", "svg", "pdf")
EXPORT_FORMATS = ("csv", "parquet")


def default_report_dir(results_path: str | Path) -> Path:
    """Report folder next to the (first) results file: ``runs/x.h5`` -> ``runs/x-report/``."""
    p = Path(results_path)
    return p.with_name(f"{p.stem}-report")


# -- gfo report ------------------------------------------------------------------------------------------
@click.command(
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
    from ..results import open_results

    verbosity = verbosity_of(ctx)
    if len(results) == 1 and results[0].is_dir():
        from ..report.sweep import make_sweep_report

        if labels:
            raise click.UsageError("--label names results files; a sweep folder's variants are named already")
        made_sweep = make_sweep_report(results[0], out_dir)
        if verbosity >= 1:
            for fig in made_sweep.figures:
                click.echo(f"figure: {fig}")
            click.echo(f"report: {made_sweep.html}")
        return
    if labels and len(labels) != len(results):
        raise click.UsageError(f"got {len(labels)} --label for {len(results)} results files")
    for path in results:  # every file readable before any figure is drawn
        open_results(path).close()
    from ..report import format_summary, make_report

    out = out_dir if out_dir is not None else default_report_dir(results[0])
    # reading errors are ResultsFileError (naming the file and dataset); make_report turns the errors of
    # writing the figures and the page (a read-only folder, a full disk) into GfoError naming the output
    made = make_report(list(results), out, labels=list(labels) if labels else None, fmt=fmt)
    for warning in made.warnings:
        click.echo(f"gfo: warning: {warning}", err=True)
    if as_json:
        echo_json({"summaries": [s.to_dict() for s in made.summaries], "figures": made.figures,
                   "html": made.html, "notes": made.notes, "warnings": made.warnings})
    elif verbosity >= 1:
        for summary in made.summaries:
            click.echo(format_summary(summary))
            click.echo()
        for fig in made.figures:
            click.echo(f"figure: {fig}")
        for note in made.notes:
            click.echo(f"note: {note}")
        click.echo(f"report: {made.html}")


# -- gfo export ------------------------------------------------------------------------------------------
@click.command(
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
    from ..results import open_results
    from ..results.export import default_export_path, table_parts
    from ..results.export import export as export_table

    out = output if output is not None else default_export_path(results, fmt)
    with open_results(results) as r:
        path, rows, columns = export_table(r, out, fmt, force=force)
        partial = r.partial
        # what the table leaves out (G, J, the static data) must still be sound, or the user hears of it
        exported = {p.path for p in table_parts(r)}
        for warning in r.unreadable(skip=exported):
            click.echo(f"gfo: warning: {warning}; the table does not include it", err=True)
    if as_json:
        echo_json({"output": path, "format": fmt, "rows": rows, "columns": columns, "partial": partial})
    elif verbosity_of(ctx) >= 1:
        note = " (partial results)" if partial else ""
        click.echo(f"{results}: {rows} steps x {columns} columns -> {path}{note}")


# -- gfo view --------------------------------------------------------------------------------------------
@click.command(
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
@click.option("--force-scale", type=click.FloatRange(min=0.0, min_open=True), metavar="MM_PER_N",
              help="Results: one arrow length per newton [mm/N] for every hand [default: per hand, the "
              "longest arrow 0.6 of the hand's grasp size].")
@click.pass_context
def view(
    ctx: click.Context, source: Path, output: Path | None, every: int | None, step: int | None,
    time_: float | None, scenario_file: Path | None, force_scale: float | None,
) -> None:
    """Write the grasp of SOURCE in 3D as one self-contained HTML file (no network needed to open it).

    SOURCE is a results file (RESULTS.h5: the robot, the object, contact points, friction cones and force
    arrows over the trajectory, with play/pause and a time slider) or a scenario (SCENARIO.yaml: one step's
    contact geometry before any run, chosen with --step or --time).
    """
    from ..view import view_results, view_scenario
    from ..view.output import check_output, is_results_file

    results = is_results_file(source)
    if results and (step is not None or time_ is not None):
        raise click.UsageError("--step and --time are for a scenario; for a results file use --every")
    if not results and (every is not None or scenario_file is not None or force_scale is not None):
        raise click.UsageError(
            "--every, --scenario and --force-scale are for a results file; for a scenario use --step or --time")
    if step is not None and time_ is not None:
        raise click.UsageError("give --step or --time, not both")
    if output is None:
        tag = "" if results else (f"-t{time_:g}" if time_ is not None else f"-step{step or 0}")
        output = source.with_name(f"{source.stem}{tag}-view.html")
    check_output(output, source)
    if results:
        out = view_results(source, output, every=every, scenario=scenario_file,
                           force_scale=None if force_scale is None else force_scale / 1000.0)
    else:
        out = view_scenario(source, output, step=step, time=time_)
    if verbosity_of(ctx) >= 1:
        click.echo(f"view: {out} ({out.stat().st_size / 1e6:.1f} MB)")


__all__ = ["EXPORT_FORMATS", "FIGURE_FORMATS", "default_report_dir", "export", "report", "view"]
