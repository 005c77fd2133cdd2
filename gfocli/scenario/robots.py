"""The scenario's robot: ``robot:`` (one source) or ``robots:`` (several, composed into one model).

A source is ``urdf: path``, ``example_robot_data: NAME`` or ``mjcf: path``, with its own ``couplings``
(in its own joint names) and, in a ``robots:`` entry, a ``prefix`` put before each of its joint, frame
and geometry names and a base ``placement`` in the world. What needs the models themselves (a prefix
that makes two names equal) is checked when they are composed (:mod:`gfocli.build.compose`).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ..model.rotations import rpy_to_matrix
from .spec import RobotSpec
from .yamltree import Cursor, type_name

#: the keys of a robot source
SOURCE_KEYS = ("urdf", "example_robot_data", "mjcf")
#: what a prefix may hold: it becomes part of joint names (CSV columns, HDF5 labels, regexes)
PREFIX = re.compile(r"[A-Za-z0-9_./-]*")


def robot_block(root: Cursor, base: Path) -> RobotSpec:
    """The robot of a scenario root: exactly one of ``robot:`` and ``robots:``."""
    if root.has("robot") and root.has("robots"):
        raise root.get("robots").error("give either 'robot' (one robot) or 'robots' (a list), not both")
    if root.has("robot"):
        return _source(root.get("robot"), base, entry=False)
    if not root.has("robots"):
        raise root.error("missing required key 'robot' (or 'robots', a list of robots)")
    at = root.get("robots")
    items = at.sequence()
    if not items:
        raise at.error("expected at least one robot (a list of {urdf | example_robot_data | mjcf, prefix, "
                       "placement, couplings})")
    parts = tuple(_source(item, base, entry=True) for item in items)
    _check_prefixes(parts, items)
    return RobotSpec(parts=parts, key="robots")


def _source(at: Cursor, base: Path, entry: bool) -> RobotSpec:
    keys = (*SOURCE_KEYS, "package_dirs", "couplings") + (("prefix", "placement") if entry else ())
    at.mapping(keys)
    given = [k for k in SOURCE_KEYS if at.has(k)]
    if len(given) != 1:
        raise at.error("give exactly one of 'urdf', 'example_robot_data' or 'mjcf'"
                       + (f" (got {', '.join(given)})" if given else ""))
    source = given[0]
    couplings: dict[str, tuple[str, float, float] | None] = {}
    if at.has("couplings"):
        cp = at.get("couplings")
        cp.mapping(tuple(str(k) for k in (cp.value or {})) if isinstance(cp.value, dict) else ())
        for name, item in cp.items():
            if item.value is None:  # drop the URDF's <mimic> tag: the joint becomes independent
                couplings[str(name)] = None
                continue
            item.mapping(("joint", "multiplier", "offset"), required=("joint",))
            couplings[str(name)] = (
                item.get("joint").string(),
                item.get("multiplier").number() if item.has("multiplier") else 1.0,
                item.get("offset").number() if item.has("offset") else 0.0,
            )
    if at.has("package_dirs") and source != "urdf":
        raise at.get("package_dirs").error("only with 'urdf'")
    prefix = _prefix(at.get("prefix")) if at.has("prefix") else ""
    position, rotation = _placement(at.get("placement")) if at.has("placement") else (np.zeros(3), np.eye(3))
    common = {"couplings": couplings, "prefix": prefix, "position": position, "rotation": rotation,
              "key": at.key}
    if source == "example_robot_data":
        return RobotSpec(example_robot_data=at.get(source).string(), **common)  # type: ignore[arg-type]
    path = at.get(source).path(base)
    if source == "mjcf":
        return RobotSpec(mjcf=path, **common)  # type: ignore[arg-type]
    dirs: tuple[Path, ...] = ()
    if at.has("package_dirs"):
        pd = at.get("package_dirs")
        items = [pd] if isinstance(pd.value, str) else pd.sequence()
        dirs = tuple(item.path(base, "dir") for item in items)
    return RobotSpec(urdf=path, package_dirs=dirs, **common)  # type: ignore[arg-type]


def _prefix(at: Cursor) -> str:
    if not isinstance(at.value, str):
        raise at.error(f"expected a string (put before each joint, frame and geometry name), got "
                       f"{type_name(at.value)}")
    if not PREFIX.fullmatch(at.value):
        raise at.error(f"prefix {at.value!r}: expected letters, digits, '_', '.', '/' or '-'")
    return at.value


def _placement(at: Cursor) -> tuple[np.ndarray, np.ndarray]:
    """``{position: [x, y, z], rpy: [roll, pitch, yaw]}``: the robot's base in the world [m, rad]."""
    if not isinstance(at.value, dict):
        raise at.error("expected a pose {position: [x, y, z], rpy: [roll, pitch, yaw]}")
    at.mapping(("position", "rpy"))
    position = at.get("position").array((3,), " [x, y, z]") if at.has("position") else np.zeros(3)
    rpy = at.get("rpy").array((3,), " [roll, pitch, yaw]") if at.has("rpy") else np.zeros(3)
    return position, rpy_to_matrix(rpy)


def _check_prefixes(parts: tuple[RobotSpec, ...], items: list[Cursor]) -> None:
    """With several robots, the prefixes tell the robot of a name: at most one empty, and no non-empty
    prefix is the start of another (``left`` and ``left_arm_`` overlap)."""
    for i, (part, item) in enumerate(zip(parts, items, strict=True)):
        for j in range(i):
            other = parts[j]
            a, b = part.prefix, other.prefix
            if a == b or (a and b and (a.startswith(b) or b.startswith(a))):
                at = item.get("prefix") if item.has("prefix") else item
                what = f"the same prefix {a!r} as" if a == b else f"prefix {a!r} overlaps prefix {b!r} of"
                raise at.error(
                    f"{what} {other.key}: with several robots each needs its own prefix, none the start of "
                    "another (at most one robot without a prefix)"
                )


__all__ = ["PREFIX", "SOURCE_KEYS", "robot_block"]
