"""Point contact with friction, m = 3 (eqs. 2, 7, 12)."""

from __future__ import annotations

import numpy as np

from .base import Array, ContactModel


class PointContactWithFriction(ContactModel):
    """PCWF: ``c_i = [c_x, c_y, c_z]`` [N]; cone ``c_x^2 + c_y^2 < mu^2 c_z^2`` (eq. 2).

    Block (eq. 7): ``F_i = [[c_z + c_x/mu, c_y/mu], [c_y/mu, c_z - c_x/mu]]``;
    extraction (eq. 12): ``c_i = 1/2 [mu (f11 - f22), 2 mu f12, f11 + f22]``.
    """

    name = "pcwf"
    m = 3
    components = ("x", "y", "z")
    pauli_slots = (1, 2, 0)

    def pauli_scale(self, mu: Array, mu_t: Array) -> Array:
        mu = np.asarray(mu, dtype=float)
        return np.stack([1.0 / mu, 1.0 / mu, np.ones_like(mu)], axis=-1)
