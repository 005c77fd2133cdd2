"""All the contacts of a grasp, possibly of mixed models, as index arrays over the stacked wrench c."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ...exceptions import ProblemError
from . import pauli
from .base import Array, ContactModel
from .registry import CONTACT_MODELS


@dataclass(frozen=True)
class ContactSet:
    """The n contacts of a grasp, in the order of ``c = [c_1; ...; c_n]`` (right hand first).

    Args:
        models: contact model name per contact (``"pcwf"`` or ``"sfc"``).
        mu: tangential friction coefficient per contact [-], > 0.
        mu_t: torsional friction coefficient per contact [m] (SFC only; ignored for PCWF), > 0.
        names: contact names (defaults ``c0``, ``c1``...).
        hands: ``"right"`` / ``"left"`` per contact (defaults all ``"right"``).
    """

    models: tuple[str, ...]
    mu: Array
    mu_t: Array
    names: tuple[str, ...] = ()
    hands: tuple[str, ...] = ()
    # derived
    m: NDArray[np.int64] = field(init=False, repr=False)
    offsets: NDArray[np.int64] = field(init=False, repr=False)
    pauli_index: NDArray[np.int64] = field(init=False, repr=False)
    pauli_scale: Array = field(init=False, repr=False)

    def __post_init__(self) -> None:
        n = len(self.models)
        mu = np.broadcast_to(np.asarray(self.mu, dtype=float), (n,)).copy()
        mu_t = np.broadcast_to(np.asarray(self.mu_t, dtype=float), (n,)).copy()
        for i, name in enumerate(self.models):
            if name not in CONTACT_MODELS:
                raise ProblemError(
                    f"contact {i}: unknown contact model {name!r}; expected one of {sorted(CONTACT_MODELS)}"
                )
        if not np.all(np.isfinite(mu)) or np.any(mu <= 0):
            raise ProblemError(f"friction coefficients mu must be finite and > 0, got {mu.tolist()}")
        is_sfc = np.array([CONTACT_MODELS[k].m == 4 for k in self.models], dtype=bool)
        if np.any(is_sfc & ~(np.isfinite(mu_t) & (mu_t > 0))):
            raise ProblemError("soft-finger contacts need a torsional friction coefficient mu_t > 0 [m]")
        mu_t = np.where(is_sfc, mu_t, 1.0)
        names = self.names or tuple(f"c{i}" for i in range(n))
        hands = self.hands or ("right",) * n
        if len(names) != n or len(hands) != n:
            raise ProblemError("contact names and hands must have one entry per contact")
        m = np.array([CONTACT_MODELS[k].m for k in self.models], dtype=np.int64)
        offsets = np.concatenate([[0], np.cumsum(m)]).astype(np.int64)
        # index into c (with a trailing zero slot at position nm) of each Pauli coordinate
        nm = int(offsets[-1])
        index = np.full((n, 4), nm, dtype=np.int64)
        scale = np.zeros((n, 4))
        for name in set(self.models):  # one pass per model, not per contact
            model = CONTACT_MODELS[name]
            sel = np.array([k == name for k in self.models])
            slots = np.array(model.pauli_slots)
            index[np.ix_(sel, slots)] = offsets[:-1][sel, None] + np.arange(model.m)[None, :]
            scale[np.ix_(sel, slots)] = model.pauli_scale(mu[sel], mu_t[sel])
        for key, value in (
            ("mu", mu), ("mu_t", mu_t), ("names", tuple(names)), ("hands", tuple(hands)), ("m", m),
            ("offsets", offsets), ("pauli_index", index), ("pauli_scale", scale),
        ):
            object.__setattr__(self, key, value)
        for a in (mu, mu_t, m, offsets, index, scale):
            a.setflags(write=False)

    # -- sizes ---------------------------------------------------------------------------------------
    @property
    def n(self) -> int:
        """Number of contacts."""
        return len(self.models)

    @property
    def nm(self) -> int:
        """Length of the stacked wrench c."""
        return int(self.offsets[-1])

    def model(self, i: int) -> ContactModel:
        return CONTACT_MODELS[self.models[i]]

    def slices(self) -> list[slice]:
        """Slice of c for each contact."""
        return [slice(int(a), int(b)) for a, b in zip(self.offsets[:-1], self.offsets[1:], strict=True)]

    def blocks(self, c: Array) -> list[Array]:
        """c split per contact (a list, for reporting; not for the solve path)."""
        return [c[s] for s in self.slices()]

    # -- the linear map c <-> Pauli coordinates --------------------------------------------------------
    def to_pauli(self, c: Array) -> Array:
        """Pauli coordinates (n, 4) of the blocks ``F_i(c_i)`` (eqs. 7, 8)."""
        cext = np.append(c, 0.0)
        return cext[self.pauli_index] * self.pauli_scale

    def pauli_direction_to_c(self, g: Array) -> Array:
        """Adjoint of :meth:`to_pauli`: maps a Pauli-coordinate gradient (n, 4) to a c-gradient (nm,)."""
        out = np.zeros(self.nm + 1)
        np.add.at(out, self.pauli_index.ravel(), (g * self.pauli_scale).ravel())
        return out[:-1]

    def from_pauli(self, p: Array) -> Array:
        """The extraction ``c(F)`` of eqs. (12)-(13) from Pauli coordinates (n, 4)."""
        out = np.zeros(self.nm + 1)
        valid = self.pauli_scale != 0
        out[self.pauli_index[valid]] = p[valid] / self.pauli_scale[valid]
        return out[:-1]

    def to_matrices(self, c: Array) -> NDArray[np.complex128]:
        """Cone blocks ``F_i`` (n, 2, 2), complex (imaginary parts are zero for PCWF)."""
        return pauli.to_matrix(self.to_pauli(c))

    def extract(self, F: NDArray) -> Array:
        """``c(F)``: the stacked extraction of eqs. (12)-(13) from blocks (n, 2, 2)."""
        return self.from_pauli(pauli.from_matrix(F))

    def metric(self) -> Array:
        """Diagonal of ``M_G`` (nm,): ``[mu^2/2, mu^2/2, 1/2]`` per PCWF contact, ``mu_t^2/2`` for c_t."""
        valid = self.pauli_scale != 0
        out = np.zeros(self.nm + 1)
        out[self.pauli_index[valid]] = 0.5 / self.pauli_scale[valid] ** 2
        return out[:-1]

    def normal_index(self) -> NDArray[np.int64]:
        """Index in c of each contact's normal component c_z."""
        return self.pauli_index[:, 0].copy()

    def hand_mask(self, hand: str) -> NDArray[np.bool_]:
        """Contacts of a hand (n,)."""
        return np.array([h == hand for h in self.hands], dtype=bool)

    def subset(self, mask: Sequence[bool] | NDArray[np.bool_]) -> ContactSet:
        """The contacts where ``mask`` is true, in order."""
        sel = np.flatnonzero(np.asarray(mask, dtype=bool))
        return ContactSet(
            models=tuple(self.models[i] for i in sel),
            mu=self.mu[sel],
            mu_t=self.mu_t[sel],
            names=tuple(self.names[i] for i in sel),
            hands=tuple(self.hands[i] for i in sel),
        )

    def c_mask(self, mask: Sequence[bool] | NDArray[np.bool_]) -> NDArray[np.bool_]:
        """Entries of c that belong to the contacts where ``mask`` is true (nm,)."""
        return np.repeat(np.asarray(mask, dtype=bool), self.m)
