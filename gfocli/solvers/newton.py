"""An exact solver beyond the paper: damped Newton on Phi(c) subject to G c = h_e.

Phi is smooth and strictly convex on the feasible set; its Hessian in c is block-diagonal per contact
(closed form in Pauli coordinates) plus ``K diag(2 w_bT tau_r / tau_R^3) K^T`` from the torque barrier,
so a Newton step costs one (nm - 6)-square solve in the null space of G. Steps are damped by Armijo
backtracking (falling back to an exact line search) inside the
closed-form distance to the boundary; convergence is quadratic near the optimum.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg as sla

from ..cost import Cost
from ..problem import GraspProblem
from .base import Array, Iterate, kkt_residual
from .linesearch import backtracking_step, exact_step
from .settings import ROUNDING_TOL


def null_space(G: Array, rtol: float = 1e-12) -> Array:
    """Orthonormal basis Z (nm, nm - rank G) of ``G dc = 0``, from the SVD of G."""
    _, s, Vt = np.linalg.svd(G)
    rank = int(np.sum(s > rtol * max(float(s[0]), 1e-300)))
    return Vt[rank:].T


def newton_direction(cost: Cost, c: Array, Z: Array) -> tuple[Array, Array]:
    """Newton step ``dc = Z dy``, ``(Z^T H Z) dy = -Z^T g``, and the gradient g.

    The null-space form keeps the step exactly on ``G dc = 0`` and computes the reduced gradient
    ``Z^T g`` as a product: the range-space form ``-H^-1 (g + G^T nu)`` subtracts two vectors of the
    size of the load's multiplier, whose rounding swamps the step near the optimum when H is
    ill-conditioned (a soft-finger torsion barely constrained, a torque barrier near its limit).
    """
    g = cost.gradient(c)
    H = cost.hessian(c)
    gr = Z.T @ g
    Hr = Z.T @ H @ Z
    try:
        cho = sla.cho_factor(Hr, lower=True, check_finite=False)
        dy = -sla.cho_solve(cho, gr, check_finite=False)
    except (np.linalg.LinAlgError, sla.LinAlgError):
        dy = -np.linalg.lstsq(Hr, gr, rcond=None)[0]
    return Z @ dy, g


def newton(
    problem: GraspProblem,
    cost: Cost,
    c0: Array,
    tol: float = 1e-10,
    max_iter: int = 100,
    Z: Array | None = None,
) -> Iterate:
    """Damped Newton from a strictly feasible ``c0`` until the KKT residual is below tol."""
    Z = null_space(problem.G) if Z is None else Z
    c = np.array(c0, dtype=float)
    phi = cost.value(c)
    kkt = math.inf
    for k in range(max_iter + 1):
        d, g = newton_direction(cost, c, Z)
        kkt = kkt_residual(cost, c, g)
        if kkt <= tol:
            return Iterate(c, phi, kkt, k, True)
        if k == max_iter:
            break
        line = cost.line(c, d)
        a = backtracking_step(line, max_halvings=8)
        if a <= 0:
            # Armijo on values fails where the decrease is at the rounding of Phi or the direction is
            # long along a flat valley: the slope-based exact search still finds the minimiser
            a = exact_step(line, cap=1.0)
        if a <= 0:
            # no representable descent left: the optimum is reached to machine precision
            return Iterate(c, phi, kkt, k, kkt <= max(tol, ROUNDING_TOL), "no further descent")
        c = c + a * d
        phi = cost.value(c)
    return Iterate(c, phi, kkt, max_iter, False, "iteration cap reached")
