"""Runs of consecutive time steps, as summaries print them: ``infeasible at t = 0.42-0.57, 0.9 s``."""

from __future__ import annotations

from collections.abc import Sequence


def index_ranges(indices: Sequence[int]) -> list[tuple[int, int]]:
    """Runs of consecutive step indices, ``[0, 1, 2, 5, 7, 8] -> [(0, 2), (5, 5), (7, 8)]``."""
    out: list[tuple[int, int]] = []
    for k in sorted(int(i) for i in indices):
        if out and k == out[-1][1] + 1:
            out[-1] = (out[-1][0], k)
        else:
            out.append((k, k))
    return out


def time_ranges(times: Sequence[float], indices: Sequence[int]) -> list[tuple[float, float]]:
    """Time intervals ``(t_first, t_last)`` [s] of the runs of consecutive steps in ``indices`` (``times``:
    the time of every step [s], a sequence or an array)."""
    return [(float(times[a]), float(times[b])) for a, b in index_ranges(indices)]


def format_ranges(ranges: Sequence[tuple[float, float]], limit: int = 8) -> str:
    """``t = 0.1-0.35, 0.8 s`` style text; at most ``limit`` ranges, then ``(+N more)``."""
    parts = [f"{a:.4g}" if a == b else f"{a:.4g}-{b:.4g}" for a, b in ranges[:limit]]
    text = ", ".join(parts) + " s"
    if len(ranges) > limit:
        text += f" (+{len(ranges) - limit} more ranges)"
    return text


__all__ = ["format_ranges", "index_ranges", "time_ranges"]
