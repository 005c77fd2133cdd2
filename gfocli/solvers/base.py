"""What every optimiser of a step shares: the stopping measure and the iteration record."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..model.cost import Cost
from .projection import psd_solve

Array = NDArray[np.float64]


@dataclass
class Iterate:
    """The optimiser's outcome: last point, cost, KKT residual, iterations, converged flag."""

    c: Array
    objective: float
    kkt_residual: float
    iterations: int
    converged: bool
    message: str = ""
    numerical_error: bool = False


def kkt_residual(cost: Cost, c: Array, gradient: Array | None = None) -> float:
    """Norm of the projected gradient in the P-metric, relative to Phi (dimensionless); dense.

    The readable form of :func:`gfocli.solvers.kernels.pmetric_kkt` (the flows' stopping measure), kept
    for the affine-decomposition flow, the Clarabel reference and the tests.

    With ``Hp`` the P-metric ``tr(P^-1 D P^-1 D)`` pulled back to c (:meth:`Cost.p_metric`), the
    projected gradient is ``w = grad Phi - G^T nu`` with ``nu`` the Hp^-1-weighted least-squares
    multiplier, and the residual is ``sqrt(w^T Hp^-1 w) / |Phi|``. It is zero exactly at the constrained
    optimum (``grad Phi = G^T nu``: eq. (23)'s flow stops), is invariant to the units of c, and is
    computed without cancellation, so its floor is machine precision.
    """
    import scipy.linalg as sla  # lazily: a run on the kernels never needs it
    g = cost.gradient(c) if gradient is None else gradient
    Hp = cost.p_metric(c)
    G = cost.problem.G
    try:
        cho = sla.cho_factor(Hp, lower=True, check_finite=False)
    except (np.linalg.LinAlgError, sla.LinAlgError):
        return math.inf
    HinvGt = sla.cho_solve(cho, G.T, check_finite=False)
    nu = psd_solve(G @ HinvGt, HinvGt.T @ g)
    w = g - G.T @ nu
    q = float(w @ sla.cho_solve(cho, w, check_finite=False))
    phi = cost.value(c)
    return math.sqrt(max(q, 0.0)) / max(abs(phi), 1e-300)
