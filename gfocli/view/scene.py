"""What ``gfo view`` draws, gathered from a results file or from a scenario's step: per-frame robot link
placements, contact points, normals, forces, friction and torque use, the object pose and the statuses.

Frames are every ``every``-th step. How big things are drawn and where the camera starts is
:mod:`.sizes`'s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..exceptions import GfoError, ResultsFileError
from .robot_visuals import VisualMesh

Array = NDArray[np.float64]

#: default cap on the number of frames when ``--every`` is not given
MAX_FRAMES = 400


@dataclass
class ViewScene:
    """Everything the page shows (arrays over F frames, n contacts, N torque-limited joints)."""

    title: str
    subtitle: str
    times: Array
    steps: NDArray[np.int64]
    status: list[str]
    meshes: list[VisualMesh]
    links: list[str]
    placements: NDArray[np.float32]  # (F, L, 12)
    mesh_torque_joint: list[int]  # per mesh: column of torque_use, -1 none
    torque_use: Array | None  # (F, N) [-], NaN where a joint has no finite limits or the step is infeasible
    contact_names: tuple[str, ...]
    contact_models: tuple[str, ...]
    mu: Array
    contact_position: Array  # (F, n, 3) [m]
    contact_normal: Array  # (F, n, 3)
    force: Array | None  # (F, n, 3) [N]
    friction_use: Array | None  # (F, n) [-]
    object_position: Array  # (F, 3) [m]
    object_rotation: Array  # (F, 3, 3)
    object_shape: dict[str, Any] | None = None
    extra: dict[str, Any] = field(default_factory=dict)
    contact_hands: tuple[str, ...] = ()  # (n,) hand of each contact
    force_scale: float | None = None  # [m/N] for every arrow (``--force-scale``); None: per hand (.sizes)


def frame_indices(steps: int, every: int | None) -> NDArray[np.int64]:
    """Steps shown: 0, K, 2K, ... (K = ``every``, default: at most :data:`MAX_FRAMES` frames)."""
    if steps <= 0:
        return np.zeros(0, dtype=np.int64)
    k = every if every is not None else max(1, math.ceil(steps / MAX_FRAMES))
    return np.arange(0, steps, k, dtype=np.int64)


def friction_use(wrench: Array, models: tuple[str, ...], mu: Array, mu_t: Array) -> Array:
    """How far into its friction cone each contact's wrench is: ``||c_t|| / (mu c_z)`` (PCWF); for SFC
    the exact elliptic cone's ``sqrt(||c_t||^2 / mu^2 + c_tau^2 / mu_t^2) / c_z``. (..., n) [-]; 1 is on the
    cone, NaN for an infeasible step."""
    w = np.asarray(wrench, dtype=float)
    tangential = np.hypot(w[..., 0], w[..., 1]) / mu
    sfc = np.array([m == "sfc" for m in models])
    if sfc.any() and w.shape[-1] > 3:
        torsion = np.where(sfc, w[..., 3] / mu_t, 0.0)
        tangential = np.hypot(tangential, torsion)
    with np.errstate(divide="ignore", invalid="ignore"):
        return tangential / w[..., 2]


def torque_use(tau: Array, lower: Array, upper: Array) -> Array:
    """How close each joint torque is to its limits: 0 at the middle of [tau_L, tau_H], 1 at a limit
    (``|tau| / tau_max`` for symmetric limits). NaN where a limit is infinite or the torque unknown."""
    tau, lower, upper = (np.asarray(a, dtype=float) for a in (tau, lower, upper))
    half = 0.5 * (upper - lower)
    with np.errstate(invalid="ignore", divide="ignore"):
        u = 1.0 - np.minimum(tau - lower, upper - tau) / half
    u[~np.isfinite(half) | (half <= 0)] = np.nan
    return np.clip(u, 0.0, None)


def _robot_frames(robot: Any, q: Array) -> tuple[list[VisualMesh], list[str], NDArray[np.float32]]:
    from .robot_visuals import link_placements, load_visuals

    meshes = load_visuals(robot)
    links = sorted({m.link for m in meshes}, key=[m.link for m in meshes].index)
    return meshes, links, link_placements(robot, links, q)


def _torque_columns(robot: Any, meshes: list[VisualMesh], torque_joints: tuple[str, ...]) -> list[int]:
    index = {name: j for j, name in enumerate(torque_joints)}
    return [index.get(robot.joint_names[m.joint], -1) if m.joint >= 0 else -1 for m in meshes]


def _object_shape(scenario: Any) -> dict[str, Any] | None:
    shape = getattr(scenario.object, "shape", None)
    if shape is None:
        return None
    out: dict[str, Any] = {"type": shape.type, **{k: v for k, v in shape.parameters.items()}}
    if shape.type == "mesh":  # drawn from its triangles (up to _MESH_FACES of them)
        from ..build.object_shape import ObjectGeometry

        tris = ObjectGeometry(shape).triangles
        if tris.shape[0] <= _MESH_FACES:
            out["vertices"] = tris.reshape(-1).tolist()
            out["faces"] = list(range(3 * tris.shape[0]))
    return out


#: the largest object mesh ``gfo view`` draws [triangles]
_MESH_FACES = 20000


def from_results(path: str | Path, every: int | None = None, scenario_path: str | Path | None = None) -> ViewScene:
    """The scene of a results file (its stored geometry; the robot is loaded from the stored scenario,
    whose relative paths resolve against ``scenario_path`` or the path stored in the file)."""
    from ..build.builder import load_robot
    from ..results import GEOMETRY_DATASETS, open_results
    from ..scenario import Scenario

    with open_results(path) as rf:
        if not rf.has_forces:
            raise ResultsFileError(f"{rf.path}: holds margins only (gfo check feasibility -o): no forces to draw")
        if not rf.has_geometry:
            missing = [d for d in (*GEOMETRY_DATASETS, "robot/joint_name") if d not in rf._file]
            why = ("it was written with --no-store-problem" if not rf.attrs.get("store_problem", True)
                   else "it was written by an older gfocli")
            raise ResultsFileError(
                f"{rf.path}: no stored geometry ({', '.join(missing[:2])}{', ...' if len(missing) > 2 else ''}): "
                f"{why}; re-run 'gfo run SCENARIO' without --no-store-problem, or view one step before "
                "solving with 'gfo view SCENARIO.yaml --step K'"
            )
        T = rf.steps_done
        if T == 0:
            raise ResultsFileError(f"{rf.path}: no step written yet (steps_done = 0)")
        idx = frame_indices(T, every)
        codes = {c: label for label, c in rf.status_codes.items()}
        status = [codes.get(int(s), str(int(s))) for s in rf.status[idx]]
        wrench = rf.wrench[idx]
        models, mu, mu_t = rf.contact_models, np.asarray(rf.mu), np.asarray(rf.mu_t)
        use_f = friction_use(wrench, models, mu, mu_t)
        use_t = torque_use(rf.torque[idx], rf.tau_lower[idx], rf.tau_upper[idx])
        q = rf.read("robot/q")[idx]
        robot_joints = tuple(rf.read("robot/joint_name"))
        pos = rf.read("contact/position_world")[idx]
        frames = rf.read("contact/frame_world")[idx]
        force = rf.read("contact/force_world")[idx]
        obj_p = rf.read("object/position")[idx]
        obj_R = rf.read("object/rotation")[idx]
        times = rf.time[idx]
        names, joints = rf.contact_names, rf.joint_names
        contact_hands = tuple(rf.contacts.hands)
        text = rf.scenario_yaml
        stored_path = rf.scenario_path
        title = rf.scenario_name or rf.path.stem
        subtitle = f"{rf.path.name}: {T} steps ({'complete' if rf.complete else 'partial'}), {rf.solver}"
        where = rf.path
    source = Path(scenario_path) if scenario_path is not None else (
        Path(stored_path) if stored_path else where.with_name("scenario.yaml"))
    try:
        scenario = Scenario.from_text(text, source) if scenario_path is None else Scenario.load(source)
        robot = load_robot(scenario)
    except GfoError as err:
        raise ResultsFileError(
            f"{where}: cannot load the robot of the stored scenario ({err}); give the scenario file with "
            "--scenario"
        ) from None
    if tuple(robot.joint_names) != robot_joints:
        raise ResultsFileError(
            f"{where}: the robot of {source} has other joints than robot/joint_name of the file; give the "
            "scenario of this run with --scenario"
        )
    meshes, links, placements = _robot_frames(robot, q)
    return ViewScene(
        title=title, subtitle=subtitle, times=times, steps=idx, status=status, meshes=meshes, links=links,
        placements=placements, mesh_torque_joint=_torque_columns(robot, meshes, joints), torque_use=use_t,
        contact_names=names, contact_models=models, mu=mu, contact_position=pos,
        contact_normal=frames[..., :, 2], force=force, friction_use=use_f, object_position=obj_p,
        object_rotation=obj_R, object_shape=_object_shape(scenario), contact_hands=contact_hands,
    )


def from_scenario(path: str | Path, step: int | None = None, time: float | None = None) -> ViewScene:
    """The scene of one step of a scenario before any run: robot, object, contact points and normals,
    friction cones (no forces). ``time`` picks the step nearest to it [s]; neither: step 0."""
    from ..build.builder import ProblemBuilder
    from ..exceptions import ScenarioError
    from ..scenario import Scenario

    scenario = Scenario.load(path)
    builder = ProblemBuilder(scenario, check_rank=False)  # a grasp without force closure is shown too
    T = builder.steps
    if time is not None:
        t = np.asarray(builder.times, dtype=float)
        if not t[0] - 1e-9 <= time <= t[-1] + 1e-9:
            raise ScenarioError(str(path), "", f"--time {time:g} s is outside the trajectory ({t[0]:g}-{t[-1]:g} s)")
        k = int(np.argmin(np.abs(t - time)))
    else:
        k = 0 if step is None else int(step)
        if not 0 <= k < T:
            raise ScenarioError(str(path), "", f"--step {k} is out of range: the scenario has steps 0..{T - 1}")
    geo = builder.geometry(k)
    meshes, links, placements = _robot_frames(builder.robot, geo.q[None, :])
    cs = builder.contact_set
    return ViewScene(
        title=scenario.name, subtitle=f"{Path(path).name}: step {k} of {T}, before solving (contact geometry)"
        + (f"; {len(builder.placements)} contacts placed at the object's surface at their reference step"
           if builder.placements else ""),
        times=np.array([float(builder.times[k])]), steps=np.array([k]), status=["not solved"], meshes=meshes,
        links=links, placements=placements, mesh_torque_joint=[-1] * len(meshes), torque_use=None,
        contact_names=tuple(cs.names), contact_models=tuple(cs.models), mu=np.asarray(cs.mu, dtype=float),
        contact_position=geo.contact_position[None], contact_normal=geo.contact_frame[None, :, :, 2],
        force=None, friction_use=None, object_position=geo.object_position[None],
        object_rotation=geo.object_rotation[None], object_shape=_object_shape(scenario),
        contact_hands=tuple(cs.hands),
    )
