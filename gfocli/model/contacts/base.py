"""The contact-model interface: how a contact wrench c_i becomes a 2x2 cone block F_i and back."""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np
from numpy.typing import NDArray

from . import pauli

Array = NDArray[np.float64]


class ContactModel(ABC):
    """A contact model: wrench dimension ``m``, cone block ``F_i(c_i)``, its exact inverse ``c_i(F_i)``.

    Every method is vectorised over the ``k`` contacts of this model: wrenches come as ``(k, m)``,
    friction coefficients as ``(k,)``.
    """

    #: registry name, as written in scenarios
    name: str
    #: dimension of the contact wrench
    m: int
    #: component names of c_i, in order
    components: tuple[str, ...]

    @abstractmethod
    def pauli_scale(self, mu: Array, mu_t: Array) -> Array:
        """Per-component factors ``s`` with ``p[:, slot] = s * c`` (k, m); see :meth:`pauli_slots`."""

    #: which Pauli coordinate (0 = z, 1 = u1, 2 = u2, 3 = u3) each wrench component feeds
    pauli_slots: tuple[int, ...]

    def to_pauli(self, c: Array, mu: Array, mu_t: Array) -> Array:
        """Pauli coordinates ``(k, 4)`` of the cone blocks ``F_i(c_i)`` (eq. 7 or 8)."""
        p = np.zeros((c.shape[0], 4))
        p[:, list(self.pauli_slots)] = c * self.pauli_scale(mu, mu_t)
        return p

    def from_pauli(self, p: Array, mu: Array, mu_t: Array) -> Array:
        """Wrenches ``(k, m)`` from Pauli coordinates: the extraction of eq. (12) or (13)."""
        return p[:, list(self.pauli_slots)] / self.pauli_scale(mu, mu_t)

    def block(self, c: Array, mu: Array, mu_t: Array) -> NDArray:
        """The cone blocks ``F_i(c_i)`` as matrices, (k, 2, 2) (eq. 7: real; eq. 8: Hermitian)."""
        F = pauli.to_matrix(self.to_pauli(c, mu, mu_t))
        return F.real.copy() if self.m == 3 else F

    def extract(self, F: NDArray, mu: Array, mu_t: Array) -> Array:
        """``c_i(F_i)``, the exact inverse of :meth:`block` (eq. 12 or the sign-corrected eq. 13)."""
        return self.from_pauli(pauli.from_matrix(F), mu, mu_t)

    def metric(self, mu: Array, mu_t: Array) -> Array:
        """Diagonal of the weight ``M_G`` per contact (k, m): ``xi(X) = M_G * (-grad_c Phi)``.

        With ``c = s^-1 p`` the extraction of ``X = x0 I + x.s`` is ``s^-1 x`` while
        ``-d Phi/dc = 2 s x``; hence ``M_G = 1 / (2 s^2)``: ``[mu^2/2, mu^2/2, 1/2]`` for PCWF.
        """
        return 0.5 / self.pauli_scale(mu, mu_t) ** 2
