"""What the benchmarks share: the two case studies (their scenario files and their problems, built once) and
the number cells of the tables they print."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ..model.problem import GraspProblem

#: the case studies: short name -> scenario file in the repository's ``scenarios/``
SCENARIOS = {"n10": "bottle-pouring-n10.yaml", "n6": "bottle-pouring-n6.yaml"}


def default_scenario_dir() -> Path:
    """The repository's ``scenarios/`` folder (beside the package)."""
    return Path(__file__).resolve().parents[2] / "scenarios"


def scenario_paths(names: Sequence[str], folder: Path | None = None) -> dict[str, Path]:
    """The scenario file of each case study in ``names`` (:data:`SCENARIOS`) in ``folder`` (default: the
    repository's); ValueError naming the first unknown one."""
    unknown = [name for name in names if name not in SCENARIOS]
    if unknown:
        raise ValueError(f"unknown case study {unknown[0]!r}; expected one of {', '.join(SCENARIOS)}")
    folder = folder or default_scenario_dir()
    return {name: folder / SCENARIOS[name] for name in names}


def build_problems(path: Path, steps: int | None) -> tuple[list[GraspProblem], str]:
    """The first ``steps`` problems of a scenario (all when None), built once; and the scenario's name."""
    from ..build.builder import ProblemBuilder
    from ..scenario import load_scenario

    scenario = load_scenario(path)
    builder = ProblemBuilder(scenario)
    total = builder.steps if steps is None else min(int(steps), builder.steps)
    return [builder.problem(k) for k in range(total)], scenario.name


def cell(x: float | None, fmt: str) -> str:
    """A table cell: ``x`` in ``fmt``, or ``-`` for None and non-finite numbers."""
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, fmt)


__all__ = ["SCENARIOS", "build_problems", "default_scenario_dir", "cell", "scenario_paths"]
