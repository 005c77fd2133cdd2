"""The ``gfo`` command line: a thin click layer over the pipeline (:mod:`gfocli.run`,
:mod:`gfocli.analysis.check`, :mod:`gfocli.sweep`, :mod:`gfocli.bench`) and :mod:`gfocli.report`.

Exit codes: 0 success; 1 some step infeasible or not converged (``run``) or not feasible (``check``);
2 bad input (any :class:`~gfocli.exceptions.GfoError`, click's usage errors, an output that cannot be
written); 3 internal error; 130 interrupted (Ctrl-C, SIGTERM); 141 the reader of stdout or stderr went
away (``gfo report X.h5 | head -1``: a quiet exit, as of any Unix tool). Errors are one line on stderr; ``--debug``
shows the traceback.

Conventions every command follows (``docs/cli.md``), so that a new command gets them by being added to
the group: ``-q/-v/--debug`` before or after the subcommand (:class:`~gfocli.cli.group.GfoGroup` adds
them to every subcommand); a command that prints a result takes ``--json``
(:data:`~gfocli.cli.common.json_option`) and prints one JSON document with
:func:`~gfocli.cli.common.echo_json`; a command that writes takes ``-o/--output``.

One module per command group: :mod:`.run`, :mod:`.check`, :mod:`.scenario`, :mod:`.sweep`, :mod:`.bench`,
:mod:`.results` (``report``, ``export``, ``view``); what they share in :mod:`.common`, :mod:`.progress` and
:mod:`.group` (the error, warning and interrupt policy). Nothing heavy is imported here: ``gfo --help``
and ``import gfocli.cli`` load click and the standard library only.
"""

from __future__ import annotations

import os
import sys

import click

from . import bench, check, results, run, scenario, sweep
from .common import (
    EXIT_BAD_INPUT,
    EXIT_INTERNAL,
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_OUTPUT_CLOSED,
    EXIT_STEPS_FAILED,
    GlobalOptions,
    done_and_closed,
)
from .group import GfoGroup, silence_closed_output


def _version(ctx: click.Context, value: bool) -> None:
    """``gfo --version`` (the version is looked up only then)."""
    if not value or ctx.resilient_parsing:
        return
    from .. import __version__

    click.echo(f"gfo {__version__}")
    ctx.exit()


@click.group(
    cls=GfoGroup,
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
    ctx.obj = GlobalOptions(verbose=verbose, quiet=quiet, debug=debug)


for command in (run.run, check.check, scenario.scenario, sweep.sweep, bench.bench, results.report, results.export,
                results.view):
    cli.add_command(command)


def main() -> None:
    """Console-script entry point (``gfo``).

    After ``gfo run`` (results file closed, lock released, summary printed) the process ends with
    ``os._exit`` once stdout and stderr are flushed: the interpreter's teardown of numba, llvmlite and
    pinocchio costs about 0.2 s and does nothing a finished run needs. Any other command, an error, or an
    interruption exits the normal way.

    What is still buffered for stdout is flushed here, not by the interpreter's exit: when the reader went
    away (``gfo report X.h5 | head -1``) the exit is quiet, with :data:`EXIT_OUTPUT_CLOSED` (141).
    """
    try:
        cli(prog_name="gfo")
    except SystemExit as done:
        if not _flushed():
            silence_closed_output()
            raise SystemExit(EXIT_OUTPUT_CLOSED) from None
        if not done_and_closed() or not isinstance(done.code, int | None):
            raise
        os._exit(done.code or 0)


def _flushed() -> bool:
    """stdout and stderr flushed; False when one is a closed pipe."""
    closed = False
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except BrokenPipeError:
            closed = True
        except (OSError, ValueError):  # a stream closed by the program: nothing left to say
            pass
    return not closed


__all__ = [
    "EXIT_BAD_INPUT", "EXIT_INTERNAL", "EXIT_INTERRUPTED", "EXIT_OK", "EXIT_OUTPUT_CLOSED", "EXIT_STEPS_FAILED",
    "cli", "main",
]
