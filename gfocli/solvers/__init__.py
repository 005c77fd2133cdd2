"""Solvers of one step: the paper's gradient flows (Euler, Dikin), its initial point, an exact Newton."""

from .sequence import SequenceSolver
from .settings import INITIAL_POINTS, METHODS, STEP_RULES, SolverSettings
from .solve import solve, solver_label
from .warmup import warm_up

__all__ = ["INITIAL_POINTS", "METHODS", "STEP_RULES", "SequenceSolver", "SolverSettings", "solve", "solver_label",
           "warm_up"]
