"""Several robot sources (``robots:``) composed into ONE :class:`~gfocli.build.robot.RobotModel`.

Each source is loaded on its own (:mod:`gfocli.build.sources`), its joint, frame and geometry names get
its prefix, and pinocchio's ``appendModel`` attaches it to the world frame at its base placement, in the
order of the list: joints, frames, Jacobians and ``tau_e = M qdd + C qd + g`` (eq. 4) are those of the
same robots merged into one URDF under a world link with fixed joints. The collision and visual
geometry are composed the same way (the ``appendModel`` overload with GeometryModels) on first use.
The couplings of each source keep their meaning with prefixed names.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import pinocchio as pin

from ..exceptions import GfoError, RobotModelError
from ..scenario.spec import RobotSpec
from .robot import RobotModel
from .sources import JointInfo, load_source

Part = tuple[str, RobotModel, pin.SE3]


def load_robot_spec(spec: RobotSpec, error: Callable[[str, str], GfoError], path: Path) -> RobotModel:
    """The robot of a scenario's ``robot:`` or ``robots:``; ``error(key, message)`` makes the error of a
    key path (``robots[1].urdf``, ``robots[1].prefix``); ``path``: the scenario (a composed robot's
    :attr:`RobotModel.path`)."""
    loaded = [_load(s, error) for s in spec.sources]
    if not spec.parts:
        return loaded[0]
    clash = name_clash([(s.prefix, r) for s, r in zip(spec.parts, loaded, strict=True)])
    if clash is not None:
        i, j, what, name = clash
        raise error(f"{spec.parts[i].key}.prefix" if spec.parts[i].prefix else spec.parts[i].key,
                    f"prefix {spec.parts[i].prefix!r} makes {what} {name!r} equal to one of {spec.parts[j].key}; "
                    "give the robots prefixes that keep every name apart")
    parts = [(s.prefix, r, pin.SE3(s.rotation, s.position)) for s, r in zip(spec.parts, loaded, strict=True)]
    return compose(parts, path)


def _load(spec: RobotSpec, error: Callable[[str, str], GfoError]) -> RobotModel:
    try:
        return load_source(spec)
    except RobotModelError as err:
        key = f"{spec.key}.{spec.source}"
        if spec.couplings and "coupl" in str(err).replace("robot.couplings", ""):
            key = f"{spec.key}.couplings"
        raise error(key, str(err)) from None


def _names(robot: RobotModel) -> dict[str, str]:
    """Every joint and frame name of a source (not the universe), -> ``joint`` or ``frame``."""
    out = {robot.model.frames[f].name: "frame" for f in range(1, robot.model.nframes)}
    out.update({robot.model.names[j]: "joint" for j in range(1, robot.model.njoints)})
    return out


def name_clash(parts: Sequence[tuple[str, RobotModel]]) -> tuple[int, int, str, str] | None:
    """``(i, j, "joint" | "frame", name)``: the first prefixed name of source i that source j < i (or
    the world) already has; None when every name is apart."""
    seen: dict[str, int] = {"universe": -1}
    for i, (prefix, robot) in enumerate(parts):
        names = _names(robot)
        for name, what in names.items():
            full = prefix + name
            if full in seen:
                return i, seen[full], what, full
        seen.update({prefix + n: i for n in names})
    return None


def prefixed_model(model: pin.Model, prefix: str) -> pin.Model:
    """A copy of ``model`` with ``prefix`` before each joint and frame name (not the universe)."""
    out = pin.Model(model)
    out.name = prefix + model.name
    for j in range(1, out.njoints):
        out.names[j] = prefix + out.names[j]
    for f in range(1, out.nframes):
        frame = out.frames[f]
        frame.name = prefix + frame.name
        out.frames[f] = frame
    return out


def prefixed_geometry(geom: pin.GeometryModel, prefix: str) -> pin.GeometryModel:
    """A copy of ``geom`` with ``prefix`` before each geometry object's name."""
    out = pin.GeometryModel()
    for obj in geom.geometryObjects:
        copy = obj.copy()
        copy.name = prefix + obj.name
        out.addGeometryObject(copy)
    return out


def compose(parts: Sequence[Part], path: Path) -> RobotModel:
    """ONE robot of ``(prefix, source robot, base placement in the world)``, attached in order to the
    world frame by ``pin.appendModel``; joint limits, types and couplings of each source kept."""
    world = pin.Model()
    for prefix, robot, placement in parts:
        world = pin.appendModel(world, prefixed_model(robot.model, prefix), 0, placement)
    world.name = "+".join(prefix + robot.name for prefix, robot, _ in parts)
    info: dict[str, JointInfo] = {}
    couplings: dict[str, tuple[str, float, float]] = {}
    for prefix, robot, _ in parts:
        lower, upper = robot.position_limits()
        effort = robot.effort_limits()
        for i, name in enumerate(robot.joint_names):
            info[prefix + name] = JointInfo(robot.joint_types[i], float(effort[i]), float(lower[i]), float(upper[i]))
        couplings.update({prefix + dep: (prefix + master, k, o) for dep, (master, k, o) in robot.couplings.items()})
    out = RobotModel(world, info, couplings, path, ())
    out.kind = "composed"
    out.parts = tuple(parts)
    out.geometry_loader = lambda kind: composed_geometry(parts, kind, out.model)
    return out


def composed_geometry(parts: Sequence[Part], kind: str, model: pin.Model) -> pin.GeometryModel:
    """The ``collision`` or ``visual`` geometry of the sources, prefixed and composed with the model by
    the ``appendModel`` overload that takes GeometryModels (the same model as :func:`compose`'s)."""
    world, geom = pin.Model(), pin.GeometryModel()
    seen: dict[str, str] = {}
    for prefix, robot, placement in parts:
        g = prefixed_geometry(robot.geometry(kind), prefix)
        for obj in g.geometryObjects:
            if obj.name in seen:
                raise RobotModelError(f"the {kind} geometry object {obj.name!r} of {prefix + robot.name} has "
                                      f"the name of one of {seen[obj.name]}; give the robots other prefixes")
            seen[obj.name] = prefix + robot.name
        world, geom = pin.appendModel(world, prefixed_model(robot.model, prefix), geom, g, 0, placement)
    assert world.njoints == model.njoints and world.nframes == model.nframes  # the same composition
    return geom


__all__ = ["Part", "compose", "composed_geometry", "load_robot_spec", "name_clash", "prefixed_geometry",
           "prefixed_model"]
