"""Initial-point iterative self-evaluation, Section VI-C (eqs. 29-33).

When the previous step's optimum ``c_{j-1}`` is not strictly feasible at step j, the paper walks from
step j-1 to step j through *virtual* problems: with ``gamma`` in (0, 1],

    c'_k = (I - G#_j G_j) c_k + gamma G#_j h_e,j + (1 - gamma) G#_{j-1} h_e,j-1,       (29)
    q'_k = gamma q_j + (1 - gamma) q_{j-1},   tau'_k = J(q'_k)^T c'_k + (virtual tau_e),   (30)-(31)

``gamma_k`` the largest value in ``(gamma_{k-1}, 1]`` keeping ``P(c'_k, tau'_k) > 0`` (32), then a
step of the flow at the virtual point (33); the walk ends when ``gamma = 1``. gfocli takes half of the
admissible increase of gamma (the largest value itself puts the virtual point on the boundary, from where
the inverse barrier's steps grow only like the distance to it and the walk crawls) and up to ten
optimiser steps per virtual point, until its KKT residual is below 1e-3. Here the virtual problem
interpolates the data of the two steps linearly (G, J, tau_e, h_e): the Jacobian at the interpolated
configuration ``J(q'_k)`` is replaced by the interpolation of the two Jacobians, which agrees to second
order in the step and needs no kinematics inside the solver. The virtual point ``c'`` is the previous
iterate moved onto the virtual balance ``G' c = h'`` by the pseudo-inverse (29).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..model.cost import Cost
from ..model.problem import GraspProblem
from .base import Array
from .gradient_flow import gradient_flow
from .newton import newton

#: fraction of the admissible gamma increase taken at each update of eq. (32)
BACKOFF = 0.5
#: optimiser steps at each virtual point, eq. (33)
STEPS_PER_GAMMA = 10
#: the optimiser at a virtual point stops once its KKT residual is below this (it need only move away
#: from the boundary, not converge)
VIRTUAL_TOL = 1e-3


@dataclass(frozen=True)
class SelfEvaluation:
    """Outcome: a strictly feasible ``c`` for step j (None when no gamma > 0 works), the steps taken and
    the gammas reached."""

    c: Array | None
    iterations: int
    gammas: tuple[float, ...]


def virtual_problem(previous: GraspProblem, current: GraspProblem, gamma: float) -> GraspProblem:
    """The data of steps j-1 and j mixed as ``gamma * current + (1 - gamma) * previous``."""
    g1 = 1.0 - gamma
    return replace(
        current,
        G=gamma * current.G + g1 * previous.G,
        J=gamma * current.J + g1 * previous.J,
        h_e=gamma * current.h_e + g1 * previous.h_e,
        tau_e=gamma * current.tau_e + g1 * previous.tau_e,
    )


def self_evaluate(
    current: GraspProblem,
    previous: GraspProblem,
    c_previous: Array,
    method: str = "gradient-flow",
    step_rule: str = "dikin",
    max_iter: int = 200,
    bisections: int = 30,
) -> SelfEvaluation:
    """Walk from ``c_previous`` (strictly feasible at ``previous``) to a strictly feasible point of
    ``current`` through the virtual problems of eqs. (29)-(33)."""
    if previous.G.shape != current.G.shape or previous.J.shape != current.J.shape:
        return SelfEvaluation(None, 0, ())
    gamma = 0.0
    c = np.asarray(c_previous, dtype=float)
    gammas: list[float] = []
    for k in range(max_iter):
        # eq. (32): the largest gamma in (gamma, 1] with P(c', tau') > 0
        virt = virtual_problem(previous, current, 1.0)
        c_try = virt.rebalance(c)
        if Cost(virt).is_interior(c_try):
            return SelfEvaluation(c_try, k, (*gammas, 1.0))
        lo, hi = gamma, 1.0
        c_lo = None
        for _ in range(bisections):
            mid = 0.5 * (lo + hi)
            virt = virtual_problem(previous, current, mid)
            c_mid = virt.rebalance(c)
            if Cost(virt).is_interior(c_mid):
                lo, c_lo = mid, c_mid
            else:
                hi = mid
        if c_lo is None or lo <= gamma + 1e-12:
            return SelfEvaluation(None, k, tuple(gammas))
        # stop short of the boundary (module docstring)
        gamma = gamma + BACKOFF * (lo - gamma)
        gammas.append(gamma)
        virt = virtual_problem(previous, current, gamma)
        c_virt = virt.rebalance(c)
        # eq. (33): steps of the optimiser at the virtual point move it away from the boundary
        if method == "newton":
            c = newton(virt, c_virt, tol=VIRTUAL_TOL, max_iter=STEPS_PER_GAMMA).c
        else:
            c = gradient_flow(virt, c_virt, step_rule=step_rule, tol=VIRTUAL_TOL, max_iter=STEPS_PER_GAMMA).c
    return SelfEvaluation(None, max_iter, tuple(gammas))
