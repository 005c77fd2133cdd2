"""The ``gfo`` group's policy, once for every subcommand: errors become one line on stderr and an exit code,
Python warnings are held back until the command is through, SIGINT and SIGTERM interrupt it once
(:mod:`gfocli.interrupts`), and every subcommand takes ``-q/-v/--debug``.
"""

from __future__ import annotations

import errno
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


def _show_warnings(caught: list[warnings.WarningMessage]) -> None:
    seen: set[str] = set()
    for w in caught:
        text = f"gfo: warning: {w.category.__name__}: {one_line(w.message)}"  # type: ignore[arg-type]
        if text not in seen:
            seen.add(text)
            click.echo(text, err=True)


def _internal(err: BaseException) -> None:
    click.echo(
        f"gfo: internal error: {type(err).__name__}: {one_line(err)}; run with --debug for the traceback",
        err=True,
    )


class GfoGroup(click.Group):
    """The top-level group: turns errors into one line on stderr and an exit code (once, for every
    subcommand), and gives every subcommand the options ``-q/-v/--debug``. The subgroups (``gfo check``,
    ``gfo bench``) are GfoGroups too, so their commands get them as well."""

    group_class = type  # subgroups (``gfo check``, ``gfo bench``) are GfoGroups too

    def add_command(self, cmd: click.Command, name: str | None = None) -> None:
        have = {opt for p in cmd.params for opt in getattr(p, "opts", ())}
        cmd.params.extend(o for o in _global_options() if not have.intersection(o.opts))
        super().add_command(cmd, name)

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
            click.echo(f"gfo: error: {one_line(err)}", err=True)
            ctx.exit(EXIT_BAD_INPUT)
        except OSError as err:
            if global_options(ctx).debug or ctx.params.get("debug"):
                raise
            if err.errno in _PATH_ERRNOS and err.filename:  # a path the user gave or can fix
                click.echo(f"gfo: error: {err.filename}: {err.strerror or one_line(err)}", err=True)
                ctx.exit(EXIT_BAD_INPUT)
            _internal(err)
            ctx.exit(EXIT_INTERNAL)
        except KeyboardInterrupt:
            ignore_interrupts()
            if global_options(ctx).debug or ctx.params.get("debug"):
                raise
            click.echo("gfo: interrupted", err=True)
            ctx.exit(EXIT_INTERRUPTED)
        except Exception as err:
            if global_options(ctx).debug or ctx.params.get("debug"):
                raise
            _internal(err)
            ctx.exit(EXIT_INTERNAL)


__all__ = ["GfoGroup"]
