"""``gfo sweep``: run the variants of a sweep file (a grid of ``--set`` overrides) on Dask and tabulate them."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import click

from .common import EXIT_INTERRUPTED, EXIT_OK, EXIT_STEPS_FAILED, verbosity_of


@click.command(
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
    from ..sweep import load_sweep
    from ..sweep.runner import import_distributed, run_sweep

    verbosity = verbosity_of(ctx)
    if scheduler is not None and workers is not None:
        raise click.UsageError("--workers sizes the local cluster: it cannot be used with --scheduler")
    spec = load_sweep(sweep_file)
    import_distributed()  # the install hint before any work
    bar: list[Any] = []

    def on_cluster(dashboard: str, n: int) -> None:
        if verbosity >= 2:
            where = scheduler or "local cluster"
            board = dashboard or "none (pip install bokeh)"
            click.echo(f"dask: {where}, {n} workers, dashboard: {board}", err=True)

    def on_start(total: int) -> None:
        if verbosity >= 1 and sys.stderr.isatty():
            bar.append(click.progressbar(length=total, label=f"{spec.path.stem}: variants", file=sys.stderr,
                                         show_pos=True, show_eta=True))
            bar[0].__enter__()

    def on_row(row: dict[str, Any]) -> None:
        if bar:
            bar[0].update(1)
        if verbosity >= 2 and row.get("state") != "ran":
            click.echo(f"{row['variant']}: {row['state']}: {row.get('error') or ''}", err=True)

    try:
        outcome = run_sweep(spec, out_dir, scheduler=scheduler, workers=workers, on_start=on_start,
                            on_row=on_row, on_cluster=on_cluster)
    finally:
        if bar:
            bar[0].__exit__(None, None, None)
    if verbosity >= 1:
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


__all__ = ["sweep"]
