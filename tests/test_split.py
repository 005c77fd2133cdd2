"""The single-hand split (Section VI-D, eqs. 34-35): balance, strict feasibility, load sharing,
suboptimality against the dual-hand optimum, worker processes, errors and the CLI."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest
from click.testing import CliRunner
from problems import GRAVITY, frame_from_normal, pinch_problem, two_hand_box

from gfocli.analysis.feasibility import feasibility_margin
from gfocli.cli import cli
from gfocli.exceptions import SolverError
from gfocli.model.contacts import ContactSet, pauli
from gfocli.model.cost import Cost
from gfocli.model.grasp import grasp_matrix
from gfocli.model.problem import GraspProblem, Weights
from gfocli.model.solve_result import Status
from gfocli.solvers import SolverSettings, solve
from gfocli.solvers.split import SplitSolver, load_shares, step_solver_label, weighted_split

NEWTON = SolverSettings(method="newton")
SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


def box_sequence(steps: int = 13, slack: float = 0.04, last: float = 1.2) -> list[GraspProblem]:
    """The two-hand box with gravity turning by ``last`` [rad] over the steps."""
    return [two_hand_box(a, slack=slack) for a in np.linspace(0.0, last, steps)]


def assert_split_physics(problem: GraspProblem, result) -> None:
    """Balance to 1e-9 relative, strict cones, strict active limits of every hand, consistent outputs."""
    c = result.c
    scale = max(float(np.abs(problem.h_e).max()), 1.0)
    np.testing.assert_allclose(problem.G @ c, problem.h_e, rtol=0, atol=1e-9 * scale)
    assert np.all(pauli.eig_min(problem.contacts.to_pauli(c)) > 0), "a contact left its friction cone"
    assert np.all(result.tau_R[problem.active] > 0), "an active torque limit is not strictly met"
    np.testing.assert_allclose(result.tau, problem.J.T @ c + problem.tau_e, atol=1e-12)
    np.testing.assert_allclose(result.tau_R, problem.residuals(c), atol=1e-12)
    assert result.objective == pytest.approx(Cost(problem).value(c), rel=1e-12)
    np.testing.assert_allclose(sum(result.info["hand_wrench"]), problem.h_e, rtol=0, atol=1e-9 * scale)
    shares = result.info["load_sharing"]
    assert sum(shares) == pytest.approx(1.0, abs=1e-12)
    assert all(0.0 < s < 1.0 for s in shares)
    assert result.lambda_min > 0


@pytest.mark.parametrize("mode", ["weighted", "plain"])
def test_split_balances_keeps_limits_and_is_suboptimal(mode: str) -> None:
    problems = box_sequence()
    excess = []
    with SplitSolver(SolverSettings(method="newton", split=mode)) as split:
        for p in problems:
            r = split.solve(p)
            assert r.status == Status.OPTIMAL, r.message
            assert r.solver == f"split-{mode}/newton"
            assert_split_physics(p, r)
            assert set(r.info["hand_status"].values()) == {"optimal"}
            dual = solve(p, NEWTON)
            assert dual.ok
            # the composed wrenches are feasible for the dual-hand problem: never below its optimum
            assert r.objective >= dual.objective * (1 - 1e-12)
            excess.append(r.objective - dual.objective)
    assert excess[0] == pytest.approx(0.0, abs=1e-8)  # the first step splits the dual-hand optimum
    assert excess[-1] > 1e-3  # later the fixed internal forces and shares cost something


def test_plain_split_shares_equally_and_weighted_helps_here() -> None:
    problems = box_sequence()
    objective = {}
    for mode in ("weighted", "plain"):
        with SplitSolver(SolverSettings(method="newton", split=mode)) as split:
            results = [split.solve(p) for p in problems]
        objective[mode] = results[-1].objective
        if mode == "plain":
            assert all(r.info["load_sharing"] == (0.5, 0.5) for r in results)
        else:
            assert results[0].info["load_sharing"] == (0.5, 0.5)  # first step: equal sharing
            assert results[-1].info["load_sharing"] != (0.5, 0.5)
    # on this grasp the torque-margin weights (eq. 34) give a better (smaller) cost than W_G = I
    assert objective["weighted"] < objective["plain"]


def test_weights_follow_the_previous_residuals() -> None:
    problems = box_sequence(steps=4)
    with SplitSolver(SolverSettings(method="newton", split="weighted")) as split:
        prev = split.solve(problems[0])
        for p in problems[1:]:
            r = split.solve(p)
            hands = np.array([[n.startswith(h) for n in p.joint_names] for h in ("right", "left")])
            expected = load_shares(prev.tau_R, hands, p.tau_range)
            assert r.info["load_sharing"] == pytest.approx(expected, abs=1e-15)
            prev = r


def test_load_shares() -> None:
    hands = np.array([[True, True, False], [False, False, True]])
    tau_range = np.full(3, 2.0)
    residuals = np.array([0.5, 0.9, 0.3, 1.5, 1.1, 1.7])  # min per joint 0.5, 0.9, 0.3
    s = load_shares(residuals, hands, tau_range)
    assert s == pytest.approx((0.5 / 0.8, 0.3 / 0.8))
    assert sum(s) == pytest.approx(1.0)
    assert load_shares(np.full(6, np.nan), hands, tau_range) is None
    violated = load_shares(np.array([-0.1, 0.9, 0.3, 1.5, 1.1, 1.7]), hands, tau_range)
    assert violated is not None and 0 < violated[0] < 1e-5  # floored: W_G finite, the hand takes ~nothing
    assert load_shares(residuals, hands, np.array([2.0, 2.0, np.inf])) is None  # left hand unlimited


def test_weighted_split_minimises_the_weighted_norm() -> None:
    p = two_hand_box(0.4)
    masks = (p.contacts.c_mask(p.contacts.hand_mask("right")), p.contacts.c_mask(p.contacts.hand_mask("left")))
    shares = (0.3, 0.7)
    c = weighted_split(p.G, p.h_e, masks, shares)
    np.testing.assert_allclose(p.G @ c, p.h_e, atol=1e-12)
    # KKT of min c^T W_G c s.t. G c = h_e: W_G c in the row space of G
    W = np.where(masks[0], 1 / shares[0], 1 / shares[1])
    nu, *_ = np.linalg.lstsq(p.G.T, W * c, rcond=None)
    np.testing.assert_allclose(p.G.T @ nu, W * c, atol=1e-10)
    # the warm-start form (29): the previous point plus the weighted correction of the load change
    c_prev = c + np.linalg.svd(p.G)[2][-1]  # add an internal (null-space) force
    c2 = weighted_split(p.G, 1.1 * p.h_e, masks, shares, c_prev)
    np.testing.assert_allclose(p.G @ c2, 1.1 * p.h_e, atol=1e-12)
    np.testing.assert_allclose(c2 - c_prev, weighted_split(p.G, 0.1 * p.h_e, masks, shares), atol=1e-12)


def test_two_workers_give_the_one_worker_result() -> None:
    problems = box_sequence(steps=6)
    out = {}
    for workers in (1, 2):
        with SplitSolver(SolverSettings(method="gradient-flow", split="weighted", workers=workers)) as split:
            out[workers] = [split.solve(p) for p in problems]
        if workers == 2:
            assert not split._workers  # closed
    for one, two in zip(out[1], out[2], strict=True):
        assert one.status == two.status == Status.OPTIMAL
        np.testing.assert_allclose(two.c, one.c, rtol=0, atol=1e-9 * np.abs(one.c).max())
        assert two.objective == pytest.approx(one.objective, rel=1e-9)
        assert two.info["load_sharing"] == pytest.approx(one.info["load_sharing"], abs=1e-9)
        assert two.iterations == one.iterations


def test_worker_processes_exit_on_close() -> None:
    split = SplitSolver(SolverSettings(method="newton", split="weighted", workers=2))
    processes = [w._process for w in split._pool]
    assert len(processes) == 2
    assert all(proc.is_alive() for proc in processes)
    split.solve(two_hand_box())
    split.close()
    assert not any(proc.is_alive() for proc in processes)
    split.close()  # twice is fine


def test_sigma_tau_selection_per_hand_leaves_no_violation() -> None:
    with SplitSolver(SolverSettings(method="newton", split="weighted", sigma_tau=0.5)) as split:
        for p in box_sequence(steps=8):
            r = split.solve(p)
            assert r.ok, r.message
            assert "resolves" in r.info
            assert np.all(r.tau_R > 0)
            assert r.n_active <= 2 * p.N


def test_infeasible_hand_is_reported_not_replaced() -> None:
    problems = box_sequence(steps=25, slack=0.02)  # tight limits: some hand shares cannot be carried
    seen = 0
    after_failure = False
    with SplitSolver(SolverSettings(method="newton", split="weighted")) as split:
        for p in problems:
            r = split.solve(p)
            if after_failure:  # the step after a failed one splits the dual-hand solution afresh
                assert r.info.get("initial_solution") == "dual-hand"
            after_failure = not r.ok
            if r.status != Status.INFEASIBLE:
                assert r.ok
                continue
            seen += 1
            assert solve(p, NEWTON).ok  # the dual-hand problem is feasible: the split is what fails
            assert "single-hand split" in r.message
            assert "right hand" in r.message or "left hand" in r.message
            assert "infeasible" in r.info["hand_status"].values()
            assert np.all(np.isnan(r.c)) and np.all(np.isnan(r.tau_R))
            assert r.lambda_min <= 0
    assert seen > 0


def test_split_without_internal_forces_fails_on_the_bottle() -> None:
    """``c' = G#_W h_e`` alone has no squeeze between the hands; a hand alone cannot squeeze the bottle."""
    from gfocli.build.builder import ProblemBuilder
    from gfocli.scenario import load_scenario

    builder = ProblemBuilder(load_scenario(SCENARIOS / "bottle-pouring-n6.yaml"))
    p = builder.problem(0)
    settings = SolverSettings(method="newton", split="plain")
    literal = SplitSolver(settings, keep_internal=False).solve(p)
    assert literal.status == Status.INFEASIBLE
    assert "hand's problem" in literal.message
    paper = SplitSolver(settings).solve(p)  # (29) with G#_W: keeps the dual-hand internal forces
    assert paper.ok
    assert_split_physics(p, paper)


def test_joint_moved_by_both_hands_raises() -> None:
    p = two_hand_box()
    J = p.J.copy()
    left_row = int(p.contacts.offsets[2])
    J[left_row, 0] = 0.01  # joint right_front_j0 now also moves the left front fingertip
    coupled = GraspProblem(p.contacts, p.G, J, p.h_e, p.tau_e, p.tau_L, p.tau_H, p.weights,
                           joint_names=p.joint_names)
    with pytest.raises(SolverError, match="right_front_j0"):
        SplitSolver(SolverSettings(split="weighted")).solve(coupled)


def test_one_handed_grasp_raises() -> None:
    with pytest.raises(SolverError, match="needs two or more hands; this grasp has one"):
        SplitSolver(SolverSettings(split="weighted")).solve(pinch_problem(limit=1.0))


def test_label() -> None:
    assert step_solver_label(SolverSettings(method="newton")) == "newton"
    assert step_solver_label(SolverSettings(method="gradient-flow", split="plain")) == "split-plain/gradient-flow/dikin"


def test_gfo_run_with_split(tmp_path: Path) -> None:
    out = tmp_path / "split.h5"
    runner = CliRunner()
    res = runner.invoke(
        cli, ["run", str(SCENARIOS / "bottle-pouring-n6.yaml"), "-o", str(out), "--steps", "5",
              "--solver", "newton", "--split", "weighted", "--workers", "2"],
    )
    assert res.exit_code == 0, res.output
    with h5py.File(out, "r") as f:
        assert f.attrs["solver"] == "split-weighted/newton"
        assert f.attrs["steps_done"] == 5
        assert np.all(f["solver/status"][:] == 0)
        shares = f["hand/torque_margin_share"][:]
        np.testing.assert_allclose(shares.sum(axis=1), 1.0)
    res = runner.invoke(cli, ["run", str(SCENARIOS / "bottle-pouring-n6.yaml"), "-o", str(out), "--workers", "2"])
    assert res.exit_code == 2
    assert "--workers 2 needs --split" in res.output


THREE_HANDS = ("h1", "h2", "h3")


def three_hand_ball(tilt: float = 0.0, slack: float = 0.05, seed: int = 3) -> GraspProblem:
    """A 40 mm ball held by three hands 120 deg apart, two fingertips each (30 deg above and below the
    equator), each fingertip moved by its own two joints; 0.2 kg, gravity tilted by ``tilt`` [rad] about
    x; limits ``tau* -/+ slack (1 + |tau*|/0.1)`` around the exact margin's torques (as two_hand_box)."""
    rng = np.random.default_rng(seed)
    names, hands, positions, normals = [], [], [], []
    for h, hand in enumerate(THREE_HANDS):
        a = np.radians(120.0 * h)
        for k, el in enumerate(np.radians([30.0, -30.0])):
            p = 0.04 * np.array([np.cos(a) * np.cos(el), np.sin(a) * np.cos(el), np.sin(el)])
            names.append(f"{hand}_f{k}")
            hands.append(hand)
            positions.append(p)
            normals.append(-p / np.linalg.norm(p))
    rotations = np.stack([frame_from_normal(n, [0, 0, 1]) for n in normals])
    cs = ContactSet(("pcwf",) * 6, np.full(6, 0.7), np.full(6, 0.01), names=tuple(names), hands=tuple(hands))
    G = grasp_matrix(cs, np.array(positions), rotations)
    J = np.zeros((cs.nm, 12))
    for i in range(6):
        J[3 * i : 3 * i + 3, 2 * i : 2 * i + 2] = rng.normal(scale=0.04, size=(3, 2))
    joint_names = tuple(f"{n}_j{k}" for n in names for k in range(2))
    mass = 0.2
    g = np.array([0.0, np.sin(tilt), -np.cos(tilt)]) * GRAVITY
    tau_e = rng.normal(scale=0.005, size=12)
    weights = Weights(w_pf=1.0, w_pt=1.0, w_bF=1.0, w_bT=0.01)
    ref = GraspProblem(cs, G, J, np.array([0, 0, mass * GRAVITY, 0, 0, 0]), tau_e, np.full(12, -np.inf),
                       np.full(12, np.inf), weights=weights, joint_names=joint_names)
    tau = ref.torque(feasibility_margin(ref, cap=2.0).c)
    width = slack * (1.0 + np.abs(tau) / 0.1)
    return GraspProblem(cs, G, J, np.concatenate([-mass * g, np.zeros(3)]), tau_e, tau - width, tau + width,
                        weights=weights, joint_names=joint_names)


def test_three_hands_split_shares_by_the_weighted_pseudo_inverse() -> None:
    """M = 3: balance, strict cones and limits, shares from the previous residuals per hand (eq. 34), the
    three hands' wrenches summing to h_e, never below the three-hand optimum."""
    problems = [three_hand_ball(t) for t in np.linspace(0.0, 0.6, 6)]
    with SplitSolver(SolverSettings(method="newton", split="weighted")) as split:
        prev = None
        for p in problems:
            r = split.solve(p)
            assert r.status == Status.OPTIMAL, r.message
            assert r.info["hands"] == THREE_HANDS
            assert len(r.info["hand_wrench"]) == 3 and set(r.info["hand_status"]) == set(THREE_HANDS)
            assert_split_physics(p, r)
            dual = solve(p, NEWTON)
            assert r.objective >= dual.objective * (1 - 1e-12)
            hands = np.array([[n.startswith(h) for n in p.joint_names] for h in THREE_HANDS])
            if prev is None:
                assert r.info["load_sharing"] == pytest.approx((1 / 3,) * 3, abs=1e-15)
            else:
                assert r.info["load_sharing"] == pytest.approx(load_shares(prev.tau_R, hands, p.tau_range), abs=1e-15)
            prev = r
    # the split point minimises c^T W_G c over G c = h_e (eq. 35) with W_G = diag(delta / delta_h)
    p = problems[-1]
    masks = [p.contacts.c_mask(p.contacts.hand_mask(h)) for h in THREE_HANDS]
    shares = (0.2, 0.5, 0.3)
    c = weighted_split(p.G, p.h_e, masks, shares)
    np.testing.assert_allclose(p.G @ c, p.h_e, atol=1e-12)
    W = np.select(masks, [1 / s for s in shares])
    nu, *_ = np.linalg.lstsq(p.G.T, W * c, rcond=None)
    np.testing.assert_allclose(p.G.T @ nu, W * c, atol=1e-10)


@pytest.mark.parametrize("workers", [2, 3, 5])
def test_k_workers_give_the_one_worker_result(workers: int) -> None:
    """Three hands in min(K, 3) processes: the same steps as in one process."""
    problems = [three_hand_ball(t) for t in np.linspace(0.0, 0.4, 4)]
    with SplitSolver(SolverSettings(method="newton", split="weighted")) as split:
        one = [split.solve(p) for p in problems]
    with SplitSolver(SolverSettings(method="newton", split="weighted", workers=workers)) as split:
        many = [split.solve(p) for p in problems]
        assert len(split._pool) == min(workers, 3)
        assert len({id(w) for w in split._workers.values()}) == min(workers, 3)
        assert all(w._process.is_alive() for w in split._pool)
        processes = [w._process for w in split._pool]
    assert not any(proc.is_alive() for proc in processes)
    for a, b in zip(one, many, strict=True):
        assert a.status == b.status == Status.OPTIMAL
        np.testing.assert_allclose(b.c, a.c, rtol=0, atol=1e-12 * np.abs(a.c).max())
        assert b.info["load_sharing"] == pytest.approx(a.info["load_sharing"], abs=1e-12)
        assert b.iterations == a.iterations


def test_joint_of_two_of_three_hands_is_named() -> None:
    p = three_hand_ball()
    J = p.J.copy()
    J[int(p.contacts.offsets[4]), 0] = 0.01  # h1_f0_j0 now also moves a fingertip of h3
    coupled = GraspProblem(p.contacts, p.G, J, p.h_e, p.tau_e, p.tau_L, p.tau_H, p.weights,
                           joint_names=p.joint_names)
    with pytest.raises(SolverError, match="h1_f0_j0 moves contacts of hands 'h1' and 'h3'"):
        SplitSolver(SolverSettings(method="newton", split="weighted")).solve(coupled)


def test_workers_setting_is_checked() -> None:
    for bad in (0, -1, 1.5, True, "2"):
        with pytest.raises(SolverError, match="workers: expected an integer >= 1"):
            SolverSettings(workers=bad)  # type: ignore[arg-type]
    assert SolverSettings(workers=7).workers == 7
