"""ProblemBuilder: per-step G, J, tau_e, h_e and limits from a scenario, against independent computations."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from test_scenario import BALL_CENTRE, BASE_YAML, _line_of, expect_one_line_error, write_tiny_hand

from gfocli.build.builder import ProblemBuilder
from gfocli.exceptions import ScenarioError
from gfocli.model.grasp import grasp_rank
from gfocli.model.problem import GraspProblem
from gfocli.scenario import Scenario

REPO = Path(__file__).resolve().parents[1]
SCENARIOS = REPO / "scenarios"


def strict_feasibility(problem: GraspProblem, cap: float = 1.0) -> float:
    """max t s.t. G c = h_e, ||c_xy|| <= mu (c_z - t) per contact (and |c_t| <= mu_t (c_z - t) for SFC),
    tau_L + t <= J^T c + tau_e <= tau_H - t (finite limits), t <= cap; an independent cvxpy formulation."""
    cp = pytest.importorskip("cvxpy")
    cs = problem.contacts
    c = cp.Variable(cs.nm)
    t = cp.Variable()
    cons = [problem.G @ c == problem.h_e, t <= cap]
    for i in range(cs.n):
        o = int(cs.offsets[i])
        mu = float(cs.mu[i])
        cons.append(cp.norm(c[o : o + 2]) <= mu * (c[o + 2] - t))
        if cs.m[i] == 4:
            cons.append(cp.abs(c[o + 3]) <= float(cs.mu_t[i]) * (c[o + 2] - t))
    tau = problem.J.T @ c + problem.tau_e
    lo, hi = np.isfinite(problem.tau_L), np.isfinite(problem.tau_H)
    if lo.any():
        cons.append(tau[lo] >= problem.tau_L[lo] + t)
    if hi.any():
        cons.append(tau[hi] <= problem.tau_H[hi] - t)
    prob = cp.Problem(cp.Maximize(t), cons)
    prob.solve(solver=cp.CLARABEL)
    return float(t.value) if prob.status == "optimal" else -np.inf


@pytest.fixture
def tiny(tmp_path) -> ProblemBuilder:
    return ProblemBuilder(Scenario.load(write_tiny_hand(tmp_path)))


def test_sizes_hand_joints_and_limits(tiny):
    b = tiny
    assert b.steps == 11 and b.times.shape == (11,)
    # the arm joint moves every contact: not a hand joint; a_j3 follows a_j2 (mimic): not independent
    assert b.joint_names == ("a_j1", "a_j2", "b_j1", "b_j2", "c_j1", "c_j2")
    assert b.joint_hands == ("right",) * 6
    lo, hi = b.tau_limits()
    np.testing.assert_allclose(hi, [1.5, 1.5, 2, 2, 2, 2])
    np.testing.assert_allclose(lo, -hi)
    p = b.problem(3)
    assert (p.n, p.nm, p.N) == (3, 9, 6)
    assert p.G.shape == (6, 9) and p.J.shape == (9, 6) and p.tau_e.shape == (6,)
    assert grasp_rank(p.G) == 6
    assert p.joint_names == b.joint_names
    assert b.problem(3) is p  # cached for a warm start
    assert len(list(b.iter_problems(2, 5))) == 3


def test_grasp_map_geometry_and_static_wrench(tiny):
    b = tiny
    p = b.problem(0)
    R_o, p_o = b.object_pose(0)
    np.testing.assert_allclose(p_o, BALL_CENTRE)
    points, frames = b.contact_points(0)
    for i in range(3):
        # G's force block is the contact frame in the object frame; its z axis points at the centre
        Ri = p.G[:3, 3 * i : 3 * i + 3]
        np.testing.assert_allclose(Ri, R_o.T @ frames[i], atol=1e-12)
        inward = (p_o - points[i]) / np.linalg.norm(p_o - points[i])
        np.testing.assert_allclose(frames[i][:, 2], inward, atol=1e-12)
        np.testing.assert_allclose(frames[i].T @ frames[i], np.eye(3), atol=1e-12)
        assert np.linalg.det(frames[i]) == pytest.approx(1.0)
    m, r = 0.2, np.array([0, 0, 0.01])
    f = np.array([0, 0, m * 9.81])
    np.testing.assert_allclose(p.h_e, np.concatenate([f, np.cross(r, f)]), atol=1e-12)


@pytest.mark.parametrize("model", ["pcwf", "sfc"])
def test_contact_jacobian_against_finite_differences(tmp_path, model):
    text = BASE_YAML.replace(
        "    frame: a_tip\n    mu: 0.6\n",
        f"    frame: a_tip\n    model: {model}\n    mu_t: 0.01\n    mu: 0.6\n    offset: [0.002, -0.001, 0.003]\n",
    )
    b = ProblemBuilder(Scenario.load(write_tiny_hand(tmp_path, text)))
    robot = b.robot
    cols = [robot.joint_index(n) for n in b.joint_names]
    eps = 1e-6
    for k in (0, 7):
        p = b.problem(k)
        q = b.q(k)
        state = robot.compute(q)
        _, frames = b.contact_frames(state, k)
        R_tip = state.placement("a_tip")[0]
        for col, j in enumerate(cols):
            dq = np.zeros_like(q)
            dq[j] = eps
            plus, minus = robot.compute(q + dq), robot.compute(q - dq)
            pp, _ = b.contact_frames(plus, k)
            pm, _ = b.contact_frames(minus, k)
            for i in range(3):
                o = int(p.contacts.offsets[i])
                expected = frames[i].T @ (pp[i] - pm[i]) / (2 * eps)
                np.testing.assert_allclose(p.J[o : o + 3, col], expected, atol=1e-8)
            if model == "sfc":
                dR = plus.placement("a_tip")[0] @ minus.placement("a_tip")[0].T
                omega = Rotation.from_matrix(dR).as_rotvec() / (2 * eps)
                assert p.J[3, col] == pytest.approx(frames[0][:, 2] @ omega, abs=1e-7)
        assert R_tip.shape == (3, 3)


def test_tau_e_is_the_robot_dynamics_on_the_hand_joints(tiny):
    b = tiny
    k = 4
    traj = b.trajectory
    state = b.robot.compute(traj.q[k], traj.qd[k], traj.qdd[k])
    cols = [b.robot.joint_index(n) for n in b.joint_names]
    np.testing.assert_allclose(b.problem(k).tau_e, state.tau[cols], atol=1e-14)
    assert np.any(np.abs(b.problem(k).tau_e) > 1e-4)  # finger weights are felt


def test_first_step_strictly_feasible(tiny):
    assert strict_feasibility(tiny.problem(0)) > 0


def test_explicit_hand_joints_resampling_and_steps_cap(tmp_path):
    text = BASE_YAML.replace("name: tiny\n", 'name: tiny\nhand_joints: ["a_.*", "b_j2"]\ndt: 0.004\nsteps: 9\n')
    b = ProblemBuilder(Scenario.load(write_tiny_hand(tmp_path, text)))
    assert b.joint_names == ("a_j1", "a_j2", "b_j2")
    assert b.steps == 9
    np.testing.assert_allclose(b.times, 0.004 * np.arange(9), atol=1e-15)
    # the trajectory is 0.05 sin(2 t + i): the spline resampling and derivatives follow it
    i = b.robot.joint_index("b_j1")
    t = b.times
    np.testing.assert_allclose(b.trajectory.q[:, i], 0.05 * np.sin(2 * t + 3), atol=1e-7)
    np.testing.assert_allclose(b.trajectory.qd[:, i], 0.1 * np.cos(2 * t + 3), atol=1e-4)
    assert b.problem(8).J.shape == (9, 3)


def test_scenario_couplings_remove_independent_joints(tmp_path):
    text = BASE_YAML.replace(
        "  urdf: tiny.urdf", "  urdf: tiny.urdf\n  couplings:\n    c_j2: {joint: b_j2, multiplier: -1.0}"
    )
    (tmp_path / "tiny.urdf").write_text("")
    path = write_tiny_hand(tmp_path, text)
    # the trajectory has a c_j2 column, which is no longer an independent joint
    csv = (tmp_path / "traj.csv").read_text().splitlines()
    (tmp_path / "traj.csv").write_text("\n".join(",".join(r.split(",")[:-1]) for r in csv) + "\n")
    b = ProblemBuilder(Scenario.load(path))
    assert b.joint_names == ("a_j1", "a_j2", "b_j1", "b_j2", "c_j1")
    assert b.problem(0).J.shape == (9, 5)


def test_object_attached_to_a_frame_and_generated_trajectory(tmp_path):
    text = BASE_YAML.replace(
        "  pose: {position: [0.0, 0.0, 0.67], rpy: [0, 0, 0]}", "  frame: palm\n  pose: {position: [0.0, 0.0, 0.07]}"
    )
    text = text.replace(
        "trajectory:\n  file: traj.csv",
        "trajectory:\n  generator: constant\n  q: {arm_j: 0.5}\n  duration: 0.2\n  dt: 0.05",
    )
    b = ProblemBuilder(Scenario.load(write_tiny_hand(tmp_path, text)))
    assert b.steps == 5
    R_o, p_o = b.object_pose(2)
    np.testing.assert_allclose(p_o, BALL_CENTRE, atol=1e-12)
    np.testing.assert_allclose(R_o, Rotation.from_euler("z", 0.5).as_matrix(), atol=1e-12)
    f = R_o.T @ [0, 0, 0.2 * 9.81]
    np.testing.assert_allclose(b.h_e[2, :3], f, atol=1e-9)
    assert strict_feasibility(b.problem(0)) > 0


BUILD_CASES = [
    # (replace, by, key, line marker, message part)
    ("    frame: b_tip", "    frame: b_tipp", "contacts[1].frame", "frame: b_tipp", "did you mean 'b_tip'"),
    (
        "name: tiny\n",
        'name: tiny\nhand_joints: ["a_.*", "d_j1"]\n',
        "hand_joints[1]",
        "hand_joints",
        "matches no independent joint",
    ),
    ("name: tiny\n", 'name: tiny\nhand_joints: ["a_j3"]\n', "hand_joints[0]", "hand_joints", "coupled"),
    ('    "a_.*": 1.5', '    "x_.*": 1.5', "torque_limits.joints['x_.*']", '"x_.*"', "matches none"),
    (
        "  - name: c\n    frame: c_tip\n    mu: 0.6\n    normal: {point: [0, 0, 0]}\n",
        "",
        "contacts",
        "contacts:",
        "rank 5 < 6",
    ),
    (
        "  pose: {position: [0.0, 0.0, 0.67], rpy: [0, 0, 0]}",
        "  pose: trajectory",
        "object.pose",
        "pose: trajectory",
        "no object pose",
    ),
    (
        "  pose: {position: [0.0, 0.0, 0.67], rpy: [0, 0, 0]}",
        "  frame: palmm",
        "object.frame",
        "frame: palmm",
        "did you mean 'palm'",
    ),
    ("  w_pf: 1.0", "  w_pf: [1.0, 2.0]", "weights.w_pf", "w_pf", "one per contact"),
    ("  urdf: tiny.urdf", "  urdf: traj.csv", "robot.urdf", "urdf: traj.csv", "not valid XML"),
    (
        "  urdf: tiny.urdf",
        "  urdf: tiny.urdf\n  couplings:\n    b_j2: {joint: c_j22}",
        "robot.couplings",
        "couplings:",
        "c_j22",
    ),
]


def _build(path: Path) -> ProblemBuilder:
    return ProblemBuilder(Scenario.load(path))


@pytest.mark.parametrize(("old", "new", "key", "marker", "part"), BUILD_CASES, ids=[c[2] for c in BUILD_CASES])
def test_bad_scenario_found_by_the_builder(tmp_path, old, new, key, marker, part):
    expect_one_line_error(tmp_path, [(old, new)], key, marker, part, load=_build)


def test_two_point_contacts_rank_error_suggests_soft_fingers(tmp_path):
    """Two point contacts cannot resist a moment about the line through them (rank 5): the error says
    what fixes it, soft-finger contacts among it; with them the same two contacts build."""
    two = BASE_YAML.replace("  - name: c\n    frame: c_tip\n    mu: 0.6\n    normal: {point: [0, 0, 0]}\n", "")
    with pytest.raises(ScenarioError) as err:
        ProblemBuilder(Scenario.load(write_tiny_hand(tmp_path, two)))
    text = str(err.value)
    assert "rank 5 < 6" in text and "add contacts or move them apart" in text
    assert "or make them soft fingers (model: sfc and mu_t on a, b" in text
    soft = two.replace("    mu: 0.6\n", "    mu: 0.6\n    model: sfc\n    mu_t: 0.005\n")
    b = ProblemBuilder(Scenario.load(write_tiny_hand(tmp_path, soft)))
    assert grasp_rank(b.problem(0).G) == 6


def _add_column(csv_path: Path, name: str, values) -> None:
    lines = csv_path.read_text().splitlines()
    out = [lines[0] + f",{name}"] + [f"{row},{v:.12g}" for row, v in zip(lines[1:], values, strict=True)]
    csv_path.write_text("\n".join(out) + "\n")


def test_a_trajectory_column_of_a_mimic_joint_is_checked_and_ignored(tmp_path):
    """a_j3 follows a_j2 (mimic, multiplier 0.5): a column for it that agrees is ignored; one that does not
    says which joint it is coupled to, not that it is no joint of the robot."""
    path = write_tiny_hand(tmp_path)
    plain = ProblemBuilder(Scenario.load(path))
    a_j2 = plain.trajectory.q[:, plain.robot.joint_index("a_j2")]
    _add_column(tmp_path / "traj.csv", "a_j3", 0.5 * a_j2)
    coupled = ProblemBuilder(Scenario.load(path))
    np.testing.assert_array_equal(coupled.trajectory.q, plain.trajectory.q)
    assert "a_j3" not in coupled.trajectory.joint_names

    path = write_tiny_hand(tmp_path)
    _add_column(tmp_path / "traj.csv", "a_j3", a_j2)  # not half of a_j2
    with pytest.raises(ScenarioError) as err:
        ProblemBuilder(Scenario.load(path))
    text = str(err.value)
    assert "joint 'a_j3' is coupled to 'a_j2' (mimic: a_j3 = 0.5 a_j2)" in text and "drop the column" in text
    assert "not a joint of the robot" not in text


def test_an_hdf5_trajectory_with_a_mimic_joint(tmp_path):
    import h5py

    from gfocli.build.trajectory import load_hdf5

    t = 0.01 * np.arange(5)
    q = np.stack([np.sin(t), 0.5 * np.sin(t) + 0.1], axis=1)
    path = tmp_path / "traj.h5"
    with h5py.File(path, "w") as f:
        f["time"], f["q"], f["joint_names"] = t, q, np.array([b"a_j2", b"a_j3"])
    couplings = {"a_j3": ("a_j2", 0.5, 0.1)}
    traj = load_hdf5(path, ["a_j2"], couplings)
    np.testing.assert_array_equal(traj.q, q[:, :1])
    with pytest.raises(ScenarioError, match=r"'a_j3' is coupled to 'a_j2' \(mimic: a_j3 = 0.5 a_j2 \+ 0.2\)"):
        load_hdf5(path, ["a_j2"], {"a_j3": ("a_j2", 0.5, 0.2)})
    with pytest.raises(ScenarioError, match="'a_j3' is not a joint of the robot"):
        load_hdf5(path, ["a_j2"])


# -- shipped scenarios ------------------------------------------------------------------------------------
def test_allegro_pinch_loads_and_its_first_step_is_feasible():
    b = ProblemBuilder(Scenario.load(SCENARIOS / "allegro-pinch.yaml"))
    p = b.problem(0)
    assert (p.n, p.N) == (3, 12)
    assert grasp_rank(p.G) == 6
    assert strict_feasibility(p) > 0
    assert strict_feasibility(b.problem(b.steps - 1)) > 0  # heavier at the end


CASE_STUDY = [("bottle-pouring-n10.yaml", 10), ("bottle-pouring-n6.yaml", 6)]


def _case_study(name: str) -> ProblemBuilder:
    return ProblemBuilder(Scenario.load(SCENARIOS / name))


@pytest.mark.parametrize(("name", "n"), CASE_STUDY)
def test_case_study_scenarios_build_problems_of_the_right_sizes(name, n):
    b = _case_study(name)
    assert b.contact_set.n == n and b.contact_set.hands[: n // 2] == ("right",) * (n // 2)
    assert len(b.joint_names) == 30
    for k in (0, b.steps // 2, b.steps - 1):
        p = b.problem(k)
        assert p.G.shape == (6, 3 * n) and p.J.shape == (3 * n, 30)
        assert grasp_rank(p.G) == 6
        assert np.all(np.isfinite(p.tau_e)) and np.all(p.tau_H > p.tau_L)
    lo, hi = b.tau_limits()
    thumb = np.array(["thumb" in j for j in b.joint_names])
    np.testing.assert_allclose(hi[thumb], 0.5)
    np.testing.assert_allclose(hi[~thumb], 0.075 if n == 10 else 0.125)


@pytest.mark.parametrize(("name", "n"), CASE_STUDY)
def test_case_study_first_step_is_strictly_feasible(name, n):
    b = _case_study(name)
    assert strict_feasibility(b.problem(0)) > 0


@pytest.mark.parametrize(("name", "n"), CASE_STUDY)
def test_case_study_contacts_stay_on_the_bottle(name, n):
    """The fingertips follow the data's fixed contact points and normals: G is constant (the paper)."""
    import h5py

    b = _case_study(name)
    with h5py.File(b.scenario.trajectory.file) as fh:
        points = fh["contact_points_object"][()]
        normals = fh["contact_normals_object"][()]
        frames = [f.decode() if isinstance(f, bytes) else str(f) for f in fh["contact_frames"][()]]
    assert frames == [c.frame for c in b.scenario.contacts]
    G0 = b.problem(0).G
    for k in np.linspace(0, b.steps - 1, 7).astype(int):
        p = b.problem(int(k))
        for i in range(n):
            np.testing.assert_allclose(p.G[:3, 3 * i + 2], normals[i], atol=1e-6)  # R_i e_z
            np.testing.assert_allclose(p.G[3:, 3 * i + 2], np.cross(points[i], normals[i]), atol=1e-6)
        np.testing.assert_allclose(p.G, G0, atol=1e-8)
    # at rest at t = 0: minus the weight, about the bottle's centre
    mass = float(b.scenario.object.mass(b.times[0]))
    f = np.array([0, 0, mass * 9.81])
    r = b.scenario.object.com(b.times[0])
    np.testing.assert_allclose(b.h_e[0], np.concatenate([f, np.cross(r, f)]), atol=1e-5)


@pytest.mark.slow
@pytest.mark.parametrize(("name", "n"), CASE_STUDY)
def test_case_study_every_hundredth_step_is_strictly_feasible(name, n):
    b = _case_study(name)
    margins = [strict_feasibility(b.problem(k)) for k in range(0, b.steps, 100)]
    assert min(margins) > 0


def test_wrench_table_gives_h_e(tmp_path):
    path = write_tiny_hand(tmp_path, BASE_YAML.replace("trajectory:\n", "wrench: {table: w.csv}\ntrajectory:\n"))
    (tmp_path / "w.csv").write_text("t,fx,fy,fz,mx,my,mz\n0,0,0,1,0,0,0\n0.1,0,0,3,0,0,0.01\n")
    b = ProblemBuilder(Scenario.load(path))
    np.testing.assert_allclose(b.h_e[:, 2], 1 + 20 * b.times, atol=1e-12)
    np.testing.assert_allclose(b.problem(5).h_e, [0, 0, 2, 0, 0, 0.005], atol=1e-12)


# -- the block path against the per-step reference ------------------------------------------------------
def _assert_same_problem(b: ProblemBuilder, k: int, atol: float = 1e-12) -> None:
    p, ref = b.problem(k), b._reference_problem(k)
    for name in ("G", "J", "tau_e", "h_e", "tau_L", "tau_H", "active"):
        np.testing.assert_allclose(
            getattr(p, name), getattr(ref, name), rtol=0, atol=atol, err_msg=f"{name} at step {k}"
        )
    assert p.contacts is ref.contacts and p.weights == ref.weights and p.joint_names == ref.joint_names
    assert not p.J.flags.writeable and not p.G.flags.writeable
    points, frames = b.contact_points(k)  # the world geometry of the step, from the block path
    g = b.geometry(k)
    np.testing.assert_allclose(g.contact_position, points, rtol=0, atol=atol)
    np.testing.assert_allclose(g.contact_frame, frames, rtol=0, atol=atol)


@pytest.mark.parametrize(("name", "n"), CASE_STUDY)
def test_case_study_block_problems_equal_the_per_step_reference(name, n):
    """Steps read in order (first block, its end, the next block), then out of order, then backwards."""
    b = _case_study(name)
    for k in range(0, 3):
        _assert_same_problem(b, k)
    for k in (127, 128, 129, b.steps - 1, 4000, 3999):
        _assert_same_problem(b, k)


@pytest.mark.parametrize("model", ["pcwf", "sfc"])
def test_block_problems_with_every_normal_kind_equal_the_reference(tmp_path, model):
    """Axis, object-frame and point normals, an offset contact point, a moving object (a robot frame)."""
    text = BASE_YAML.replace(
        "    frame: a_tip\n    mu: 0.6\n    normal: {point: [0, 0, 0]}\n",
        f"    frame: a_tip\n    model: {model}\n    mu_t: 0.01\n    mu: 0.6\n    offset: [0.002, -0.001, 0.003]\n"
        "    normal: {axis: z}\n",
    ).replace(
        "    frame: b_tip\n    mu: 0.6\n    normal: {point: [0, 0, 0]}\n",
        "    frame: b_tip\n    mu: 0.6\n    normal: {object: [0.6, 0.0, -0.8]}\n",
    ).replace(
        "  pose: {position: [0.0, 0.0, 0.67], rpy: [0, 0, 0]}", "  frame: palm\n  pose: {position: [0.0, 0.0, 0.07]}"
    )
    b = ProblemBuilder(Scenario.load(write_tiny_hand(tmp_path, text, rows=21)))
    for k in range(b.steps):
        _assert_same_problem(b, k)
    _assert_same_problem(b, 3)


def test_resampling_step_is_bounded_before_allocating(tmp_path):
    text = BASE_YAML.replace("solver:\n", "dt: 1.0e-12\nsolver:\n", 1)
    path = write_tiny_hand(tmp_path, text)
    with pytest.raises(ScenarioError, match=r"more than 2000000 steps; choose a larger dt") as info:
        ProblemBuilder(Scenario.load(path))
    assert info.value.key == "dt" and info.value.line == _line_of(text, "dt: 1.0e-12")


def test_alex_psyonic_scenario_runs_without_editing_the_urdf():
    """example-robot-data's alex_psyonic_hands has broken <mimic> tags; the shipped scenario repairs them
    with robot.couplings: its problems build, and its pinch is strictly feasible."""
    sc = Scenario.load(SCENARIOS / "alex-psyonic-pinch.yaml")
    assert sc.robot.example_robot_data == "alex_psyonic_hands" and len(sc.robot.couplings) == 8
    b = ProblemBuilder(sc)
    assert b.steps == 21 and b.contact_set.n == 3
    assert set(b.joint_names) == {"Right_index_q1", "Right_middle_q1", "Right_thumb_q1", "Right_thumb_q2"}
    p = b.problem(0)
    assert grasp_rank(p.G) == 6
    assert strict_feasibility(p) > 0.05
    # the load is the 40 g ball's weight
    np.testing.assert_allclose(np.linalg.norm(p.h_e[:3]), 0.04 * 9.81, rtol=1e-9)


def test_couplings_with_example_robot_data_and_dropped_tags():
    text = (SCENARIOS / "alex-psyonic-pinch.yaml").read_text()
    sc = Scenario.from_text(text.replace(
        "    Right_pinky_q2: {joint: Right_pinky_q1, multiplier: 1.05851325, offset: 0.72349796}",
        "    Right_pinky_q2: null"), SCENARIOS / "x.yaml")
    assert sc.robot.couplings["Right_pinky_q2"] is None
    b = ProblemBuilder(sc)
    assert "Right_pinky_q2" in b.robot.joint_names  # its broken tag dropped: an independent joint
    broken = Scenario.from_text(text.replace(
        "    Right_pinky_q2: {joint: Right_pinky_q1, multiplier: 1.05851325, offset: 0.72349796}\n", ""),
        SCENARIOS / "x.yaml")
    with pytest.raises(ScenarioError, match=r"robot\.example_robot_data: .*1 <mimic> tag name joints .*"
                       r"'Right_pinky_q2' -> 'pinky_q1'"):
        ProblemBuilder(broken)


C_LEFT = ("  - name: c\n    frame: c_tip", "  - name: c\n    hand: left\n    frame: c_tip")
HAND_CASES = [
    # (replacements, key, line marker, message part)
    (
        [C_LEFT, ("name: tiny\n", 'name: tiny\nhand_joints: ["a_.*", "b_.*"]\n')],
        "contacts[2].hand", "hand: left",
        "hand 'left' has no torque-limited joint: no joint of 'hand_joints' moves its contacts (c)",
    ),
    (
        [C_LEFT],
        "contacts[2].hand", "hand: left", "the left hand has a single contact",
    ),
    (
        [C_LEFT, ("name: tiny\n", 'name: tiny\nhand_joints: {left: ["a_j1"]}\n')],
        "hand_joints.left[0]", "hand_joints",
        "pattern 'a_j1' matches no joint of hand 'left' (it matches a_j1, which moves contacts of hand 'right')",
    ),
]


@pytest.mark.parametrize(("replacements", "key", "marker", "part"), HAND_CASES, ids=[c[3][:30] for c in HAND_CASES])
def test_bad_hands_give_one_line_errors(tmp_path, replacements, key, marker, part):
    expect_one_line_error(tmp_path, replacements, key, marker, part, load=_build)


def test_per_hand_hand_joints_and_hand_order(tmp_path):
    """``hand_joints: {hand: [...]}`` for one hand, the default for the other; J's columns by hand."""
    text = BASE_YAML.replace(*C_LEFT, 1).replace("  - name: a\n    frame: a_tip", "  - name: a\n    hand: h0\n"
                                                 "    frame: a_tip", 1)
    text = text.replace("  - name: b\n    frame: b_tip", "  - name: b\n    hand: h0\n    frame: b_tip", 1)
    text = text.replace("name: tiny\n", 'name: tiny\nhand_joints: {left: ["c_j1", "(a|c)_j2"]}\n', 1)
    b = ProblemBuilder(Scenario.load(write_tiny_hand(tmp_path, text)))
    # h0 by default (its fingers' joints); left: c's joints only (a_j2 moves no contact of hand left)
    assert b.joint_names == ("a_j1", "a_j2", "b_j1", "b_j2", "c_j1", "c_j2")
    assert b.joint_hands == ("h0",) * 4 + ("left",) * 2
    p = b.problem(0)
    rows_c = p.contacts.c_mask(p.contacts.hand_mask("left"))
    assert np.all(p.J[~rows_c][:, 4:] == 0) and np.any(p.J[rows_c][:, 4:] != 0)


def test_contact_on_another_hands_chain_is_named(tmp_path):
    """A right-hand contact on a frame of the left arm's chain: the error names the left hand."""
    src = SCENARIOS / "bottle-pouring-n6.yaml"
    text = src.read_text()
    old = "{name: right_little, hand: right, frame: right_little_tip"
    assert old in text
    text = text.replace(old, "{name: right_little, hand: right, frame: left_little_tip")
    sc = Scenario.from_text(text, src)
    with pytest.raises(ScenarioError) as info:
        ProblemBuilder(sc)
    msg = str(info.value)
    assert "contacts[2].hand" in msg and "\n" not in msg
    assert "contact 'right_little' of hand 'right' is on frame 'left_little_tip' of hand 'left''s chain" in msg
