"""The world geometry of one time step, as stored in results files and drawn by ``gfo view``.

The builder has it at hand when it builds a step's problem (:meth:`gfocli.build.builder.ProblemBuilder.geometry`);
the results writer stores it per step (``robot/q``, ``contact/position_world``, ``contact/frame_world``,
``contact/force_world``, ``object/position``, ``object/rotation``; ``docs/results.md``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


@dataclass(frozen=True)
class StepGeometry:
    """Where the robot, the contacts and the object are at one step (world frame).

    Args:
        q: independent joint positions of the robot (nq,) [rad or m].
        contact_position: contact points (n, 3) [m].
        contact_frame: contact frames ``R_ci = [x_i y_i z_i]`` (n, 3, 3), z the inward normal.
        object_position: object frame origin (3,) [m].
        object_rotation: object frame orientation (3, 3).
    """

    q: Array
    contact_position: Array
    contact_frame: Array
    object_position: Array
    object_rotation: Array



def force_world(contact_frame: Array, wrench: Array) -> Array:
    """The force part of contact-frame wrenches (..., n, m >= 3) [N] rotated to the world by the contact
    frames (..., n, 3, 3): (..., n, 3) [N] (one step, or a block of steps)."""
    f = np.asarray(wrench, dtype=float)[..., :3]
    return (contact_frame @ f[..., None])[..., 0]  # (einsum is several times slower here)
