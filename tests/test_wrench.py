"""h_e: the object wrench by Newton-Euler from a sampled pose trajectory, and from a table."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gfocli.build.wrench import ObjectMotion, inertial_wrench, scheduled_wrench, table_wrench
from gfocli.model.schedule import Schedule

G = np.array([0.0, 0.0, -9.81])


def _rz(a: float) -> np.ndarray:
    return Rotation.from_euler("z", a).as_matrix()


def _ry(a: float) -> np.ndarray:
    return Rotation.from_euler("y", a).as_matrix()


def test_static_object_balances_minus_the_weight_and_its_moment():
    rng = np.random.default_rng(0)
    T = 4
    R = Rotation.random(T, random_state=1).as_matrix()
    motion = ObjectMotion.at_rest(np.arange(T) * 0.1, [0.3, -0.2, 1.0], R[0])
    motion = ObjectMotion(motion.times, motion.position, R, motion.acceleration, motion.omega_b, motion.omega_dot_b)
    m = 0.7
    r = rng.normal(scale=0.05, size=3)
    inertia = np.diag([1e-3, 2e-3, 3e-3])
    h = inertial_wrench(motion, np.full(T, m), np.tile(r, (T, 1)), np.tile(inertia, (T, 1, 1)), G)
    for k in range(T):
        f = R[k].T @ np.array([0.0, 0.0, m * 9.81])  # minus the weight, object frame
        np.testing.assert_allclose(h[k, :3], f, atol=1e-12)
        np.testing.assert_allclose(h[k, 3:], np.cross(r, f), atol=1e-12)


def test_static_pose_samples_give_the_static_wrench():
    t = np.linspace(0, 1, 21)
    R = np.tile(_rz(0.4) @ _ry(0.3), (t.size, 1, 1))
    motion = ObjectMotion.from_poses(t, np.tile([0.1, 0.2, 0.3], (t.size, 1)), R)
    np.testing.assert_allclose(motion.omega_b, 0, atol=1e-12)
    np.testing.assert_allclose(motion.acceleration, 0, atol=1e-12)
    h = scheduled_wrench(
        motion, Schedule.constant(2.0), Schedule.constant([0, 0, 0.1]), Schedule.constant(np.eye(3) * 1e-3), G
    )
    f = R[0].T @ [0, 0, 2 * 9.81]
    np.testing.assert_allclose(h[:, :3], np.tile(f, (t.size, 1)), atol=1e-10)
    np.testing.assert_allclose(h[:, 3:], np.tile(np.cross([0, 0, 0.1], f), (t.size, 1)), atol=1e-10)


def _tumbling(t: np.ndarray):
    """R(t) = Rz(a(t)) Ry(b(t)) with a = 0.8 t + 0.3 t^2, b = 0.5 sin(2 t); origin on a parabola.
    Returns R, p, the world angular velocity and acceleration and the world origin acceleration."""
    a, da, dda = 0.8 * t + 0.3 * t**2, 0.8 + 0.6 * t, 0.6 + 0 * t
    b, db, ddb = 0.5 * np.sin(2 * t), np.cos(2 * t), -2 * np.sin(2 * t)
    R = np.stack([_rz(ak) @ _ry(bk) for ak, bk in zip(a, b, strict=True)])
    ez = np.array([0.0, 0.0, 1.0])
    ey_rot = np.stack([_rz(ak) @ [0.0, 1.0, 0.0] for ak in a])  # the y axis after the z rotation
    w = da[:, None] * ez + db[:, None] * ey_rot
    dw = dda[:, None] * ez + ddb[:, None] * ey_rot + (db * da)[:, None] * np.cross(ez, ey_rot)
    p = np.stack([0.1 * t, 0.05 * t**2, 1.0 + 0.2 * t**2], axis=1)
    acc = np.tile([0.0, 0.1, 0.4], (t.size, 1))
    return R, p, w, dw, acc


def test_rotating_object_against_a_hand_computation():
    t = np.linspace(0.0, 2.0, 801)
    R, p, w_w, dw_w, acc = _tumbling(t)
    motion = ObjectMotion.from_poses(t, p, R)
    inner = slice(20, -20)
    Rt = np.swapaxes(R, 1, 2)
    np.testing.assert_allclose(motion.omega_b[inner], np.einsum("tij,tj->ti", Rt, w_w)[inner], atol=1e-6)
    np.testing.assert_allclose(motion.omega_dot_b[inner], np.einsum("tij,tj->ti", Rt, dw_w)[inner], atol=1e-4)
    np.testing.assert_allclose(motion.acceleration[inner], acc[inner], atol=1e-8)

    m, r = 1.3, np.array([0.02, -0.01, 0.05])
    I_c = np.array([[2e-3, 1e-4, 0.0], [1e-4, 3e-3, 2e-4], [0.0, 2e-4, 4e-3]])
    h = inertial_wrench(motion, np.full(t.size, m), np.tile(r, (t.size, 1)), np.tile(I_c, (t.size, 1, 1)), G)
    # by hand, in the world frame, then rotated into the object frame
    for k in range(20, t.size - 20, 97):
        rw = R[k] @ r
        a_com = acc[k] + np.cross(dw_w[k], rw) + np.cross(w_w[k], np.cross(w_w[k], rw))
        f_w = m * (a_com - G)
        I_w = R[k] @ I_c @ R[k].T
        n_com = I_w @ dw_w[k] + np.cross(w_w[k], I_w @ w_w[k])
        n_o = n_com + np.cross(rw, f_w)
        np.testing.assert_allclose(h[k, :3], R[k].T @ f_w, atol=1e-6)
        np.testing.assert_allclose(h[k, 3:], R[k].T @ n_o, atol=1e-6)


def test_quaternion_sign_flips_in_the_data_do_not_matter():
    t = np.linspace(0.0, 1.0, 101)
    R, p, w_w, _, _ = _tumbling(t)
    motion = ObjectMotion.from_poses(t, p, R)
    quat = Rotation.from_matrix(R).as_quat()
    quat[::3] *= -1  # the same rotations
    flipped = ObjectMotion.from_poses(t, p, Rotation.from_quat(quat).as_matrix())
    np.testing.assert_allclose(flipped.omega_b, motion.omega_b, atol=1e-12)


def test_gravity_only_ignores_the_motion():
    t = np.linspace(0.0, 1.0, 51)
    R, p, _, _, _ = _tumbling(t)
    motion = ObjectMotion.from_poses(t, p, R)
    h = inertial_wrench(motion, np.ones(t.size), np.zeros((t.size, 3)), np.zeros((t.size, 3, 3)), G, inertial=False)
    np.testing.assert_allclose(h[:, :3], np.einsum("tji,j->ti", R, [0, 0, 9.81]), atol=1e-12)
    np.testing.assert_allclose(h[:, 3:], 0.0, atol=1e-12)


def test_mass_schedule_changes_the_weight():
    t = np.array([0.0, 1.0, 2.0, 3.0])
    motion = ObjectMotion.at_rest(t, np.zeros(3), np.eye(3))
    h = scheduled_wrench(
        motion, Schedule([1.0, 2.0], [1.0, 0.5]), Schedule.constant(np.zeros(3)), Schedule.constant(np.zeros((3, 3))), G
    )
    np.testing.assert_allclose(h[:, 2], 9.81 * np.array([1.0, 1.0, 0.5, 0.5]))


def test_table_wrench_interpolates_and_holds_the_ends():
    table = np.array([[0, 0, 1, 0, 0, 0], [0, 0, 3, 0, 0, 1.0]])
    h = table_wrench(np.array([1.0, 2.0]), table, np.array([0.0, 1.5, 5.0]))
    np.testing.assert_allclose(h[:, 2], [1, 2, 3])
    np.testing.assert_allclose(h[:, 5], [0, 0.5, 1])


@pytest.mark.parametrize("method", ["spline", "savgol"])
def test_both_differentiation_methods_recover_a_constant_spin(method):
    t = np.linspace(0.0, 1.0, 201)
    R = np.stack([_rz(2.0 * tk) for tk in t])
    motion = ObjectMotion.from_poses(t, np.zeros((t.size, 3)), R, method=method)
    np.testing.assert_allclose(motion.omega_b[10:-10], np.tile([0, 0, 2.0], (t.size - 20, 1)), atol=1e-5)
    np.testing.assert_allclose(motion.omega_dot_b[10:-10], 0, atol=1e-3)
