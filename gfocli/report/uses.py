"""How close each step's forces come to the limits: the torque use of every limited joint and the friction
use of every contact (the report's figures, the margins figure and the view use them)."""

from __future__ import annotations

import numpy as np

from ..results import ResultsFile
from .plotting import Array


def torque_use(r: ResultsFile) -> tuple[Array, list[int]]:
    """``|tau_j - mid_j| / half_range_j`` (T, N') of the joints with both limits finite, 1 at a limit and
    above 1 beyond it, and the indices of those joints. Equals ``|tau_j| / limit_j`` for symmetric limits."""
    N = len(r.joint_names)
    lo, hi = r.tau_lower, r.tau_upper
    half = 0.5 * (hi - lo)
    limited = np.flatnonzero(np.all(np.isfinite(half) & (half > 0), axis=0)) if r.steps_done else np.arange(0)
    res = r.residual
    use = 1.0 - np.minimum(res[:, limited], res[:, N + limited]) / half[:, limited]
    return use, [int(j) for j in limited]


def cone_coordinates(r: ResultsFile, i: int) -> tuple[Array, Array, float]:
    """(normal force c_z [N], tangential magnitude [N], mu) of contact i.

    For SFC the tangential magnitude includes the torsion, ``mu sqrt(|c_xy|^2/mu^2 + c_t^2/mu_t^2)``, so
    that the cone is ``tangential < mu c_z`` for both models.
    """
    w = r.wrench[:, i, :]
    mu = float(r.mu[i])
    tangential = np.hypot(w[:, 0], w[:, 1])
    if r.contact_models[i] == "sfc":
        tangential = mu * np.sqrt((tangential / mu) ** 2 + (w[:, 3] / float(r.mu_t[i])) ** 2)
    return w[:, 2], tangential, mu


def friction_use(r: ResultsFile, i: int) -> Array:
    """``||c_t|| / (mu c_z)`` of contact i per step [-]: 0 along the normal, 1 on the cone."""
    z, t, mu = cone_coordinates(r, i)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(z > 0, t / (mu * z), np.where(np.isnan(z), np.nan, np.inf))


__all__ = ["cone_coordinates", "friction_use", "torque_use"]
