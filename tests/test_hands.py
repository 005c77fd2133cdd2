"""Any number of hands: the hand rules of gfocli/analysis/hands.py, and the shipped three-hand scenario
(``scenarios/tri-allegro-ball.yaml``) end to end: builder, ``gfo run`` with both solvers and the split
over three worker processes, the independent cvxpy reference, ``gfo report`` and bad input."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from reference import reference_optimum

from gfocli.analysis.hands import hand_names, hands_by_name, joint_hand_labels, masks_from_labels, torque_margin_shares
from gfocli.build.builder import ProblemBuilder
from gfocli.build.robot import RobotModel
from gfocli.cli import cli
from gfocli.model.cost import Cost
from gfocli.model.solve_result import Status
from gfocli.results import open_results
from gfocli.scenario import Scenario

REPO = Path(__file__).resolve().parents[1]
SCENARIO = REPO / "scenarios" / "tri-allegro-ball.yaml"
URDF = REPO / "robots" / "tri_allegro" / "tri_allegro.urdf"
CSV = REPO / "scenarios" / "data" / "tri-allegro-ball.csv"
HANDS = ("h1", "h2", "h3")
BALL_RADIUS = 0.05  # [m], robots/tri_allegro/generate_tri_allegro.py


def invoke(*args: object):
    return CliRunner().invoke(cli, [str(a) for a in args])


# -- the rules -------------------------------------------------------------------------------------------
def test_hand_rules() -> None:
    assert hand_names(["b", "b", "a", "c", "a"]) == ("b", "a", "c")
    # the longest hand name that a joint name starts with: h1 does not claim h10's joints
    by_name = hands_by_name(("h10_j0", "h1_j0", "H1_wrist", "other"), 4, ("h1", "h10"))
    assert by_name.tolist() == [[False, True, True, False], [True, False, False, False]]
    masks = np.array([[1, 0, 1, 0], [0, 1, 1, 0], [0, 0, 1, 0]], dtype=bool)
    labels = joint_hand_labels(masks, ("a", "b", "c"))
    assert labels == ["a", "b", "a+b+c", ""]
    assert masks_from_labels(labels, ("a", "b", "c")).tolist() == masks.tolist()
    # delta_h / sum(delta): residuals [tau - tau_L; tau_H - tau] of 3 joints, one per hand
    residual = np.array([0.2, 0.5, 0.3, 0.4, 0.1, 0.9])  # per joint min: 0.2, 0.1, 0.3
    np.testing.assert_allclose(torque_margin_shares(residual, np.eye(3, dtype=bool)), [2 / 6, 1 / 6, 3 / 6])
    assert np.all(np.isnan(torque_margin_shares(np.full(6, np.nan), np.eye(3, dtype=bool))))


# -- the shipped three-hand scenario ---------------------------------------------------------------------
@pytest.fixture(scope="module")
def builder() -> ProblemBuilder:
    return ProblemBuilder(Scenario.load(SCENARIO))


def test_tri_allegro_files_are_small_and_meshes_resolve() -> None:
    for path in (URDF, CSV, URDF.parent / "generate_tri_allegro.py"):
        assert path.stat().st_size < 200_000, path  # well under the 2 MB budget
    robot = RobotModel.from_urdf(URDF)
    assert len(robot.joint_names) == 48
    assert all(n.startswith(HANDS) for n in robot.joint_names)
    uris = [m.get("filename") for m in ET.parse(URDF).getroot().iter("mesh")]
    assert len(uris) == 3 * 21
    assert all(robot.resolve_uri(u).is_file() for u in uris)


def test_tri_allegro_has_three_hands_with_their_own_joints(builder: ProblemBuilder) -> None:
    b = builder
    assert b.scenario.hands == HANDS
    assert b.contact_set.hands == tuple(h for h in HANDS for _ in range(2))
    # per hand, the index and middle joints that move its two fingertips, the hands in order
    assert b.N == 24
    assert b.joint_hands == tuple(h for h in HANDS for _ in range(8))
    assert all(name.startswith(hand) for name, hand in zip(b.joint_names, b.joint_hands, strict=True))
    for k in (0, b.steps // 2, b.steps - 1):
        p = b.problem(k)
        for h, hand in enumerate(HANDS):
            rows = p.contacts.c_mask(p.contacts.hand_mask(hand))
            cols = np.arange(24) // 8 == h
            assert np.all(p.J[rows][:, ~cols] == 0) and np.all(p.J[~rows][:, cols] == 0)  # J = diag(J_1, J_2, J_3)
            assert np.linalg.matrix_rank(p.J[rows][:, cols]) == 6
        # the fingertips stay on the ball (radius 50 mm), at the same points of the turning ball
        state = b.robot.compute(b.trajectory.q[k])
        R_o, p_o = b.object_rotation[k], b.object_position[k]
        local = np.array([R_o.T @ (state.placement(c.frame)[1] - p_o) for c in b.scenario.contacts])
        np.testing.assert_allclose(np.linalg.norm(local, axis=1), BALL_RADIUS, rtol=0, atol=1e-9)
        if k == 0:
            first = local
        np.testing.assert_allclose(local, first, rtol=0, atol=1e-6)
        assert np.linalg.matrix_rank(p.G) == 6


def _check_against_reference(path: Path, steps: list[int]) -> None:
    """Balance, strict feasibility and the optimum of the independent cvxpy formulation."""
    with open_results(path) as r:
        assert r.hands == HANDS and r.torque_margin_share.shape == (r.steps_done, 3)
        np.testing.assert_allclose(r.torque_margin_share.sum(axis=1), 1.0, rtol=1e-12)
        assert np.all(r.torque_margin_share > 0.1)
        for k in steps:
            p = r.problem(k)
            c = r.c[k]
            scale = max(1.0, float(np.abs(p.h_e).max()))
            assert np.abs(p.G @ c - p.h_e).max() < 1e-9 * scale
            assert Cost(p).is_interior(c)
            ref, c_ref = reference_optimum(p)
            assert r.objective[k] == pytest.approx(ref, rel=1e-6)
            np.testing.assert_allclose(c, c_ref, rtol=0, atol=1e-3 * np.abs(c_ref).max())


def test_tri_allegro_runs_to_all_optimal_with_newton(tmp_path: Path) -> None:
    out = tmp_path / "newton.h5"
    res = invoke("run", SCENARIO, "--solver", "newton", "-o", out)
    assert res.exit_code == 0, res.output
    with open_results(out) as r:
        assert r.steps_done == r.steps_total == 126
        assert np.all(r.status == Status.OPTIMAL)
        ls = r.torque_margin_share
        # delta_h / sum(delta) from the residuals, each hand's joints by name; the off-centre weight
        # turning with the ball changes the shares
        N = len(r.joint_names)
        per_joint = np.minimum(r.residual[:, :N], r.residual[:, N:])
        delta = np.stack([per_joint[:, [n.startswith(h) for n in r.joint_names]].min(axis=1) for h in HANDS], axis=1)
        np.testing.assert_allclose(ls, delta / delta.sum(axis=1, keepdims=True), rtol=1e-12)
        assert np.all(np.ptp(ls, axis=0)[[0, 2]] > 0.03)
        # the load each hand carries: G_h c_h from the stored G and c, summing to h_e; shares sum to 1
        W, share = r.hand_wrench, r.load_share
        for k in (0, 63, 125):
            p = r.problem(k)
            for h, hand in enumerate(HANDS):
                mine = np.array([x == hand for x in p.contacts.hands])
                np.testing.assert_allclose(W[k, h], p.G[:, p.contacts.c_mask(mine)] @ r.c[k][p.contacts.c_mask(mine)],
                                           rtol=0, atol=1e-12 * np.abs(p.h_e).max())
            np.testing.assert_allclose(W[k].sum(axis=0), p.h_e, rtol=0, atol=1e-9 * np.abs(p.h_e).max())
        np.testing.assert_allclose(share.sum(axis=1), 1.0, rtol=1e-12)
    _check_against_reference(out, [0, 63, 125])
    report = tmp_path / "report"
    res = invoke("report", out, "--out", report)
    assert res.exit_code == 0, res.output
    for hand in HANDS:
        assert f"load share, {hand} hand" in res.stdout and f"torque-margin share (35), {hand} hand" in res.stdout
        assert f"{hand} " in res.stdout.split("per hand:")[1].splitlines()[0]
    assert (report / "load_share.png").stat().st_size > 10_000
    assert "h3 hand" in (report / "report.html").read_text()


def test_tri_allegro_default_solver_reduced(tmp_path: Path) -> None:
    """The scenario's own solver (the paper's gradient flow) on the first steps; the full run is slow."""
    out = tmp_path / "flow.h5"
    res = invoke("run", SCENARIO, "--steps", "20", "-o", out)
    assert res.exit_code == 0, res.output
    _check_against_reference(out, [19])


@pytest.mark.slow
def test_tri_allegro_default_solver_full(tmp_path: Path) -> None:
    out = tmp_path / "flow.h5"
    res = invoke("run", SCENARIO, "-o", out)
    assert res.exit_code == 0, res.output
    with open_results(out) as r:
        assert np.all(r.status == Status.OPTIMAL)
    _check_against_reference(out, [0, 40, 80, 125])


def test_tri_allegro_split_in_three_workers(tmp_path: Path) -> None:
    out = {}
    for workers in ("1", "3"):
        out[workers] = tmp_path / f"split{workers}.h5"
        res = invoke("run", SCENARIO, "--solver", "newton", "--split", "weighted", "--workers", workers,
                     "--steps", "12", "-o", out[workers])
        assert res.exit_code == 0, res.output
    with open_results(out["1"]) as one, open_results(out["3"]) as three:
        assert one.solver == "split-weighted/newton"
        np.testing.assert_allclose(three.c, one.c, rtol=0, atol=1e-12 * np.abs(one.c).max())
        for k in range(12):
            p = one.problem(k)
            assert np.abs(p.G @ one.c[k] - p.h_e).max() < 1e-9 * max(1.0, float(np.abs(p.h_e).max()))
            assert Cost(p).is_interior(one.c[k])


def test_tri_allegro_bad_hands_are_one_line_errors(tmp_path: Path) -> None:
    text = SCENARIO.read_text().replace("../robots/", str(REPO / "robots") + "/").replace(
        "data/tri-allegro-ball.csv", str(CSV)
    )
    cases = [
        # a contact of h1 on a fingertip of h2's chain
        (text.replace("{name: h1_middle, hand: h1, frame: h1_link_7.0_tip",
                      "{name: h1_middle, hand: h1, frame: h2_link_11.0_tip"),
         "contacts[1].hand: contact 'h1_middle' of hand 'h1' is on frame 'h2_link_11.0_tip' of hand 'h2''s chain"),
        # a per-hand pattern matching joints of another hand only
        (text.replace("torque_limits:", 'hand_joints: {h2: ["h3_joint_[0-7][.]0"]}\n\ntorque_limits:'),
         "hand_joints.h2[0]: pattern 'h3_joint_[0-7][.]0' matches no joint of hand 'h2' (it matches h3_joint_0.0, "
         "h3_joint_1.0, h3_joint_2.0 ..., which move contacts of hand 'h3')"),
        # explicit joints that leave a hand without any
        (text.replace("torque_limits:", 'hand_joints: ["h[12]_joint_[0-7][.]0"]\n\ntorque_limits:'),
         "hand 'h3' has no torque-limited joint"),
    ]
    for i, (bad, expected) in enumerate(cases):
        path = tmp_path / f"bad{i}.yaml"
        path.write_text(bad)
        res = invoke("run", path, "--steps", "2", "-o", tmp_path / f"bad{i}.h5")
        assert res.exit_code == 2, res.output
        lines = res.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("gfo: error: "), res.stderr
        assert expected in lines[0], lines[0]


def test_split_of_a_one_hand_grasp_is_refused_before_any_file(tmp_path: Path) -> None:
    out = tmp_path / "one.h5"
    res = invoke("run", REPO / "scenarios" / "allegro-pinch.yaml", "--split", "weighted", "--workers", "2",
                 "--steps", "2", "-o", out)
    assert res.exit_code == 2
    lines = res.stderr.strip().splitlines()
    assert lines == ["gfo: error: the single-hand split needs two or more hands; this grasp has one ('right'): "
                     "solve it without --split"]
    assert not out.exists()


# -- the load each hand carries (issue 19) ----------------------------------------------------------------------
def _pinching_hands(centres, directions, mass: float, com, half_gap: float = 0.03, mu: float = 1.0):
    """Hands that each pinch the object between two fingertips at ``centre +- half_gap direction`` (all in the
    plane z = 0, inward normals along -+direction), an object of ``mass`` with its centre of mass at ``com``
    (weight along -z), every joint unlimited: the problem and its contact set."""
    from problems import GRAVITY, frame_from_normal

    from gfocli.model.contacts import ContactSet
    from gfocli.model.grasp import grasp_matrix
    from gfocli.model.problem import GraspProblem

    positions, rotations, hands, names = [], [], [], []
    for h, (centre, d) in enumerate(zip(np.asarray(centres, float), np.asarray(directions, float), strict=True)):
        for side in (1.0, -1.0):
            positions.append(centre + side * half_gap * d)
            rotations.append(frame_from_normal(-side * d))
            hands.append(f"hand{h}")
            names.append(f"hand{h}_{'a' if side > 0 else 'b'}")
    n = len(names)
    cs = ContactSet(("pcwf",) * n, [mu] * n, [1.0] * n, names=tuple(names), hands=tuple(hands))
    G = grasp_matrix(cs, np.array(positions), np.array(rotations))
    weight = np.array([0.0, 0.0, -mass * GRAVITY])
    h_e = -np.concatenate([weight, np.cross(np.asarray(com, float), weight)])  # what the contacts must apply
    J = np.zeros((cs.nm, n))
    for i in range(n):
        J[cs.offsets[i] + 2, i] = 0.05
    inf = np.full(n, np.inf)
    return GraspProblem(cs, G, J, h_e, tau_e=np.zeros(n), tau_L=-inf, tau_H=inf), cs


def test_load_shares_follow_statics_for_an_off_centre_load():
    """Two hands pinching at x = -a and x = +a, every fingertip at z = 0: the moment about y is carried by
    the hands' vertical forces alone, so statics fixes them; with the centre of mass at x = 2a/3 the right
    hand carries 5/6 of the weight and the left 1/6, whatever the squeeze."""
    from gfocli.analysis.hands import hand_load_shares, hand_rows, hand_wrenches
    from gfocli.solvers import SolverSettings, solve

    a = 0.1
    problem, cs = _pinching_hands([[-a, 0, 0], [a, 0, 0]], [[0, 1, 0], [0, 1, 0]], 1.5, [2 * a / 3, 0.02, 0])
    result = solve(problem, SolverSettings(method="newton"))
    assert result.status == Status.OPTIMAL
    W = hand_wrenches(problem.G, result.c, hand_rows(cs))
    np.testing.assert_allclose(W.sum(axis=0), problem.h_e, rtol=0, atol=1e-9)
    share = hand_load_shares(W)
    np.testing.assert_allclose(share, [1 / 6, 5 / 6], rtol=0, atol=1e-9)
    # blocks of steps: the same numbers, step by step
    Wb = hand_wrenches(np.stack([problem.G] * 3), np.stack([result.c] * 3), hand_rows(cs))
    np.testing.assert_allclose(hand_load_shares(Wb), np.stack([share] * 3), rtol=0, atol=1e-15)


def test_three_hands_share_a_centred_load_equally_and_a_hand_can_push():
    """Three hands at 120 degrees around a centred load: one third each (the optimum is unique and the grasp
    symmetric). A hand that pushes down on the others has a negative share; the shares still sum to 1."""
    from gfocli.analysis.hands import hand_load_shares, hand_rows, hand_wrenches
    from gfocli.solvers import SolverSettings, solve

    angles = np.deg2rad([90.0, 210.0, 330.0])
    centres = 0.08 * np.column_stack([np.cos(angles), np.sin(angles), np.zeros(3)])
    tangents = np.column_stack([-np.sin(angles), np.cos(angles), np.zeros(3)])
    problem, cs = _pinching_hands(centres, tangents, 0.9, [0, 0, 0])
    result = solve(problem, SolverSettings(method="newton"))
    assert result.status == Status.OPTIMAL
    share = hand_load_shares(hand_wrenches(problem.G, result.c, hand_rows(cs)))
    np.testing.assert_allclose(share, [1 / 3] * 3, rtol=0, atol=1e-8)
    pushed = np.array([[[0, 0, -2.0, 0, 0, 0], [0, 0, 5.0, 0, 0, 0], [1.0, 0, 0, 0, 0, 0]]])
    # f = (1, 0, 3), |f|^2 = 10: the first hand pushes down against the second
    np.testing.assert_allclose(hand_load_shares(pushed), [[-0.6, 1.5, 0.1]], rtol=1e-12)
    assert np.all(np.isnan(hand_load_shares(np.zeros((2, 6)))))  # no net force: nothing to share
