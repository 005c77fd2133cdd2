"""Contacts placed from geometry (``at: surface``, docs/scenario.md "Contacts placed from geometry").

At the contact's reference step k (``at: {surface: true, step: k}``, default 0), with the robot at q(t_k)
and the object at its pose then:

1. the contact frame's link is the link the frame belongs to (the frame itself when it is a link, the
   child link of a fixed joint frame, the parent link of an operational frame); its collision geometry
   is the robot's collision shapes of that link (URDF or MJCF; prefixed in a composed robot;
   :meth:`~gfocli.build.robot.RobotModel.geometry`);
2. coal measures the signed distance from each of those shapes to the object's shape
   (:class:`~gfocli.build.object_shape.ObjectGeometry`) and keeps the nearest one; its witness point on the
   link (the link's point nearest to the object, or its deepest point inside it when they overlap) goes
   to the nearest point of the object's surface, where the link touches or would touch it (analytic
   signed distance for the primitive shapes: exactly on the surface; coal for a mesh);
3. the contact is put there, fixed in the contact frame (``offset``), with the surface's inward normal
   there as a fixed axis of that frame (``normal: {axis: [...]}``).

The placed contact lies on the surface at step k by construction; how far the link's geometry itself is
from the surface (``link_gap``: > 0 a gap, < 0 overlapping) is reported with it, and the contact's
distance to the surface at every step is checked by :mod:`gfocli.analysis.contact_gap`.
"""

from __future__ import annotations

import dataclasses
import json
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ..exceptions import RobotModelError
from ..scenario import Scenario
from ..scenario.spec import ContactSpec, NormalSpec
from .object_shape import ObjectGeometry
from .robot import RobotModel

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Placement:
    """Where a contact was placed.

    Args:
        name: the contact; key: its key path (``contacts[2]``); frame: its robot frame; link: the link whose
            collision geometry was used; geometry: that geometry's name (pinocchio's).
        step, time: the reference step and its time [s].
        offset: the contact point in the frame (3,) [m]; normal: the inward normal in the frame (3,) [-].
        point_object: the contact point in the object frame (3,) [m].
        link_gap: signed distance from the link's geometry to the object at that step [m] (< 0 overlapping).
        shape: the object's shape, described (``sphere (radius 0.03 m)``).
    """

    name: str
    key: str
    frame: str
    link: str
    geometry: str
    step: int
    time: float
    offset: Array
    normal: Array
    point_object: Array
    link_gap: float
    shape: str

    def line(self) -> str:
        """One line for the terminal."""
        off = ", ".join(f"{x * 1e3:.4g}" for x in self.offset)
        nrm = ", ".join(f"{x:.4g}" for x in self.normal)
        gap = self.link_gap * 1e3
        where = (f"{gap:.3g} mm from" if gap >= 0 else f"{-gap:.3g} mm inside")
        return (f"contact {self.name} placed at step {self.step} (t = {self.time:g} s) on the object's {self.shape}: "
                f"offset [{off}] mm, normal [{nrm}] in frame {self.frame} (the collision geometry of link "
                f"{self.link} is {where} the object)")


def _link_frame(model: pin.Model, fid: int) -> int | None:
    """The link (BODY frame) a frame belongs to: itself, the child link of a joint frame, or the parent
    link of an operational frame; None for the world frame (``universe``) and a frame of no link."""
    if fid == 0:  # pinocchio's universe frame: the world, no link (its "children" are every root link)
        return None
    frame = model.frames[fid]
    if frame.type == pin.FrameType.BODY:
        return fid
    if frame.type in (pin.FrameType.FIXED_JOINT, pin.FrameType.JOINT):
        for j, f in enumerate(model.frames):
            if f.type == pin.FrameType.BODY and f.parentFrame == fid:
                return j
        return None
    parent = int(frame.parentFrame)
    return parent if parent != 0 and model.frames[parent].type == pin.FrameType.BODY else None


def _source_of(scenario: Scenario, robot: RobotModel, link: str) -> str:
    """The robot file a link comes from: ``hand.urdf``; for a composed robot the source's file and its
    ``robots:`` entry, ``panda.urdf (robots[0])``."""
    for i, (prefix, part, _) in enumerate(robot.parts):
        if link.startswith(prefix) and part.model.existFrame(link[len(prefix):]):
            parts = scenario.robot.parts
            key = parts[i].key if i < len(parts) else f"robots[{i}]"
            return f"{part.path.name} ({key})"
    return robot.path.name


def _transform(R: Array, p: Array) -> Any:
    import coal

    return coal.Transform3s(np.ascontiguousarray(R, dtype=float), np.ascontiguousarray(p, dtype=float))


def place_contacts(
    scenario: Scenario, robot: RobotModel, q: Array, times: Array, object_position: Array, object_rotation: Array,
) -> tuple[Scenario, tuple[Placement, ...]]:
    """The scenario with every ``at: surface`` contact placed (its ``offset`` and ``normal`` filled in,
    its ``placement`` kept), and where each one went. ``q`` (T, n_ind) [rad or m], ``times`` (T,) [s] and
    the object pose (T, 3), (T, 3, 3) are the run's steps. ScenarioError at the contact when its reference
    step is beyond the trajectory, its frame belongs to no link, its link has no collision geometry or is
    farther than ``contact_tolerance`` outside the object at the reference step."""
    import coal

    shape = scenario.object.shape
    assert shape is not None  # validated: a placed contact needs object.shape
    obj = ObjectGeometry(shape)
    obj_geom = obj.coal_geometry()
    try:
        geoms = robot.geometry("collision")
    except RobotModelError as err:
        raise scenario.error("robot", str(err)) from None
    model = robot.model
    contacts: list[ContactSpec] = []
    placements: list[Placement] = []
    T = int(times.shape[0])
    for c in scenario.contacts:
        if c.placement is None:
            contacts.append(c)
            continue
        k = c.placement.step
        if k >= T:
            raise scenario.error(c.placement.key, f"step {k} is beyond the run's steps 0..{T - 1}")
        fid = robot.frame_id(c.frame)
        link_id = _link_frame(model, fid)
        if link_id is None:
            raise scenario.error(
                c.placement.key,
                f"frame {c.frame!r} belongs to no link of the robot, so there is no geometry to place the "
                "contact from: use a link's frame, or give the contact's offset and normal instead",
            )
        link = model.frames[link_id].name
        mine = [g for g in geoms.geometryObjects if int(g.parentFrame) == link_id]
        if not mine:
            raise scenario.error(
                c.placement.key,
                f"link {link!r} (of frame {c.frame!r}) has no collision geometry in "
                f"{_source_of(scenario, robot, link)}: "
                "give the contact's offset and normal instead",
            )
        state = robot.compute(q[k])
        R_f, p_f = state.placement(c.frame)
        R_l, p_l = state.placement(link)
        link_in_joint = model.frames[link_id].placement
        R_o, p_o = object_rotation[k], object_position[k]
        best: tuple[float, Array, str] | None = None
        for g in mine:
            local = link_in_joint.inverse() * g.placement  # the geometry in the link frame
            res = coal.DistanceResult()
            d = coal.distance(obj_geom, _transform(R_o, p_o), g.geometry,
                              _transform(R_l @ local.rotation, p_l + R_l @ local.translation),
                              coal.DistanceRequest(), res)
            if best is None or d < best[0]:
                best = (float(d), np.asarray(res.getNearestPoint2(), dtype=float).copy(), str(g.name))
        assert best is not None
        link_gap, witness, geometry = best
        if link_gap > scenario.contact_tolerance:  # overlap is expected (a fingertip's sphere in the ball)
            raise scenario.error(
                c.placement.key,
                f"link {link!r} (of frame {c.frame!r}) is {link_gap * 1e3:.4g} mm from the object at step {k}, "
                f"more than contact_tolerance ({scenario.contact_tolerance * 1e3:.4g} mm): a wrong frame or "
                "object pose? (a contact is placed where its link touches the object)",
            )
        # the link's witness point (its point nearest to the object, or deepest inside it) projected onto
        # the surface along the surface's normal: coal's witness on the object exactly on the analytic
        # surface, with the normal well defined on a box's edge too
        p_link = R_o.T @ (witness - p_o)
        gap, inward = obj.signed_distance(p_link)
        surface = p_link + gap * inward
        offset = R_f.T @ (p_o + R_o @ surface - p_f)
        normal = R_f.T @ (R_o @ inward)
        normal = normal / float(np.linalg.norm(normal))
        # the contact uses the normal as the scenario's validation makes it of the printed one (it divides by
        # its norm again), so that the frozen contacts (frozen_contacts) give the same numbers to the bit
        used = normal / float(np.linalg.norm(normal))
        contacts.append(dataclasses.replace(c, offset=offset, normal=NormalSpec("axis", used)))
        placements.append(Placement(c.name, c.key, c.frame, link, geometry, k, float(times[k]), offset, normal,
                                    surface, link_gap, obj.describe()))
    return dataclasses.replace(scenario, contacts=tuple(contacts)), tuple(placements)


_PLAIN = re.compile(r"[A-Za-z_][A-Za-z0-9_.\-]*")
_YAML_WORDS = {"true", "false", "yes", "no", "on", "off", "null", "y", "n", "~"}


def _scalar(v: str | float) -> str:
    """A YAML scalar that reads back as ``v`` exactly (floats by their shortest round-trip repr)."""
    if isinstance(v, float):
        return repr(v)
    return v if _PLAIN.fullmatch(v) and v.lower() not in _YAML_WORDS else json.dumps(v)


def _vector(v: Array) -> str:
    return "[" + ", ".join(_scalar(float(x)) for x in v) + "]"


def frozen_contacts(contacts: Sequence[ContactSpec], placements: Sequence[Placement]) -> list[str]:
    """The ``contacts:`` block of a scenario as YAML lines, every contact with its ``offset`` and ``normal``
    written out (``placements``: where the placed ones went), so that pasting it over the scenario's block
    freezes the placement: a placed contact reads back as the same numbers to the last bit."""
    placed = {p.name: p for p in placements}
    lines = ["contacts:"]
    for c in contacts:
        normal = placed[c.name].normal if c.name in placed else c.normal.vector
        items = [f"name: {_scalar(c.name)}", f"hand: {_scalar(c.hand)}", f"frame: {_scalar(c.frame)}",
                 f"model: {c.model}", f"mu: {_scalar(float(c.mu))}"]
        if c.model == "sfc":
            items.append(f"mu_t: {_scalar(float(c.mu_t))}")
        if c.friction_reserve != 1.0:
            items.append(f"friction_reserve: {_scalar(float(c.friction_reserve))}")
        items.append(f"offset: {_vector(c.offset)}")
        items.append(f"normal: {{{c.normal.kind}: {_vector(normal)}}}")
        lines.append("  - {" + ", ".join(items) + "}")
    return lines


__all__ = ["Placement", "frozen_contacts", "place_contacts"]
