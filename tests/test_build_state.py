"""``gfocli.build.state``: one robot state's problem by the compiled path equals ``gfo run``'s (G, J, tau_e) on
four scenarios, and the block path's for one step (``problem_at``) at states off the trajectories too. The
compiled sums follow the order of the BLAS products they replace, so on this project's machines the arrays
are bitwise equal; the tests hold them to 1e-15 of each array's scale, since another BLAS (or another
OPENBLAS_CORETYPE) may sum in another order."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from test_scenario import BASE_YAML, write_tiny_hand

import gfocli
from gfocli.build.builder import ProblemBuilder
from gfocli.build.state import StateBuilder
from gfocli.exceptions import ProblemError
from gfocli.scenario import Scenario

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ("bottle-pouring-n10", "bottle-pouring-n6", "tri-allegro-ball", "dual-panda-box")
STATES = 40


def _same(a, b, err_msg: str = "") -> None:
    """Equal to 1e-15 of the array's largest entry (a few units in the last place)."""
    a, b = np.asarray(a), np.asarray(b)
    scale = max(float(np.abs(b).max(initial=0.0)), 1e-300)
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-15 * scale, err_msg=err_msg)


def _contiguous(*arrays):
    return [np.ascontiguousarray(a, dtype=float) for a in arrays]


@pytest.fixture(scope="module", params=SCENARIOS)
def grasp(request) -> gfocli.ScenarioProblems:
    return gfocli.problem_from_scenario(ROOT / "scenarios" / f"{request.param}.yaml")


def test_the_state_path_equals_the_block_path_bitwise(grasp):
    block = grasp._builder  # problem_at: the block path of gfo run for one step
    rng = np.random.default_rng(22)
    steps = np.unique(np.linspace(0, grasp.steps - 1, STATES).astype(int))
    for k in steps:
        s = grasp.state(int(k))
        q, qd, qdd, h_e, R, p = _contiguous(s.q, s.qd, s.qdd, s.h_e, *s.object_pose)
        # off the trajectory too: other joint angles and rates, the object turned and moved
        for shift in (0.0, 0.05):
            q_ = q + shift * rng.standard_normal(q.size)
            qd_ = qd + 10 * shift * rng.standard_normal(q.size)
            a = grasp.problem(q_, qd_, qdd, h_e=h_e, object_pose=(R, p))
            ref = block.problem_at(q_, qd_, qdd, R, p, h_e)
            for name in ("G", "J", "h_e"):
                _same(getattr(a, name), getattr(ref, name), err_msg=f"{name} at step {k}")
            # tau_e is summed as gfo run's blocks of 128 steps sum it (gemm); problem_at's one step (gemv)
            # rounds differently in the last bits
            scale = float(np.abs(ref.tau_e).max())
            np.testing.assert_allclose(a.tau_e, ref.tau_e, rtol=0, atol=1e-15 * scale, err_msg=f"step {k}")
            assert a.contacts is ref.contacts or a.contacts.names == ref.contacts.names
            np.testing.assert_array_equal(a.tau_L, ref.tau_L)


def test_the_state_path_gives_gfo_runs_problems_bitwise(grasp):
    run = ProblemBuilder(grasp.scenario)
    steps = np.unique(np.linspace(0, grasp.steps - 1, STATES).astype(int))
    for k in steps:
        s = grasp.state(int(k))
        a = grasp.problem(s.q, s.qd, s.qdd, h_e=s.h_e, object_pose=s.object_pose)
        ref = run.problem(int(k))
        for name in ("G", "J", "tau_e", "h_e"):
            _same(getattr(a, name), getattr(ref, name), err_msg=f"{name} at step {k}")


def test_problems_keep_their_arrays_and_the_pinocchio_state_is_the_blocks(grasp):
    robot = grasp._builder.robot
    s0, s1 = grasp.state(0), grasp.state(grasp.steps - 1)
    h = np.array(s0.h_e)
    first = grasp.problem(s0.q, s0.qd, s0.qdd, h_e=h, object_pose=s0.object_pose)
    G0, J0, t0 = first.G.copy(), first.J.copy(), first.tau_e.copy()
    h[:] = 0.0  # the caller's buffer, reused
    grasp.problem(s1.q, s1.qd, s1.qdd, h_e=s1.h_e, object_pose=s1.object_pose)
    np.testing.assert_array_equal(first.G, G0)
    np.testing.assert_array_equal(first.J, J0)
    np.testing.assert_array_equal(first.tau_e, t0)
    np.testing.assert_array_equal(first.h_e, s0.h_e)
    for s in (s0, s1):
        one = robot.pinocchio_state(*_contiguous(s.q, s.qd, s.qdd))
        many = robot.pinocchio_states(s.q[None], s.qd[None], s.qdd[None])
        for a, b in zip(one, many, strict=True):
            np.testing.assert_array_equal(a, b[0])


def test_an_object_on_a_robot_frame_takes_its_pose_from_the_state(tmp_path):
    text = BASE_YAML.replace(
        "  pose: {position: [0.0, 0.0, 0.67], rpy: [0, 0, 0]}", "  frame: palm\n  pose: {position: [0.0, 0.0, 0.07]}"
    ).replace("trajectory:\n  file: traj.csv",
              "trajectory:\n  generator: constant\n  q: {arm_j: 0.5}\n  duration: 0.2\n  dt: 0.05")
    grasp = gfocli.problem_from_scenario(Scenario.load(write_tiny_hand(tmp_path, text)))
    b = grasp._builder
    for k in range(grasp.steps):
        s = grasp.state(k)
        q = s.q + 0.1 * k  # the arm and fingers elsewhere: the object moves with the palm
        a = grasp.problem(q, s.qd, s.qdd, h_e=s.h_e)
        R_f, p_f = b.robot.compute(q).placement("palm")
        pose = b.scenario.object.pose
        ref = b.problem_at(*_contiguous(q, s.qd, s.qdd), R_f @ pose.rotation, p_f + R_f @ pose.position,
                           np.ascontiguousarray(s.h_e))
        for name in ("G", "J", "tau_e"):
            _same(getattr(a, name), getattr(ref, name), err_msg=f"{name} at step {k}")


def test_a_contact_on_its_normals_target_and_non_finite_results_are_problem_errors():
    grasp = gfocli.problem_from_scenario(ROOT / "scenarios" / "tri-allegro-ball.yaml")  # normals to the centre
    s = grasp.state(0)
    state = StateBuilder(grasp._builder)
    q, qd, qdd, h_e, R, _ = _contiguous(s.q, s.qd, s.qdd, s.h_e, *s.object_pose)
    first = grasp.scenario.contacts[0]
    point = grasp._builder.geometry(0).contact_position[0]  # contact h1_index's point: the object's centre there
    with pytest.raises(ProblemError, match=rf"^contact {first.name}: the contact point is on its normal's target"):
        state.problem(q, qd, qdd, h_e, R, np.ascontiguousarray(point - R @ np.asarray(first.normal.vector)))
    with pytest.raises(ProblemError, match=r"non-finite G, J or tau_e") as info:
        state.problem(q, qd, qdd, h_e, R, np.array([np.inf, 0.0, 0.0]))
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("name", [*SCENARIOS, "allegro-pinch", "alex-psyonic-pinch"])
def test_the_compiled_block_equals_the_numpy_block(name):
    """``gfo run``'s blocks by the compiled kernel (``state_kernel.contact_block``) and by the vectorised
    NumPy form: G, J, tau_e, the world and object-frame contact points and frames, on the trajectory bitwise
    but where BLAS sums in another order, off it a few units in the last place (1e-14 of the largest entry
    at most); the verdicts
    (a contact on its normal's target point, non-finite data) the same, also off the trajectory."""
    from dataclasses import fields

    b = ProblemBuilder(Scenario.load(ROOT / "scenarios" / f"{name}.yaml"))
    t = b.trajectory
    rng = np.random.default_rng(5)
    for k0 in (0, max(0, b.steps - 40)):
        k1 = min(b.steps, k0 + 128)
        R_o, p_o = b.object_rotation[k0:k1].copy(), b.object_position[k0:k1].copy()
        h_e = b.h_e[k0:k1].copy()
        q = t.q[k0:k1] + 0.01 * rng.standard_normal(t.q[k0:k1].shape)
        if name == "tri-allegro-ball" and k0 == 0:  # the normals point to the centre: put it on contact 0
            geo = b._block_at(k0, q, b._qd[k0:k1], b._qdd[k0:k1], R_o, p_o, h_e, compiled=False)
            vec = np.asarray(b.scenario.contacts[0].normal.vector)
            p_o[3] = geo.points[3, 0] - R_o[3] @ vec
            h_e[5, 2] = np.nan
            p_o[7, 0] = np.inf
            # and on contact 2 (hand h2) at a step where a joint of hand h1 is NaN: contact 2 is named, not
            # the NaN contact 0 (argmin over NaN)
            vec2 = np.asarray(b.scenario.contacts[2].normal.vector)
            p_o[9] = geo.points[9, 2] - R_o[9] @ vec2
            q = q.copy()
            q[9, list(b.robot.joint_names).index("h1_joint_0.0")] = np.nan
        args = (k0, q, b._qd[k0:k1], b._qdd[k0:k1], R_o, p_o, h_e)
        a, ref = b._block_at(*args, compiled=True), b._block_at(*args, compiled=False)
        ok = ref.finite & (ref.bad_point < 0)
        np.testing.assert_array_equal(a.bad_point, ref.bad_point)
        np.testing.assert_array_equal(a.finite[ref.bad_point < 0], ref.finite[ref.bad_point < 0])
        for f in fields(a):
            x = getattr(a, f.name)
            if isinstance(x, np.ndarray) and x.dtype.kind == "f":  # a few units in the last place at most
                want = getattr(ref, f.name)[ok]
                np.testing.assert_allclose(x[ok], want, rtol=0, atol=1e-14 * max(float(np.abs(want).max()), 1e-300),
                                           err_msg=f"{f.name}, steps {k0}..")
        if name == "tri-allegro-ball" and k0 == 0:
            assert a.bad_point[3] == 0 and not a.finite[5] and not a.finite[7] and a.bad_point[9] == 2
            assert ok.sum() == ok.size - 4
