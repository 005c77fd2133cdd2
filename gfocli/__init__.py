"""gfocli: grasping force optimisation for multi-arm robots with multifingered hands.

Implements Lippiello, Siciliano, Villani, "A Grasping Force Optimization Algorithm for Multiarm Robots
With Multifingered Hands", IEEE T-RO 29(1), 2013, and goes beyond it (an exact Newton solver, an exact
feasibility margin).

The public Python API (docs/python-api.md): :func:`open_results` (read a results file);
:class:`GraspOptimizer`, :class:`Solution`, :func:`problem_from_scenario` (the optimiser in a control loop);
:func:`solve_trajectory`, :class:`TrajectorySolution` (a whole trajectory from stacked arrays); and the
types they take (:class:`ContactSet`, :class:`Weights`, :class:`GraspProblem`, :class:`SolverSettings`).
Everything but :func:`open_results` is imported on first use, so ``import gfocli`` stays light (no NumPy
until a name needs it).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .api.optimizer import GraspOptimizer
    from .api.scenario_problem import RobotState, ScenarioProblems, problem_from_scenario
    from .api.solution import Solution
    from .api.trajectory import TrajectorySolution, solve_trajectory
    from .model.contacts import ContactSet
    from .model.problem import GraspProblem, Weights
    from .results import ResultsFile
    from .solvers.settings import SolverSettings

__all__ = [
    "ContactSet", "GraspOptimizer", "GraspProblem", "RobotState", "ScenarioProblems", "Solution",
    "SolverSettings", "TrajectorySolution", "Weights", "__version__", "open_results", "problem_from_scenario",
    "solve_trajectory",
]

#: the lazily imported public names: name -> module (relative to this package)
_LAZY = {
    "GraspOptimizer": ".api.optimizer",
    "Solution": ".api.solution",
    "ScenarioProblems": ".api.scenario_problem",
    "RobotState": ".api.scenario_problem",
    "problem_from_scenario": ".api.scenario_problem",
    "TrajectorySolution": ".api.trajectory",
    "solve_trajectory": ".api.trajectory",
    "ContactSet": ".model.contacts",
    "GraspProblem": ".model.problem",
    "Weights": ".model.problem",
    "SolverSettings": ".solvers.settings",
}


def __getattr__(name: str) -> Any:
    """The public names of :data:`_LAZY` and ``__version__``, looked up on first use (NumPy, the solver
    and importlib.metadata cost start-up time ``gfo --help`` does not need)."""
    module = _LAZY.get(name)
    if module is not None:
        from importlib import import_module

        value = getattr(import_module(module, __name__), name)
        globals()[name] = value
        return value
    if name != "__version__":
        raise AttributeError(f"module 'gfocli' has no attribute {name!r}")
    from importlib.metadata import PackageNotFoundError, version

    try:
        value = version("gfocli")
    except PackageNotFoundError:  # running from a source tree that was not installed
        value = "0.1.0"
    globals()["__version__"] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


def open_results(path: Any) -> ResultsFile:
    """Open a results file for reading: ``gfocli.open_results("run.h5").to_xarray()``.

    The same as :func:`gfocli.results.open_results` (a context manager; see ``docs/python-api.md``). h5py
    and the results module are imported on the first call, so ``import gfocli`` stays light.
    """
    from .results import open_results as _open

    return _open(path)
