"""Per-step grasp problems from a scenario: robot kinematics and dynamics along the trajectory.

For step k at time t_k with joint state (q, qd, qdd) and object pose (R_o, p_o) in the world:

- contact i sits on robot frame f_i (placement R_f, p_f) at ``p_i = p_f + R_f offset_i``; its inward
  normal ``z_i`` is a robot-frame axis (``R_f a``), an object-frame direction (``R_o d``) or points towards
  an object-frame point; ``x_i`` is the robot frame's x axis projected on the tangent plane (its y axis
  when x is along the normal), ``y_i = z_i x x_i``; ``R_ci = [x_i y_i z_i]`` (world);
- G (eq. 1) from the contact points and frames relative to the object frame, ``R_o^T (p_i - p_o)`` and
  ``R_o^T R_ci``;
- J (eq. 4), rows of contact i: ``R_ci^T J_p,i`` (the contact-frame linear velocity of the finger's
  contact point) and, for SFC, ``z_i^T J_w,i`` (its angular velocity about the normal), restricted to the
  N torque-limited hand joints;
- tau_e = ``M qdd + C qd + g`` of the whole robot on those joints; h_e from :mod:`gfocli.build.wrench`.
"""

from __future__ import annotations

import re
from collections.abc import Iterator

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ..exceptions import ProblemError, ScenarioError
from ..model.contacts import ContactSet
from ..model.geometry import StepGeometry
from ..model.grasp import grasp_matrix, grasp_rank, skew
from ..model.problem import GraspProblem, Weights
from ..model.rotations import quaternion_to_matrix
from ..scenario import Scenario
from ..text import did_you_mean
from .blocks import ProblemBlock, RunConstants, frozen, parent_joint
from .compose import load_robot_spec
from .hand_joints import HandJoints, joint_hint
from .placement import Placement, place_contacts
from .robot import KinematicState, RobotModel
from .trajectory import Trajectory, constant, load, uniform_times
from .wrench import ObjectMotion, scheduled_wrench, table_wrench

Array = NDArray[np.float64]

#: below this norm the projected x axis is degenerate and the robot frame's y axis is used
_TANGENT_EPS = 1e-6


def load_robot(scenario: Scenario) -> RobotModel:
    """The scenario's robot model: its ``robot:``, or its ``robots:`` composed into one
    (:mod:`gfocli.build.compose`); RobotModelError re-raised as a ScenarioError at the source's key."""
    return load_robot_spec(scenario.robot, scenario.error, scenario.path)


class ProblemBuilder:
    """The per-step problems of a scenario. Loads the robot and the trajectory once.

    Attributes:
        scenario: the scenario.
        robot: the robot model.
        trajectory: the joint trajectory at the step times (with velocities and accelerations).
        times: step times (T,) [s]; steps: T.
        contact_set: the n contacts.
        joint_names: the N torque-limited hand joints (independent): the first hand's, then the next
            hand's..., each in robot order (hands in order of first appearance among the contacts).
        joint_hands: the hand of each joint (``""`` where a joint serves no contact).
        joint_types: the type of each joint (``revolute``, ``continuous``, ``prismatic``: its units,
            :mod:`gfocli.units`).
        h_e: the object wrench at every step (T, 6) [N, N m], object frame.
        placements: where the ``at: surface`` contacts were placed (``scenario`` then holds them placed).
        object_position, object_rotation: object pose in the world at every step, (T, 3), (T, 3, 3).
    """

    #: the blocks' geometry, J, G and tau_e by the compiled kernel (:func:`.state_kernel.contact_block`; the
    #: same numbers as the NumPy form): ``gfo run`` sets it, as its process has numba loaded anyway
    compiled_geometry: bool = False

    def __init__(self, scenario: Scenario, robot: RobotModel | None = None, check_rank: bool = True):
        self.scenario = scenario
        self.robot = robot if robot is not None else load_robot(scenario)
        g = np.asarray(scenario.wrench.gravity, dtype=float)  # the robot's tau_e feels the same gravity
        self.robot.model.gravity = pin.Motion(np.concatenate([g, np.zeros(3)]))
        self._check_frames()
        self.trajectory = self._trajectory()
        self.times = self.trajectory.times
        # with_derivatives filled these in
        self._qd: Array = np.asarray(self.trajectory.qd)
        self._qdd: Array = np.asarray(self.trajectory.qdd)
        self.steps = int(self.times.size)
        self.object_position, self.object_rotation, self.h_e = self._object_and_wrench()
        #: the contacts placed from geometry (``at: surface``, :mod:`gfocli.build.placement`), in order
        self.placements: tuple[Placement, ...] = ()
        if any(c.placement is not None for c in scenario.contacts):
            scenario, self.placements = place_contacts(scenario, self.robot, self.trajectory.q, self.times,
                                                       self.object_position, self.object_rotation)
            self.scenario = scenario
        contacts = scenario.contacts
        self.contact_set = ContactSet(
            models=tuple(c.model for c in contacts),
            mu=np.array([c.design_mu for c in contacts]),  # the cones the forces must keep inside
            mu_t=np.array([c.design_mu_t for c in contacts]),
            names=tuple(c.name for c in contacts),
            hands=tuple(c.hand for c in contacts),
        )
        self._sfc = np.array([c.model == "sfc" for c in contacts])
        self._offsets = np.array([c.offset for c in contacts], dtype=float)
        self._frame_names = tuple(c.frame for c in contacts)
        kinds = np.array([c.normal.kind for c in contacts])
        self._normal_kinds = (kinds == "axis", kinds == "object", kinds == "point")
        self._normal_vectors = np.array([c.normal.vector for c in contacts], dtype=float)
        offs = self.contact_set.offsets[:-1]
        self._force_rows = (offs[:, None] + np.arange(3)[None, :]).ravel()
        self._torsion_rows = offs[self._sfc] + 3
        state0 = self.robot.compute(self.trajectory.q[0], self._qd[0], self._qdd[0])
        self._columns, self.joint_names, self.joint_hands = HandJoints(scenario, self.robot).select(state0)
        self.N = len(self.joint_names)
        types = dict(zip(self.robot.joint_names, self.robot.joint_types, strict=True))
        self.joint_types = tuple(types[n] for n in self.joint_names)
        self._tau_L, self._tau_H = self._limits()
        self.weights = self._weights()
        self._cache: dict[int, GraspProblem] = {}
        self._local: dict[int, tuple[Array, Array]] = {}  # object-frame contact points/frames of cached steps
        if check_rank:  # off for gfo view, which shows a grasp's contacts whatever their rank
            self._check_rank()
        # the fast path (problem()): per-run constants made on first use, problems made in blocks of steps
        self._run: RunConstants | None = None
        self._block: ProblemBlock | None = None
        self._template: GraspProblem | None = None

    # ------------------------------------------------------------------ set-up
    def _check_frames(self) -> None:
        names = self.robot.frame_names()
        wanted = [(f"{c.key}.frame", c.frame) for c in self.scenario.contacts]
        if self.scenario.object.pose.source == "frame":
            wanted.append(("object.frame", self.scenario.object.pose.frame or ""))
        for key, frame in wanted:
            if not self.robot.has_frame(frame):
                hint = did_you_mean(frame, names, n=3)
                raise self.scenario.error(key, f"robot {self.robot.name!r} has no frame {frame!r}{hint}")

    def _trajectory(self) -> Trajectory:
        spec = self.scenario.trajectory
        joints = self.robot.joint_names
        if spec.file is not None:
            try:
                traj = load(spec.file, joints, self.robot.couplings)
            except ScenarioError as err:
                raise self.scenario.error("trajectory.file", str(err)) from None
        else:
            q = self.robot.neutral()
            for pattern, value in spec.q:
                rx = re.compile(pattern)
                hits = [j for j, n in enumerate(joints) if rx.fullmatch(n)]
                if not hits:
                    raise self.scenario.error(
                        f"trajectory.q[{pattern!r}]",
                        f"pattern matches no independent joint of the robot{joint_hint(pattern, joints)}",
                    )
                q[hits] = value
            traj = constant(joints, q, spec.duration, spec.dt)
        if self.scenario.dt is not None and traj.T > 1:
            if spec.derivatives == "savgol":
                traj = self._derive(traj)
            try:
                times = uniform_times(traj.times[0], traj.times[-1], self.scenario.dt)
            except ValueError as err:  # before allocating: dt: 1e-12 would be terabytes
                raise self.scenario.error("dt", f"{err}; choose a larger dt") from None
            traj = traj.resampled(times)
        traj = self._derive(traj)
        self._full_trajectory = traj
        if self.scenario.steps is not None:
            traj = traj.head(self.scenario.steps)
        return traj

    def _derive(self, traj: Trajectory) -> Trajectory:
        spec = self.scenario.trajectory
        try:
            return traj.with_derivatives(spec.derivatives, spec.window, spec.order)
        except ValueError as err:
            raise self.scenario.error("trajectory.derivatives", str(err)) from None

    def _limits(self) -> tuple[Array, Array]:
        spec = self.scenario.torque_limits
        if spec.default == "urdf":
            effort = self.robot.effort_limits()[self._columns]
            lo, hi = -effort, effort.copy()
        else:
            lo = np.full(self.N, float(spec.default[0]))
            hi = np.full(self.N, float(spec.default[1]))
        for rule in spec.joints:
            rx = re.compile(rule.pattern)
            mask = np.array([bool(rx.fullmatch(n)) for n in self.joint_names], dtype=bool)
            if not mask.any():
                raise self.scenario.error(
                    rule.key,
                    f"pattern {rule.pattern!r} matches none of the {self.N} torque-limited joints"
                    f"{joint_hint(rule.pattern, self.joint_names)}",
                )
            lo[mask], hi[mask] = rule.lower, rule.upper
        lo.setflags(write=False)
        hi.setflags(write=False)
        return lo, hi

    def _weights(self) -> Weights:
        w = self.scenario.weights
        n, N = self.contact_set.n, self.N
        for name, sizes in (("w_pf", (n,)), ("w_bF", (n,)), ("w_bT", (N,)), ("w_pt", (2 * N,))):
            v = np.asarray(getattr(w, name))
            if v.ndim and v.shape != sizes:
                what = {"w_pf": "contact", "w_bF": "contact", "w_bT": "joint", "w_pt": "torque constraint"}
                raise self.scenario.error(
                    f"weights.{name}",
                    f"expected one value or {sizes[0]} (one per {what[name]}), got {v.size}",
                )
        return w

    def _object_and_wrench(self) -> tuple[Array, Array, Array]:
        """Object pose at every step and h_e, computed over the whole trajectory (before the steps cap,
        so that the derivatives at the last kept step are not end-of-data ones)."""
        sc = self.scenario
        traj = self._full_trajectory
        pose = sc.object.pose
        T = traj.T
        if pose.source == "trajectory":
            if not traj.has_object_pose:
                raise sc.error(
                    "object.pose",
                    "the trajectory has no object pose (HDF5 object_position/object_quaternion, or CSV "
                    "object_x.. columns); give a constant pose or a robot frame",
                )
            position = np.asarray(traj.object_position, dtype=float)
            rotation = quaternion_to_matrix(np.asarray(traj.object_quaternion, dtype=float))
        elif pose.source == "constant":
            position = np.broadcast_to(pose.position, (T, 3)).copy()
            rotation = np.broadcast_to(pose.rotation, (T, 3, 3)).copy()
        else:
            position = np.empty((T, 3))
            rotation = np.empty((T, 3, 3))
            for k in range(T):
                R_f, p_f = self.robot.compute(traj.q[k]).placement(pose.frame or "")
                position[k] = p_f + R_f @ pose.position
                rotation[k] = R_f @ pose.rotation
        spec = sc.trajectory
        if sc.wrench.table_times is not None and sc.wrench.table_values is not None:
            h_e = table_wrench(sc.wrench.table_times, sc.wrench.table_values, traj.times)
        else:
            if pose.source == "constant" or not sc.wrench.inertial:
                motion = ObjectMotion.at_rest(traj.times, position[0], rotation[0])
                motion = ObjectMotion(traj.times, position, rotation, motion.acceleration, motion.omega_b,
                                      motion.omega_dot_b)
            else:
                motion = ObjectMotion.from_poses(traj.times, position, rotation, spec.derivatives,
                                                 spec.window, spec.order)
            obj = sc.object
            h_e = scheduled_wrench(
                motion, obj.mass, obj.com, obj.inertia, sc.wrench.gravity, sc.wrench.inertial
            )
        keep = self.steps
        out = []
        for a in (position[:keep], rotation[:keep], h_e[:keep]):
            a = np.ascontiguousarray(a)
            a.setflags(write=False)
            out.append(a)
        return out[0], out[1], out[2]

    def _check_rank(self) -> None:
        positions, rotations, _, _ = self._kinematics(0)
        G = grasp_matrix(self.contact_set, positions, rotations)
        r = grasp_rank(G)
        if r < 6:
            point = [c.name for c in self.scenario.contacts if c.model != "sfc"]
            # two point contacts cannot resist a moment about the line through them: soft fingers can
            soft = (f", or make them soft fingers (model: sfc and mu_t on {', '.join(point)}: a torsional "
                    "moment about each normal)") if point else ""
            raise self.scenario.error(
                "contacts",
                f"the grasp map G has rank {r} < 6 at step 0 (t = {self.times[0]:g} s): contacts "
                f"{', '.join(self.contact_set.names)} cannot balance every object wrench (no force closure "
                f"is possible); add contacts or move them apart{soft}",
            )

    # ------------------------------------------------------------------ per step
    def q(self, k: int) -> Array:
        """Independent joint positions at step k (n_ind,)."""
        return self.trajectory.q[k]

    def object_pose(self, k: int) -> tuple[Array, Array]:
        """(R (3, 3), p (3,) [m]) of the object frame in the world at step k."""
        return self.object_rotation[k], self.object_position[k]

    def tau_limits(self) -> tuple[Array, Array]:
        """(tau_L, tau_H) (N,) [N m]: the same at every step."""
        return self._tau_L, self._tau_H

    def contact_frames(self, state: KinematicState, k: int) -> tuple[Array, Array]:
        """World contact points (n, 3) [m] and contact frames (n, 3, 3) at step k."""
        points, frames, _ = self._frames(state, k)
        return points, frames

    def _frames(self, state: KinematicState, k: int) -> tuple[Array, Array, Array]:
        """Contact points (n, 3), contact frames (n, 3, 3) and the robot frames' rotations (n, 3, 3),
        world; vectorised over the contacts."""
        R_o, p_o = self.object_rotation[k], self.object_position[k]
        placements = [state.placement(f) for f in self._frame_names]
        R_f = np.array([pl[0] for pl in placements])
        p_f = np.array([pl[1] for pl in placements])
        points = p_f + np.einsum("nij,nj->ni", R_f, self._offsets)
        z = np.empty_like(points)
        axis, obj, pt = self._normal_kinds
        z[axis] = np.einsum("nij,nj->ni", R_f[axis], self._normal_vectors[axis])
        z[obj] = self._normal_vectors[obj] @ R_o.T
        if pt.any():
            d = p_o + self._normal_vectors[pt] @ R_o.T - points[pt]
            norm = np.linalg.norm(d, axis=1)
            if np.any(norm < 1e-12):
                nearest = int(np.argmin(np.where(norm < 1e-12, norm, np.inf)))  # not a NaN's index
                c = [c for c, m in zip(self.scenario.contacts, pt, strict=True) if m][nearest]
                raise self.scenario.error(
                    f"{c.key}.normal", f"at step {k} the contact point is on the normal's target point"
                )
            z[pt] = d / norm[:, None]
        # tangent x: a hint axis projected on the tangent plane. A normal fixed in the object frame takes
        # the object's z axis (x where z is the normal), so that a contact fixed on the object has a
        # fixed contact frame and G is constant however the finger rolls; a normal along a robot-frame
        # axis takes the robot frame's x axis (y where x is the normal).
        in_object = obj | pt
        hint = R_f[:, :, 0].copy()
        fallback = R_f[:, :, 1].copy()
        hint[in_object] = R_o[:, 2]
        fallback[in_object] = R_o[:, 0]
        x = hint - np.einsum("ni,ni->n", hint, z)[:, None] * z
        nx = np.linalg.norm(x, axis=1)
        bad = nx < _TANGENT_EPS
        if bad.any():
            y_f = fallback[bad]
            x[bad] = y_f - np.einsum("ni,ni->n", y_f, z[bad])[:, None] * z[bad]
            nx[bad] = np.linalg.norm(x[bad], axis=1)
        x /= nx[:, None]
        frames = np.stack([x, _cross(z, x), z], axis=2)
        return points, frames, R_f

    def _kinematics(self, k: int) -> tuple[Array, Array, Array, Array]:
        """(positions (n, 3), rotations (n, 3, 3)) in the object frame, J (nm, N), tau_e (N,)."""
        traj = self.trajectory
        state = self.robot.compute(traj.q[k], self._qd[k], self._qdd[k])
        points, frames, R_f = self._frames(state, k)
        cols = self._columns
        Jv = np.array([state.point_jacobian(f)[:, cols] for f in self._frame_names])  # (n, 3, N)
        Jw = np.array([state.angular_jacobian(f)[:, cols] for f in self._frame_names])
        # velocity of the contact point p_f + r: v_f + w x r = Jv - S(r) Jw
        r = np.einsum("nij,nj->ni", R_f, self._offsets)
        Jp = Jv - skew(r) @ Jw
        J = np.zeros((self.contact_set.nm, self.N))
        J[self._force_rows] = (np.swapaxes(frames, 1, 2) @ Jp).reshape(-1, self.N)
        if self._sfc.any():
            J[self._torsion_rows] = np.einsum("ni,nij->nj", frames[self._sfc, :, 2], Jw[self._sfc])
        R_o, p_o = self.object_rotation[k], self.object_position[k]
        positions = (points - p_o) @ R_o  # rows: R_o^T (p_i - p_o)
        rotations = np.einsum("ji,njk->nik", R_o, frames)  # R_o^T R_ci
        return positions, rotations, J, state.tau[cols]

    def problem(self, k: int) -> GraspProblem:
        """The grasp problem of step k.

        Steps are computed in blocks (:data:`_BLOCK_STEPS` when read in order, a few when read out of
        order): one pinocchio pass per step, then the contact geometry, J, G and tau_e of the whole block
        in vectorised form. The first problem is validated in full; the others share its contacts, limits,
        weights and joint names (:meth:`GraspProblem.from_trusted`), only their per-step arrays are
        checked.
        """
        if not 0 <= k < self.steps:
            raise IndexError(f"step {k} out of range 0..{self.steps - 1}")
        cached = self._cache.get(k)
        if cached is not None:
            return cached
        block = self._block
        if block is None or not block.start <= k < block.stop:
            sequential = block is None and k == 0 or block is not None and k == block.stop
            size = _BLOCK_STEPS if sequential else _RANDOM_BLOCK_STEPS
            block = self._block = self._compute_block(k, min(self.steps, k + size))
        i = k - block.start
        bad = int(block.bad_point[i])
        if bad >= 0:
            c = self.scenario.contacts[bad]
            raise self.scenario.error(
                f"{c.key}.normal", f"at step {k} the contact point is on the normal's target point"
            )
        G, J, tau_e = block.G[i], block.J[i], block.tau_e[i]
        self._local[k] = (block.positions[i], block.rotations[i])
        if self._template is None:
            prob = GraspProblem(
                contacts=self.contact_set, G=G, J=J, h_e=self.h_e[k], tau_e=tau_e,
                tau_L=self._tau_L, tau_H=self._tau_H, weights=self.weights, joint_names=self.joint_names,
            )
            self._template = prob
        else:
            prob = GraspProblem.from_trusted(
                self._template, G=G, J=J, h_e=self.h_e[k], tau_e=tau_e, checked=bool(block.finite[i])
            )
        if len(self._cache) >= 2:  # a warm start looks one step back; keep no more
            self._local.pop(next(iter(self._cache)), None)
            self._cache.pop(next(iter(self._cache)))
        self._cache[k] = prob
        return prob

    def block(self, k: int) -> ProblemBlock:
        """The block of steps that holds step k (``_BLOCK_STEPS`` steps from k when no block holds it yet),
        computed once: G, J and tau_e of its steps stacked, with the world geometry (:meth:`problem` of its
        steps then costs no kinematics). A caller that reads the steps in order takes the blocks in turn
        (the next from the last's ``stop``); a step whose contact point is on its normal's target point
        (``bad_point``) or with non-finite data (``finite``) gets its error from :meth:`problem`."""
        if not 0 <= k < self.steps:
            raise IndexError(f"step {k} out of range 0..{self.steps - 1}")
        block = self._block
        if block is None or not block.start <= k < block.stop:
            block = self._block = self._compute_block(k, min(self.steps, k + _BLOCK_STEPS))
        return block

    def problem_at(self, q: Array, qd: Array, qdd: Array, R_o: Array, p_o: Array, h_e: Array) -> GraspProblem:
        """The grasp problem of one robot state of the caller's (:class:`gfocli.ScenarioProblems`): the block
        path of :meth:`problem` for one step, from independent-joint positions, velocities and accelerations
        (n_ind,), the object pose (R_o (3, 3), p_o (3,) [m], world) and the object wrench h_e (6,) [N, N m],
        object frame; the caller checks their shapes. Shares the run's contacts, limits and weights."""
        block = self._block_at(0, q[None], qd[None], qdd[None], R_o[None], p_o[None], h_e[None])
        bad = int(block.bad_point[0])
        if bad >= 0:
            c = self.scenario.contacts[bad]
            raise ProblemError(f"contact {c.name}: the contact point is on its normal's target point")
        G, J, tau_e = block.G[0], block.J[0], block.tau_e[0]
        if self._template is None:
            self._template = GraspProblem(
                contacts=self.contact_set, G=G, J=J, h_e=h_e, tau_e=tau_e,
                tau_L=self._tau_L, tau_H=self._tau_H, weights=self.weights, joint_names=self.joint_names,
            )
            return self._template
        if not block.finite[0]:
            raise ProblemError("the state gives non-finite G, J or tau_e (check q, qd, qdd and the pose)")
        return GraspProblem.from_trusted(self._template, G=G, J=J, h_e=h_e, tau_e=tau_e, checked=True)

    def _reference_problem(self, k: int) -> GraspProblem:
        """The problem of step k by the readable per-step path (one :meth:`RobotModel.compute`, then
        :meth:`_frames` and :meth:`_kinematics`): the oracle the block path is tested against."""
        positions, rotations, J, tau_e = self._kinematics(k)
        G = grasp_matrix(self.contact_set, positions, rotations)
        return GraspProblem(
            contacts=self.contact_set, G=G, J=J, h_e=self.h_e[k], tau_e=tau_e,
            tau_L=self._tau_L, tau_H=self._tau_H, weights=self.weights, joint_names=self.joint_names,
        )

    def _run_constants(self) -> RunConstants:
        if self._run is None:
            robot = self.robot
            model = robot.model
            S_cols = robot.velocity_map[:, self._columns]  # (nv, N): pinocchio rates per hand-joint rate
            cs = self.contact_set
            frame_ids = tuple(robot.frame_id(f) for f in self._frame_names)
            # contact i moves with the joints that support its frame; of those only the rows of S_cols
            # that are nonzero matter, and they reach only some hand joints: J's nonzero pattern
            chains = []
            used = np.any(S_cols != 0, axis=1)
            for fid in frame_ids:
                joint = parent_joint(model.frames[fid])
                support = [v for j in model.supports[joint] if j > 0
                           for v in range(model.joints[j].idx_v, model.joints[j].idx_v + model.joints[j].nv)]
                rows = np.array([v for v in support if used[v]], dtype=np.int64)
                cols = np.flatnonzero(np.any(S_cols[rows] != 0, axis=0)) if rows.size else np.zeros(0, np.int64)
                chains.append((rows, cols, np.ascontiguousarray(S_cols[np.ix_(rows, cols)])))
            self._run = RunConstants(
                model=model, data=model.createData(), data_dyn=model.createData(), frame_ids=frame_ids,
                chains=tuple(chains), S_cols=np.ascontiguousarray(S_cols),
                force_cols=(cs.offsets[:-1, None] + np.arange(3)[None, :]).ravel(),
                sfc_cols=cs.offsets[:-1][self._sfc] + 3,
            )
        return self._run

    def _compute_block(self, start: int, stop: int) -> ProblemBlock:
        """G, J, tau_e of steps start..stop-1: the pinocchio pass step by step into preallocated arrays,
        the rest vectorised over the steps (the formulas of :meth:`_frames` and :meth:`_kinematics`).

        The contact point's Jacobian comes from the world-frame joint Jacobians (``data.J``, one array
        per step): ``J_p = J_O - S(p) J_w``, ``J_O`` the linear velocity of the point at the world origin.
        """
        traj = self.trajectory
        return self._block_at(
            start, traj.q[start:stop], self._qd[start:stop], self._qdd[start:stop],
            self.object_rotation[start:stop], self.object_position[start:stop], self.h_e[start:stop],
        )

    def _block_at(
        self, start: int, q: Array, qd: Array, qdd: Array, R_o: Array, p_o: Array, h_e: Array,
        compiled: bool | None = None,
    ) -> ProblemBlock:
        """The block of B steps from their independent-joint states (B, n_ind), object poses (B, 3, 3),
        (B, 3) and wrenches (B, 6), numbered from ``start`` (:meth:`_compute_block`, :meth:`problem_at`).

        The pinocchio pass step by step; the contact geometry, J, G and tau_e by one compiled call
        (:func:`.state_kernel.contact_block`) where ``compiled`` (None: :attr:`compiled_geometry`), else
        by the vectorised NumPy below: the readable form, which the compiled one equals bitwise on the
        shipped scenarios' trajectories but for a few units in the last place where BLAS sums tau_e in
        another order (alex-psyonic-pinch: 1e-19 N m; tested)."""
        rc = self._run_constants()
        model, data, data_dyn = rc.model, rc.data, rc.data_dyn
        fids = rc.frame_ids
        n, B, nv = len(fids), q.shape[0], model.nv
        J_world = np.empty((B, 6, nv))
        H = np.empty((B, n, 4, 4))
        tau_all = np.empty((B, nv))
        # one frame placement per contact rather than updateFramePlacements (every frame of the model)
        jacobians, placement, rnea = pin.computeJointJacobians, pin.updateFramePlacement, pin.rnea
        Q, V, A = self.robot.pinocchio_states(q, qd, qdd)
        for b in range(B):
            q = Q[b]
            jacobians(model, data, q)  # also the joint placements
            J_world[b] = data.J
            Hb = H[b]
            for i, f in enumerate(fids):
                Hb[i] = placement(model, data, f).homogeneous
            tau_all[b] = rnea(model, data_dyn, q, V[b], A[b])
        cs, N = self.contact_set, self.N
        if self.compiled_geometry if compiled is None else compiled:
            return self._compiled_block(start, rc, J_world, H, tau_all, R_o, p_o, h_e)
        R_f, p_f = H[:, :, :3, :3], H[:, :, :3, 3]
        points, frames, bad_point = self._frames_block(R_f, p_f, R_o, p_o)
        J = np.zeros((B, cs.nm, N))
        S_p = skew(points)
        for i, (rows, cols, S_i) in enumerate(rc.chains):
            if not cols.size:
                continue
            Jw = J_world[:, 3:, rows] @ S_i  # (B, 3, n_cols)
            Jp = J_world[:, :3, rows] @ S_i - S_p[:, i] @ Jw
            o = int(cs.offsets[i])
            J[:, o : o + 3, cols] = np.swapaxes(frames[:, i], 1, 2) @ Jp
            if self._sfc[i]:
                J[:, o + 3, cols] = (frames[:, i, None, :, 2] @ Jw)[:, 0]
        positions, rotations = _in_object_frame(points, frames, R_o, p_o)
        G = np.zeros((B, 6, cs.nm))
        G[:, :3, rc.force_cols] = rotations.transpose(0, 2, 1, 3).reshape(B, 3, -1)
        G[:, 3:, rc.force_cols] = (skew(positions) @ rotations).transpose(0, 2, 1, 3).reshape(B, 3, -1)
        if rc.sfc_cols.size:
            G[:, 3:, rc.sfc_cols] = np.swapaxes(rotations[:, self._sfc][..., 2], 1, 2)
        tau_e = tau_all @ rc.S_cols
        finite = np.asarray(
            np.isfinite(G).all(axis=(1, 2)) & np.isfinite(J).all(axis=(1, 2))
            & np.isfinite(tau_e).all(axis=1) & np.isfinite(h_e).all(axis=1)
        )
        return _frozen_block(start, G, J, tau_e, bad_point, finite, positions, rotations, points, frames)

    def _compiled_block(self, start: int, rc: RunConstants, J_world: Array, H: Array, tau_all: Array, R_o: Array,
                        p_o: Array, h_e: Array) -> ProblemBlock:
        """The rest of :meth:`_block_at` by :func:`.state_kernel.contact_block`: G, J, tau_e and the world
        contact points and frames; their object-frame form as the NumPy path computes it."""
        cs, N, B, n = self.contact_set, self.N, H.shape[0], H.shape[1]
        G, J = np.zeros((B, 6, cs.nm)), np.zeros((B, cs.nm, N))
        tau_e, points, frames = np.empty((B, N)), np.empty((B, n, 3)), np.empty((B, n, 3, 3))
        codes = np.empty(B, dtype=np.int64)
        R_o, p_o = frozen(R_o), frozen(p_o)  # one type of argument whoever calls
        from . import state_kernel

        ints, floats = rc.packed(self)
        state_kernel.contact_block(J_world, H, R_o, p_o, tau_all, rc.S_cols, ints, floats, G, J, tau_e, points,
                                   frames, codes)
        bad_point = np.where(codes >= 0, codes, -1)
        finite = (codes != state_kernel.NOT_FINITE) & np.isfinite(h_e).all(axis=1)
        positions, rotations = _in_object_frame(points, frames, R_o, p_o)
        return _frozen_block(start, G, J, tau_e, bad_point, finite, positions, rotations, points, frames)

    def _frames_block(self, R_f: Array, p_f: Array, R_o: Array, p_o: Array) -> tuple[Array, Array, NDArray[np.int64]]:
        """:meth:`_frames` over a block of steps: contact points (B, n, 3), contact frames (B, n, 3, 3) and
        per step the first contact whose point is on its normal's target point (-1: none)."""
        # (matmul, not einsum: einsum is several times slower on these small strided blocks)
        points = p_f + (R_f @ self._offsets[:, :, None])[..., 0]
        z = np.empty_like(points)
        axis, obj, pt = self._normal_kinds
        z[:, axis] = (R_f[:, axis] @ self._normal_vectors[axis][:, :, None])[..., 0]
        z[:, obj] = (R_o[:, None] @ self._normal_vectors[obj][:, :, None])[..., 0]
        bad_point = np.full(points.shape[0], -1, dtype=np.int64)
        if pt.any():
            d = p_o[:, None, :] + (R_o[:, None] @ self._normal_vectors[pt][:, :, None])[..., 0] - points[:, pt]
            norm = np.linalg.norm(d, axis=2)
            on = norm < 1e-12
            if on.any():
                rows = np.flatnonzero(on.any(axis=1))
                bad_point[rows] = np.flatnonzero(pt)[np.argmin(np.where(on[rows], norm[rows], np.inf), axis=1)]
                norm[on] = 1.0
            z[:, pt] = d / norm[:, :, None]
        in_object = obj | pt
        hint = R_f[:, :, :, 0].copy()
        fallback = R_f[:, :, :, 1].copy()
        hint[:, in_object] = R_o[:, None, :, 2]
        fallback[:, in_object] = R_o[:, None, :, 0]
        x = hint - (hint * z).sum(axis=2)[:, :, None] * z
        nx = np.linalg.norm(x, axis=2)
        bad = nx < _TANGENT_EPS
        if bad.any():
            y_f, zb = fallback[bad], z[bad]
            x[bad] = y_f - np.einsum("ni,ni->n", y_f, zb)[:, None] * zb
            nx[bad] = np.linalg.norm(x[bad], axis=1)
        x /= nx[:, :, None]
        frames = np.stack([x, _cross(z, x), z], axis=3)
        return points, frames, bad_point

    @property
    def robot_joint_names(self) -> tuple[str, ...]:
        """The robot's independent joints, the columns of :attr:`StepGeometry.q`."""
        return self.robot.joint_names

    @property
    def robot_joint_types(self) -> tuple[str, ...]:
        """The type of each of :attr:`robot_joint_names`."""
        return self.robot.joint_types

    def geometry(self, k: int) -> StepGeometry:
        """The world geometry of step k (robot q, contact points and frames, object pose).

        After :meth:`problem` (k) it costs next to nothing: the block of steps that holds k has the world
        contact points and frames; for another cached step they are kept in the object frame and rotated
        back; otherwise the step's kinematics are computed.
        """
        R_o, p_o = self.object_rotation[k], self.object_position[k]
        block = self._block
        local = self._local.get(k)
        if block is not None and block.start <= k < block.stop:  # the world arrays of the block path
            points, frames = block.points[k - block.start], block.frames[k - block.start]
        elif local is None:
            points, frames = self.contact_points(k)
        else:
            positions, rotations = local
            points = positions @ R_o.T + p_o
            frames = np.einsum("ij,njk->nik", R_o, rotations)
        return StepGeometry(np.asarray(self.trajectory.q[k], dtype=float), points, frames, p_o, R_o)

    def iter_problems(self, start: int = 0, stop: int | None = None) -> Iterator[GraspProblem]:
        """The problems of steps start..stop-1, in order."""
        for k in range(start, self.steps if stop is None else min(stop, self.steps)):
            yield self.problem(k)

    def contact_points(self, k: int) -> tuple[Array, Array]:
        """World contact points (n, 3) [m] and contact frames (n, 3, 3) at step k (for reports)."""
        traj = self.trajectory
        state = self.robot.compute(traj.q[k], self._qd[k], self._qdd[k])
        return self.contact_frames(state, k)


#: steps per block when problems are read in order, and when read out of order
_BLOCK_STEPS = 128
_RANDOM_BLOCK_STEPS = 4


def _in_object_frame(points: Array, frames: Array, R_o: Array, p_o: Array) -> tuple[Array, Array]:
    """World contact points (B, n, 3) and frames (B, n, 3, 3) in the object frame: ``R_o^T (p_i - p_o)``
    and ``R_o^T R_ci``."""
    R_oT = np.swapaxes(R_o, 1, 2)[:, None]
    return (R_oT @ (points - p_o[:, None, :])[..., None])[..., 0], R_oT @ frames


def _frozen_block(start: int, G: Array, J: Array, tau_e: Array, *rest: Array) -> ProblemBlock:
    """The block of steps from ``start``, its G, J and tau_e read-only: the types of a problem's arrays,
    which the compiled block of warm steps takes (``rest``: the other fields of :class:`ProblemBlock`)."""
    for a in (G, J, tau_e):
        a.setflags(write=False)
    return ProblemBlock(start, start + G.shape[0], G, J, tau_e, *rest)


def _cross(a: Array, b: Array) -> Array:
    """Row-wise cross products of (..., 3) arrays (np.cross is slow on small arrays)."""
    return np.stack([
        a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
        a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
        a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0],
    ], axis=-1)
