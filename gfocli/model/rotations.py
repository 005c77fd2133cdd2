"""Rotation matrices from and to unit quaternions (xyzw) and roll-pitch-yaw angles, vectorised.

The conventions are scipy's ``Rotation`` (``from_quat``/``as_quat`` with xyzw quaternions, ``from_euler("xyz")``:
extrinsic x, then y, then z, the URDF rpy); NumPy only, so that reading a scenario and building its problems
do not import ``scipy.spatial`` (a noticeable part of ``gfo run``'s start-up).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


def quaternion_to_matrix(quat: ArrayLike) -> Array:
    """Rotation matrices (..., 3, 3) of quaternions (..., 4) xyzw (normalised here; nonzero)."""
    q = np.asarray(quat, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    xx, yy, zz, ww = x * x, y * y, z * z, w * w
    xy, zw, xz, yw, yz, xw = x * y, z * w, x * z, y * w, y * z, x * w
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = xx - yy - zz + ww
    R[..., 1, 0] = 2 * (xy + zw)
    R[..., 2, 0] = 2 * (xz - yw)
    R[..., 0, 1] = 2 * (xy - zw)
    R[..., 1, 1] = -xx + yy - zz + ww
    R[..., 2, 1] = 2 * (yz + xw)
    R[..., 0, 2] = 2 * (xz + yw)
    R[..., 1, 2] = 2 * (yz - xw)
    R[..., 2, 2] = -xx - yy + zz + ww
    return R


def matrix_to_quaternion(matrix: ArrayLike) -> Array:
    """Unit quaternions (..., 4) xyzw of rotation matrices (..., 3, 3), by Shepperd's method (the largest
    of the trace and the diagonal picks the well-conditioned formula), with scipy's sign choice."""
    R = np.asarray(matrix, dtype=float)
    shape = R.shape[:-2]
    R = R.reshape(-1, 3, 3)
    diag = np.stack([R[:, 0, 0], R[:, 1, 1], R[:, 2, 2]], axis=1)
    trace = diag.sum(axis=1)
    choice = np.argmax(np.concatenate([diag, trace[:, None]], axis=1), axis=1)
    q = np.empty((R.shape[0], 4))
    rows = np.arange(R.shape[0])
    use_trace = choice == 3
    t = rows[use_trace]
    q[t, 0] = R[t, 2, 1] - R[t, 1, 2]
    q[t, 1] = R[t, 0, 2] - R[t, 2, 0]
    q[t, 2] = R[t, 1, 0] - R[t, 0, 1]
    q[t, 3] = 1 + trace[t]
    d = rows[~use_trace]
    i = choice[d]
    j = (i + 1) % 3
    k = (j + 1) % 3
    q[d, i] = 1 - trace[d] + 2 * R[d, i, i]
    q[d, j] = R[d, j, i] + R[d, i, j]
    q[d, k] = R[d, k, i] + R[d, i, k]
    q[d, 3] = R[d, k, j] - R[d, j, k]
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return q.reshape(shape + (4,))


def rpy_to_matrix(rpy: ArrayLike) -> Array:
    """``Rz(yaw) Ry(pitch) Rx(roll)`` (..., 3, 3) of angles (..., 3) [rad] (URDF rpy)."""
    a = np.asarray(rpy, dtype=float)
    cr, sr = np.cos(a[..., 0]), np.sin(a[..., 0])
    cp, sp = np.cos(a[..., 1]), np.sin(a[..., 1])
    cy, sy = np.cos(a[..., 2]), np.sin(a[..., 2])
    R = np.empty(a.shape[:-1] + (3, 3))
    R[..., 0, 0] = cy * cp
    R[..., 0, 1] = cy * sp * sr - sy * cr
    R[..., 0, 2] = cy * sp * cr + sy * sr
    R[..., 1, 0] = sy * cp
    R[..., 1, 1] = sy * sp * sr + cy * cr
    R[..., 1, 2] = sy * sp * cr - cy * sr
    R[..., 2, 0] = -sp
    R[..., 2, 1] = cp * sr
    R[..., 2, 2] = cp * cr
    return R


def continuous_quaternions(quat: Array) -> Array:
    """Flip signs so that consecutive quaternions (T, 4) are in the same hemisphere."""
    q = np.array(quat, dtype=float)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    dots = np.einsum("ij,ij->i", q[1:], q[:-1])
    flips = np.concatenate([[1.0], np.cumprod(np.where(dots < 0, -1.0, 1.0))])
    return q * flips[:, None]


def quaternion_conjugate(quat: Array) -> Array:
    """Conjugate of xyzw quaternions."""
    out = np.array(quat, dtype=float)
    out[..., :3] *= -1
    return out


def quaternion_product_vec(a: Array, b: Array) -> Array:
    """Vector part of the products ``a b`` of xyzw quaternions (..., 4) -> (..., 3)."""
    av, aw = a[..., :3], a[..., 3:]
    bv, bw = b[..., :3], b[..., 3:]
    return aw * bv + bw * av + np.cross(av, bv)
