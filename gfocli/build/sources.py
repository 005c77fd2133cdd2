"""One robot source into a :class:`~gfocli.build.robot.RobotModel`: a URDF file, an example-robot-data
robot, or an MJCF file through pinocchio's MJCF parser.

An MJCF file's joint couplings are its ``<equality><joint joint1 joint2 polycoef>`` elements: MuJoCo's
``q1 = a0 + a1 q2 + a2 q2^2 + ...`` (joints without a ``ref``) is the coupling ``q1 = a1 q2 + a0`` when
``a2 = a3 = a4 = 0`` (``q_all = S q_ind + offset``, the independent-joint view of eq. (4)). Any other
active equality (``connect``, ``weld``, ``tendon``, a non-linear polynomial, a joint held fixed without
``joint2``, a coupled joint with a ``ref``) is not such a coupling and is refused. ``<include>`` is not
supported yet (refused), nor a ``<default>`` class that sets a joint ``ref`` in a file with couplings
(default classes are not resolved here).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Mapping
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from ..exceptions import RobotModelError
from ..scenario.spec import RobotSpec
from .robot import RobotModel, _joint_type

Coupling = tuple[str, float, float]


class JointInfo(NamedTuple):
    """What :class:`RobotModel` reads of a joint: its type (revolute, continuous, prismatic), effort
    limit [N m or N] (``inf`` or 0: none) and position limits [rad or m]."""

    type: str
    effort: float
    lower: float
    upper: float


def load_source(spec: RobotSpec) -> RobotModel:
    """The robot of one source (``urdf``, ``example_robot_data`` or ``mjcf``) with its couplings, in
    its own names (no prefix, no placement: :mod:`gfocli.build.compose` adds those)."""
    if spec.example_robot_data is not None:
        return RobotModel.from_example_robot_data(spec.example_robot_data, couplings=spec.couplings)
    if spec.mjcf is not None:
        return load_mjcf(spec.mjcf, couplings=spec.couplings)
    assert spec.urdf is not None  # the scenario gives exactly one source
    return RobotModel.from_urdf(spec.urdf, package_dirs=spec.package_dirs, couplings=spec.couplings)


def load_mjcf(path: str | Path, couplings: Mapping[str, Coupling | None] | None = None) -> RobotModel:
    """An MJCF robot: pinocchio's model (``pin.buildModelFromMJCF``), its joint equalities as couplings
    (a coupling given here replaces the joint's equality; ``None`` drops it), effort limits from
    ``actuatorfrcrange`` and position limits from ``range`` as pinocchio reads them; geometry from
    ``pin.buildGeomFromMJCF`` on first use."""
    path = Path(path)
    try:
        root = ET.fromstring(path.read_text())
    except OSError as err:
        raise RobotModelError(f"{path}: cannot read the MJCF file: {err.strerror or err}") from err
    except ET.ParseError as err:
        raise RobotModelError(f"{path}: not valid XML: {err}") from err
    if root.tag != "mujoco":
        raise RobotModelError(f"{path}: not an MJCF file (root element <{root.tag}>, expected <mujoco>)")
    given = dict(couplings or {})
    mimics = {dep: c for dep, c in joint_equalities(root, path).items() if dep not in given}
    mimics.update({dep: c for dep, c in given.items() if c is not None})
    try:
        model = pin.buildModelFromMJCF(str(path))
    except (RuntimeError, ValueError) as err:
        raise RobotModelError(f"{path}: pinocchio cannot load the MJCF file: {err}") from err
    info = {}
    for j in range(1, model.njoints):
        jm = model.joints[j]
        if jm.nv != 1:
            continue  # RobotModel refuses it, naming the joint
        info[model.names[j]] = JointInfo(
            _joint_type(jm.shortname(), None), float(model.effortLimit[jm.idx_v]),
            float(model.lowerPositionLimit[jm.idx_q]), float(model.upperPositionLimit[jm.idx_q]),
        )
    robot = RobotModel(model, info, mimics, path, (path.resolve().parent,))
    robot.kind = "mjcf"

    def geometry(kind: str) -> pin.GeometryModel:
        gtype = pin.GeometryType.COLLISION if kind == "collision" else pin.GeometryType.VISUAL
        try:
            return pin.buildGeomFromMJCF(robot.model, str(path), gtype)
        except (RuntimeError, ValueError) as err:
            raise RobotModelError(f"{path}: pinocchio cannot load the {kind} geometry: {err}") from err

    robot.geometry_loader = geometry
    return robot


def joint_equalities(root: ET.Element, path: Path) -> dict[str, Coupling]:
    """The active ``<equality>`` elements of an MJCF tree as couplings ``joint1 -> (joint2, a1, offset)``;
    RobotModelError naming the file and the first equality that is not a linear joint coupling."""
    include = next(root.iter("include"), None)
    if include is not None:
        raise RobotModelError(f"{path}: <include file={include.get('file', '')!r}> is not supported yet (the "
                              "included file's joints and equalities would be missed): merge it into one file")
    defaults = [j for d in root.iter("default") for j in d.findall("joint") if j.get("ref") is not None]
    refs = {j.get("name", ""): _number(j.get("ref", "0"), f"{path}: <joint name={j.get('name', '')!r}> ref")
            for j in root.iter("joint") if j not in defaults}
    out: dict[str, Coupling] = {}
    for block in root.findall("equality"):
        for i, eq in enumerate(block):
            if eq.get("active", "true") == "false":
                continue  # an inactive equality constrains nothing
            attrs = " ".join(f"{k}={v!r}" for k, v in eq.attrib.items())
            what = f"{path}: <equality> element {i} <{eq.tag}{' ' + attrs if attrs else ''}>"
            if eq.tag != "joint":
                raise RobotModelError(f"{what} is not a joint coupling; only <joint joint1 joint2 polycoef> "
                                      "with a linear polycoef maps to couplings")
            dep, master = eq.get("joint1"), eq.get("joint2")
            coef = np.array([_number(x, f"{what}: polycoef") for x in eq.get("polycoef", "0 1 0 0 0").split()]
                            + [0.0] * 5)[:5]
            if not dep or not master:
                raise RobotModelError(f"{what} holds joint {dep!r} fixed: not a coupling of two joints")
            if np.any(coef[2:] != 0):
                raise RobotModelError(f"{what}: polycoef {coef.tolist()} is not linear (a2 = a3 = a4 = 0 "
                                      "makes a coupling q1 = a1 q2 + offset)")
            if dep in out:
                raise RobotModelError(f"{what}: joint {dep!r} is coupled twice")
            with_ref = [n for n in (dep, master) if refs.get(n, 0.0) != 0.0]
            if with_ref:  # MuJoCo's polynomial is about the refs; pinocchio's q is not shifted by them
                raise RobotModelError(f"{what}: joint {with_ref[0]!r} has a ref; couplings of joints with "
                                      "a ref are not supported")
            out[dep] = (master, float(coef[1]), float(coef[0]))
    if out:
        for d in root.iter("default"):
            for j in d.findall("joint"):
                if j.get("ref") is not None and _number(j.get("ref", "0"), f"{path}: <default> joint ref") != 0.0:
                    cls = d.get("class", "main")
                    raise RobotModelError(f"{path}: <default class={cls!r}> sets a joint ref ({j.get('ref')}); "
                                          "couplings of joints with a ref are not supported, and default "
                                          "classes are not resolved: remove the ref")
    return out


def _number(text: str | None, what: str) -> float:
    """A number of the MJCF file; RobotModelError naming ``what`` otherwise."""
    try:
        return float(text if text is not None else "")
    except ValueError:
        raise RobotModelError(f"{what}: {text!r} is not a number") from None


__all__ = ["JointInfo", "joint_equalities", "load_mjcf", "load_source"]
