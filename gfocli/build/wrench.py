"""The object wrench h_e(t) that the contacts must exert (eq. 1), from Newton-Euler or from a table.

Conventions: the object frame O has its origin at the object reference point; ``R`` (3, 3) is O's
orientation in the world and ``p`` (3,) its origin in the world. ``omega_b``, ``omega_dot_b`` are the
angular velocity and acceleration of O expressed in O (``omega_b = R^T omega_w``; because
``d/dt (R^T omega_w) = R^T omega_dot_w`` the body acceleration is the rotated world one). ``h_e`` is
``[f; n]``, the resultant force [N] and the moment [N m] about O's origin of the contact wrenches,
expressed in O:

    f = m (R^T a_o + omega_dot_b x r + omega_b x (omega_b x r) - R^T g)
    n = I_c omega_dot_b + omega_b x (I_c omega_b) + r x f

with ``r`` the centre of mass in O, ``I_c`` the inertia about the centre of mass in O, ``a_o`` the
world acceleration of O's origin and ``g`` the gravity vector in the world. For an object at rest
``h_e = [R^T (-m g); r x R^T (-m g)]``: minus the weight and its moment. The rates of m, r and I_c
(water pouring out) are not included: the inertial parameters are taken as frozen at each instant.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..model.rotations import continuous_quaternions, matrix_to_quaternion, quaternion_conjugate, quaternion_product_vec
from ..model.schedule import Schedule
from .interp import differentiate

Array = NDArray[np.float64]


@dataclass(frozen=True)
class ObjectMotion:
    """Pose, velocity and acceleration of the object frame at T times.

    Args:
        times: (T,) [s].
        position: origin in the world (T, 3) [m].
        rotation: orientation in the world (T, 3, 3).
        acceleration: world acceleration of the origin (T, 3) [m/s^2].
        omega_b: angular velocity in the object frame (T, 3) [rad/s].
        omega_dot_b: angular acceleration in the object frame (T, 3) [rad/s^2].
    """

    times: Array
    position: Array
    rotation: Array
    acceleration: Array
    omega_b: Array
    omega_dot_b: Array

    @classmethod
    def at_rest(cls, times: Array, position: Array, rotation: Array) -> ObjectMotion:
        """A constant pose at every time."""
        T = len(times)
        return cls(
            times=np.asarray(times, dtype=float),
            position=np.broadcast_to(np.asarray(position, dtype=float), (T, 3)).copy(),
            rotation=np.broadcast_to(np.asarray(rotation, dtype=float), (T, 3, 3)).copy(),
            acceleration=np.zeros((T, 3)),
            omega_b=np.zeros((T, 3)),
            omega_dot_b=np.zeros((T, 3)),
        )

    @classmethod
    def from_poses(
        cls,
        times: Array,
        position: Array,
        rotation: Array,
        method: str = "spline",
        window: int = 9,
        order: int = 3,
    ) -> ObjectMotion:
        """Velocities and accelerations of a sampled pose trajectory by smooth differentiation.

        The orientation is differentiated as a unit quaternion ``q(t)`` (signs made continuous):
        ``omega_b = 2 vec(q* q')`` and ``omega_dot_b = 2 vec(q* q'')`` (``q'* q'`` is real).
        See :func:`gfocli.build.trajectory.differentiate` for the methods.
        """
        times = np.asarray(times, dtype=float)
        position = np.asarray(position, dtype=float)
        rotation = np.asarray(rotation, dtype=float)
        if len(times) < 2:
            return cls.at_rest(times, position[0], rotation[0])
        _, _, acc = differentiate(times, position, method, window, order)
        quat = matrix_to_quaternion(rotation)  # xyzw
        quat = continuous_quaternions(quat)
        _, dq, ddq = differentiate(times, quat, method, window, order)
        omega_b = 2.0 * quaternion_product_vec(quaternion_conjugate(quat), dq)
        omega_dot_b = 2.0 * quaternion_product_vec(quaternion_conjugate(quat), ddq)
        return cls(times, position, rotation, acc, omega_b, omega_dot_b)


def inertial_wrench(
    motion: ObjectMotion,
    mass: Array,
    com: Array,
    inertia: Array,
    gravity: Array,
    inertial: bool = True,
) -> Array:
    """``h_e`` (T, 6) [N, N m] in the object frame about its origin, by Newton-Euler (module docstring).

    Args:
        motion: the object's pose and its derivatives.
        mass: (T,) [kg]; com: (T, 3) [m], object frame; inertia: (T, 3, 3) [kg m^2] about the com,
            object frame.
        gravity: world gravity vector (3,) [m/s^2].
        inertial: include the inertial terms; ``False`` balances gravity only.
    """
    R = motion.rotation
    Rt = np.swapaxes(R, 1, 2)
    g_b = Rt @ np.asarray(gravity, dtype=float)  # (T, 3)
    r = np.asarray(com, dtype=float)
    m = np.asarray(mass, dtype=float)[:, None]
    I_c = np.asarray(inertia, dtype=float)
    if inertial:
        w, dw = motion.omega_b, motion.omega_dot_b
        a_b = (
            np.einsum("tij,tj->ti", Rt, motion.acceleration)
            + np.cross(dw, r)
            + np.cross(w, np.cross(w, r))
        )
        f = m * (a_b - g_b)
        Iw = np.einsum("tij,tj->ti", I_c, w)
        n = np.einsum("tij,tj->ti", I_c, dw) + np.cross(w, Iw) + np.cross(r, f)
    else:
        f = -m * g_b
        n = np.cross(r, f)
    return np.concatenate([f, n], axis=1)


def scheduled_wrench(
    motion: ObjectMotion,
    mass: Schedule,
    com: Schedule,
    inertia: Schedule,
    gravity: Array,
    inertial: bool = True,
) -> Array:
    """:func:`inertial_wrench` with the inertial parameters evaluated from their schedules."""
    t = motion.times
    return inertial_wrench(motion, mass(t).reshape(-1), com(t), inertia(t), gravity, inertial)


def table_wrench(table_times: Array, table: Array, times: Array) -> Array:
    """An explicit wrench table (K, 6) at ``table_times`` (K,), linearly interpolated at ``times``
    (constant outside the table's range), shape (T, 6)."""
    return Schedule(np.asarray(table_times, dtype=float), np.asarray(table, dtype=float))(times)
