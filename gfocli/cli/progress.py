"""The progress bar of ``gfo run`` and ``gfo check feasibility`` on stderr, and its ETA."""

from __future__ import annotations

import collections
import sys
import time
from typing import Any

import click


class Eta:
    """Time left, from the rate over a moving window of the last steps; None until it means something
    (at least ``min_steps`` steps over at least ``min_seconds``), so the first steps (the robot model,
    the compilation, a cold cache) do not make a 44-minute estimate of a 20-second run."""

    def __init__(self, total: int, window: float = 5.0, min_steps: int = 10, min_seconds: float = 1.0):
        self.total = total
        self.window = window
        self.min_steps = min_steps
        self.min_seconds = min_seconds
        self._marks: collections.deque[tuple[float, int]] = collections.deque()
        self._first: float | None = None

    def update(self, done: int, now: float | None = None) -> float | None:
        """Record ``done`` steps at ``now`` [s, monotonic]; return the seconds left or None."""
        now = time.monotonic() if now is None else now
        if self._first is None:
            self._first = now
        marks = self._marks
        marks.append((now, done))
        while len(marks) > 2 and now - marks[1][0] >= self.window:
            marks.popleft()
        (t0, k0), (t1, k1) = marks[0], marks[-1]
        if k1 - k0 < self.min_steps or t1 - t0 <= 0 or now - self._first < self.min_seconds:
            return None
        return max(0.0, (self.total - done) * (t1 - t0) / (k1 - k0))


def eta_text(seconds: float | None) -> str:
    """``", ETA 1:05"`` (``", ETA 1:02:05"`` from an hour), or ``""`` while there is no estimate."""
    if seconds is None:
        return ""
    s = int(round(seconds))
    return f", ETA {s // 3600:d}:{s // 60 % 60:02d}:{s % 60:02d}" if s >= 3600 else f", ETA {s // 60:d}:{s % 60:02d}"


class Progress:
    """A progress bar on stderr, only when stderr is a terminal and not quiet; its ETA is :class:`Eta`'s."""

    def __init__(self, enabled: bool, label: str):
        self.enabled = enabled and sys.stderr.isatty()
        self.label = label
        self._bar: Any = None
        self._eta: Eta | None = None
        self._done = 0

    def start(self, total: int) -> None:
        """Show the bar for ``total`` steps (not when disabled, or for no steps)."""
        if not self.enabled or total <= 0:
            return
        self._eta = Eta(total)
        self._done = 0
        self._bar = click.progressbar(
            length=total, label=self.label, file=sys.stderr, show_pos=True, show_eta=False,
            item_show_func=lambda item: None if item is None else item,
        )
        self._bar.__enter__()

    def step(self, t: float, done: int | None = None) -> None:
        """One step done, at time ``t`` [s] of the trajectory; ``done``: the steps done so far (a run's
        blocks report once for many steps), else one more than before."""
        if self._bar is not None and self._eta is not None:
            new = self._done + 1 if done is None else max(self._done, int(done))
            if new == self._done:
                return
            step, self._done = new - self._done, new
            left = self._eta.update(self._done)
            self._bar.update(step, current_item=f"t = {t:.3f} s{eta_text(left)}")

    def finish(self) -> None:
        """Close the bar (it stays on screen)."""
        if self._bar is not None:
            bar, self._bar = self._bar, None
            bar.__exit__(None, None, None)


__all__ = ["Eta", "Progress"]
