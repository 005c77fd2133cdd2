"""The ``gfo`` group's policy, once for every subcommand: errors become one line on stderr and an exit code,
Python warnings are held back until the command is through, SIGINT and SIGTERM interrupt it once
(:mod:`gfocli.interrupts`), and every subcommand takes ``-q/-v/--debug``.
"""

from __future__ import annotations

import errno
import os
import sys
import warnings
from typing import Any

import click

from ..exceptions import GfoError
from ..interrupts import ignore_interrupts, interruptible
from ..text import one_line
from .common import (
    EXIT_BAD_INPUT,
    EXIT_INTERNAL,
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_OUTPUT_CLOSED,
    EXIT_STEPS_FAILED,
    GlobalOptions,
    global_options,
)

#: errno values of an output (or input) path the user can fix: exit 2 with one line, not an internal error
_PATH_ERRNOS = {
    errno.EACCES, errno.EPERM, errno.EROFS, errno.ENOSPC, errno.ENOENT, errno.ENOTDIR, errno.EISDIR,
    errno.EEXIST, errno.EDQUOT, errno.ENAMETOOLONG,
}


def _global_option(ctx: click.Context, param: click.Parameter, value: Any) -> None:
    """Callback of ``-q/-v/--debug`` on a subcommand: adds to the group's settings."""
    options = ctx.find_object(GlobalOptions)
    if options is None:
        options = ctx.ensure_object(GlobalOptions)
    if param.name == "verbose":
        options.verbose += int(value or 0)
    elif param.name == "quiet":
        options.quiet |= bool(value)
    elif param.name == "debug":
        options.debug |= bool(value)


def _global_options() -> list[click.Option]:
    """``-v``, ``-q``, ``--debug`` as options of a subcommand (same meaning as on ``gfo`` itself)."""
    kw: dict[str, Any] = {"expose_value": False, "callback": _global_option}
    return [
        click.Option(["-v", "--verbose"], count=True, help="More output (repeat for more).", **kw),
        click.Option(["-q", "--quiet"], is_flag=True, help="No progress bar and no summary; errors only.", **kw),
        click.Option(["--debug"], is_flag=True, help="Show the full traceback of an error.", **kw),
    ]


def silence_closed_output() -> None:
    """After a write to a closed pipe (``gfo report X.h5 | head -1``): what stdout and stderr still hold is
    flushed where it can be, then both are pointed at /dev/null, so that nothing more is written and the
    interpreter's own flush at exit does not fail again ("Exception ignored ... BrokenPipeError"): the
    standard recipe of the Python documentation (``signal``, "Note on SIGPIPE"). Streams that are no
    files (click's test runner) are left as they are."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        for stream in (sys.stdout, sys.stderr):
            try:
                os.dup2(devnull, stream.fileno())
            except (AttributeError, OSError, ValueError):
                pass
    finally:
        os.close(devnull)


def _say(text: str) -> None:
    """One line on stderr; when stderr is a closed pipe, nothing (the exit code still says it)."""
    try:
        click.echo(text, err=True)
    except BrokenPipeError:
        silence_closed_output()


def _show_warnings(caught: list[warnings.WarningMessage]) -> None:
    seen: set[str] = set()
    for w in caught:
        text = f"gfo: warning: {w.category.__name__}: {one_line(w.message)}"  # type: ignore[arg-type]
        if text not in seen:
            seen.add(text)
            _say(text)


def _internal(err: BaseException) -> None:
    _say(f"gfo: internal error: {type(err).__name__}: {one_line(err)}; run with --debug for the traceback")


class GfoGroup(click.Group):
    """The top-level group: turns errors into one line on stderr and an exit code (once, for every
    subcommand), and gives every subcommand the options ``-q/-v/--debug``. The subgroups (``gfo check``,
    ``gfo bench``) are GfoGroups too, so their commands get them as well."""

    group_class = type  # subgroups (``gfo check``, ``gfo bench``) are GfoGroups too

    def add_command(self, cmd: click.Command, name: str | None = None) -> None:
        have = {opt for p in cmd.params for opt in getattr(p, "opts", ())}
        cmd.params.extend(o for o in _global_options() if not have.intersection(o.opts))
        super().add_command(cmd, name)

    def parse_args(self, ctx: click.Context, args: list[str]) -> list[str]:
        try:  # ``gfo --help | head -1``: the help is written while the arguments are parsed
            return super().parse_args(ctx, args)
        except BrokenPipeError:
            silence_closed_output()
            ctx.exit(EXIT_OUTPUT_CLOSED)

    def invoke(self, ctx: click.Context) -> Any:
        # Python warnings (numpy, scipy, h5py) are held back: after a bad input the error line says
        # what is wrong and they are dropped; after a command that went through they are shown once each
        with warnings.catch_warnings(record=True) as caught, interruptible():
            try:
                result = self._invoke(ctx)
            except BaseException as err:
                if isinstance(err, click.exceptions.Exit) and err.exit_code in (EXIT_OK, EXIT_STEPS_FAILED):
                    _show_warnings(caught)
                if isinstance(err, click.exceptions.Exit) and err.exit_code == EXIT_INTERRUPTED:
                    ignore_interrupts()  # exit 130, whatever signal comes next
                raise
        _show_warnings(caught)
        return result

    def _invoke(self, ctx: click.Context) -> Any:
        try:
            return super().invoke(ctx)
        except (click.exceptions.Exit, click.exceptions.Abort, click.ClickException):
            raise
        except GfoError as err:
            if global_options(ctx).debug or ctx.params.get("debug"):
                raise
            _say(f"gfo: error: {one_line(err)}")
            ctx.exit(EXIT_BAD_INPUT)
        except BrokenPipeError:
            # the reader of stdout or stderr went away (``| head``): a quiet exit, as of any Unix tool
            silence_closed_output()
            ctx.exit(EXIT_OUTPUT_CLOSED)
        except OSError as err:
            if global_options(ctx).debug or ctx.params.get("debug"):
                raise
            if err.errno in _PATH_ERRNOS and err.filename:  # a path the user gave or can fix
                _say(f"gfo: error: {err.filename}: {err.strerror or one_line(err)}")
                ctx.exit(EXIT_BAD_INPUT)
            _internal(err)
            ctx.exit(EXIT_INTERNAL)
        except KeyboardInterrupt:
            ignore_interrupts()
            if global_options(ctx).debug or ctx.params.get("debug"):
                raise
            _say("gfo: interrupted")
            ctx.exit(EXIT_INTERRUPTED)
        except Exception as err:
            if global_options(ctx).debug or ctx.params.get("debug"):
                raise
            _internal(err)
            ctx.exit(EXIT_INTERNAL)


__all__ = ["GfoGroup", "silence_closed_output"]
