"""The validated scenario's blocks: frozen dataclasses (format: docs/scenario.md).

:class:`~gfocli.scenario.Scenario` holds one of each; :mod:`gfocli.scenario.validate` builds them from the
YAML tree.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ..model.schedule import Schedule

Array = NDArray[np.float64]

#: the hand of a contact that names none
DEFAULT_HAND = "right"


@dataclass(frozen=True)
class RobotSpec:
    """The robot: one source (a URDF file, an example-robot-data name or an MJCF file), or several
    sources composed into one model (``robots:``, :mod:`gfocli.build.compose`).

    Args:
        urdf: URDF path (resolved against the scenario's folder), or None.
        example_robot_data: robot name in example-robot-data, or None.
        package_dirs: folders searched for ``package://`` meshes.
        couplings: dependent joint -> (independent joint, multiplier [-], offset [rad or m]), on top of
            the URDF's mimic joints (MJCF: its joint equalities), replacing the joint's tag; ``None``
            drops the joint's tag. In the source's own joint names (without ``prefix``).
        mjcf: MJCF path, or None.
        prefix: put before each joint, frame and geometry name of this source (``robots:`` entries).
        position, rotation: the source's base placement in the world [m], (3, 3).
        key: the key path of this source in the scenario (``robot``, ``robots[1]``).
        parts: the ``robots:`` entries (each a single-source RobotSpec); empty for one source.
    """

    urdf: Path | None = None
    example_robot_data: str | None = None
    package_dirs: tuple[Path, ...] = ()
    couplings: Mapping[str, tuple[str, float, float] | None] = field(default_factory=dict)
    mjcf: Path | None = None
    prefix: str = ""
    position: Array = field(default_factory=lambda: np.zeros(3))
    rotation: Array = field(default_factory=lambda: np.eye(3))
    key: str = "robot"
    parts: tuple[RobotSpec, ...] = ()

    @property
    def source(self) -> str:
        """The source key of a single-source spec: ``urdf``, ``example_robot_data`` or ``mjcf``."""
        return "mjcf" if self.mjcf is not None else "example_robot_data" if self.example_robot_data else "urdf"

    @property
    def sources(self) -> tuple[RobotSpec, ...]:
        """The single-source specs: the ``robots:`` entries, or this one."""
        return self.parts or (self,)

    @property
    def files(self) -> tuple[Path, ...]:
        """The robot description files the scenario names (URDF, MJCF)."""
        return tuple(p for s in self.sources for p in (s.urdf, s.mjcf) if p is not None)


@dataclass(frozen=True)
class PoseSpec:
    """Where the object frame is.

    Args:
        source: ``"trajectory"`` (object pose datasets/columns of the trajectory), ``"constant"`` (fixed
            in the world) or ``"frame"`` (rigidly attached to a robot frame).
        position: constant position in the world, or offset in the robot frame (3,) [m].
        rotation: constant orientation in the world, or relative to the robot frame (3, 3).
        frame: the robot frame for ``"frame"``.
    """

    source: str
    position: Array = field(default_factory=lambda: np.zeros(3))
    rotation: Array = field(default_factory=lambda: np.eye(3))
    frame: str | None = None


@dataclass(frozen=True)
class ObjectShape:
    """The object's shape: drawn by ``gfo view``, the surface contacts are placed on (``at: surface``) and
    checked against along the trajectory (``contact/gap``, ``contact/normal_angle``).

    Args:
        type: ``"cylinder"``, ``"capsule"`` (axes along the object frame's z), ``"sphere"``, ``"box"``,
            centred at the object frame's origin, or ``"mesh"`` (a triangle mesh file, in the object frame).
        parameters: ``radius``, ``length`` [m] (cylinder, capsule: the length of its cylindrical part);
            ``radius`` [m] (sphere); ``size`` [x, y, z] [m] (box); ``scale`` [x, y, z] [-] (mesh).
        file: the mesh file (resolved against the scenario's folder), for ``"mesh"``.
    """

    type: str
    parameters: Mapping[str, float | tuple[float, ...]]
    file: Path | None = None


#: the keys of each object shape (a mesh's ``scale`` is optional)
SHAPE_KEYS = {"cylinder": ("radius", "length"), "sphere": ("radius",), "box": ("size",),
              "capsule": ("radius", "length"), "mesh": ("file",)}


@dataclass(frozen=True)
class ObjectSpec:
    """The grasped object: inertial parameters (schedules in time) and the pose source.

    Args:
        mass: [kg], shape ().
        com: centre of mass in the object frame (3,) [m].
        inertia: inertia about the centre of mass in the object frame (3, 3) [kg m^2].
        pose: where the object frame is.
        shape: the object's surface (``gfo view``, ``at: surface``, ``contact/gap``), or None.
    """

    mass: Schedule
    com: Schedule
    inertia: Schedule
    pose: PoseSpec
    shape: ObjectShape | None = None


@dataclass(frozen=True)
class PlacementSpec:
    """A contact placed from geometry (``at: surface``): at reference step ``step``, the point of the
    object's surface nearest to the collision geometry of the contact frame's link, fixed in that link,
    with the surface's inward normal (:mod:`gfocli.build.placement`).

    Args:
        step: the reference step (0-based, of the steps the run solves).
        key: its key path in the scenario (``contacts[2].at``).
    """

    step: int
    key: str


@dataclass(frozen=True)
class NormalSpec:
    """The inward contact normal (the direction the finger pushes in).

    Args:
        kind: ``"axis"`` (a direction fixed in the contact's robot frame), ``"object"`` (a direction fixed
            in the object frame) or ``"point"`` (towards a point fixed in the object frame).
        vector: the unit direction, or the point [m] for ``"point"``.
    """

    kind: str
    vector: Array


@dataclass(frozen=True)
class ContactSpec:
    """One contact.

    Args:
        name: unique name; hand: the hand's name (any name; hands are ordered as they first appear);
        frame: robot frame the contact is fixed to.
        model: ``"pcwf"`` or ``"sfc"``; mu: friction coefficient [-]; mu_t: torsional one [m] (SFC).
        offset: contact point in the robot frame (3,) [m].
        normal: the inward normal.
        key: its key path in the scenario (``contacts[2]``).
        friction_reserve: s >= 1: the forces are optimised inside the cone of ``mu / s`` (and ``mu_t / s``),
            so they keep at least ``1 - 1/s`` of the contact's friction in reserve (1: none).
        placement: the contact is placed from geometry (``at: surface``), or None; until the builder has
            placed it, ``offset`` is 0 and ``normal`` the frame's z axis (placeholders).
    """

    name: str
    hand: str
    frame: str
    model: str
    mu: float
    mu_t: float
    offset: Array
    normal: NormalSpec
    key: str
    friction_reserve: float = 1.0
    placement: PlacementSpec | None = None

    @property
    def design_mu(self) -> float:
        """The friction coefficient the forces are optimised with, ``mu / friction_reserve``."""
        return self.mu / self.friction_reserve

    @property
    def design_mu_t(self) -> float:
        """The torsional coefficient the forces are optimised with, ``mu_t / friction_reserve``."""
        return self.mu_t / self.friction_reserve


@dataclass(frozen=True)
class JointLimitRule:
    """Torque limits [N m] of the joints whose name matches ``pattern`` (``re.fullmatch``)."""

    pattern: str
    lower: float
    upper: float
    key: str


@dataclass(frozen=True)
class TorqueLimitSpec:
    """Torque limits: a default (``"urdf"`` effort limits, or ``(lower, upper)``), then rules in order,
    later ones overriding earlier ones."""

    default: str | tuple[float, float] = "urdf"
    joints: tuple[JointLimitRule, ...] = ()


@dataclass(frozen=True)
class WrenchSpec:
    """How h_e is obtained: Newton-Euler with ``gravity`` [m/s^2] (world) and optionally the inertial
    terms, or an explicit table (t [s], fx, fy, fz [N], mx, my, mz [N m], object frame). ``gravity``
    also acts on the robot (tau_e), with a table too."""

    gravity: Array = field(default_factory=lambda: np.array([0.0, 0.0, -9.81]))
    inertial: bool = True
    table: Path | None = None
    table_times: Array | None = None
    table_values: Array | None = None


@dataclass(frozen=True)
class TrajectorySpec:
    """The joint trajectory: a file (CSV or HDF5), or a generated constant configuration.

    Args:
        file: path (resolved against the scenario's folder) or None.
        generator: ``"constant"`` or None.
        q: generator joint values, ``(regex, value)`` in order, later ones overriding; others 0.
        duration, dt: generator length and sampling [s].
        derivatives: ``"spline"`` or ``"savgol"`` (see :mod:`gfocli.build.trajectory`); window, order: savgol.
    """

    file: Path | None = None
    generator: str | None = None
    q: tuple[tuple[str, float], ...] = ()
    duration: float = 0.0
    dt: float = 0.01
    derivatives: str = "spline"
    window: int = 9
    order: int = 3


__all__ = [
    "DEFAULT_HAND", "SHAPE_KEYS", "ContactSpec", "JointLimitRule", "NormalSpec", "ObjectShape", "ObjectSpec",
    "PlacementSpec", "PoseSpec", "RobotSpec", "TorqueLimitSpec", "TrajectorySpec", "WrenchSpec",
]
