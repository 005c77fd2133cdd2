"""Compile, or load from numba's on-disk cache, the kernels a run uses, before its first step."""

from __future__ import annotations

import numpy as np

from ..model.contacts import ContactSet
from ..model.grasp import grasp_matrix
from ..model.problem import GraspProblem
from .sequence import SequenceSolver
from .settings import SolverSettings


def warm_up(method: str = "newton") -> None:
    """Compile, or load from numba's on-disk cache, the kernels a run uses, on a two-finger pinch: a cold
    step (phase I, then the optimiser) and a warm one. ``gfo run`` calls it during start-up, so that the
    first step's solve time is the step's and not the compiler's."""
    if method not in ("newton", "gradient-flow"):
        return
    cs = ContactSet(("pcwf", "pcwf"), np.array([0.5, 0.5]), np.array([0.01, 0.01]))
    x, z = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])
    # contact frames with z along the inward normals +x (left finger) and -x (right finger)
    R_left = np.column_stack([z, np.cross(x, z), x])
    R_right = np.column_stack([z, np.cross(-x, z), -x])
    G = grasp_matrix(cs, np.array([[-0.04, 0.0, 0.0], [0.04, 0.0, 0.0]]), np.stack([R_left, R_right]))
    J = np.zeros((cs.nm, 2))
    J[2, 0] = J[5, 1] = 0.05
    problem = GraspProblem(cs, G, J, np.array([0.0, 0.0, 4.9, 0.0, 0.0, 0.0]), np.zeros(2), -np.ones(2),
                           np.ones(2))
    seq = SequenceSolver(SolverSettings(method=method))
    for _ in range(2):
        seq.solve(problem)
