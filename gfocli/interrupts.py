"""The one SIGINT/SIGTERM policy of gfocli: Ctrl-C and ``kill`` stop a run, a check or a sweep the same way.

While an :func:`interruptible` block is open, SIGINT and SIGTERM raise :class:`KeyboardInterrupt` once,
where the main thread is; every later signal is ignored until the outermost block ends, so that a second
Ctrl-C cannot cut short the saving of what the first one stopped. A :func:`deferred` block (a step's
write, a flush of the results file) holds a signal until it ends: the results writer must not be cut in
the middle of a flush, which would write a half-reset buffer on close, so the interrupt lands between two
steps.

Blocks nest and share one state (signal handlers are the process's): the CLI opens one around each
command, and :func:`gfocli.run.run`, :func:`gfocli.analysis.check.check_feasibility` and
:func:`gfocli.sweep.runner.run_sweep` open their own, so that a library user gets what ``gfo`` does. A
process on its way out after an interruption calls :func:`ignore_interrupts` and exits with
:data:`EXIT_INTERRUPTED`.

Python delivers signals to the main thread only: in any other thread (a Dask worker's task, a test's
runner thread) the blocks do nothing.
"""

from __future__ import annotations

import signal
import threading
from types import FrameType
from typing import Any

#: exit code of an interrupted command (128 + SIGINT), as shells report it
EXIT_INTERRUPTED = 130

#: the signals that interrupt
SIGNALS = (signal.SIGINT, signal.SIGTERM)


class _State:
    """What the open blocks share (one per process).

    Args:
        depth: open :func:`interruptible` blocks.
        holding: open :func:`deferred` blocks.
        pending: the signal held by a deferred block, None when none came.
        fired: a signal came in the outermost block: every further one is ignored.
        previous: the handlers the outermost block replaced.
    """

    def __init__(self) -> None:
        self.depth = 0
        self.holding = 0
        self.pending: int | None = None
        self.fired = False
        self.previous: dict[int, Any] = {}

    def fire(self, signum: int) -> None:
        self.fired = True
        raise KeyboardInterrupt(f"signal {signum}")


_STATE = _State()


def _in_main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def _handler(signum: int, frame: FrameType | None) -> None:
    if _STATE.fired:
        return  # a second Ctrl-C must not cut short the saving of what the first one stopped
    if _STATE.holding:
        _STATE.pending = signum
    else:
        _STATE.fire(signum)


class _Interruptible:
    """The context of :func:`interruptible`."""

    __slots__ = ("_active",)

    def __init__(self) -> None:
        self._active = False

    def __enter__(self) -> None:
        self._active = _in_main_thread()
        if not self._active:
            return
        if _STATE.depth == 0:
            _STATE.fired, _STATE.pending = False, None
            _STATE.previous = {s: signal.signal(s, _handler) for s in SIGNALS}
        _STATE.depth += 1

    def __exit__(self, *exc: object) -> None:
        if not self._active:
            return
        _STATE.depth -= 1
        if _STATE.depth == 0:
            for s, old in _STATE.previous.items():
                if signal.getsignal(s) is _handler:  # not after ignore_interrupts: the process is leaving
                    signal.signal(s, old)
            _STATE.previous = {}


class _Deferred:
    """The context of :func:`deferred` (a class, not a generator: a run enters one a step)."""

    __slots__ = ("_active", "_raise")

    def __init__(self, raise_pending: bool):
        self._raise = raise_pending
        self._active = False

    def __enter__(self) -> None:
        self._active = _in_main_thread()
        if self._active:
            _STATE.holding += 1

    def __exit__(self, exc_type: type[BaseException] | None, *exc: object) -> None:
        if not self._active:
            return
        _STATE.holding -= 1
        if _STATE.holding or _STATE.pending is None:
            return
        signum, _STATE.pending = _STATE.pending, None
        # the block's own exception goes on as it is; a signal held during a clean block is raised now
        if self._raise and exc_type is None:
            _STATE.fire(signum)
        _STATE.fired = True  # held and not raised: later signals are ignored, as after an interruption


def interruptible() -> _Interruptible:
    """A block in which SIGINT and SIGTERM raise :class:`KeyboardInterrupt` once (module docstring); in a
    block already open, it joins it."""
    return _Interruptible()


def deferred(raise_pending: bool = True) -> _Deferred:
    """A block that holds SIGINT and SIGTERM until it ends; then :class:`KeyboardInterrupt` if one came
    (and ``raise_pending``, and the block ended without an exception of its own)."""
    return _Deferred(raise_pending)


def ignore_interrupts() -> None:
    """SIGINT and SIGTERM ignored from now on (main thread only), for a process on its way out after an
    interruption: a second signal must not kill it (Python resets its own handlers to the default at
    exit, which a late second Ctrl-C would die of, rc -2); the exit code stays 130."""
    if _in_main_thread():
        for s in SIGNALS:
            signal.signal(s, signal.SIG_IGN)


__all__ = ["EXIT_INTERRUPTED", "SIGNALS", "deferred", "ignore_interrupts", "interruptible"]
