"""The scenario tree -> the validated blocks (format: docs/scenario.md).

Each block has its function (robot: :mod:`gfocli.scenario.robots`; object, contacts, hand_joints,
torque_limits, wrench, trajectory, solver, weights), walking the tree with a
:class:`~gfocli.scenario.yamltree.Cursor`: every error is a :class:`~gfocli.exceptions.ScenarioError` at
the key path and line of the culprit.
:func:`scenario_fields` checks the root mapping and runs them in order.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..build.trajectory import DIFF_METHODS, MAX_STEPS, check_times, read_csv, step_count_of
from ..exceptions import ProblemError, ScenarioError, SolverError
from ..model.contacts import CONTACT_MODELS
from ..model.problem import Weights
from ..model.rotations import quaternion_to_matrix, rpy_to_matrix
from ..model.schedule import Schedule
from ..solvers.settings import FIELDS, SolverSettings
from ..text import did_you_mean
from .robots import robot_block
from .spec import (
    DEFAULT_HAND,
    SHAPE_KEYS,
    Array,
    ContactSpec,
    JointLimitRule,
    NormalSpec,
    ObjectShape,
    ObjectSpec,
    PlacementSpec,
    PoseSpec,
    TorqueLimitSpec,
    TrajectorySpec,
    WrenchSpec,
)
from .yamltree import Cursor, type_name

#: what a hand name may be: it names HDF5 labels and report columns (``+`` joins hands in ``joint/hand``)
HAND_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]*")
AXES = {
    "x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0),
    "-x": (-1.0, 0.0, 0.0), "-y": (0.0, -1.0, 0.0), "-z": (0.0, 0.0, -1.0),
}
AXES.update({"+" + k: v for k, v in list(AXES.items()) if not k.startswith("-")})
WRENCH_COLUMNS = ("t", "fx", "fy", "fz", "mx", "my", "mz")


# -- the root ------------------------------------------------------------------------------------------------
TOP_KEYS = (
    "name", "description", "robot", "robots", "object", "contacts", "hand_joints", "torque_limits", "wrench",
    "trajectory", "dt", "steps", "solver", "weights", "friction_reserve", "contact_tolerance",
)

#: ``contact_tolerance``: the default [m] and the range accepted, (0, MAX] (docs/scenario.md)
CONTACT_TOLERANCE = 2e-3
MAX_CONTACT_TOLERANCE = 0.1


def scenario_fields(root: Cursor, base: Path) -> dict[str, Any]:
    """The validated blocks of a scenario tree, by :class:`~gfocli.scenario.Scenario` field name (every
    field but ``path``, ``text`` and ``locations``). Relative paths resolve against ``base``."""
    if root.value is None:
        raise root.error("the scenario is empty")
    root.mapping(TOP_KEYS, required=("name", "object", "contacts", "trajectory"))
    reserve = _friction_reserve(root.get("friction_reserve")) if root.has("friction_reserve") else 1.0
    contacts = _contacts(root.get("contacts"), reserve)
    hand_joints = _hand_joints(root.get("hand_joints"), contacts) if root.has("hand_joints") else None
    dt = root.get("dt").number(positive=True) if root.has("dt") else None
    steps = root.get("steps").integer(minimum=1) if root.has("steps") else None
    obj = _object(root.get("object"), base)
    if obj.shape is None:  # a contact placed on the surface needs the surface
        placed = [c for c in contacts if c.placement is not None]
        if placed:
            key = placed[0].placement.key  # type: ignore[union-attr]
            raise ScenarioError(root.file, key, "a contact placed at the object's surface needs object.shape "
                                "(sphere, box, cylinder, capsule or mesh)", root.locations.get(key))
    return {  # in this order: the first error found is the one reported
        "name": root.get("name").string(),
        "description": root.get("description").string() if root.has("description") else "",
        "robot": robot_block(root, base),
        "object": obj,
        "contacts": contacts,
        "contact_tolerance": _contact_tolerance(root.get("contact_tolerance")) if root.has("contact_tolerance")
        else CONTACT_TOLERANCE,
        "trajectory": _trajectory(root.get("trajectory"), base),
        "torque_limits": _torque_limits(root.get("torque_limits")) if root.has("torque_limits")
        else TorqueLimitSpec(),
        "wrench": _wrench(root.get("wrench"), base) if root.has("wrench") else WrenchSpec(),
        "hand_joints": hand_joints,
        "dt": dt,
        "steps": steps,
        "solver": _solver(root.get("solver")) if root.has("solver") else SolverSettings(),
        "weights": _weights(root.get("weights")) if root.has("weights") else Weights(),
    }


# -- the blocks -----------------------------------------------------------------------------------------------
def _patterns(at: Cursor) -> tuple[str, ...]:
    items = [at] if isinstance(at.value, str) else at.sequence()
    if not items:
        raise at.error("expected at least one joint-name pattern")
    return tuple(item.regex() for item in items)


def _hand_joints(
    at: Cursor, contacts: tuple[ContactSpec, ...]
) -> tuple[str, ...] | Mapping[str, tuple[str, ...]]:
    """``hand_joints``: patterns for every hand, or ``{hand: patterns}``."""
    if not isinstance(at.value, dict):
        return _patterns(at)
    hands = tuple(dict.fromkeys(c.hand for c in contacts))
    at.mapping(tuple(str(k) for k in at.value))
    out: dict[str, tuple[str, ...]] = {}
    for hand, item in at.items():
        if str(hand) not in hands:
            raise item.error(f"no contact is on hand {hand!r}; the hands are {', '.join(hands)}"
                             f"{did_you_mean(hand, hands)}")
        out[str(hand)] = _patterns(item)
    if not out:
        raise at.error("expected joint-name patterns per hand ({hand: [regex, ...]})")
    return out


def _schedule(at: Cursor, shape: tuple[int, ...], convert: Callable[[Cursor], Array]) -> Schedule:
    """A constant, or ``{t: [...], value: [...]}`` piecewise linear in time."""
    if isinstance(at.value, dict):
        at.mapping(("t", "value"), required=("t", "value"))
        t = at.get("t").array()
        if t.ndim != 1 or t.size == 0:
            raise at.get("t").error("expected a non-empty list of times")
        if np.any(np.diff(t) <= 0):
            raise at.get("t").error("times must be strictly increasing")
        vat = at.get("value")
        if not isinstance(vat.value, list) or len(vat.value) != t.size:
            raise vat.error(f"expected a list of {t.size} values (one per time)")
        values = np.array([convert(item) for item in vat.sequence()])
        return Schedule(t, values)
    return Schedule.constant(convert(at))


def _inertia(at: Cursor) -> Array:
    arr = at.array(what=" (3x3, or [Ixx, Iyy, Izz, Ixy, Ixz, Iyz])")
    if arr.shape == (6,):
        xx, yy, zz, xy, xz, yz = arr
        arr = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    elif arr.shape != (3, 3):
        raise at.error(f"expected a 3x3 matrix or 6 numbers [Ixx, Iyy, Izz, Ixy, Ixz, Iyz], got shape "
                       f"{list(arr.shape)}")
    if not np.allclose(arr, arr.T, atol=1e-12, rtol=1e-9):
        raise at.error("the inertia matrix must be symmetric")
    if np.min(np.linalg.eigvalsh(arr)) < -1e-12 * max(1.0, float(np.abs(arr).max())):
        raise at.error("the inertia matrix must be positive semi-definite")
    return arr


def _rotation(at: Cursor) -> Array:
    """``rpy`` [rad] (URDF convention R = Rz(yaw) Ry(pitch) Rx(roll)) or ``quaternion`` xyzw."""
    if at.has("rpy") and at.has("quaternion"):
        raise at.error("give either 'rpy' or 'quaternion', not both")
    if at.has("quaternion"):
        qa = at.get("quaternion")
        quat = qa.array((4,), " [x, y, z, w]")
        if np.linalg.norm(quat) < 1e-9:
            raise qa.error("zero quaternion")
        return quaternion_to_matrix(quat / np.linalg.norm(quat))
    if at.has("rpy"):
        return rpy_to_matrix(at.get("rpy").array((3,), " [roll, pitch, yaw]"))
    return np.eye(3)


def _pose_offset(at: Cursor) -> tuple[Array, Array]:
    at.mapping(("position", "rpy", "quaternion"))
    pos = at.get("position").array((3,)) if at.has("position") else np.zeros(3)
    return pos, _rotation(at)


def _contact_tolerance(at: Cursor) -> float:
    """``contact_tolerance: d`` [m], in (0, 0.1]: a contact further than d off the object's surface warns."""
    d = at.number(positive=True)
    if d > MAX_CONTACT_TOLERANCE:
        raise at.error(f"must be in (0, {MAX_CONTACT_TOLERANCE:g}] m (a contact further than this off the "
                       f"object's surface warns), got {d:g}")
    return d


def _object(at: Cursor, base: Path) -> ObjectSpec:
    at.mapping(("mass", "com", "inertia", "pose", "frame", "shape"), required=("mass",))
    mass = _schedule(at.get("mass"), (), lambda a: np.array(a.number(positive=True)))
    com = _schedule(at.get("com"), (3,), lambda a: a.array((3,))) if at.has("com") \
        else Schedule.constant(np.zeros(3))
    inertia = _schedule(at.get("inertia"), (3, 3), _inertia) if at.has("inertia") \
        else Schedule.constant(np.zeros((3, 3)))
    if at.has("frame"):
        frame = at.get("frame").string()
        pos, rot = _pose_offset(at.get("pose")) if at.has("pose") else (np.zeros(3), np.eye(3))
        pose = PoseSpec("frame", pos, rot, frame)
    elif not at.has("pose"):
        raise at.error("missing 'pose' (trajectory, or {position, rpy}) or 'frame'")
    elif at.get("pose").value == "trajectory":
        pose = PoseSpec("trajectory")
    elif isinstance(at.get("pose").value, str):
        raise at.get("pose").error(
            f"expected 'trajectory' or a mapping {{position, rpy}}, got {at.get('pose').value!r}"
        )
    else:
        pos, rot = _pose_offset(at.get("pose"))
        pose = PoseSpec("constant", pos, rot)
    shape = _shape(at.get("shape"), base) if at.has("shape") else None
    return ObjectSpec(mass, com, inertia, pose, shape)


def _shape(at: Cursor, base: Path) -> ObjectShape:
    """``{type: cylinder | capsule, radius, length}``, ``{type: sphere, radius}``, ``{type: box, size: [x, y,
    z]}`` or ``{type: mesh, file, scale}`` (the mesh is read here: a missing file or one that is not a mesh
    is an error at ``file``)."""
    at.mapping(("type", "radius", "length", "size", "file", "scale"), required=("type",))
    kind = at.get("type").string(tuple(SHAPE_KEYS))
    optional = ("scale",) if kind == "mesh" else ()
    at.mapping(("type", *SHAPE_KEYS[kind], *optional), required=("type", *SHAPE_KEYS[kind]))
    params: dict[str, float | tuple[float, ...]] = {}
    if kind == "mesh":
        from ..build.object_shape import load_mesh

        sub = at.get("file")
        path = base / sub.string()
        scale = at.get("scale").array((3,)) if at.has("scale") else np.ones(3)
        if not np.all(scale > 0):
            raise at.get("scale").error(f"every scale must be > 0, got {scale.tolist()}")
        try:
            load_mesh(path, scale)
        except ValueError as err:
            raise sub.error(str(err)) from None
        params["scale"] = tuple(float(x) for x in scale)
        return ObjectShape(kind, params, path)
    for key in SHAPE_KEYS[kind]:
        if key == "size":
            size = at.get(key).array((3,))
            if not np.all(size > 0):
                raise at.get(key).error(f"every size must be > 0, got {size.tolist()}")
            params[key] = tuple(float(x) for x in size)
        else:
            params[key] = at.get(key).number(positive=True)
    return ObjectShape(kind, params)


def _unit(at: Cursor, what: str) -> Array:
    v = at.array((3,))
    norm = float(np.linalg.norm(v))
    if norm < 1e-12:
        raise at.error(f"the {what} must not be zero")
    return v / norm


def _normal(at: Cursor) -> NormalSpec:
    at.mapping(("axis", "object", "point"))
    given = [k for k in ("axis", "object", "point") if at.has(k)]
    if len(given) != 1:
        raise at.error("give exactly one of axis (robot frame), object (direction in the object frame) "
                       "or point (towards a point in the object frame)")
    kind = given[0]
    sub = at.get(kind)
    if kind == "axis" and isinstance(sub.value, str):
        return NormalSpec("axis", np.array(AXES[sub.string(tuple(AXES))]))
    if kind == "point":
        return NormalSpec("point", sub.array((3,)))
    return NormalSpec(kind, _unit(sub, "normal"))


CONTACT_KEYS = ("name", "hand", "frame", "model", "mu", "mu_t", "offset", "normal", "friction_reserve", "at")

#: what ``at:`` accepts: ``surface``, or ``{surface: true, step: k}`` (docs/scenario.md, "Contacts placed
#: from geometry")
_AT_EXPECTED = "expected 'surface' or {surface: true, step: k} (placed at the object's surface at step k, default 0)"


def _placement(at: Cursor) -> PlacementSpec:
    """``at: surface`` or ``at: {surface: true, step: k}``: placed from geometry at reference step k."""
    if isinstance(at.value, str):
        if at.value != "surface":
            raise at.error(f"{_AT_EXPECTED}, got {at.value!r}")
        return PlacementSpec(0, at.key)
    if not isinstance(at.value, dict):
        raise at.error(f"{_AT_EXPECTED}, got {type_name(at.value)}")
    at.mapping(("surface", "step"), required=("surface",))
    if at.get("surface").value is not True:
        raise at.get("surface").error(f"expected true (the only placement there is), got {at.get('surface').value!r}")
    step = at.get("step").integer(minimum=0) if at.has("step") else 0
    return PlacementSpec(step, at.key)


def _friction_reserve(at: Cursor) -> float:
    """``friction_reserve: s``, a number >= 1 (the forces keep ``1 - 1/s`` of the friction in reserve)."""
    s = at.number()
    if not s >= 1.0:
        raise at.error(f"must be >= 1 (the forces are optimised with mu / friction_reserve; 1 keeps no "
                       f"reserve, 1.5 keeps a third of the friction), got {s:g}")
    return s


def _contacts(at: Cursor, default_reserve: float = 1.0) -> tuple[ContactSpec, ...]:
    items = at.sequence()
    if not items:
        raise at.error("expected at least one contact")
    out = []
    seen: dict[str, str] = {}
    for item in items:
        item.mapping(CONTACT_KEYS, required=("frame", "mu"))
        placement = _placement(item.get("at")) if item.has("at") else None
        if placement is not None and (item.has("offset") or item.has("normal")):
            given = " and ".join(k for k in ("offset", "normal") if item.has(k))
            raise item.get("at").error(f"give either at (placed from the geometry) or {given}, not both")
        if placement is None and not item.has("normal"):
            raise item.error("missing required key 'normal' (or 'at: surface': placed from the geometry)")
        frame = item.get("frame").string()
        name = item.get("name").string() if item.has("name") else frame
        if name in seen:
            raise (item.get("name") if item.has("name") else item).error(
                f"duplicate contact name {name!r} (also {seen[name]})"
            )
        seen[name] = item.key
        model = item.get("model").string(tuple(CONTACT_MODELS)) if item.has("model") else "pcwf"
        mu = item.get("mu").number(positive=True)
        if model == "sfc":
            if not item.has("mu_t"):
                raise item.error("a soft-finger (sfc) contact needs mu_t [m]")
            mu_t = item.get("mu_t").number(positive=True)
        else:
            mu_t = item.get("mu_t").number(positive=True) if item.has("mu_t") else 1.0
        out.append(ContactSpec(
            name=name,
            hand=_hand_name(item.get("hand")) if item.has("hand") else DEFAULT_HAND,
            frame=frame,
            model=model,
            mu=mu,
            mu_t=mu_t,
            offset=item.get("offset").array((3,)) if item.has("offset") else np.zeros(3),
            normal=_normal(item.get("normal")) if placement is None else NormalSpec("axis", np.array([0.0, 0.0, 1.0])),
            key=item.key,
            friction_reserve=_friction_reserve(item.get("friction_reserve")) if item.has("friction_reserve")
            else default_reserve,
            placement=placement,
        ))
    # c = [c_1; ...; c_M] (the paper's order): a hand's contacts together; reordering silently would
    # shift per-contact weights and names
    first: dict[str, int] = {}
    for i, (cur, item) in enumerate(zip(out, items, strict=True)):
        if cur.hand in first and out[i - 1].hand != cur.hand:
            between = out[i - 1].hand
            raise (item.get("hand") if item.has("hand") else item).error(
                f"the contacts of hand {cur.hand!r} must be listed together (c = [c_1; ...; c_M]); this one "
                f"comes after contacts of hand {between!r}, {items[first[cur.hand]].key} is the first of {cur.hand!r}"
            )
        first.setdefault(cur.hand, i)
    return tuple(out)


def _hand_name(at: Cursor) -> str:
    name = at.string()
    if not HAND_NAME.fullmatch(name):
        raise at.error(
            f"hand name {name!r}: expected letters, digits, '_', '.' or '-' (not starting with '.' or '-')"
        )
    return name


def _limit_pair(at: Cursor) -> tuple[float, float]:
    if isinstance(at.value, list):
        lo_hi = at.sequence()
        if len(lo_hi) != 2:
            raise at.error("expected a symmetric limit or [lower, upper]")
        lo = lo_hi[0].number(finite=False)
        hi = lo_hi[1].number(finite=False)
        if not lo < hi:
            raise at.error(f"lower limit {lo:g} is not below the upper limit {hi:g}")
        return lo, hi
    v = at.number(positive=True, finite=False)
    return -v, v


def _torque_limits(at: Cursor) -> TorqueLimitSpec:
    at.mapping(("default", "joints"))
    default: str | tuple[float, float] = "urdf"
    if at.has("default"):
        d = at.get("default")
        default = "urdf" if d.value == "urdf" else _limit_pair(d)
    rules = []
    if at.has("joints"):
        j = at.get("joints")
        if not isinstance(j.value, dict):
            raise j.error("expected a mapping of joint-name patterns to limits")
        for pattern, item in j.items():
            pat = item.with_value(str(pattern)).regex()
            lo, hi = _limit_pair(item)
            rules.append(JointLimitRule(pat, lo, hi, item.key))
    return TorqueLimitSpec(default, tuple(rules))


def _wrench(at: Cursor, base: Path) -> WrenchSpec:
    at.mapping(("gravity", "inertial", "table"))
    gravity = at.get("gravity").array((3,)) if at.has("gravity") else np.array([0.0, 0.0, -9.81])
    if at.has("table"):
        if at.has("inertial"):
            raise at.get("inertial").error("an explicit wrench table replaces the Newton-Euler terms")
        tat = at.get("table")
        table = tat.path(base)
        try:
            header, data, lines = read_csv(table)
            missing = [c for c in WRENCH_COLUMNS if c not in header]
            if missing:
                raise ScenarioError(str(table), missing[0], "missing column; expected columns "
                                    + ", ".join(WRENCH_COLUMNS), lines[0] - 1)
            extra = [c for c in header if c not in WRENCH_COLUMNS]
            if extra:
                raise ScenarioError(str(table), extra[0], "unknown column" + did_you_mean(extra[0], WRENCH_COLUMNS),
                                    lines[0] - 1)
            cols = [header.index(c) for c in WRENCH_COLUMNS]
            values = data[:, cols]
            check_times(str(table), values[:, 0], "t", lines)
            bad = np.argwhere(~np.isfinite(values[:, 1:]))
            if bad.size:
                row, col = (int(x) for x in bad[0])
                raise ScenarioError(str(table), WRENCH_COLUMNS[col + 1], "non-finite value", lines[row])
        except ScenarioError as err:
            raise tat.error(str(err)) from None
        return WrenchSpec(gravity=gravity, table=table, table_times=values[:, 0], table_values=values[:, 1:])
    inertial = at.get("inertial").boolean() if at.has("inertial") else True
    return WrenchSpec(gravity=gravity, inertial=inertial)


def _trajectory(at: Cursor, base: Path) -> TrajectorySpec:
    at.mapping(("file", "generator", "q", "duration", "dt", "derivatives", "window", "order"))
    if at.has("file") == at.has("generator"):
        raise at.error("give exactly one of 'file' or 'generator'")
    derivatives = at.get("derivatives").string(DIFF_METHODS) if at.has("derivatives") else "spline"
    window = at.get("window").integer(minimum=3) if at.has("window") else 9
    order = at.get("order").integer(minimum=1) if at.has("order") else 3
    if at.has("window") and window % 2 == 0:
        raise at.get("window").error(f"must be odd, got {window}")
    if order >= window:
        raise at.get("order").error(f"must be below the window ({window}), got {order}")
    if at.has("file"):
        for k in ("q", "duration", "dt"):
            if at.has(k):
                raise at.get(k).error("only with 'generator'")
        return TrajectorySpec(file=at.get("file").path(base), derivatives=derivatives, window=window,
                              order=order)
    generator = at.get("generator").string(("constant",))
    q: list[tuple[str, float]] = []
    if at.has("q"):
        qa = at.get("q")
        if not isinstance(qa.value, dict):
            raise qa.error("expected a mapping of joint-name patterns to values")
        for pattern, item in qa.items():
            q.append((item.with_value(str(pattern)).regex(), item.number()))
    duration = at.get("duration").number(nonneg=True) if at.has("duration") else 0.0
    dt = at.get("dt").number(positive=True) if at.has("dt") else 0.01
    if step_count_of(duration, dt) > MAX_STEPS:
        raise (at.get("dt") if at.has("dt") else at).error(
            f"duration {duration:g} s at dt = {dt:g} s is {step_count_of(duration, dt):.3g} steps; at most "
            f"{MAX_STEPS} are allowed"
        )
    return TrajectorySpec(generator=generator, q=tuple(q), duration=duration, dt=dt,
                          derivatives=derivatives, window=window, order=order)


def _solver(at: Cursor) -> SolverSettings:
    """Each setting typed and range-checked at its own line (:data:`gfocli.solvers.settings.FIELDS`)."""
    names = SolverSettings.keys()
    if not isinstance(at.value, dict):
        raise at.error(f"expected a mapping of solver settings ({', '.join(names)}), got {type_name(at.value)}")
    kwargs: dict[str, Any] = {}
    for key, item in at.items():
        name = str(key).replace("-", "_")
        if name not in names:
            raise item.error(
                f"unknown solver setting {key!r}{did_you_mean(name, names)}; valid settings: {', '.join(names)}"
            )
        if name in kwargs:
            raise item.error(f"given twice (as {name!r} and {key!r})")
        spec = FIELDS.get(name)
        try:
            kwargs[name] = spec.check(name, item.value) if spec is not None else item.value
        except SolverError as err:
            raise item.error(str(err).split(": ", 1)[-1]) from None
    try:
        return SolverSettings(**kwargs)
    except (SolverError, TypeError) as err:
        raise at.error(str(err)) from None


def _weights(at: Cursor) -> Weights:
    names = ("w_pf", "w_pt", "w_bF", "w_bT")
    at.mapping(names)
    kwargs: dict[str, Any] = {}
    for name in names:
        if at.has(name):
            w = at.get(name)
            value: float | Array = w.array() if isinstance(w.value, list) else w.number(positive=True)
            if np.any(np.asarray(value) <= 0):
                raise w.error("weights must be > 0")
            kwargs[name] = value
    weights = Weights(**kwargs)
    try:
        weights.check()
    except ProblemError as err:
        raise at.error(str(err)) from None
    return weights


__all__ = ["AXES", "CONTACT_KEYS", "HAND_NAME", "TOP_KEYS", "WRENCH_COLUMNS", "scenario_fields"]
