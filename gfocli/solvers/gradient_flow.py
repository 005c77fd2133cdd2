"""The paper's optimiser: the linearly constrained gradient flow on P > 0 (Section IV-B).

- Euler steps, eq. (24): ``xi_{k+1} = xi_k + alpha_k Q xi(X(P_k))``, alpha_k from a bounded exact line
  search on ``(0, 0.99 alpha_max]`` (downhill, and P_{k+1} > 0 by construction).
- Dikin-type steps, eq. (25) with the sign that goes downhill:
  ``xi_{k+1} = xi_k + alpha_k Q xi(X) / nu_k``, ``0 <= alpha_k <= 1`` from a bounded line search
  minimising Phi(P_{k+1}); ``||X||_Y = sqrt(tr(Y^-1 X Y^-1 X))``. The paper prints ``nu_k = ||X||_{P_k}``
  (``dikin_normaliser="paper"``); since ``X`` does not vanish at the optimum (only its projection
  does), those steps shrink towards it and convergence is slow. The default ``"step"`` normalises by
  ``||D_k||_{P_k}``, the P-norm of the projected step matrix itself: every ``alpha <= 1`` then stays in
  the Dikin ellipsoid ``||D||_P < 1`` and is positive definite by construction.

In both, ``Q xi(X)`` is computed in c as ``Pi (-grad_c Phi)`` (identical, see :mod:`.projection`), and the
trial points are kept inside the feasible set by the closed-form distance to its boundary. ``Pi`` is
applied on the structure: ``H0 = M_G^-1 + K K^T`` is block diagonal by cluster, so it is factored per
cluster once per step and the balance is eliminated by a 6 x 6 Schur complement
(:func:`gfocli.solvers.kernels.flow.flow`). The affine decomposition (eq. 28) runs on the dense projector
(:func:`decomposed_gradient_flow`).
"""

from __future__ import annotations

import math

import numpy as np

from ..model.cost import Cost
from ..model.problem import GraspProblem
from . import kernels
from .base import Array, Iterate, kkt_residual
from .linesearch import exact_step
from .projection import DecomposedProjector, FlowProjector
from .settings import ROUNDING_TOL
from .workspace import Workspace

#: iterations between evaluations of the KKT residual
CHECK_EVERY = 5


def x_norm(cost: Cost, c: Array) -> float:
    """``||X(P)||_P = sqrt(tr(P^-1 X P^-1 X))`` with ``X = P^-1 W_b P^-1 - W_p``.

    Each cone block ``X_i = w_bF mu_i F_i^-2 - w_pf I`` shares the eigenvectors of ``F_i``: with the
    eigenvalues ``l = z -/+ |u|`` of ``F_i`` those of ``F_i^-1 X_i`` are ``(w_bF mu_i / l^2 - w_pf) / l``.
    """
    p, t = cost.split(c)
    r = np.linalg.norm(p[:, 1:], axis=1)
    lam = np.stack([p[:, 0] - r, p[:, 0] + r], axis=1)
    cones = (cost.w_bF_mu[:, None] / lam**2 - cost.w_pf[:, None]) / lam
    torques = (cost.w_bT_r / t**2 - cost.w_pt) / t
    return float(math.sqrt(np.sum(cones**2) + np.sum(torques**2)))


def gradient_flow(
    problem: GraspProblem,
    c0: Array,
    step_rule: str = "dikin",
    tol: float = 1e-6,
    max_iter: int = 2000,
    dikin_normaliser: str = "step",
    workspace: Workspace | None = None,
) -> Iterate:
    """Run the flow (24) or (25) from a strictly feasible ``c0`` until the KKT residual is below tol."""
    ws = workspace if workspace is not None else Workspace()
    st = ws.structure_for(problem)
    c = np.array(c0, dtype=float)
    ints, floats = st.packed
    status, iters, phi, kkt = kernels.flow_packed(
        c, problem.G, problem.h_e, ws.G_pinv(problem.G), problem.J, problem.tau_e, problem.tau_L,
        problem.tau_H, ints, floats, step_rule == "dikin", dikin_normaliser == "paper", float(tol),
        ROUNDING_TOL, int(max_iter), CHECK_EVERY,
    )
    return Iterate(c, float(phi), float(kkt), int(iters), status == kernels.CONVERGED, kernels.MESSAGES[status],
                   numerical_error=status == kernels.NUMERICAL)


def decomposed_gradient_flow(
    cost: Cost,
    projector: FlowProjector | DecomposedProjector,
    c0: Array,
    step_rule: str = "dikin",
    tol: float = 1e-6,
    max_iter: int = 2000,
    dikin_normaliser: str = "step",
) -> Iterate:
    """The flow (24) or (25) on a dense projector (the affine decomposition of eq. 28, and the tests)."""
    c = np.array(c0, dtype=float)
    phi = cost.value(c)
    kkt = math.inf
    problem = cost.problem
    for k in range(max_iter + 1):
        grad = cost.gradient(c)
        d = projector.project_xi(cost.xi_X(c)) if projector.uses_xi else projector(-grad)
        d -= problem.G_pinv @ (problem.G @ d)  # balance-exact direction (docs/maths.md)
        slope = float(grad @ d)
        floor = not slope < -1e-15 * max(abs(phi), 1.0)  # no descent left above rounding
        # the residual costs an nm-size factorisation: check it every few steps, at a floor, at the end
        if k % CHECK_EVERY == 0 or k == max_iter or floor:
            kkt = kkt_residual(cost, c, grad)
            if kkt <= tol:
                return Iterate(c, phi, kkt, k, True)
            if floor:
                return Iterate(c, phi, kkt, k, kkt <= max(tol, ROUNDING_TOL), "no descent above rounding error")
        if k == max_iter:
            break
        if step_rule == "dikin":
            nx = x_norm(cost, c) if dikin_normaliser == "paper" else cost.p_metric_norm(c, d)
            d = d / nx
            a = exact_step(cost.line(c, d), cap=1.0)
        else:
            a = exact_step(cost.line(c, d))
        c_new = c + a * d
        # keep G c = h_e to rounding (the flow keeps it in exact arithmetic)
        c_bal = problem.rebalance(c_new)
        if cost.is_interior(c_bal):
            c_new = c_bal
        phi_new = cost.value(c_new)
        if a <= 0 or not phi_new <= phi:
            kkt = kkt_residual(cost, c, grad)
            return Iterate(c, phi, kkt, k, kkt <= max(tol, ROUNDING_TOL), "no decrease above rounding error")
        c, phi = c_new, phi_new
    return Iterate(c, phi, kkt, max_iter, False, "iteration cap reached")

