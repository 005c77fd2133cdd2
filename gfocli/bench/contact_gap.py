"""``gfo bench contacts``: the per-step cost of checking the contacts against the object's shape
(``contact/gap``, ``contact/normal_angle``, :mod:`gfocli.analysis.contact_gap`) against building the step's
problem and against the drift check, measured in one process as ratios."""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .case_studies import scenario_paths

#: steps per block, as the results writer hands them to the trackers (``flush_every_steps`` / 2 in a run)
BLOCK = 500


@dataclass(frozen=True)
class GapRow:
    """One case study.

    Args:
        scenario: ``n10`` or ``n6``; steps: steps measured; contacts: n; shape: the object's shape.
        build_us: building one step's problem (``ProblemBuilder.problem``, in order), best of ``repeat``
            [us/step].
        gap_us: the gap check of one step, in blocks of :data:`BLOCK` steps, best of ``repeat`` [us/step].
        drift_us: the drift check of one step, the same way [us/step].
        gap_ratio: gap_us / build_us; drift_ratio: drift_us / build_us.
        max_gap_mm: the largest |gap| over the steps [mm]; max_angle_deg: the largest normal angle [deg].
    """

    scenario: str
    steps: int
    contacts: int
    shape: str
    build_us: float
    gap_us: float
    drift_us: float
    gap_ratio: float
    drift_ratio: float
    max_gap_mm: float
    max_angle_deg: float


def gap_bench(scenarios: Sequence[str] = ("n10", "n6"), steps: int | None = None, repeat: int = 3,
              scenario_dir: Path | None = None) -> list[GapRow]:
    """Measure :class:`GapRow` of each case study over its first ``steps`` steps (all when None)."""
    from ..analysis.contact_gap import GapTracker
    from ..analysis.drift import DriftTracker
    from ..build.builder import ProblemBuilder
    from ..build.object_shape import ObjectGeometry
    from ..scenario import load_scenario

    rows = []
    for name, path in scenario_paths(scenarios, scenario_dir).items():
        sc = load_scenario(path)
        assert sc.object.shape is not None
        total = None
        build = np.inf
        G = None
        for _ in range(repeat):
            builder = ProblemBuilder(sc)
            total = builder.steps if steps is None else min(int(steps), builder.steps)
            t0 = time.perf_counter()
            problems = [builder.problem(k) for k in range(total)]
            build = min(build, time.perf_counter() - t0)
            G = np.stack([p.G for p in problems])
        assert G is not None and total is not None
        names, offsets, times = tuple(builder.contact_set.names), builder.contact_set.offsets, builder.times
        geometry = ObjectGeometry(sc.object.shape)
        best = {"gap": np.inf, "drift": np.inf}
        gap = angle = np.zeros((0, len(names)))
        for _ in range(repeat):
            for which in ("gap", "drift"):
                tracker = GapTracker(names, geometry, sc.contact_tolerance) if which == "gap" else DriftTracker(names)
                t0 = time.perf_counter()
                out = [tracker.update_block(times[s:s + BLOCK], G[s:s + BLOCK], offsets)
                       for s in range(0, total, BLOCK)]
                best[which] = min(best[which], time.perf_counter() - t0)
                if which == "gap":
                    gap = np.concatenate([o[0] for o in out])
                    angle = np.concatenate([o[1] for o in out])
        us = {k: v / total * 1e6 for k, v in best.items()}
        build_us = build / total * 1e6
        rows.append(GapRow(name, total, len(names), geometry.describe(), build_us, us["gap"], us["drift"],
                           us["gap"] / build_us, us["drift"] / build_us, float(np.abs(gap).max() * 1e3),
                           float(np.rad2deg(angle.max()))))
    return rows


def format_gap_table(rows: Sequence[GapRow]) -> str:
    """The rows as a text table."""
    head = (f"{'case':<5} {'steps':>6} {'n':>3}  {'build us':>9} {'gap us':>7} {'drift us':>8} {'gap/build':>9} "
            f"{'drift/build':>11} {'max |gap| mm':>12} {'max angle deg':>13}  shape")
    lines = [head]
    for r in rows:
        lines.append(f"{r.scenario:<5} {r.steps:>6} {r.contacts:>3}  {r.build_us:>9.1f} {r.gap_us:>7.2f} "
                     f"{r.drift_us:>8.2f} {r.gap_ratio:>9.3f} {r.drift_ratio:>11.3f} {r.max_gap_mm:>12.3g} "
                     f"{r.max_angle_deg:>13.3g}  {r.shape}")
    return "\n".join(lines)


__all__ = ["BLOCK", "GapRow", "format_gap_table", "gap_bench"]
