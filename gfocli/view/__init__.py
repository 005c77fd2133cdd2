"""``gfo view``: the grasp in 3D over the trajectory, as one self-contained offline HTML file.

:func:`view_results` draws a results file (its stored geometry, ``docs/results.md``);
:func:`view_scenario` one step of a scenario before any run. See ``docs/cli-view.md``.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from .html import render, write
from .scene import ViewScene, frame_indices, friction_use, from_results, from_scenario, torque_use


def view_results(path: str | Path, output: str | Path, every: int | None = None,
                 scenario: str | Path | None = None, force_scale: float | None = None) -> Path:
    """Write the view of a results file; returns the HTML file. ``force_scale`` [m/N]: one arrow scale for
    every hand (default: per hand, :mod:`.sizes`)."""
    scene = from_results(path, every, scenario)
    if force_scale is not None:
        scene = replace(scene, force_scale=force_scale)
    return write(scene, output)


def view_scenario(path: str | Path, output: str | Path, step: int | None = None,
                  time: float | None = None) -> Path:
    """Write the view of one step of a scenario (contact geometry, no forces); returns the HTML file."""
    return write(from_scenario(path, step, time), output)


__all__ = [
    "ViewScene", "frame_indices", "friction_use", "from_results", "from_scenario", "render", "torque_use",
    "view_results", "view_scenario", "write",
]
