"""Closed-form operations on the 2x2 friction-cone blocks, vectorised over all contacts.

Every cone block of eqs. (7) and (8) is a real-symmetric or Hermitian 2x2 matrix, and every such matrix
is ``F = z I + u1 s3 + u2 s1 + u3 s2`` with the Pauli matrices ``s1 = [[0, 1], [1, 0]]``,
``s2 = [[0, -j], [j, 0]]``, ``s3 = [[1, 0], [0, -1]]``. Its *Pauli coordinates* ``p = (z, u1, u2, u3)``
make every operation closed-form:

- eigenvalues ``z -/+ |u|``; ``F > 0`` iff ``z > |u|``; ``det F = z^2 - |u|^2``;
- ``F^-1 = (z I - u.s) / det F``; ``F^-2 = ((z^2 + |u|^2) I - 2 z u.s) / det^2``;
- ``tr F = 2 z``, ``tr F^-1 = 2 z / det F``.

For PCWF (eq. 7) ``p = (c_z, c_x / mu, c_y / mu, 0)``; for SFC (eq. 8) the fourth coordinate is
``c_t / mu_t``. Arrays here have shape ``(n, 4)`` (one row per contact) unless stated otherwise; nothing
loops over contacts in Python.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def det(p: Array) -> Array:
    """``det F = z^2 - |u|^2`` per block, shape (n,)."""
    return p[:, 0] ** 2 - np.einsum("ij,ij->i", p[:, 1:], p[:, 1:])


def eig_min(p: Array) -> Array:
    """Smallest eigenvalue ``z - |u|`` per block, shape (n,)."""
    return p[:, 0] - np.linalg.norm(p[:, 1:], axis=1)


def eig_max(p: Array) -> Array:
    """Largest eigenvalue ``z + |u|`` per block, shape (n,)."""
    return p[:, 0] + np.linalg.norm(p[:, 1:], axis=1)


def inverse(p: Array) -> Array:
    """Pauli coordinates of ``F^-1``."""
    q = np.empty_like(p)
    d = det(p)
    q[:, 0] = p[:, 0] / d
    q[:, 1:] = -p[:, 1:] / d[:, None]
    return q


def to_matrix(p: Array) -> NDArray[np.complex128]:
    """The 2x2 (Hermitian) blocks, shape (n, 2, 2), complex."""
    z, u1, u2, u3 = p.T
    F = np.empty((p.shape[0], 2, 2), dtype=np.complex128)
    F[:, 0, 0] = z + u1
    F[:, 1, 1] = z - u1
    F[:, 0, 1] = u2 - 1j * u3
    F[:, 1, 0] = u2 + 1j * u3
    return F


def from_matrix(F: NDArray) -> Array:
    """Pauli coordinates of Hermitian 2x2 blocks ``F`` (n, 2, 2); the exact inverse of :func:`to_matrix`."""
    F = np.asarray(F)
    p = np.empty((F.shape[0], 4))
    p[:, 0] = 0.5 * np.real(F[:, 0, 0] + F[:, 1, 1])
    p[:, 1] = 0.5 * np.real(F[:, 0, 0] - F[:, 1, 1])
    p[:, 2] = 0.5 * np.real(F[:, 0, 1] + F[:, 1, 0])
    p[:, 3] = 0.5 * np.imag(F[:, 1, 0] - F[:, 0, 1])
    return p


def min_eigvec_projector(p: Array) -> Array:
    """Pauli coordinates of ``v v^H``, ``v`` the unit eigenvector of the smallest eigenvalue.

    ``v v^H = (I - u.s / |u|) / 2``; where ``u = 0`` any unit vector is an eigenvector and the
    isotropic ``I / 2`` (the average over them) is returned.
    """
    norm = np.linalg.norm(p[:, 1:], axis=1)
    q = np.zeros_like(p)
    q[:, 0] = 0.5
    nz = norm > 0
    q[nz, 1:] = -0.5 * p[nz, 1:] / norm[nz, None]
    return q


def inverse_barrier(p: Array, weight: Array) -> Array:
    """``weight * tr(F^-1) = 2 weight z / det`` per block (the barrier of eq. 18); inf outside the cone."""
    d = det(p)
    with np.errstate(divide="ignore", invalid="ignore"):
        val = 2.0 * weight * p[:, 0] / d
    return np.where((p[:, 0] > 0) & (d > 0), val, np.inf)


def inverse_barrier_gradient(p: Array, weight: Array) -> Array:
    """Gradient of :func:`inverse_barrier` with respect to the Pauli coordinates, (n, 4).

    ``d/dz = -2 w (z^2 + s) / d^2``, ``d/du = 4 w z u / d^2`` with ``s = |u|^2``, ``d = z^2 - s``.
    """
    z = p[:, 0]
    u = p[:, 1:]
    s = np.einsum("ij,ij->i", u, u)
    d2 = (z * z - s) ** 2
    g = np.empty_like(p)
    g[:, 0] = -2.0 * weight * (z * z + s) / d2
    g[:, 1:] = (4.0 * weight * z / d2)[:, None] * u
    return g


def inverse_barrier_hessian(p: Array, weight: Array) -> Array:
    """Hessian of :func:`inverse_barrier` in Pauli coordinates, (n, 4, 4).

    ``H_zz = 4 w z (z^2 + 3 s) / d^3``, ``H_zu = -4 w (3 z^2 + s) u / d^3``,
    ``H_uu = 4 w z (I / d^2 + 4 u u^T / d^3)``.
    """
    z = p[:, 0]
    u = p[:, 1:]
    s = np.einsum("ij,ij->i", u, u)
    d = z * z - s
    d3 = d**3
    H = np.empty((p.shape[0], 4, 4))
    H[:, 0, 0] = 4.0 * weight * z * (z * z + 3.0 * s) / d3
    hzu = (-4.0 * weight * (3.0 * z * z + s) / d3)[:, None] * u
    H[:, 0, 1:] = hzu
    H[:, 1:, 0] = hzu
    H[:, 1:, 1:] = (4.0 * weight * z / (d * d))[:, None, None] * np.eye(3) + (16.0 * weight * z / d3)[
        :, None, None
    ] * (u[:, :, None] * u[:, None, :])
    return H


def step_to_boundary(p: Array, dp: Array) -> Array:
    """Largest ``a >= 0`` with ``p + t dp`` inside the open cone for every ``t in [0, a)``, per block.

    Inside the cone means ``z > |u|``; along the line ``q(t) = det(p + t dp)`` is a quadratic
    ``d + 2 b t + c t^2`` and ``z(t)`` is linear. Returns ``inf`` where the line never leaves the cone.
    """
    z, dz = p[:, 0], dp[:, 0]
    u, du = p[:, 1:], dp[:, 1:]
    d = z * z - np.einsum("ij,ij->i", u, u)
    b = z * dz - np.einsum("ij,ij->i", u, du)
    c = dz * dz - np.einsum("ij,ij->i", du, du)
    t = np.full(p.shape[0], np.inf)
    # The cone z > |u| is convex and p is inside, so the line leaves it at most once: at the smallest
    # positive root of q(t) (where z(t) is still positive) or where z(t) reaches 0, whichever is first.
    with np.errstate(divide="ignore", invalid="ignore"):
        disc = b * b - c * d
        sq = np.sqrt(np.maximum(disc, 0.0))
        # numerically stable roots of c t^2 + 2 b t + d = 0
        qq = -(b + np.copysign(sq, b))
        r1 = np.where(qq != 0, d / qq, np.inf)
        r2 = np.where(c != 0, qq / c, np.where(b != 0, -d / (2 * b), np.inf))
        lin = np.where(dz < 0, -z / dz, np.inf)
    for r in (r1, r2):
        ok = (disc >= 0) & np.isfinite(r) & (r > 0)
        t = np.where(ok, np.minimum(t, r), t)
    return np.minimum(t, lin)
