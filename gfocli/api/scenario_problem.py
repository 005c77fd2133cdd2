"""A step's grasp problem from a scenario and a robot state the caller brings (the online API's model side).

:func:`problem_from_scenario` loads a scenario's robot (pinocchio), contacts, torque limits and weights once;
:meth:`ScenarioProblems.problem` builds the problem of one state ``(q, qd, qdd)`` by the pinocchio pass of
``gfo run`` (:meth:`gfocli.build.builder.ProblemBuilder.problem_at`: G of eq. 1, J and ``tau_e = M qdd + C qd
+ g`` of eq. 4), and :meth:`ScenarioProblems.optimizer` the :class:`~.optimizer.GraspOptimizer` that solves
them.
"""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..exceptions import ProblemError
from ..model.contacts import ContactSet
from ..model.problem import GraspProblem, Weights
from .optimizer import GraspOptimizer

if TYPE_CHECKING:
    from ..build.builder import ProblemBuilder
    from ..scenario import Scenario
    from ..solvers.settings import SolverSettings

Array = NDArray[np.float64]


@dataclass(frozen=True)
class RobotState:
    """One instant of the scenario's trajectory, as a controller would measure it.

    Args:
        t: time [s].
        q, qd, qdd: independent-joint positions, velocities, accelerations (n_ind,) [rad, rad/s, rad/s^2].
        object_rotation, object_position: object pose in the world (3, 3), (3,) [m].
        h_e: the wrench the contacts must exert on the object (6,) [N, N m], object frame.
    """

    t: float
    q: Array
    qd: Array
    qdd: Array
    object_rotation: Array
    object_position: Array
    h_e: Array

    @property
    def object_pose(self) -> tuple[Array, Array]:
        """``(R, p)`` for :meth:`ScenarioProblems.problem`."""
        return self.object_rotation, self.object_position


class ScenarioProblems:
    """The per-state grasp problems of one scenario's grasp (robot, contacts, limits, weights).

    Attributes:
        scenario: the validated scenario.
        contacts: the n contacts; joint_names: the N torque-limited joints (J's columns, the torques'
            order); robot_joint_names: the robot's independent joints (the order of q, qd, qdd).
        tau_lower, tau_upper: torque limits (N,) [N m]; weights: the cost weights; settings: the
            scenario's solver settings.
    """

    def __init__(self, scenario: Scenario, builder: ProblemBuilder | None = None) -> None:
        from ..build.builder import ProblemBuilder
        from ..build.state import StateBuilder

        self.scenario = scenario
        self._builder = builder if builder is not None else ProblemBuilder(scenario)
        b = self._builder
        self.contacts: ContactSet = b.contact_set
        self.joint_names: tuple[str, ...] = tuple(b.joint_names)
        self.robot_joint_names: tuple[str, ...] = tuple(b.robot_joint_names)
        self.tau_lower, self.tau_upper = b.tau_limits()
        self.weights: Weights = b.weights
        self.settings: SolverSettings = scenario.solver
        self._state = StateBuilder(b)
        pose = scenario.object.pose
        self._constant_pose = (np.array(pose.rotation, dtype=float), np.array(pose.position, dtype=float))
        # the first problem, of step 0: the state kernel loaded from numba's cache (or compiled) before a
        # control loop's first call, and the structure validated once
        R0, p0 = b.object_pose(0)
        self._state.problem(b.q(0), b._qd[0], b._qdd[0], b.h_e[0], np.array(R0), np.array(p0))

    @property
    def model(self) -> Any:
        """The robot's pinocchio model (every URDF joint; couplings applied by gfocli)."""
        return self._builder.robot.model

    @property
    def steps(self) -> int:
        """Steps of the scenario's trajectory."""
        return int(self._builder.steps)

    @property
    def times(self) -> Array:
        """Times of the scenario's steps (T,) [s]."""
        return self._builder.times

    def state(self, k: int) -> RobotState:
        """Step k of the scenario's trajectory as a robot state (for a stand-in of a controller's
        measurements, and to compare with ``gfo run``)."""
        b = self._builder
        try:
            k = operator.index(k)
        except TypeError:
            raise ProblemError(
                f"state: step {k!r} ({type(k).__name__}): expected an integer in 0..{b.steps - 1}"
            ) from None
        if not 0 <= k < b.steps:
            raise ProblemError(f"state: step {k} out of range 0..{b.steps - 1}")
        R, p = b.object_pose(k)
        return RobotState(float(b.times[k]), b.q(k), b._qd[k], b._qdd[k], R, p, b.h_e[k])

    def problem(
        self,
        q: ArrayLike,
        qd: ArrayLike | None = None,
        qdd: ArrayLike | None = None,
        *,
        h_e: ArrayLike,
        object_pose: tuple[ArrayLike, ArrayLike] | None = None,
    ) -> GraspProblem:
        """The grasp problem of the robot in state ``(q, qd, qdd)`` holding the object at ``object_pose``.

        Args:
            q, qd, qdd: independent-joint positions, velocities, accelerations (n_ind,) in the order of
                :attr:`robot_joint_names` [rad, rad/s, rad/s^2 or m, m/s, m/s^2]; qd and qdd zero when
                omitted (then ``tau_e`` is the gravity torque).
            h_e: the wrench the contacts must exert on the object (6,) [N, N m], object frame (its weight
                and inertia: ``-(m g) - m a`` and the moments about the object frame's origin).
            object_pose: ``(R (3, 3), p (3,) [m])`` of the object frame in the world. Needed when the
                scenario's pose comes from its trajectory (``object.pose: trajectory``); default the
                scenario's constant pose, or its robot frame's placement at q.

        Raises:
            ProblemError: a wrong shape or a non-finite entry, naming the argument.
        """
        n_ind = len(self.robot_joint_names)
        q_ = _vector("q", q, n_ind, "the robot's independent joints")
        qd_ = np.zeros(n_ind) if qd is None else _vector("qd", qd, n_ind, "the robot's independent joints")
        qdd_ = np.zeros(n_ind) if qdd is None else _vector("qdd", qdd, n_ind, "the robot's independent joints")
        h = _vector("h_e", h_e, 6, "[N, N m], object frame")
        R, p = self._pose(object_pose)
        return self._state.problem(q_, qd_, qdd_, h, R, p)

    def optimizer(self, **options: Any) -> GraspOptimizer:
        """A :class:`~.optimizer.GraspOptimizer` for these contacts, limits and weights with the scenario's
        solver settings (``options`` override them: ``method``, ``tol``, ...)."""
        settings = replace(self.settings, split=None)  # the online API solves the whole grasp
        method = options.pop("method", settings.method)
        return GraspOptimizer(self.contacts, self.tau_lower, self.tau_upper, weights=self.weights, method=method,
                              joint_names=self.joint_names, settings=settings, **options)

    def _pose(self, object_pose: tuple[ArrayLike, ArrayLike] | None) -> tuple[Array | None, Array | None]:
        """The object pose given, checked; the scenario's constant one; (None, None) for the state
        builder to take it from the robot frame's placement."""
        pose = self.scenario.object.pose
        if object_pose is not None:
            try:
                R_in, p_in = object_pose
            except (TypeError, ValueError):
                raise ProblemError("problem: object_pose: expected (R (3, 3), p (3,) [m])") from None
            R = np.array(R_in, dtype=float)  # a writable C array: the one type the state kernel is compiled for
            if R.shape != (3, 3):
                raise ProblemError(f"problem: object_pose: R has shape {R.shape}, expected a finite (3, 3) rotation")
            if not _is_rotation(R):
                if not np.isfinite(R).all():
                    raise ProblemError("problem: object_pose: R has shape (3, 3), expected a finite (3, 3) rotation")
                raise ProblemError("problem: object_pose: R is not a rotation (R^T R = I, det R = 1 within 1e-6)")
            return R, _vector("object_pose p", p_in, 3, "[m], world").copy()
        if pose.source == "constant":
            return self._constant_pose
        if pose.source == "frame":
            return None, None
        raise ProblemError(
            f"problem: object_pose: scenario {self.scenario.name!r} takes the object pose from its trajectory "
            "(object.pose: trajectory); pass object_pose=(R, p)"
        )


def _is_rotation(R: Array) -> bool:
    """R^T R = I and det R = 1 within 1e-6 (False for a non-finite R), in Python floats: NumPy's calls on
    a (3, 3) matrix cost a microsecond each."""
    (a, b, c), (d, e, f), (g, h, i) = R.tolist()
    tol = 1e-6
    return (abs(a * a + d * d + g * g - 1.0) <= tol and abs(b * b + e * e + h * h - 1.0) <= tol
            and abs(c * c + f * f + i * i - 1.0) <= tol and abs(a * b + d * e + g * h) <= tol
            and abs(a * c + d * f + g * i) <= tol and abs(b * c + e * f + h * i) <= tol
            and a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g) > 0.0)


def _vector(name: str, value: Any, size: int, what: str) -> Array:
    try:
        v = np.ascontiguousarray(value, dtype=float)
    except (TypeError, ValueError) as err:
        raise ProblemError(f"problem: {name}: expected {size} numbers ({what}); {err}") from None
    if v.shape != (size,):
        raise ProblemError(f"problem: {name} has shape {v.shape}, expected ({size},) ({what})")
    # NaN or inf make the sum of squares non-finite; a finite overflow (|x| > 1e154) is checked in full
    if not math.isfinite(v @ v) and not np.isfinite(v).all():
        raise ProblemError(f"problem: {name} has non-finite entries; expected finite numbers")
    return v


def problem_from_scenario(scenario: str | Path | Scenario, overrides: Any = ()) -> ScenarioProblems:
    """The grasp of a scenario file (or a loaded :class:`~gfocli.scenario.Scenario`) as per-state problems.

    Loads the robot model (pinocchio) and the scenario's trajectory once. ``overrides``: ``--set`` style
    ``"KEY=VALUE"`` strings, as ``gfo run --set`` (a single string is one override). Raises
    :class:`~gfocli.exceptions.ScenarioError` (file, key, line) for a bad scenario.
    """
    from ..inputs import load_scenario
    from ..scenario import Scenario

    if isinstance(overrides, str):  # one "KEY=VALUE", not its characters
        overrides = (overrides,)
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario, overrides)
    return ScenarioProblems(sc)


__all__ = ["RobotState", "ScenarioProblems", "problem_from_scenario"]
