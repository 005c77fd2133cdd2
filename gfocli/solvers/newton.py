"""An exact solver beyond the paper: damped Newton on Phi(c) subject to G c = h_e, on the structure.

Phi is smooth and strictly convex on the feasible set; its Hessian in c is block diagonal by cluster
(contacts that share an active torque-limited joint: a finger, or a hand) with closed-form 2x2 cone
blocks, plus ``K_C diag(2 w_bT tau_r / tau_R^3) K_C^T`` from the torque barrier. An iteration factors each
cluster block once and eliminates the six balance rows with a 6 x 6 Schur complement, so it costs time
linear in the number of contacts; it stops on the Newton decrement, which the factorisation gives for
free. Steps are damped by Armijo backtracking (falling back to an exact line search) inside the
closed-form distance to the boundary; convergence is quadratic near the optimum. The arithmetic is the
compiled :func:`gfocli.solvers.kernels.newton.newton`.
"""

from __future__ import annotations

import numpy as np

from ..model.problem import GraspProblem
from . import kernels
from .base import Array, Iterate
from .settings import ROUNDING_TOL
from .workspace import Workspace


def newton(
    problem: GraspProblem,
    c0: Array,
    tol: float = 1e-10,
    max_iter: int = 100,
    workspace: Workspace | None = None,
) -> Iterate:
    """Damped Newton from a strictly feasible ``c0`` until ``lambda / sqrt(|Phi|) <= tol``.

    ``lambda`` is the Newton decrement (``lambda^2 / 2`` estimates ``Phi - Phi*``); the ratio, stored as
    the step's ``kkt_residual``, is dimensionless. ``workspace`` carries the structure and the balance
    multiplier between consecutive steps.
    """
    ws = workspace if workspace is not None else Workspace()
    st = ws.structure_for(problem)
    c = np.array(c0, dtype=float)
    nu = ws.nu.copy()
    ints, floats = st.packed
    status, iters, phi, kkt = kernels.newton_packed(
        c, nu, problem.G, problem.h_e, problem.J, problem.tau_e, problem.tau_L, problem.tau_H, ints, floats,
        float(tol), ROUNDING_TOL, int(max_iter),
    )
    converged = status == kernels.CONVERGED
    if converged:
        ws.nu = nu
    return Iterate(c, float(phi), float(kkt), int(iters), converged, kernels.MESSAGES[status],
                   numerical_error=status == kernels.NUMERICAL)
