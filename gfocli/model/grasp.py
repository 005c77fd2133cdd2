"""The grasp map G and the weighted pseudo-inverses of the paper."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..exceptions import ProblemError
from .contacts import ContactSet

Array = NDArray[np.float64]


def skew(v: Array) -> Array:
    """Cross-product matrices S(v), shape (..., 3, 3)."""
    v = np.asarray(v, dtype=float)
    S = np.zeros(v.shape[:-1] + (3, 3))
    S[..., 0, 1], S[..., 0, 2] = -v[..., 2], v[..., 1]
    S[..., 1, 0], S[..., 1, 2] = v[..., 2], -v[..., 0]
    S[..., 2, 0], S[..., 2, 1] = -v[..., 1], v[..., 0]
    return S


def grasp_matrix(contacts: ContactSet, positions: Array, rotations: Array) -> Array:
    """The grasp map ``G`` (6, nm) of eq. (1): ``h_e = G c``.

    Column block i is ``[R_i; S(p_i) R_i]`` for the force part and ``[0; R_i e_z]`` for the SFC torsion
    column, with ``p_i`` [m] the contact point and ``R_i`` the contact frame (z = inward normal), both
    relative to the object reference point and expressed in the object frame.
    """
    positions = np.asarray(positions, dtype=float).reshape(contacts.n, 3)
    rotations = np.asarray(rotations, dtype=float).reshape(contacts.n, 3, 3)
    G = np.zeros((6, contacts.nm))
    cols = contacts.offsets[:-1, None] + np.arange(3)[None, :]  # force columns (n, 3)
    forces = rotations  # (n, 3, 3): R_i
    moments = skew(positions) @ rotations
    G[:3, cols.ravel()] = forces.transpose(1, 0, 2).reshape(3, -1)
    G[3:, cols.ravel()] = moments.transpose(1, 0, 2).reshape(3, -1)
    sfc = contacts.m == 4
    if np.any(sfc):
        G[3:, contacts.offsets[:-1][sfc] + 3] = rotations[sfc, :, 2].T
    return G


def weighted_pinv(A: Array, weight: Array | None = None) -> Array:
    """``A# = M A^T (A M A^T)^-1`` with ``M = diag(weight)`` (eq. 23, 46, 47); plain ``A^+`` without.

    Raises ProblemError when ``A M A^T`` is singular (A is not of full row rank).
    """
    MAt = A.T if weight is None else weight[:, None] * A.T
    gram = A @ MAt
    try:
        L = np.linalg.cholesky(gram)
    except np.linalg.LinAlgError as err:
        raise ProblemError(
            f"matrix of shape {A.shape} is rank-deficient: no force closure is possible"
        ) from err
    return MAt @ np.linalg.inv(L).T @ np.linalg.inv(L)


def grasp_rank(G: Array, rtol: float = 1e-9) -> int:
    """Numerical rank of G (6 for a grasp that can balance any wrench)."""
    s = np.linalg.svd(G, compute_uv=False)
    return int(np.sum(s > rtol * max(s[0], 1e-300)))
