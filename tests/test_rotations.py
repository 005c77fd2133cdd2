"""gfocli.model.rotations against scipy's Rotation (the convention it follows)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from gfocli.model.rotations import matrix_to_quaternion, quaternion_to_matrix, rpy_to_matrix


def _rotations() -> Rotation:
    # random ones, and the cases where each of Shepperd's four formulas is picked (trace, x, y, z largest)
    special = Rotation.from_rotvec([[0, 0, 0], [np.pi, 0, 0], [0, 3.0, 0], [0, 0, -3.1], [2.0, 2.0, 0.5]])
    return Rotation.concatenate([Rotation.random(200, random_state=3), special])


def test_quaternion_to_matrix_is_scipys():
    rot = _rotations()
    quat = rot.as_quat()
    np.testing.assert_allclose(quaternion_to_matrix(quat), rot.as_matrix(), atol=1e-15)
    np.testing.assert_allclose(quaternion_to_matrix(3.0 * quat[0]), rot[0].as_matrix(), atol=1e-15)  # normalised


def test_matrix_to_quaternion_is_scipys_with_its_sign():
    R = _rotations().as_matrix()
    q = matrix_to_quaternion(R)
    np.testing.assert_allclose(q, Rotation.from_matrix(R).as_quat(), atol=1e-14)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-15)
    assert matrix_to_quaternion(np.eye(3)).shape == (4,)


def test_rpy_is_extrinsic_xyz():
    rpy = np.random.default_rng(2).uniform(-3, 3, size=(50, 3))
    np.testing.assert_allclose(rpy_to_matrix(rpy), Rotation.from_euler("xyz", rpy).as_matrix(), atol=1e-15)
