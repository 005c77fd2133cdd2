"""What every ``gfo`` command shares: the exit codes, the global options' settings, ``--json``, the scenario
argument and ``--set``, and the solver choices (read lazily).

Nothing heavy is imported here: ``gfo --help`` and the commands that solve nothing stay light.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import click

from ..interrupts import EXIT_INTERRUPTED
from ..text import json_text

EXIT_OK = 0
EXIT_STEPS_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_INTERNAL = 3
#: the reader of stdout (or stderr) went away (``gfo report X.h5 | head -1``): a quiet exit with 128 + SIGPIPE,
#: the status a shell reports for a Unix tool that a closed pipe stopped
EXIT_OUTPUT_CLOSED = 141


# -- the global options -------------------------------------------------------------------------------------
@dataclass
class GlobalOptions:
    """``-q/-v/--debug``; given before and after the subcommand, they add up."""

    verbose: int = 0
    quiet: bool = False
    debug: bool = False

    @property
    def verbosity(self) -> int:
        """0 quiet, 1 normal, 2+ verbose."""
        return 0 if self.quiet else 1 + self.verbose


def global_options(ctx: click.Context) -> GlobalOptions:
    """The global options of the command being run."""
    found = ctx.find_object(GlobalOptions)
    return found if found is not None else GlobalOptions()


def verbosity_of(ctx: click.Context) -> int:
    """0 quiet, 1 normal, 2+ verbose (:attr:`GlobalOptions.verbosity`)."""
    return global_options(ctx).verbosity


# -- --json ---------------------------------------------------------------------------------------------
#: ``--json`` of a command that prints a result: one JSON document on stdout instead of the text
json_option = click.option(
    "--json", "as_json", is_flag=True, help="Print the result as one JSON document on stdout (docs/cli.md)."
)


def echo_json(obj: Any) -> None:
    """Print one JSON document on stdout (the ``--json`` convention: non-finite numbers as null)."""
    click.echo(json_text(obj))


# -- the scenario and --set --------------------------------------------------------------------------------
SCENARIO = click.Path(path_type=Path)

set_option = click.option(
    "--set", "overrides", multiple=True, metavar="KEY=VALUE",
    help='Override a scenario key before validation (repeatable): contacts[*].mu=0.6, object.mass=0.8, '
    'torque_limits.joints[".*_thumb_j."]=0.4, steps=500 (docs/scenario.md, "Overrides").',
)


# -- solver choices, read on first use -------------------------------------------------------------------
class _SolverNames(Sequence[str]):
    """A tuple of :mod:`gfocli.solvers` names, read on first use: ``gfo --help`` and the commands that
    solve nothing do not import the solvers (and scipy.linalg with them)."""

    def __init__(self, name: str):
        self._name = name
        self._items: tuple[str, ...] | None = None

    def _load(self) -> tuple[str, ...]:
        if self._items is None:
            from .. import solvers

            self._items = tuple(getattr(solvers, self._name))
        return self._items

    def __getitem__(self, i: Any) -> Any:
        return self._load()[i]

    def __len__(self) -> int:
        return len(self._load())

    def __repr__(self) -> str:
        return repr(self._load())


class LazyChoice(click.Choice):
    """A :class:`click.Choice` over solver names, resolved when an option is parsed or shown."""

    def __init__(self, names: _SolverNames):
        super().__init__(())
        self._names = names

    @property  # type: ignore[override]
    def choices(self) -> tuple[str, ...]:
        return tuple(self._names)

    @choices.setter
    def choices(self, value: Any) -> None:  # click's __init__ sets it; the names are read lazily instead
        pass


#: solver methods, gradient-flow step rules and initial points (``gfocli.solvers.METHODS``, ...), read lazily
METHODS = _SolverNames("METHODS")
STEP_RULES = _SolverNames("STEP_RULES")
INITIAL_POINTS = _SolverNames("INITIAL_POINTS")


# -- the process's exit ------------------------------------------------------------------------------------
#: set by a command whose work is done and on disk (``gfo run``: the results file closed, its lock released):
#: :func:`gfocli.cli.main` may then end the process without the interpreter's teardown
_DONE_AND_CLOSED = False


def mark_done_and_closed() -> None:
    """Say that the command's work is done and on disk."""
    global _DONE_AND_CLOSED
    _DONE_AND_CLOSED = True


def done_and_closed() -> bool:
    """Whether :func:`mark_done_and_closed` was called."""
    return _DONE_AND_CLOSED


__all__ = [
    "EXIT_BAD_INPUT", "EXIT_INTERNAL", "EXIT_INTERRUPTED", "EXIT_OK", "EXIT_OUTPUT_CLOSED", "EXIT_STEPS_FAILED",
    "INITIAL_POINTS", "METHODS", "SCENARIO", "STEP_RULES", "GlobalOptions", "LazyChoice", "done_and_closed",
    "echo_json", "global_options", "json_option", "mark_done_and_closed", "set_option", "verbosity_of",
]
