"""Robot models: URDF via pinocchio, seen through the independent (actuated) joints.

A hand with coupled joints (URDF ``<mimic>``, or couplings given by the caller) has fewer independent
joints than joints. With ``q_all = S q_ind + offset`` the model presents the independent-joint view used
by the paper (Section VII, N = 30 actuated hand joints for 40 joints):

- Jacobians ``J_ind = J_all S``;
- joint torques ``tau_ind = S^T tau_all`` with ``tau_all = M(q) qdd + C(q, qd) qd + g(q)`` (eq. 4, ``tau_e``).

The pinocchio model is built with every URDF joint as an ordinary joint (``mimic=False``) and the
couplings are applied here, so the behaviour does not depend on the mimic support of the installed
pinocchio. Only the kinematic/dynamic model is loaded up front; the collision and visual geometry
(:meth:`RobotModel.geometry`) on first use. MJCF sources and robots composed of several sources are built
by :mod:`gfocli.build.sources` and :mod:`gfocli.build.compose` into the same class.
"""

from __future__ import annotations

import difflib
import os
import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ..exceptions import RobotModelError
from ..model.grasp import skew
from ..text import install_hint
from ..units import JOINT_TYPES

Array = NDArray[np.float64]

__all__ = ["KinematicState", "RobotModel", "example_robot_data_dir"]

#: A few example-robot-data loader names whose URDF file is not simply ``<name>.urdf``.
#: Any other name is looked up as a URDF file stem (``allegro_right_hand`` -> ``allegro_right_hand.urdf``).
EXAMPLE_ROBOT_DATA_ALIASES: dict[str, tuple[str, str]] = {
    "panda": ("panda_description", "urdf/panda.urdf"),
    "ur3": ("ur_description", "urdf/ur3_robot.urdf"),
    "ur5": ("ur_description", "urdf/ur5_robot.urdf"),
    "ur10": ("ur_description", "urdf/ur10_robot.urdf"),
    "ur3_limited": ("ur_description", "urdf/ur3_joint_limited_robot.urdf"),
    "ur5_limited": ("ur_description", "urdf/ur5_joint_limited_robot.urdf"),
    "ur10_limited": ("ur_description", "urdf/ur10_joint_limited_robot.urdf"),
    "talos_arm": ("talos_data", "robots/talos_left_arm.urdf"),
    "double_pendulum": ("double_pendulum_description", "urdf/double_pendulum.urdf"),
    "xarm": ("xarm_description", "urdf/xarm7.urdf"),
    "z1": ("z1_description", "urdf/z1.urdf"),
    "kinova": ("kinova_description", "robots/kinova.urdf"),
}


def _suggest(name: str, candidates: Iterable[str], n: int = 3) -> str:
    close = difflib.get_close_matches(name, list(candidates), n=n, cutoff=0.5)
    return f" (did you mean {', '.join(repr(c) for c in close)}?)" if close else ""


def _suggest_stem(name: str, stems: Iterable[str], n: int = 5) -> str:
    """The robot names that contain ``name`` (``g1`` -> ``g1_29dof_rev_1_0``, ...), shortest first; else
    the closest spellings."""
    key = name.lower()
    containing = sorted((s for s in stems if key and key in s.lower()), key=lambda s: (len(s), s))
    if not containing:
        return _suggest(name, sorted(stems))
    shown = ", ".join(repr(c) for c in containing[:n])
    more = f" and {len(containing) - n} more" if len(containing) > n else ""
    return f" (did you mean {shown}{more}?)"


def _likely_master(dependent: str, master: str, movable: Sequence[str]) -> list[str]:
    """The joint a broken ``<mimic>`` tag probably meant: one ending with the name it gives and sharing
    the most of the dependent joint's prefix (``Right_index_q2`` -> ``index_q1``: ``Right_index_q1``),
    else the closest spelling."""
    ending = [m for m in movable if m.endswith(master) and m != dependent]
    if ending:
        return [max(ending, key=lambda m: (len(os.path.commonprefix([m, dependent])), -len(m)))]
    return difflib.get_close_matches(master, list(movable), n=1, cutoff=0.5)


def example_robot_data_dir() -> Path:
    """The ``robots`` folder of the installed example-robot-data.

    ``EXAMPLE_ROBOT_DATA_MODEL_DIR`` overrides it; otherwise the Python module of older releases
    (``example_robot_data.getModelPath``) or the data shipped by the cmeel wheel of newer ones is used.
    """
    env = os.environ.get("EXAMPLE_ROBOT_DATA_MODEL_DIR")
    if env:
        return Path(env)
    try:  # example-robot-data <= 4.x ships a Python module with the path
        from example_robot_data.path import EXAMPLE_ROBOT_DATA_MODEL_DIR  # type: ignore[import-not-found]

        return Path(EXAMPLE_ROBOT_DATA_MODEL_DIR)
    except ImportError:
        pass
    try:
        from importlib.metadata import PackageNotFoundError, distribution

        dist = distribution("example-robot-data")
        found = Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data/robots")))
        if found.is_dir():
            return found
    except PackageNotFoundError as err:
        raise RobotModelError(
            f"this scenario's robot comes from example-robot-data, which is not installed: {install_hint('robots')}"
        ) from err
    raise RobotModelError("cannot find the robots folder of example-robot-data; set EXAMPLE_ROBOT_DATA_MODEL_DIR")


class _UrdfJoint:
    __slots__ = ("name", "type", "effort", "lower", "upper", "mimic")

    def __init__(self, element: ET.Element):
        self.name = element.get("name", "")
        self.type = element.get("type", "")
        limit = element.find("limit")
        self.effort = float(limit.get("effort", "0")) if limit is not None else 0.0
        self.lower = float(limit.get("lower", "-inf")) if limit is not None else -np.inf
        self.upper = float(limit.get("upper", "inf")) if limit is not None else np.inf
        if self.type == "continuous":
            self.lower, self.upper = -np.inf, np.inf
        mimic = element.find("mimic")
        self.mimic: tuple[str, float, float] | None = None
        if mimic is not None:
            self.mimic = (
                mimic.get("joint", ""),
                float(mimic.get("multiplier", "1")),
                float(mimic.get("offset", "0")),
            )


class RobotModel:
    """A fixed-base robot from a URDF, with coupled joints resolved to the independent ones.

    Attributes:
        name: the URDF robot name.
        joint_names: the independent joints (what a trajectory gives), pinocchio order.
        all_joint_names: every 1-dof joint of the model, pinocchio order.
        S: coupling matrix (n_all, n_ind): ``q_all = S @ q_ind + offset``.
        offset: coupling offset (n_all,) [rad or m].
        path: the URDF file (the MJCF file; the scenario for a composed robot).
        package_dirs: folders searched for ``package://`` URIs.
        model: the pinocchio model (every joint an ordinary joint).
        kind: ``urdf``, ``mjcf`` or ``composed`` (several sources, :mod:`gfocli.build.compose`).
        parts: a composed robot's sources, ``(prefix, RobotModel, placement in the world)``; else empty.
    """

    name: str
    joint_names: tuple[str, ...]
    all_joint_names: tuple[str, ...]
    S: Array
    offset: Array

    def __init__(
        self,
        model: pin.Model,
        urdf_joints: Mapping[str, Any],
        couplings: Mapping[str, tuple[str, float, float]],
        path: Path,
        package_dirs: Sequence[Path],
    ):
        self.model = model
        self.path = path
        self.package_dirs = tuple(package_dirs)
        self.name = model.name
        self._data = model.createData()
        self._data_dyn = model.createData()

        joint_ids = [j for j in range(1, model.njoints)]
        for j in joint_ids:
            if model.joints[j].nv != 1:
                raise RobotModelError(
                    f"{path}: joint {model.names[j]!r} has {model.joints[j].nv} DOF; only 1-dof joints "
                    "(revolute, continuous, prismatic) are supported"
                )
        self.all_joint_names = tuple(model.names[j] for j in joint_ids)
        all_index = {n: i for i, n in enumerate(self.all_joint_names)}

        resolved = _resolve_couplings(couplings, all_index, path)
        #: dependent joint -> (the independent joint it follows, multiplier, offset), chains resolved
        self.couplings: dict[str, tuple[str, float, float]] = dict(resolved)
        self.joint_names = tuple(n for n in self.all_joint_names if n not in resolved)
        ind_index = {n: i for i, n in enumerate(self.joint_names)}
        n_all, n_ind = len(self.all_joint_names), len(self.joint_names)
        self.S = np.zeros((n_all, n_ind))
        self.offset = np.zeros(n_all)
        for i, n in enumerate(self.all_joint_names):
            if n in resolved:
                master, k, o = resolved[n]
                self.S[i, ind_index[master]] = k
                self.offset[i] = o
            else:
                self.S[i, ind_index[n]] = 1.0
        self._joint_index = ind_index

        # Configuration layout: 1-dof joints store the angle, continuous ones (cos, sin).
        idx_q = np.array([model.joints[j].idx_q for j in joint_ids], dtype=int)
        nq = np.array([model.joints[j].nq for j in joint_ids], dtype=int)
        self._idx_v = np.array([model.joints[j].idx_v for j in joint_ids], dtype=int)
        self._q1_all = np.flatnonzero(nq == 1)
        self._q1_pin = idx_q[nq == 1]
        self._q2_all = np.flatnonzero(nq == 2)
        self._q2_pin = idx_q[nq == 2]
        # S in pinocchio's velocity order, so that J_all[:, :] @ S_v maps independent rates directly.
        self._S_v = np.zeros((model.nv, n_ind))
        self._S_v[self._idx_v] = self.S
        # pinocchio_state (one instant): per pinocchio entry, the independent joint it follows, its
        # multiplier and offset, in pinocchio's order (every joint is 1-dof: idx_v is a permutation of nv)
        master = np.argmax(self.S != 0, axis=1)
        factor = self.S[np.arange(n_all), master]
        in_v = np.argsort(self._idx_v)
        self._one_q1 = (self._q1_pin, master[self._q1_all], factor[self._q1_all], self.offset[self._q1_all],
                        bool(np.array_equal(self._q1_pin, np.arange(model.nq))))
        self._one_q2 = (self._q2_pin, master[self._q2_all], factor[self._q2_all], self.offset[self._q2_all])
        self._one_v = (master[in_v], factor[in_v])

        self._effort = np.array(
            [urdf_joints[n].effort if n in urdf_joints else 0.0 for n in self.joint_names], dtype=float
        )
        self._effort[~(self._effort > 0)] = np.inf
        self._lower = np.array([urdf_joints[n].lower if n in urdf_joints else -np.inf for n in self.joint_names])
        self._upper = np.array([urdf_joints[n].upper if n in urdf_joints else np.inf for n in self.joint_names])
        types = {n: _joint_type(model.joints[j].shortname(), urdf_joints.get(n)) for n, j in
                 zip(self.all_joint_names, joint_ids, strict=True)}
        #: the URDF type of each independent joint (revolute, continuous, prismatic): its units
        #: (:mod:`gfocli.units`)
        self.joint_types = tuple(types[n] for n in self.joint_names)

        self._frame_names = tuple(f.name for f in model.frames)
        self._frame_ids: dict[str, int] = {}
        self._generation = 0
        self.kind = "urdf"
        self.parts: tuple[tuple[str, RobotModel, pin.SE3], ...] = ()
        self._geometry: dict[str, pin.GeometryModel] = {}
        #: kind ("collision" | "visual") -> the GeometryModel (set by the MJCF and composed loaders)
        self.geometry_loader: Callable[[str], pin.GeometryModel] = self._urdf_geometry

    # ------------------------------------------------------------------ loading
    @classmethod
    def from_urdf(
        cls,
        path: str | os.PathLike[str],
        package_dirs: Sequence[str | os.PathLike[str]] = (),
        couplings: Mapping[str, tuple[str, float, float] | None] | None = None,
    ) -> RobotModel:
        """Load a URDF (model only, no geometry).

        Args:
            path: the URDF file.
            package_dirs: folders that hold ``package://`` packages; the URDF's own folder and its
                parents are searched too.
            couplings: dependent joint -> (independent joint, multiplier [-], offset [rad or m]), in
                addition to the URDF ``<mimic>`` tags; a coupling given here replaces the joint's tag, and
                ``None`` drops the tag (the joint becomes independent). Every broken tag (naming a joint
                that does not exist or is fixed) not replaced or dropped is listed in one error.
        """
        path = Path(path)
        try:
            text = path.read_text()
        except OSError as err:
            raise RobotModelError(f"{path}: cannot read the URDF: {err.strerror or err}") from err
        try:
            root = ET.fromstring(text)
        except ET.ParseError as err:
            raise RobotModelError(f"{path}: not valid XML: {err}") from err
        if root.tag != "robot":
            raise RobotModelError(f"{path}: not a URDF (root element <{root.tag}>, expected <robot>)")
        urdf_joints = {j.name: j for j in (_UrdfJoint(e) for e in root.findall("joint"))}

        given = dict(couplings or {})
        mimics: dict[str, tuple[str, float, float]] = {}
        broken: list[str] = []
        movable = [n for n, u in urdf_joints.items() if u.type != "fixed"]
        for j in urdf_joints.values():
            if j.mimic is None or j.name in given:  # a coupling given for the joint replaces its tag
                continue
            master = j.mimic[0]
            if master not in urdf_joints or urdf_joints[master].type == "fixed":
                what = "a fixed joint" if master in urdf_joints else "no such joint"
                hint = _likely_master(j.name, master, movable)
                broken.append(f"{j.name!r} -> {master!r} ({what}" + (f"; did you mean {hint[0]!r}?)" if hint else ")"))
                continue
            mimics[j.name] = j.mimic
        if broken:
            raise RobotModelError(
                f"{path}: {len(broken)} <mimic> tag{'s' if len(broken) > 1 else ''} name joints that are not "
                f"movable joints of the model: {', '.join(broken)}; override or drop them with robot.couplings "
                "(docs/scenario.md, 'Broken <mimic> tags')"
            )
        mimics.update({dep: c for dep, c in given.items() if c is not None})

        try:
            model = pin.buildModelFromXML(text)
        except (RuntimeError, ValueError) as err:
            raise RobotModelError(f"{path}: pinocchio cannot load the URDF: {err}") from err
        dirs = [Path(d) for d in package_dirs] + [path.resolve().parent, *path.resolve().parents]
        return cls(model, urdf_joints, mimics, path, dirs)

    @classmethod
    def from_example_robot_data(
        cls, name: str, couplings: Mapping[str, tuple[str, float, float] | None] | None = None
    ) -> RobotModel:
        """Load a robot of example-robot-data by loader name (``"allegro_right_hand"``, ``"panda"``...);
        ``couplings`` as in :meth:`from_urdf` (to repair a URDF's broken ``<mimic>`` tags)."""
        robots = example_robot_data_dir()
        if name in EXAMPLE_ROBOT_DATA_ALIASES:
            package, sub = EXAMPLE_ROBOT_DATA_ALIASES[name]
            urdf = robots / package / sub
        else:
            found = sorted(robots.glob(f"*/*/{name}.urdf"))
            if not found:
                stems = {p.stem for p in robots.glob("*/*/*.urdf")} | set(EXAMPLE_ROBOT_DATA_ALIASES)
                raise RobotModelError(f"example-robot-data has no robot {name!r}{_suggest_stem(name, stems)}")
            urdf = found[0]
        return cls.from_urdf(urdf, package_dirs=(robots,), couplings=couplings)

    # ------------------------------------------------------------------ geometry
    def geometry(self, kind: str = "collision") -> pin.GeometryModel:
        """The robot's ``collision`` or ``visual`` geometry as a pinocchio GeometryModel over
        :attr:`model`, loaded once on first use; a composed robot's is its sources' composed with the
        model (names prefixed)."""
        if kind not in ("collision", "visual"):
            raise ValueError(f"geometry kind {kind!r}: expected 'collision' or 'visual'")
        geom = self._geometry.get(kind)
        if geom is None:
            geom = self._geometry[kind] = self.geometry_loader(kind)
        return geom

    def _urdf_geometry(self, kind: str) -> pin.GeometryModel:
        gtype = pin.GeometryType.COLLISION if kind == "collision" else pin.GeometryType.VISUAL
        dirs = [str(d) for d in self.package_dirs]
        try:
            dirs.append(str(example_robot_data_dir().parent.parent))  # package://example-robot-data/
        except RobotModelError:
            pass
        try:
            return pin.buildGeomFromUrdf(self.model, str(self.path), gtype, package_dirs=dirs)
        except (RuntimeError, ValueError) as err:
            raise RobotModelError(f"{self.path}: pinocchio cannot load the {kind} geometry: {err}") from err

    # ------------------------------------------------------------------ queries
    def frame_names(self) -> tuple[str, ...]:
        """Every frame of the model (links, joints, fixed frames), pinocchio order."""
        return self._frame_names

    def has_frame(self, name: str) -> bool:
        return name in self._frame_names

    def frame_id(self, name: str) -> int:
        """pinocchio frame id; RobotModelError naming the frame and close names if unknown."""
        fid = self._frame_ids.get(name)
        if fid is None:
            if name not in self._frame_names:
                raise RobotModelError(
                    f"robot {self.name!r} ({self.path}) has no frame {name!r}{_suggest(name, self._frame_names)}"
                )
            fid = self.model.getFrameId(name)
            self._frame_ids[name] = fid
        return fid

    def joint_index(self, name: str) -> int:
        """Index of an independent joint in :attr:`joint_names`."""
        try:
            return self._joint_index[name]
        except KeyError:
            if name in self.all_joint_names:
                raise RobotModelError(
                    f"robot {self.name!r}: joint {name!r} is coupled to another joint (mimic), not independent"
                ) from None
            raise RobotModelError(
                f"robot {self.name!r} has no joint {name!r}{_suggest(name, self.joint_names)}"
            ) from None

    def effort_limits(self) -> Array:
        """Effort limits of the independent joints [N m or N], ``inf`` where the URDF gives none or 0."""
        return self._effort.copy()

    def position_limits(self) -> tuple[Array, Array]:
        """(lower, upper) position limits of the independent joints [rad or m], infinite where absent."""
        return self._lower.copy(), self._upper.copy()

    def neutral(self) -> Array:
        """A configuration of the independent joints: 0 clipped into the position limits [rad or m]."""
        return np.clip(np.zeros(len(self.joint_names)), self._lower, self._upper)

    def full_configuration(self, q: Array) -> Array:
        """``q_all = S q + offset`` over :attr:`all_joint_names` [rad or m]."""
        return self.S @ np.asarray(q, dtype=float) + self.offset

    def resolve_uri(self, uri: str) -> Path:
        """A file path for a ``package://`` or ``file://`` URI (or a path relative to the URDF).

        ``package://`` URIs are looked up in :attr:`package_dirs`; ``package://example-robot-data/...``
        also in the installed example-robot-data (as its own URDFs write their meshes)."""
        if uri.startswith("file://"):
            return Path(uri[len("file://") :])
        if uri.startswith("package://"):
            rest = uri[len("package://") :]
            package, _, sub = rest.partition("/")
            for d in self.package_dirs:
                for candidate in (d / package / sub, d / sub if d.name == package else None):
                    if candidate is not None and candidate.exists():
                        return candidate
            if package == "example-robot-data":  # a URDF built on example-robot-data's meshes, anywhere
                try:
                    candidate = example_robot_data_dir().parent / sub
                except RobotModelError:
                    candidate = None
                if candidate is not None and candidate.exists():
                    return candidate
            raise RobotModelError(f"{self.path}: cannot resolve {uri!r} in {[str(d) for d in self.package_dirs]}")
        return (self.path.parent / uri).resolve()

    # ------------------------------------------------------------------ evaluation
    def _pin_q(self, q_all: Array) -> Array:
        q_pin = np.empty(self.model.nq)
        q_pin[self._q1_pin] = q_all[self._q1_all]
        a = q_all[self._q2_all]
        q_pin[self._q2_pin] = np.cos(a)
        q_pin[self._q2_pin + 1] = np.sin(a)
        return q_pin

    def pinocchio_states(self, q: Array, qd: Array, qdd: Array) -> tuple[Array, Array, Array]:
        """What :meth:`compute` feeds pinocchio, for T instants at once: configurations (T, nq),
        velocities and accelerations (T, nv) from independent-joint states (T, n_ind) [rad, rad/s, rad/s^2
        or m, m/s, m/s^2]."""
        q, qd, qdd = (np.asarray(x, dtype=float) for x in (q, qd, qdd))
        # every joint follows one independent joint (itself, or its master with a multiplier): gather and
        # scale rather than multiply by S (a dense (T, n_ind) x (n_ind, n_all) product is much slower)
        master = np.argmax(self.S != 0, axis=1)
        factor = self.S[np.arange(self.S.shape[0]), master]
        q_all = q[:, master] * factor + self.offset
        Q = np.empty((q_all.shape[0], self.model.nq))
        Q[:, self._q1_pin] = q_all[:, self._q1_all]
        a = q_all[:, self._q2_all]
        Q[:, self._q2_pin] = np.cos(a)
        Q[:, self._q2_pin + 1] = np.sin(a)
        V = np.empty((q.shape[0], self.model.nv))
        A = np.empty_like(V)
        V[:, self._idx_v] = qd[:, master] * factor
        A[:, self._idx_v] = qdd[:, master] * factor
        return Q, V, A

    def pinocchio_state(self, q: Array, qd: Array, qdd: Array) -> tuple[Array, Array, Array]:
        """:meth:`pinocchio_states` of one instant, the same numbers (the same gathers and products entry
        by entry) at a fraction of the cost: configuration (nq,), velocity and acceleration (nv,) from
        independent-joint states (n_ind,) of float64 (not checked)."""
        pin_1, master_1, factor_1, offset_1, whole = self._one_q1
        lin = q[master_1]
        lin *= factor_1
        lin += offset_1
        if whole:  # no continuous joint: the angles are the configuration, in pinocchio's order
            Q = lin
        else:
            Q = np.empty(self.model.nq)
            Q[pin_1] = lin
            pin_2, master_2, factor_2, offset_2 = self._one_q2
            a = q[master_2] * factor_2 + offset_2
            Q[pin_2] = np.cos(a)
            Q[pin_2 + 1] = np.sin(a)
        master_v, factor_v = self._one_v
        V = qd[master_v]
        V *= factor_v
        A = qdd[master_v]
        A *= factor_v
        return Q, V, A

    @property
    def velocity_map(self) -> Array:
        """(nv, n_ind): pinocchio velocities per unit independent joint rate (the couplings S in
        pinocchio's velocity order); ``J_ind = J_pin @ velocity_map``, ``tau_ind = velocity_map^T tau_pin``."""
        return self._S_v

    def _vector(self, x: Array | None, what: str) -> Array:
        n = len(self.joint_names)
        if x is None:
            return np.zeros(n)
        x = np.asarray(x, dtype=float)
        if x.shape != (n,):
            raise RobotModelError(
                f"robot {self.name!r}: {what} has shape {x.shape}, expected ({n},) (the independent joints)"
            )
        return x

    def compute(self, q: Array, qd: Array | None = None, qdd: Array | None = None) -> KinematicState:
        """Kinematics and inverse dynamics at one instant, over the independent joints.

        Args:
            q: positions (n_ind,) [rad or m].
            qd: velocities (n_ind,) [rad/s or m/s], zero if omitted.
            qdd: accelerations (n_ind,) [rad/s^2 or m/s^2], zero if omitted.
        """
        q, qd, qdd = self._vector(q, "q"), self._vector(qd, "qd"), self._vector(qdd, "qdd")
        state = KinematicState(self, q, qd, qdd)
        self._update(state)
        return state

    def _update(self, state: KinematicState) -> None:
        model = self.model
        q_pin = self._pin_q(self.S @ state.q + self.offset)
        v = self._S_v @ state.qd
        a = self._S_v @ state.qdd
        data = self._data
        pin.computeJointJacobians(model, data, q_pin)  # also the joint placements
        pin.updateFramePlacements(model, data)
        if state.tau is None:
            tau_all = pin.rnea(model, self._data_dyn, q_pin, v, a)
            state.tau = self._S_v.T @ tau_all
        self._generation += 1
        state._generation = self._generation
        state._jacobians.clear()


class KinematicState:
    """Frame placements, Jacobians and joint torques at one configuration (from :meth:`RobotModel.compute`).

    The state reads the model's pinocchio data lazily; if the model has computed another state since,
    the kinematics are recomputed transparently on access.

    Attributes:
        q, qd, qdd: the independent-joint positions, velocities, accelerations given.
        tau: (n_ind,) ``S^T (M qdd + C qd + g)`` [N m or N], the ``tau_e`` of eq. (4).
    """

    def __init__(self, robot: RobotModel, q: Array, qd: Array, qdd: Array):
        self.robot = robot
        self.q, self.qd, self.qdd = q, qd, qdd
        self.tau: Array = None  # type: ignore[assignment]  # set by RobotModel._update
        self._generation = -1
        self._jacobians: dict[int, Array] = {}

    def _data(self) -> pin.Data:
        if self._generation != self.robot._generation:
            self.robot._update(self)
        return self.robot._data

    def placement(self, frame: str) -> tuple[Array, Array]:
        """(R (3, 3), p (3,) [m]) of a frame in the world frame."""
        fid = self.robot.frame_id(frame)
        M = self._data().oMf[fid]
        return M.rotation.copy(), M.translation.copy()

    def _jacobian6(self, frame: str) -> Array:
        fid = self.robot.frame_id(frame)
        data = self._data()
        J = self._jacobians.get(fid)
        if J is None:
            J6 = pin.getFrameJacobian(self.robot.model, data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            J = J6 @ self.robot._S_v
            self._jacobians[fid] = J
        return J

    def point_jacobian(self, frame: str, offset_local: Array | None = None) -> Array:
        """(3, n_ind): world-frame linear velocity [m/s] of the point ``p + R @ offset_local`` per unit
        independent joint rate."""
        J = self._jacobian6(frame)
        if offset_local is None:
            return J[:3].copy()
        R = self._data().oMf[self.robot.frame_id(frame)].rotation
        r = R @ np.asarray(offset_local, dtype=float)
        return J[:3] - skew(r) @ J[3:]

    def angular_jacobian(self, frame: str) -> Array:
        """(3, n_ind): world-frame angular velocity [rad/s] per unit independent joint rate."""
        return self._jacobian6(frame)[3:].copy()


def _joint_type(shortname: str, urdf: _UrdfJoint | None) -> str:
    """``revolute``, ``continuous`` or ``prismatic``: the URDF's type, else pinocchio's joint model's."""
    if urdf is not None and urdf.type in JOINT_TYPES:
        return urdf.type
    if "Prismatic" in shortname or shortname.startswith("JointModelP"):
        return "prismatic"
    if "Unbounded" in shortname or shortname.startswith("JointModelRUB"):
        return "continuous"
    return "revolute"


def _resolve_couplings(
    couplings: Mapping[str, tuple[str, float, float]], all_index: Mapping[str, int], path: Path
) -> dict[str, tuple[str, float, float]]:
    """Flatten chains (a mimics b mimics c) so that every dependent joint names an independent one."""
    for dep, (master, _, _) in couplings.items():
        for role, n in (("coupled joint", dep), ("joint it follows", master)):
            if n not in all_index:
                raise RobotModelError(
                    f"{path}: coupling {dep!r} -> {master!r}: the {role} {n!r} is not a 1-dof joint of the "
                    f"model{_suggest(n, all_index)}"
                )
    resolved: dict[str, tuple[str, float, float]] = {}
    for dep in couplings:
        master, k, o = couplings[dep]
        seen = {dep}
        while master in couplings:
            if master in seen:
                raise RobotModelError(f"{path}: joint couplings form a cycle through {sorted(seen)}")
            seen.add(master)
            m2, k2, o2 = couplings[master]
            master, k, o = m2, k * k2, k * o2 + o
        resolved[dep] = (master, k, o)
    return resolved
