"""An exact solver beyond the paper: damped Newton on Phi(c) subject to G c = h_e.

Phi is smooth and strictly convex on the feasible set; its Hessian in c is block-diagonal per contact
(closed form in Pauli coordinates) plus ``K diag(2 w_bT tau_r / tau_R^3) K^T`` from the torque barrier,
so a Newton step costs one (nm + 6) KKT solve. Steps are damped by Armijo backtracking inside the
closed-form distance to the boundary; convergence is quadratic near the optimum.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg as sla

from ..cost import Cost
from ..problem import GraspProblem
from .base import Array, Iterate, kkt_residual
from .linesearch import backtracking_step
from .projection import psd_solve
from .settings import ROUNDING_TOL


def newton_direction(problem: GraspProblem, cost: Cost, c: Array) -> tuple[Array, Array]:
    """Newton step ``dc`` with ``G dc = 0`` and the gradient: ``dc = -H^-1 (g + G^T nu)``."""
    g = cost.gradient(c)
    H = cost.hessian(c)
    G = problem.G
    try:
        cho = sla.cho_factor(H, lower=True, check_finite=False)
        HinvGt = sla.cho_solve(cho, G.T, check_finite=False)
        Hinvg = sla.cho_solve(cho, g, check_finite=False)
        nu = psd_solve(G @ HinvGt, -G @ Hinvg)
        d = -(Hinvg + HinvGt @ nu)
    except (np.linalg.LinAlgError, sla.LinAlgError):
        n = H.shape[0]
        KKT = np.block([[H, G.T], [G, np.zeros((6, 6))]])
        sol = np.linalg.lstsq(KKT, np.concatenate([-g, np.zeros(6)]), rcond=None)[0]
        d = sol[:n]
    return d, g


def newton(
    problem: GraspProblem,
    cost: Cost,
    c0: Array,
    tol: float = 1e-10,
    max_iter: int = 100,
    G_pinv: Array | None = None,
) -> Iterate:
    """Damped Newton from a strictly feasible ``c0`` until the KKT residual is below tol.

    Each direction is projected onto ``G dc = 0`` once more with ``G^+``: near the optimum the gradient is
    dominated by ``G^T nu`` (the load), so a rounding-level balance error in the direction, times the
    large multiplier, would otherwise swamp the true slope and stop the line search early.
    """
    G_pinv = np.linalg.pinv(problem.G) if G_pinv is None else G_pinv
    c = np.array(c0, dtype=float)
    phi = cost.value(c)
    kkt = math.inf
    for k in range(max_iter + 1):
        d, g = newton_direction(problem, cost, c)
        d -= G_pinv @ (problem.G @ d)
        kkt = kkt_residual(cost, c, g)
        if kkt <= tol:
            return Iterate(c, phi, kkt, k, True)
        if k == max_iter:
            break
        a = backtracking_step(cost.line(c, d))
        if a <= 0:
            # no representable descent left: the optimum is reached to machine precision
            return Iterate(c, phi, kkt, k, kkt <= max(tol, ROUNDING_TOL), "no further descent")
        c = c + a * d
        phi = cost.value(c)
    return Iterate(c, phi, kkt, max_iter, False, "iteration cap reached")
