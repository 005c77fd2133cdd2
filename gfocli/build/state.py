"""The grasp problem of one robot state, fast: the online API's path (:class:`gfocli.ScenarioProblems`).

The block path of ``gfo run`` (:meth:`gfocli.build.builder.ProblemBuilder.problem`) spreads NumPy's
per-call overhead over 128 steps; a control loop brings one state at a time. :class:`StateBuilder` makes
what does not change from state to state once (the pinocchio data, the contact frames' ids, the chains
of J packed as index arrays, the placements' buffer, the problem's contacts, limits and weights) and per
state does the pinocchio pass of the block path (joint Jacobians, one placement per contact frame, RNEA)
and hands the rest to one compiled kernel (:func:`gfocli.build.state_kernel.contact_problem`): G, J and
``tau_e`` bitwise equal to ``gfo run``'s (tested on four scenarios, on and off their trajectories).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ..exceptions import ProblemError
from ..model.problem import GraspProblem
from .state_kernel import NOT_FINITE, OK, contact_problem

if TYPE_CHECKING:
    from .builder import ProblemBuilder

Array = NDArray[np.float64]


class StateBuilder:
    """The per-state problems of one scenario's grasp (a :class:`~gfocli.build.builder.ProblemBuilder`'s
    robot, contacts, limits and weights).

    One builder serves one thread: it keeps its own pinocchio data. Every problem has its own G, J and
    ``tau_e`` (a problem the caller keeps does not change under it).
    """

    def __init__(self, builder: ProblemBuilder) -> None:
        rc = builder._run_constants()
        robot = builder.robot
        self._robot = robot
        self._model = model = rc.model
        self._data, self._data_dyn = model.createData(), model.createData()
        self._frame_ids = rc.frame_ids
        self._S_cols = rc.S_cols
        cs = builder.contact_set
        self._ints, self._floats = rc.packed(builder)
        self._H = np.empty((len(self._frame_ids), 4, 4))
        self._points, self._frames = np.empty((len(self._frame_ids), 3)), np.empty((len(self._frame_ids), 3, 3))
        self._shapes = (6, cs.nm), (cs.nm, builder.N)
        self._names = cs.names
        pose = builder.scenario.object.pose
        #: the object's pose from a robot frame (``object.pose: {frame: ...}``): its id and the pose on it
        self._object_frame = (robot.frame_id(pose.frame or ""), np.asarray(pose.rotation, dtype=float),
                              np.asarray(pose.position, dtype=float)) if pose.source == "frame" else None
        self._contacts, self._builder = cs, builder
        #: the first problem, validated in full: its contacts, limits and weights serve the next ones
        self._template: GraspProblem | None = None

    def problem(self, q: Array, qd: Array, qdd: Array, h_e: Array, R_o: Array | None = None,
                p_o: Array | None = None) -> GraspProblem:
        """The grasp problem of independent-joint positions, velocities, accelerations (n_ind,), the object
        wrench h_e (6,) [N, N m], object frame, and the object pose R_o (3, 3), p_o (3,) [m], world (None:
        the scenario's robot frame's placement, for ``object.pose: {frame: ...}``). The caller checks the
        inputs' shapes, dtype (float64, contiguous) and finiteness.

        Raises:
            ProblemError: a contact point on its normal's target point; non-finite G, J or tau_e.
        """
        model, data = self._model, self._data
        Q, V, A = self._robot.pinocchio_state(q, qd, qdd)
        pin.computeJointJacobians(model, data, Q)  # also the joint placements
        Jw = data.J
        H = self._H
        placement = pin.updateFramePlacement
        for i, f in enumerate(self._frame_ids):
            H[i] = placement(model, data, f).homogeneous
        if R_o is None or p_o is None:
            R_o, p_o = self._frame_pose()
        tau_all = pin.rnea(model, self._data_dyn, Q, V, A)
        G, J, tau_e = np.zeros(self._shapes[0]), np.zeros(self._shapes[1]), np.empty(self._shapes[1][1])
        code = contact_problem(Jw, H, R_o, p_o, tau_all, self._S_cols, self._ints, self._floats, G, J, tau_e,
                               self._points, self._frames)
        if code != OK:
            self._refuse(code)
        if self._template is None:
            b = self._builder
            self._template = GraspProblem(contacts=self._contacts, G=G, J=J, h_e=h_e.copy(), tau_e=tau_e,
                                          tau_L=b._tau_L, tau_H=b._tau_H, weights=b.weights,
                                          joint_names=b.joint_names)
            return self._template
        return GraspProblem.from_trusted(self._template, G=G, J=J, h_e=h_e.copy(), tau_e=tau_e, checked=True)

    def _frame_pose(self) -> tuple[Array, Array]:
        """The object pose from its robot frame's placement at the state of :attr:`_data`."""
        assert self._object_frame is not None  # the caller gives the pose otherwise
        fid, R, p = self._object_frame
        M = pin.updateFramePlacement(self._model, self._data, fid)
        R_f, p_f = M.rotation, M.translation
        return R_f @ R, p_f + R_f @ p

    def _refuse(self, code: int) -> None:
        if code >= 0:
            raise ProblemError(f"contact {self._names[code]}: the contact point is on its normal's target point")
        assert code == NOT_FINITE
        raise ProblemError("the state gives non-finite G, J or tau_e (check q, qd, qdd and the pose)")


__all__ = ["StateBuilder"]
