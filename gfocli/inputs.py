"""What a run or a check starts from: the scenario (with ``--set`` overrides), its per-step problem builder,
the solver settings with the CLI's overrides, and the files the scenario reads.

The run loop (:mod:`gfocli.run`), the feasibility check (:mod:`gfocli.analysis.check`), the ``--find``
search and the sweep all get their problems from :func:`make_builder`, looked up on this module when they
start: tests patch in a stand-in builder here.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

if TYPE_CHECKING:
    import numpy as np
    from numpy.typing import NDArray

    from .model.contacts import ContactSet
    from .model.problem import GraspProblem
    from .scenario import Scenario
    from .solvers import SolverSettings


class Builder(Protocol):
    """What a run or a check needs from :class:`gfocli.build.builder.ProblemBuilder` (tests pass stand-ins)."""

    @property
    def times(self) -> NDArray[np.float64]: ...

    @property
    def steps(self) -> int: ...

    @property
    def contact_set(self) -> ContactSet: ...

    @property
    def joint_names(self) -> tuple[str, ...]: ...

    def problem(self, k: int) -> GraspProblem: ...


def load_scenario(path: str | Path, overrides: Sequence[Any] = ()) -> Scenario:
    """Read and validate a scenario file (raises :class:`~gfocli.exceptions.ScenarioError`), with
    ``--set KEY=VALUE`` overrides applied before validation (:mod:`gfocli.scenario.overrides`)."""
    from .scenario import Scenario

    return Scenario.load(path, overrides)


def make_builder(scenario: Scenario) -> Builder:
    """The per-step problem builder of a scenario (loads the robot model: the slow part of building)."""
    from .build.builder import ProblemBuilder

    return ProblemBuilder(scenario)


def solver_settings(scenario: Scenario, **overrides: Any) -> SolverSettings:
    """The scenario's solver settings with the CLI's overrides (None: keep the scenario's value).

    An unset tolerance follows the method in force (``SolverSettings.tolerance``). Every override goes
    through the same type and range checks as the scenario's block (SolverError naming the option).
    """
    from .solvers.settings import FIELDS

    for name, value in overrides.items():
        if value is not None and name in FIELDS:
            FIELDS[name].check("--" + name.replace("_", "-"), value)
    return scenario.solver.updated(**overrides)


def scenario_inputs(scenario: Scenario) -> tuple[Path, ...]:
    """The files a run reads (scenario, trajectory, wrench table, URDF/MJCF, object mesh): never overwritten by it."""
    shape = getattr(scenario.object, "shape", None)
    files = [scenario.path, scenario.trajectory.file, scenario.wrench.table, *scenario.robot.files,
             getattr(shape, "file", None)]
    return tuple(Path(p) for p in files if p is not None and str(p) != "<scenario>")


def step_count(builder: Builder, steps: int | None) -> int:
    """Steps to process: the builder's, capped at ``steps`` (the first K)."""
    total = int(builder.steps)
    return total if steps is None else max(0, min(int(steps), total))


__all__ = ["Builder", "load_scenario", "make_builder", "scenario_inputs", "solver_settings", "step_count"]
