"""Solvers against hand-derived optima, physics checks, and an independent cvxpy formulation."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from problems import GRAVITY, frame_from_normal, pinch_optimum, pinch_problem, random_grasp
from reference import reference_margin, reference_optimum
from scipy.optimize import minimize_scalar

from gfocli.model.contacts import ContactSet, pauli
from gfocli.model.cost import Cost
from gfocli.model.grasp import grasp_matrix
from gfocli.model.problem import GraspProblem, Weights
from gfocli.model.solve_result import Status
from gfocli.solvers import SolverSettings, solve

SOLVERS = {
    "newton": SolverSettings(method="newton"),
    "euler": SolverSettings(method="gradient-flow", step_rule="euler", max_iter=20000),
    "dikin": SolverSettings(method="gradient-flow", step_rule="dikin", max_iter=20000),
}


def assert_physics(problem: GraspProblem, result, rtol: float = 1e-9) -> None:
    """Balance G c = h_e, strict friction cones, strict active torque limits, consistent outputs."""
    c = result.c
    scale = max(np.abs(problem.h_e).max(), 1.0)
    np.testing.assert_allclose(problem.G @ c, problem.h_e, rtol=0, atol=rtol * scale)
    assert np.all(pauli.eig_min(problem.contacts.to_pauli(c)) > 0), "a contact left its friction cone"
    assert np.all(result.tau_R[problem.active] > 0), "an active torque limit is not strictly met"
    np.testing.assert_allclose(result.tau, problem.J.T @ c + problem.tau_e, atol=1e-12)
    assert result.lambda_min > 0
    assert result.objective == pytest.approx(Cost(problem).value(c), rel=1e-12)


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("model", ["pcwf", "sfc"])
def test_two_finger_pinch_has_the_symmetric_optimum(solver, model):
    mass, mu = 0.5, 0.5
    problem = pinch_problem(model, mass=mass, mu=mu)
    result = solve(problem, SOLVERS[solver])
    assert result.status == Status.OPTIMAL
    assert_physics(problem, result)
    N = pinch_optimum(mass, mu)
    for block in problem.contacts.blocks(result.c):
        # frame x axis is up: each finger carries half the weight tangentially, squeezes with N
        np.testing.assert_allclose(block[:3], [mass * GRAVITY / 2, 0.0, N], rtol=1e-6, atol=1e-8)
        if model == "sfc":
            assert abs(block[3]) < 1e-8  # no torsion by symmetry


@pytest.mark.parametrize("solver", SOLVERS)
def test_three_finger_grasp_of_a_cylinder(solver):
    """Three fingers at 120 deg around a vertical cylinder: each carries m g / 3, same squeeze N."""
    mass, mu, radius = 0.3, 0.6, 0.035
    angles = np.deg2rad([0.0, 120.0, 240.0])
    pos = np.stack([radius * np.cos(angles), radius * np.sin(angles), np.zeros(3)], axis=1)
    R = np.stack([frame_from_normal(-p, [0, 0, 1]) for p in pos])
    cs = ContactSet(("pcwf",) * 3, [mu] * 3, [0.0] * 3)
    G = grasp_matrix(cs, pos, R)
    h_e = np.array([0, 0, mass * GRAVITY, 0, 0, 0])
    problem = GraspProblem(cs, G, np.zeros((9, 0)), h_e, np.zeros(0), np.zeros(0), np.zeros(0))
    result = solve(problem, SOLVERS[solver])
    assert result.status == Status.OPTIMAL
    assert_physics(problem, result)
    s = (mass * GRAVITY / (3 * mu)) ** 2
    N = minimize_scalar(
        lambda N: 2 * N + 2 * mu * N / (N * N - s),
        bounds=(np.sqrt(s) * 1.0001, 50),
        method="bounded",
        options={"xatol": 1e-12},
    ).x
    for block in cs.blocks(result.c):
        np.testing.assert_allclose(block, [mass * GRAVITY / 3, 0.0, N], rtol=1e-6, atol=1e-7)


@pytest.mark.parametrize("solver", SOLVERS)
def test_pinch_with_torque_limits_trades_squeeze_for_torque_margin(solver):
    """Joint torque 0.05 c_z against +-L: the optimum minimises the 1D cost with the torque barrier."""
    mass, mu, L = 0.5, 0.5, 0.3
    w = Weights(w_pf=1.0, w_pt=1.0, w_bF=1.0, w_bT=0.05)
    problem = pinch_problem(mass=mass, mu=mu, limit=L, weights=w)
    result = solve(problem, SOLVERS[solver])
    assert result.status == Status.OPTIMAL
    assert_physics(problem, result)
    s = (mass * GRAVITY / (2 * mu)) ** 2

    def phi(N: float) -> float:  # both fingers, both limits of both joints
        tau = 0.05 * N
        return 2 * (2 * N + 2 * mu * N / (N * N - s)) + 2 * (
            2 * L + w.w_bT * 2 * L / (tau + L) + w.w_bT * 2 * L / (L - tau)
        )

    N = minimize_scalar(
        phi, bounds=(np.sqrt(s) * 1.00001, L / 0.05 * 0.99999), method="bounded", options={"xatol": 1e-12}
    ).x
    unlimited = pinch_optimum(mass, mu)
    for block in problem.contacts.blocks(result.c):
        np.testing.assert_allclose(block[2], N, rtol=1e-6)
        assert block[2] < unlimited  # the torque barrier pulls the squeeze down
    assert result.objective == pytest.approx(phi(N), rel=1e-9)
    free = solve(problem.without_torque_limits(), SOLVERS["newton"])
    np.testing.assert_allclose(free.c[2], unlimited, rtol=1e-7)


def test_infeasible_pinch_is_reported_not_invented():
    # the squeeze needs c_z > m g / (2 mu) = 4.9 N, i.e. torque > 0.245 N m, against a 0.2 N m limit
    problem = pinch_problem(mass=0.5, mu=0.5, limit=0.2)
    result = solve(problem)
    assert result.status == Status.INFEASIBLE
    assert np.all(np.isnan(result.c)) and np.all(np.isnan(result.tau))
    assert result.lambda_min < 0
    assert result.limiting.constraints, "the binding torque limits must be named"
    assert reference_margin(problem) < 0


def test_warm_start_reaches_the_same_optimum():
    rng = np.random.default_rng(5)
    problem = random_grasp(rng, 6, "pcwf", N=12)
    cold = solve(problem, SOLVERS["newton"])
    warm = solve(problem, SOLVERS["newton"], c_start=cold.c * (1 + 1e-3 * rng.normal(size=cold.c.size)))
    assert warm.info["initial_point"] == "warm" and warm.iterations_initial == 0
    np.testing.assert_allclose(warm.c, cold.c, rtol=1e-6, atol=1e-9)


# -- properties over random grasps ------------------------------------------------------------------

grasps = st.builds(
    lambda seed, n, model, sparse, limits: (
        seed,
        n,
        model if not (n == 2 and model == "pcwf") else "sfc",
        sparse,
        limits,
    ),
    st.integers(0, 2**31 - 1),
    st.integers(2, 12),
    st.sampled_from(["pcwf", "sfc", "mixed"]),
    st.booleans(),
    st.sampled_from(["none", "random", "tight"]),
)


def make(spec) -> GraspProblem:
    seed, n, model, sparse, limits = spec
    if n == 2:
        model = "sfc"
    return random_grasp(np.random.default_rng(seed), n, model, N=max(2, 3 * n), sparse_J=sparse, limits=limits)


@given(grasps)
def test_newton_optimum_is_physical_and_matches_cvxpy(spec):
    problem = make(spec)
    result = solve(problem, SOLVERS["newton"])
    assert result.status == Status.OPTIMAL, result.message
    assert_physics(problem, result)
    ref, _ = reference_optimum(problem)
    # Phi is minimised over the same set: gfocli may only be (slightly) lower than an inexact reference
    assert result.objective == pytest.approx(ref, rel=1e-6)
    assert result.objective <= ref * (1 + 1e-9)


@settings(max_examples=6)
@given(st.integers(0, 2**31 - 1), st.integers(3, 6), st.booleans(), st.sampled_from(["none", "random"]))
def test_euler_and_dikin_flows_agree(seed, n, sparse, limits):
    """The paper's two step rules reach the same optimum as each other and as Newton.

    PCWF grasps with moderate limits: with SFC (the metric weights torsion by mu_t^2 / 2 ~ 1e-4 m^2) or
    millinewton-metre slack the fixed-metric flow needs more than 20000 iterations (docs/maths.md).
    """
    problem = make((seed, n, "pcwf", sparse, limits))
    a = solve(problem, SOLVERS["euler"])
    b = solve(problem, SOLVERS["dikin"])
    assert a.status == b.status == Status.OPTIMAL
    assert_physics(problem, a)
    assert_physics(problem, b)
    assert a.objective == pytest.approx(b.objective, rel=1e-8)
    newton = solve(problem, SOLVERS["newton"])
    assert a.objective == pytest.approx(newton.objective, rel=1e-8)
    np.testing.assert_allclose(a.c, b.c, rtol=1e-3, atol=1e-4 * np.abs(newton.c).max())


@given(st.integers(0, 2**31 - 1), st.integers(3, 10), st.floats(2.0, 60.0))
def test_infeasible_verdicts_agree_with_an_socp(seed, n, overload):
    """Limits around a feasible point, then the load multiplied: the verdict must match cvxpy's."""
    rng = np.random.default_rng(seed)
    base = random_grasp(rng, n, "pcwf", N=2 * n, limits="random")
    problem = GraspProblem(
        base.contacts,
        base.G,
        base.J,
        base.h_e * overload,
        base.tau_e,
        base.tau_L,
        base.tau_H,
        weights=base.weights,
    )
    margin = reference_margin(problem)
    assume(abs(margin) > 1e-6)
    result = solve(problem, SOLVERS["newton"])
    if margin > 0:
        assert result.status == Status.OPTIMAL
        assert_physics(problem, result)
    else:
        assert result.status == Status.INFEASIBLE
        assert np.all(np.isnan(result.c))
        assert result.lambda_min == pytest.approx(margin, rel=1e-4, abs=1e-7)


@pytest.mark.parametrize("step_rule", ["euler", "dikin"])
@pytest.mark.parametrize("limits", ["none", "random"])
def test_affine_decomposition_flow(step_rule, limits):
    """Eq. (28): iterating on c with Qbar keeps the balance and the limits and approaches the optimum.

    Without torque constraints Qbar is Q and the flow converges. With them, Qbar's direction turns
    orthogonal to the gradient before the optimum (its fixed point is not eq. (23)'s): the flow alone
    (``finish: none``) stops with no descent left, about 1e-7 above the optimal cost, and says so in its
    status; by default Newton finishes the step from there, to the optimum.
    """
    problem = random_grasp(np.random.default_rng(21), 5, "pcwf", N=10, limits=limits)
    best = solve(problem, SOLVERS["newton"]).objective
    for finish in ("none", "newton"):
        settings = SolverSettings(method="gradient-flow", step_rule=step_rule, affine_decomposition=True,
                                  max_iter=20000, finish=finish)
        result = solve(problem, settings)
        assert_physics(problem, result)
        if limits == "none" or finish == "newton":
            assert result.status == Status.OPTIMAL
            assert result.objective == pytest.approx(best, rel=1e-9)
        else:
            assert result.status in (Status.OPTIMAL, Status.MAX_ITERATIONS)
            assert best <= result.objective <= best * (1 + 1e-6)


def test_decomposed_projector_matches_Q_without_torque_limits():
    """With no torque constraint, Qbar is the c-part of Q exactly (both are the M_G projection)."""
    from gfocli.solvers.projection import DecomposedProjector, FlowProjector

    problem = random_grasp(np.random.default_rng(8), 6, "mixed", N=12, limits="none")
    c = solve(problem, SOLVERS["newton"]).c * 1.1
    c = c + np.linalg.pinv(problem.G) @ (problem.h_e - problem.G @ c)
    cost = Cost(problem)
    xi = cost.xi_X(c)
    a = DecomposedProjector(problem, cost).project_xi(xi)
    b = FlowProjector(problem, cost).project_xi(xi)
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12 * np.abs(b).max())


def test_initial_point_flow_reaches_a_strictly_feasible_point_by_itself():
    """Eq. (27), with the tied-block ascent direction, without the exact-margin fallback: it reaches a
    strictly feasible point on the hand-derived grasps and the case studies' first steps, and reports
    an infeasible step as such."""
    from gfocli.build.builder import ProblemBuilder
    from gfocli.scenario import load_scenario
    from gfocli.solvers.initial_point import find_initial_point
    from gfocli.solvers.projection import FlowProjector

    root = Path(__file__).resolve().parents[1] / "scenarios"
    problems = [pinch_problem(), pinch_problem(model="sfc"), pinch_problem(limit=0.3)]
    problems += [ProblemBuilder(load_scenario(root / f"bottle-pouring-{n}.yaml")).problem(0) for n in ("n10", "n6")]
    for problem in problems:
        cost = Cost(problem)
        ip = find_initial_point(problem, cost, FlowProjector(problem, cost), use_margin_fallback=False)
        assert ip.c is not None and ip.method == "flow"
        assert cost.is_interior(ip.c)
        np.testing.assert_allclose(problem.G @ ip.c, problem.h_e, atol=1e-9 * np.abs(problem.h_e).max())
    infeasible = pinch_problem(mass=0.5, mu=0.5, limit=0.2)
    cost = Cost(infeasible)
    ip = find_initial_point(infeasible, cost, FlowProjector(infeasible, cost), use_margin_fallback=False)
    assert ip.c is None and ip.lambda_min < 0


# -- settings: typed and range-checked ---------------------------------------------------------------------
@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"tol": float("inf")}, "tol: expected a finite number > 0"),
        ({"tol": float("nan")}, "tol: expected a finite number"),
        ({"tol": 0.5}, "<= 0.01"),
        ({"warm_start": "false"}, "warm_start: expected true or false, got 'false'"),
        ({"max_iter": 2.5}, "max_iter: expected an integer >= 1"),
        ({"max_iter": None}, "max_iter: expected an integer"),
        ({"method": [1, 2]}, "method: expected one of"),
        ({"hysteresis": 1.0}, "hysteresis: expected a finite number >= 0 and < 1"),
    ],
)
def test_settings_are_typed_and_range_checked(changes, message):
    from gfocli.exceptions import SolverError
    from gfocli.solvers import SolverSettings

    with pytest.raises(SolverError, match=message):
        SolverSettings(**changes)
    if None not in changes.values():  # updated() keeps the value of a None (an option not given)
        with pytest.raises(SolverError, match=message):
            SolverSettings().updated(**changes)


def test_settings_accept_valid_values_and_convert():
    from gfocli.solvers import SolverSettings

    s = SolverSettings(max_iter=100.0, tol=None, sigma_tau=1, split=None)
    assert s.max_iter == 100 and isinstance(s.max_iter, int)
    assert s.sigma_tau == 1.0 and isinstance(s.sigma_tau, float)
    assert s.tolerance == pytest.approx(1e-6 if s.method == "gradient-flow" else 1e-10)


def test_every_setting_is_checked_and_documented():
    from gfocli.solvers import SolverSettings
    from gfocli.solvers.settings import FIELDS

    doc = (Path(__file__).resolve().parents[1] / "docs" / "scenario.md").read_text()
    for name in SolverSettings.keys():
        assert name in FIELDS, f"{name} has no type/range in FIELDS"
        assert f"| `{name}` |" in doc, f"{name} is not in docs/scenario.md's solver table"


# -- the force and torque margins of `gfo check feasibility` -----------------------------------------------
def _reference_load_margins(problem):
    """The two margins written from their definitions (docs/cli-check.md) in cvxpy."""
    import cvxpy as cp
    from reference import _blocks

    from gfocli.analysis.feasibility import torque_scales

    tau = problem.J.T @ (c := cp.Variable(problem.nm)) + problem.tau_e
    resid = cp.hstack([tau - problem.tau_L, problem.tau_H - tau])
    act = np.flatnonzero(problem.active)
    out = []
    for mode in ("force", "torque"):
        t = cp.Variable()
        cons = [problem.G @ c == problem.h_e, t <= 1e4]
        shift = t if mode == "force" else 0
        cons += [cp.norm(cp.hstack(u)) <= z - shift for z, u in _blocks(problem, c)]
        scale = torque_scales(problem)[act]
        cons.append(resid[act] >= (0 if mode == "force" else cp.multiply(scale, t)))
        prob = cp.Problem(cp.Maximize(t), cons)
        prob.solve(solver=cp.CLARABEL)
        out.append(float(t.value) if prob.status == "optimal" else np.nan)
    return out


@pytest.mark.parametrize("seed", range(4))
def test_load_margins_match_their_definitions(seed):
    from gfocli.analysis.feasibility import feasibility_margin, load_margins

    rng = np.random.default_rng(100 + seed)
    problem = random_grasp(rng, n=3 + seed % 2, model="sfc" if seed % 2 else "pcwf", limits="random")
    m = load_margins(problem)
    force, torque = _reference_load_margins(problem)
    assert m.force.margin == pytest.approx(force, rel=1e-5, abs=1e-6)
    assert m.torque.margin == pytest.approx(torque, rel=1e-5, abs=1e-6)
    # feasible (both > 0) exactly when the paper's mixed-unit margin is > 0
    assert m.feasible == (feasibility_margin(problem).margin > 0)
    # binding: most binding first, each with a share of the dual above the tolerance
    for lm in (m.force, m.torque):
        shares = [b.share for b in lm.binding]
        assert shares == sorted(shares, reverse=True) and all(s >= 1e-3 for s in shares)


def test_a_limit_that_touches_the_margin_but_does_not_bind_is_not_listed():
    """The pinch with a third joint of its own whose torque is 0 whatever c: both of its limits sit at
    the same residual in every solution, yet neither stops either margin."""
    from dataclasses import replace

    from gfocli.analysis.feasibility import load_margins

    base = pinch_problem(limit=1.0)
    J = np.hstack([base.J, np.zeros((base.nm, 1))])
    problem = replace(base, J=J, tau_e=np.zeros(3), tau_L=np.array([-1.0, -1.0, -0.5]),
                      tau_H=np.array([1.0, 1.0, 0.5]), active=None, joint_names=("l", "r", "idle"))
    m = load_margins(problem)
    assert m.force.margin == pytest.approx(20.0 - 0.5 * GRAVITY, rel=1e-7)
    assert m.torque.margin == pytest.approx(1.0 - 0.05 * 0.5 * GRAVITY, rel=1e-6)
    for lm in (m.force, m.torque):
        assert {b.constraint for b in lm.binding if b.constraint is not None} == {3, 4}  # the upper limits


def test_a_numerical_failure_after_phase_one_says_how_thin_the_margin_is(monkeypatch):
    """Newton failing numerically from phase I's point (as on a step at the edge of feasibility, a margin
    of 1e-6 N: n10 with a 1.6 kg bottle, steps 838 and 1325) is a numerical-error step whose lambda_min is
    the start's margin and whose message says the step is at the edge."""
    import importlib

    from gfocli.solvers import warmup

    solve_module = importlib.import_module("gfocli.solvers.solve")  # the module (the package exports solve())

    problem = warmup._pinch()
    real = solve_module._optimise

    def failing(problem, settings, cands, ws, st, t0, label, init_iters, init_method):
        result = real(problem, settings, cands, ws, st, t0, label, init_iters, init_method)
        if init_method != "phase-one":
            return result
        return solve_module._failed(problem, Status.NUMERICAL_ERROR, "numerical failure", t0, label)

    monkeypatch.setattr(solve_module, "_optimise", failing)
    r = solve_module.solve(problem, SolverSettings(method="newton"))
    assert r.status == Status.NUMERICAL_ERROR and r.lambda_min > 1e-3
    assert r.message == "numerical failure"  # the pinch's comfortable margin: nothing to add
    from dataclasses import replace

    phase_one = solve_module.phase_one
    monkeypatch.setattr(solve_module, "phase_one", lambda *a, **k: replace(phase_one(*a, **k), lambda_min=1.2e-6))
    r = solve_module.solve(problem, SolverSettings(method="newton"))
    assert r.status == Status.NUMERICAL_ERROR and r.lambda_min == 1.2e-6
    assert r.message.startswith("numerical failure, from a start with lambda_min(P) = 1.2e-06")
    assert "edge of feasibility" in r.message
