"""Soft finger contact, m = 4 (eqs. 3, 8, 13), with physical friction coefficients."""

from __future__ import annotations

import numpy as np

from .base import Array, ContactModel


class SoftFingerContact(ContactModel):
    """SFC: ``c_i = [c_x, c_y, c_z, c_t]`` [N, N, N, N m]; elliptic cone
    ``(c_x^2 + c_y^2)/mu^2 + c_t^2/mu_t^2 < c_z^2``.

    ``mu`` is the tangential Coulomb coefficient [-] and ``mu_t`` the torsional one [m]: the paper's
    eq. (3) and (8) write ``sqrt(mu)``, ``sqrt(mu_t)`` (its coefficients are the squares); gfocli takes
    the physical coefficients, ``a = mu``, ``b = mu_t`` (see docs/maths.md).

    Block (eq. 8): ``F_i = [[c_z + c_x/a, c_y/a - j c_t/b], [c_y/a + j c_t/b, c_z - c_x/a]]``;
    extraction (eq. 13, sign corrected to be the exact inverse): ``c_t = b Im(f21)``.
    """

    name = "sfc"
    m = 4
    components = ("x", "y", "z", "t")
    pauli_slots = (1, 2, 0, 3)

    def pauli_scale(self, mu: Array, mu_t: Array) -> Array:
        mu = np.asarray(mu, dtype=float)
        mu_t = np.asarray(mu_t, dtype=float)
        return np.stack([1.0 / mu, 1.0 / mu, np.ones_like(mu), 1.0 / mu_t], axis=-1)
