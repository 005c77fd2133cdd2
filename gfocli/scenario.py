"""YAML scenarios, validated into frozen dataclasses (format: docs/scenario.md).

Every user error is a :class:`~gfocli.exceptions.ScenarioError` with the file, the key path
(``contacts[2].mu``) and the YAML line. :attr:`Scenario.locations` keeps the line of every key path so
that later stages (the problem builder) can point at the YAML too (:meth:`Scenario.error`).
"""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray

from .build.trajectory import DIFF_METHODS, MAX_MAGNITUDE, MAX_STEPS, read_csv, step_count_of
from .exceptions import ProblemError, ScenarioError, SolverError
from .model.contacts import CONTACT_MODELS
from .model.problem import Weights
from .model.rotations import quaternion_to_matrix, rpy_to_matrix
from .model.schedule import Schedule
from .solvers.settings import SolverSettings

Array = NDArray[np.float64]

#: the hand of a contact that names none
DEFAULT_HAND = "right"
#: what a hand name may be: it names HDF5 labels and report columns (``+`` joins hands in ``joint/hand``)
HAND_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]*")
AXES = {
    "x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0),
    "-x": (-1.0, 0.0, 0.0), "-y": (0.0, -1.0, 0.0), "-z": (0.0, 0.0, -1.0),
}
AXES.update({"+" + k: v for k, v in list(AXES.items()) if not k.startswith("-")})
WRENCH_COLUMNS = ("t", "fx", "fy", "fz", "mx", "my", "mz")


# -- the validated scenario ----------------------------------------------------------------------------
@dataclass(frozen=True)
class RobotSpec:
    """The robot: a URDF file or an example-robot-data name.

    Args:
        urdf: URDF path (resolved against the scenario's folder), or None.
        example_robot_data: robot name in example-robot-data, or None.
        package_dirs: folders searched for ``package://`` meshes.
        couplings: dependent joint -> (independent joint, multiplier [-], offset [rad or m]), on top of
            the URDF's mimic joints, replacing the joint's tag; ``None`` drops the joint's tag.
    """

    urdf: Path | None = None
    example_robot_data: str | None = None
    package_dirs: tuple[Path, ...] = ()
    couplings: Mapping[str, tuple[str, float, float] | None] = field(default_factory=dict)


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
    """A simple shape of the object, drawn by ``gfo view`` (it takes no part in the computation).

    Args:
        type: ``"cylinder"`` (axis along the object frame's z), ``"sphere"`` or ``"box"``, centred at the
            object frame's origin.
        parameters: ``radius``, ``length`` [m] (cylinder); ``radius`` [m] (sphere); ``size`` [x, y, z] [m]
            (box).
    """

    type: str
    parameters: Mapping[str, float | tuple[float, ...]]


#: the keys of each object shape
SHAPE_KEYS = {"cylinder": ("radius", "length"), "sphere": ("radius",), "box": ("size",)}


@dataclass(frozen=True)
class ObjectSpec:
    """The grasped object: inertial parameters (schedules in time) and the pose source.

    Args:
        mass: [kg], shape ().
        com: centre of mass in the object frame (3,) [m].
        inertia: inertia about the centre of mass in the object frame (3, 3) [kg m^2].
        pose: where the object frame is.
        shape: a simple shape for ``gfo view``, or None.
    """

    mass: Schedule
    com: Schedule
    inertia: Schedule
    pose: PoseSpec
    shape: ObjectShape | None = None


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


@dataclass(frozen=True)
class Scenario:
    """A validated scenario.

    Args:
        name: short name; description: free text.
        path: the scenario file; text: its full YAML text (stored in results files).
        robot, object, contacts, torque_limits, wrench, trajectory: the validated blocks.
        hand_joints: regexes of the torque-limited joints, or per hand ``{hand: regexes}`` (hands not
            listed keep the default), or None (per hand, the joints the contacts' frames depend on).
        dt: resampling step [s] or None (the trajectory's own times); steps: cap on the step count.
        solver: solver settings; weights: cost weights.
        locations: 1-based YAML line of each key path.
    """

    name: str
    path: Path
    text: str
    robot: RobotSpec
    object: ObjectSpec
    contacts: tuple[ContactSpec, ...]
    trajectory: TrajectorySpec
    torque_limits: TorqueLimitSpec = field(default_factory=TorqueLimitSpec)
    wrench: WrenchSpec = field(default_factory=WrenchSpec)
    hand_joints: tuple[str, ...] | Mapping[str, tuple[str, ...]] | None = None
    dt: float | None = None
    steps: int | None = None
    solver: SolverSettings = field(default_factory=SolverSettings)
    weights: Weights = field(default_factory=Weights)
    description: str = ""
    locations: Mapping[str, int] = field(default_factory=dict, repr=False)

    def line(self, key: str) -> int | None:
        """YAML line of a key path, or of its nearest recorded parent."""
        while key:
            if key in self.locations:
                return self.locations[key]
            cut = max(key.rfind("."), key.rfind("["))
            key = key[:cut] if cut > 0 else ""
        return None

    @property
    def hands(self) -> tuple[str, ...]:
        """The hands, in order of first appearance among the contacts (c = [c_1; ...; c_M])."""
        return tuple(dict.fromkeys(c.hand for c in self.contacts))

    def error(self, key: str, message: str) -> ScenarioError:
        """A ScenarioError at a key path of this scenario (for later stages: builder, robot)."""
        return ScenarioError(str(self.path), key, message, self.line(key))

    @classmethod
    def load(cls, path: str | Path, overrides: Sequence[Any] = ()) -> Scenario:
        """Read and validate a scenario file, with ``--set`` overrides (:mod:`gfocli.overrides`)."""
        p = Path(path)
        try:
            text = p.read_text()
        except OSError as err:
            raise ScenarioError(str(p), "", f"cannot read the scenario: {err.strerror or err}") from err
        return cls.from_text(text, p, overrides)

    @classmethod
    def from_text(cls, text: str, path: str | Path = "<scenario>", overrides: Sequence[Any] = ()) -> Scenario:
        """Validate YAML text; relative paths resolve against ``path``'s folder. ``overrides``
        (``KEY=VALUE`` strings or :class:`gfocli.overrides.Override`) change the tree before validation."""
        if overrides:
            from .overrides import load_with_overrides

            return load_with_overrides(text, Path(path), overrides)
        return _parse(text, Path(path))


def load_scenario(path: str | Path, overrides: Sequence[Any] = ()) -> Scenario:
    """Read and validate a scenario file (:meth:`Scenario.load`)."""
    return Scenario.load(path, overrides)


# -- YAML with line numbers ---------------------------------------------------------------------------
class _Map(dict):
    """A YAML mapping that remembers the line of each key."""

    line: int = 0
    lines: dict[Any, int]


class _Seq(list):
    """A YAML sequence that remembers the line of each item."""

    line: int = 0
    lines: list[int]


class _LineLoader(yaml.SafeLoader):
    pass


# YAML 1.1 (PyYAML) reads ``1e-6`` as a string: it wants a dot. Scenarios are written by people, so
# accept the exponent forms that YAML 1.2 and every programming language take as floats.
_LineLoader.yaml_implicit_resolvers = {k: list(v) for k, v in yaml.SafeLoader.yaml_implicit_resolvers.items()}
_LineLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


def _construct_mapping(loader: _LineLoader, node: yaml.MappingNode) -> _Map:
    loader.flatten_mapping(node)
    out = _Map()
    out.lines = {}
    out.line = node.start_mark.line + 1
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=True)
        try:
            hash(key)
        except TypeError:
            raise yaml.constructor.ConstructorError(
                None, None, "mapping keys must be plain values", key_node.start_mark
            ) from None
        if key in out:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {key!r}", key_node.start_mark
            )
        out[key] = loader.construct_object(value_node, deep=True)
        out.lines[key] = key_node.start_mark.line + 1
    return out


def _construct_sequence(loader: _LineLoader, node: yaml.SequenceNode) -> _Seq:
    out = _Seq(loader.construct_object(child, deep=True) for child in node.value)
    out.line = node.start_mark.line + 1
    out.lines = [child.start_mark.line + 1 for child in node.value]
    return out


_LineLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)
_LineLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_SEQUENCE_TAG, _construct_sequence)


def _closest_hint(name: str, candidates: Sequence[str]) -> str:
    close = difflib.get_close_matches(str(name), [str(c) for c in candidates], n=1, cutoff=0.5)
    return f"; did you mean {close[0]!r}?" if close else ""


def _type_name(value: Any) -> str:
    if value is None:
        return "nothing"
    return {bool: "a boolean", int: "a number", float: "a number", str: "a string"}.get(
        type(value), "a list" if isinstance(value, list) else "a mapping" if isinstance(value, dict) else
        type(value).__name__
    )


class _At:
    """A value in the YAML tree with its file, key path and line."""

    def __init__(self, file: str, key: str, value: Any, line: int | None, locs: dict[str, int]):
        self.file, self.key, self.value, self.line, self.locs = file, key, value, line, locs
        if key and line is not None:
            locs.setdefault(key, line)

    def error(self, message: str) -> ScenarioError:
        return ScenarioError(self.file, self.key, message, self.line)

    def _child_key(self, name: str | int) -> str:
        if isinstance(name, int):
            return f"{self.key}[{name}]"
        if re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name):
            return f"{self.key}.{name}" if self.key else name
        return f"{self.key}[{name!r}]"

    # -- structure
    def mapping(self, allowed: Sequence[str], required: Sequence[str] = ()) -> _At:
        if not isinstance(self.value, dict):
            raise self.error(f"expected a mapping, got {_type_name(self.value)}")
        for k in self.value:
            if k not in allowed:
                line = getattr(self.value, "lines", {}).get(k, self.line)
                raise ScenarioError(
                    self.file, self._child_key(str(k)),
                    f"unknown key {k!r}{_closest_hint(str(k), allowed)}", line,
                )
        for k in required:
            if k not in self.value:
                raise self.error(f"missing required key {k!r}")
        return self

    def has(self, name: str) -> bool:
        return isinstance(self.value, dict) and name in self.value

    def get(self, name: str) -> _At:
        """Child at a key; its value is None when absent (line: the parent's)."""
        value = self.value.get(name) if isinstance(self.value, dict) else None
        line = getattr(self.value, "lines", {}).get(name, None) if isinstance(self.value, dict) else None
        return _At(self.file, self._child_key(name), value, line if line is not None else self.line,
                   self.locs if line is not None else {})

    def items(self) -> list[tuple[Any, _At]]:
        lines = getattr(self.value, "lines", {})
        return [
            (k, _At(self.file, self._child_key(str(k)), v, lines.get(k, self.line), self.locs))
            for k, v in self.value.items()
        ]

    def sequence(self) -> list[_At]:
        if not isinstance(self.value, list):
            raise self.error(f"expected a list, got {_type_name(self.value)}")
        lines = getattr(self.value, "lines", [self.line] * len(self.value))
        return [_At(self.file, self._child_key(i), v, lines[i], self.locs) for i, v in enumerate(self.value)]

    # -- scalars
    def string(self, choices: Sequence[str] | None = None) -> str:
        if not isinstance(self.value, str) or not self.value:
            raise self.error(f"expected a non-empty string, got {_type_name(self.value)}")
        if choices is not None and self.value not in choices:
            raise self.error(
                f"{self.value!r} is not one of {', '.join(choices)}{_closest_hint(self.value, choices)}"
            )
        return self.value

    def number(self, *, positive: bool = False, nonneg: bool = False, finite: bool = True) -> float:
        v = self.value
        if isinstance(v, str):
            try:
                v = float(v)
            except ValueError:
                raise self.error(f"expected a number, got {self.value!r}") from None
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise self.error(f"expected a number, got {_type_name(v)}")
        try:
            v = float(v)
        except OverflowError:  # an integer beyond the float range
            raise self.error(f"a {len(str(v))}-digit integer is out of range: |value| must be <= "
                             f"{MAX_MAGNITUDE:g}") from None
        if math.isnan(v) or (finite and math.isinf(v)):
            raise self.error(f"expected a finite number, got {v}")
        if math.isfinite(v) and abs(v) > MAX_MAGNITUDE:
            # beyond it products (m g, J^T c, the cost's squares) overflow; no SI quantity of a grasp is
            # that large. An unbounded torque limit is .inf.
            raise self.error(f"{v:g} is out of range: |value| must be <= {MAX_MAGNITUDE:g}"
                             + (" (.inf for no limit)" if not finite else ""))
        if positive and not v > 0:
            raise self.error(f"must be > 0, got {v:g}")
        if nonneg and not v >= 0:
            raise self.error(f"must be >= 0, got {v:g}")
        return v

    def integer(self, minimum: int = 0) -> int:
        v = self.value
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.error(f"expected an integer, got {_type_name(v)}")
        if v < minimum:
            raise self.error(f"must be >= {minimum}, got {v}")
        return int(v)

    def boolean(self) -> bool:
        if not isinstance(self.value, bool):
            raise self.error(f"expected true or false, got {_type_name(self.value)}")
        return self.value

    def array(self, shape: tuple[int, ...] | None = None, what: str = "") -> Array:
        """A nested list of numbers of a given shape (any when None)."""
        def conv(node: Any) -> Any:
            if isinstance(node, list):
                return [conv(x) for x in node]
            return _At(self.file, self.key, node, self.line, {}).number()

        if not isinstance(self.value, list):
            raise self.error(f"expected a list of numbers{what}, got {_type_name(self.value)}")
        try:
            arr = np.array(conv(self.value), dtype=float)
        except ValueError:
            raise self.error("ragged nested list") from None
        if shape is not None and arr.shape != shape:
            raise self.error(f"expected shape {list(shape)}{what}, got {list(arr.shape)}")
        return arr

    def path(self, base: Path, kind: str = "file") -> Path:
        raw = self.string()
        p = Path(raw).expanduser()
        if not p.is_absolute():
            p = base / p
        if kind == "file" and not p.is_file():
            raise self.error(f"file not found: {p}")
        if kind == "dir" and not p.is_dir():
            raise self.error(f"folder not found: {p}")
        return p

    def regex(self) -> str:
        pattern = self.string()
        try:
            re.compile(pattern)
        except re.error as err:
            raise self.error(f"invalid regular expression {pattern!r}: {err}") from None
        return pattern


# -- the blocks -------------------------------------------------------------------------------------------
TOP_KEYS = (
    "name", "description", "robot", "object", "contacts", "hand_joints", "torque_limits", "wrench",
    "trajectory", "dt", "steps", "solver", "weights",
)


def _parse(text: str, path: Path) -> Scenario:
    try:
        return _parse_tree(text, path)
    except RecursionError:
        raise ScenarioError(str(path), "", "the YAML is nested too deeply") from None


def _parse_tree(text: str, path: Path) -> Scenario:
    file = str(path)
    try:
        data = yaml.load(text, Loader=_LineLoader)  # noqa: S506 -- a SafeLoader subclass
    except yaml.MarkedYAMLError as err:
        mark = err.problem_mark or err.context_mark
        problem = " ".join(str(err.problem or err.context or "invalid YAML").split())
        raise ScenarioError(file, "", f"invalid YAML: {problem}", mark.line + 1 if mark else None) from None
    except yaml.YAMLError as err:
        raise ScenarioError(file, "", f"invalid YAML: {' '.join(str(err).split())}") from None
    locs: dict[str, int] = {}
    root = _At(file, "", data, 1, locs)
    if data is None:
        raise root.error("the scenario is empty")
    root.mapping(TOP_KEYS, required=("name", "robot", "object", "contacts", "trajectory"))
    base = path.parent if path.parent != Path("") else Path(".")

    contacts = _contacts(root.get("contacts"))
    hand_joints = _hand_joints(root.get("hand_joints"), contacts) if root.has("hand_joints") else None
    dt = root.get("dt").number(positive=True) if root.has("dt") else None
    steps = root.get("steps").integer(minimum=1) if root.has("steps") else None
    return Scenario(
        name=root.get("name").string(),
        description=root.get("description").string() if root.has("description") else "",
        path=path,
        text=text,
        robot=_robot(root.get("robot"), base),
        object=_object(root.get("object")),
        contacts=contacts,
        trajectory=_trajectory(root.get("trajectory"), base),
        torque_limits=_torque_limits(root.get("torque_limits")) if root.has("torque_limits")
        else TorqueLimitSpec(),
        wrench=_wrench(root.get("wrench"), base) if root.has("wrench") else WrenchSpec(),
        hand_joints=hand_joints,
        dt=dt,
        steps=steps,
        solver=_solver(root.get("solver")) if root.has("solver") else SolverSettings(),
        weights=_weights(root.get("weights")) if root.has("weights") else Weights(),
        locations=locs,
    )


def _patterns(at: _At) -> tuple[str, ...]:
    items = [at] if isinstance(at.value, str) else at.sequence()
    if not items:
        raise at.error("expected at least one joint-name pattern")
    return tuple(item.regex() for item in items)


def _hand_joints(
    at: _At, contacts: tuple[ContactSpec, ...]
) -> tuple[str, ...] | Mapping[str, tuple[str, ...]]:
    """``hand_joints``: patterns for every hand, or ``{hand: patterns}``."""
    if not isinstance(at.value, dict):
        return _patterns(at)
    hands = tuple(dict.fromkeys(c.hand for c in contacts))
    at.mapping(tuple(str(k) for k in at.value))
    out: dict[str, tuple[str, ...]] = {}
    for hand, item in at.items():
        if str(hand) not in hands:
            raise ScenarioError(
                item.file, item.key,
                f"no contact is on hand {hand!r}; the hands are {', '.join(hands)}{_closest_hint(str(hand), hands)}",
                item.line,
            )
        out[str(hand)] = _patterns(item)
    if not out:
        raise at.error("expected joint-name patterns per hand ({hand: [regex, ...]})")
    return out


def _robot(at: _At, base: Path) -> RobotSpec:
    at.mapping(("urdf", "example_robot_data", "package_dirs", "couplings"))
    if at.has("urdf") == at.has("example_robot_data"):
        raise at.error("give exactly one of 'urdf' or 'example_robot_data'")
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
    if at.has("example_robot_data"):
        if at.has("package_dirs"):
            raise at.get("package_dirs").error("only with 'urdf'")
        return RobotSpec(example_robot_data=at.get("example_robot_data").string(), couplings=couplings)
    urdf = at.get("urdf").path(base)
    dirs: tuple[Path, ...] = ()
    if at.has("package_dirs"):
        pd = at.get("package_dirs")
        items = [pd] if isinstance(pd.value, str) else pd.sequence()
        dirs = tuple(item.path(base, "dir") for item in items)
    return RobotSpec(urdf=urdf, package_dirs=dirs, couplings=couplings)


def _schedule(at: _At, shape: tuple[int, ...], convert: Callable[[_At], Array]) -> Schedule:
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


def _inertia(at: _At) -> Array:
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


def _rotation(at: _At) -> Array:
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


def _pose_offset(at: _At) -> tuple[Array, Array]:
    at.mapping(("position", "rpy", "quaternion"))
    pos = at.get("position").array((3,)) if at.has("position") else np.zeros(3)
    return pos, _rotation(at)


def _object(at: _At) -> ObjectSpec:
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
    shape = _shape(at.get("shape")) if at.has("shape") else None
    return ObjectSpec(mass, com, inertia, pose, shape)


def _shape(at: _At) -> ObjectShape:
    """``{type: cylinder, radius, length}``, ``{type: sphere, radius}`` or ``{type: box, size: [x, y, z]}``."""
    at.mapping(("type", "radius", "length", "size"), required=("type",))
    kind = at.get("type").string(tuple(SHAPE_KEYS))
    at.mapping(("type", *SHAPE_KEYS[kind]), required=("type", *SHAPE_KEYS[kind]))
    params: dict[str, float | tuple[float, ...]] = {}
    for key in SHAPE_KEYS[kind]:
        if key == "size":
            size = at.get(key).array((3,))
            if not np.all(size > 0):
                raise at.get(key).error(f"every size must be > 0, got {size.tolist()}")
            params[key] = tuple(float(x) for x in size)
        else:
            params[key] = at.get(key).number(positive=True)
    return ObjectShape(kind, params)


def _unit(at: _At, what: str) -> Array:
    v = at.array((3,))
    norm = float(np.linalg.norm(v))
    if norm < 1e-12:
        raise at.error(f"the {what} must not be zero")
    return v / norm


def _normal(at: _At) -> NormalSpec:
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


CONTACT_KEYS = ("name", "hand", "frame", "model", "mu", "mu_t", "offset", "normal")


def _contacts(at: _At) -> tuple[ContactSpec, ...]:
    items = at.sequence()
    if not items:
        raise at.error("expected at least one contact")
    out = []
    seen: dict[str, str] = {}
    for item in items:
        item.mapping(CONTACT_KEYS, required=("frame", "mu", "normal"))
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
            normal=_normal(item.get("normal")),
            key=item.key,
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


def _hand_name(at: _At) -> str:
    name = at.string()
    if not HAND_NAME.fullmatch(name):
        raise at.error(
            f"hand name {name!r}: expected letters, digits, '_', '.' or '-' (not starting with '.' or '-')"
        )
    if name == "both":
        raise at.error("hand name 'both' is reserved (old results files label joints of two hands 'both')")
    return name


def _limit_pair(at: _At) -> tuple[float, float]:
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


def _torque_limits(at: _At) -> TorqueLimitSpec:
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
            pat = _At(item.file, item.key, str(pattern), item.line, {}).regex()
            lo, hi = _limit_pair(item)
            rules.append(JointLimitRule(pat, lo, hi, item.key))
    return TorqueLimitSpec(default, tuple(rules))


def _wrench(at: _At, base: Path) -> WrenchSpec:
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
                raise ScenarioError(str(table), extra[0], "unknown column" + _closest_hint(
                    extra[0], WRENCH_COLUMNS), lines[0] - 1)
            cols = [header.index(c) for c in WRENCH_COLUMNS]
            values = data[:, cols]
            from .build.trajectory import check_times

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


def _trajectory(at: _At, base: Path) -> TrajectorySpec:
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
            q.append((_At(item.file, item.key, str(pattern), item.line, {}).regex(), item.number()))
    duration = at.get("duration").number(nonneg=True) if at.has("duration") else 0.0
    dt = at.get("dt").number(positive=True) if at.has("dt") else 0.01
    if step_count_of(duration, dt) > MAX_STEPS:
        raise (at.get("dt") if at.has("dt") else at).error(
            f"duration {duration:g} s at dt = {dt:g} s is {step_count_of(duration, dt):.3g} steps; at most "
            f"{MAX_STEPS} are allowed"
        )
    return TrajectorySpec(generator=generator, q=tuple(q), duration=duration, dt=dt,
                          derivatives=derivatives, window=window, order=order)


def _solver(at: _At) -> SolverSettings:
    """Each setting typed and range-checked at its own line (:data:`gfocli.solvers.settings.FIELDS`)."""
    from .solvers.settings import FIELDS

    names = SolverSettings.keys()
    if not isinstance(at.value, dict):
        raise at.error(f"expected a mapping of solver settings ({', '.join(names)}), got {_type_name(at.value)}")
    kwargs: dict[str, Any] = {}
    for key, item in at.items():
        name = str(key).replace("-", "_")
        if name not in names:
            raise item.error(
                f"unknown solver setting {key!r}{_closest_hint(name, names)}; valid settings: {', '.join(names)}"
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


def _weights(at: _At) -> Weights:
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


__all__ = [
    "ContactSpec", "JointLimitRule", "NormalSpec", "ObjectShape", "ObjectSpec", "PoseSpec", "RobotSpec",
    "Scenario", "TorqueLimitSpec", "load_scenario", "TrajectorySpec", "WrenchSpec",
]
