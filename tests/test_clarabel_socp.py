"""The Clarabel reference solver: the SOCP form of eq. (18), its optimum against cvxpy's formulation and
gfocli's Newton solver, infeasible steps, the mapping of Clarabel's statuses, and ``--solver clarabel``."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import h5py
import numpy as np
import pytest
from click.testing import CliRunner
from problems import pinch_problem, random_grasp, two_hand_box
from reference import reference_optimum

from gfocli.analysis.feasibility import feasibility_margin
from gfocli.cli import cli
from gfocli.model.contacts import pauli
from gfocli.model.cost import Cost
from gfocli.model.solve_result import Status
from gfocli.solvers import SequenceSolver, SolverSettings, solve
from gfocli.solvers.clarabel_socp import socp_data, solve_clarabel
from gfocli.solvers.settings import DEFAULT_TOL

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


def assert_physical(problem, r) -> None:
    """Balance, strict cones and strict active limits, finite cost equal to Phi(c)."""
    cost = Cost(problem)
    assert np.linalg.norm(problem.G @ r.c - problem.h_e) < 1e-9 * max(1.0, np.linalg.norm(problem.h_e))
    assert cost.is_interior(r.c)
    assert r.objective == pytest.approx(cost.value(r.c), rel=1e-14)
    np.testing.assert_allclose(r.tau, problem.torque(r.c))


# -- the formulation ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("model", ["pcwf", "sfc", "mixed"])
def test_socp_is_eq18_on_its_tight_points(model: str) -> None:
    """At x = (c, h, 1/h, 1/t), h = z - |u|^2/z: every cone holds with equality where it should, the
    balance rows vanish, and the SOCP's cost plus w_pt . r0 is Phi(c) of eq. (18)."""
    rng = np.random.default_rng(3)
    problem = random_grasp(rng, 5, model=model, N=10, limits="random")
    cost = Cost(problem)
    c = feasibility_margin(problem).c  # strictly feasible, balanced
    p, t = cost.split(c)
    z, u2 = p[:, 0], np.einsum("ij,ij->i", p[:, 1:], p[:, 1:])
    h = z - u2 / z
    x = np.concatenate([c, h, 1.0 / h, 1.0 / t])
    A, b, q, cones = socp_data(problem, cost)
    assert A.shape == (b.size, x.size) and sum(d for _, d in cones) == b.size
    s = b - A @ x
    blocks = np.split(s, np.cumsum([d for _, d in cones])[:-1])
    assert cones[0] == ("zero", 6)
    np.testing.assert_allclose(blocks[0], 0.0, atol=1e-12)
    n = problem.n
    for k, (kind, _) in enumerate(cones[1:], start=1):
        v = blocks[k]
        assert kind == "soc"
        assert v[0] > 0
        # tight: ||v[1:]|| = v[0] (the boundary of the cone) for every cone at this point
        assert np.linalg.norm(v[1:]) == pytest.approx(v[0], rel=1e-10)
    first = blocks[1 : 1 + n]
    np.testing.assert_allclose([v[1] for v in first], h, rtol=1e-14)  # second entry is h
    assert q @ x + cost.w_pt @ cost.r0 == pytest.approx(cost.value(c), rel=1e-12)
    # the barrier of each block is 2 w r = w tr F^-1
    np.testing.assert_allclose(2.0 / h, 2.0 * z / pauli.det(p), rtol=1e-12)


# -- the optimum -------------------------------------------------------------------------------------------
@pytest.mark.parametrize("model", ["pcwf", "sfc"])
@pytest.mark.parametrize("limits", ["none", "random"])
@pytest.mark.parametrize("seed", [0, 1])
def test_same_optimum_as_cvxpy(model: str, limits: str, seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    problem = random_grasp(rng, 4 + 2 * seed, model=model, N=12, limits=limits)
    r = solve_clarabel(problem)
    assert r.status == Status.OPTIMAL, r.message
    assert r.solver == "clarabel" and r.iterations > 0
    assert_physical(problem, r)
    ref, _ = reference_optimum(problem)
    assert abs(r.objective - ref) <= 1e-8 * abs(ref)
    newton = solve(problem, SolverSettings(method="newton"))
    assert abs(r.objective - newton.objective) <= 1e-8 * abs(newton.objective)
    assert r.kkt_residual < 1e-4  # the projected gradient: ~ sqrt of Clarabel's gap tolerance
    assert np.isfinite(r.info["clarabel_solve_time"]) and r.info["clarabel_status"] in ("Solved", "AlmostSolved")


@pytest.mark.parametrize("model", ["pcwf", "sfc", "mixed"])
def test_tight_limits_are_solved_to_the_tolerance(model: str) -> None:
    """Torque residuals of 1e-4 N m: the scaled torque cones keep Clarabel at "Solved" (unscaled it
    stopped "AlmostSolved" with cost gaps up to 5e-7)."""
    rng = np.random.default_rng(0)
    for _ in range(3):
        problem = random_grasp(rng, 6, model=model, N=12, limits="tight")
        r = solve_clarabel(problem)
        assert r.status == Status.OPTIMAL and r.info["clarabel_status"] == "Solved"
        assert_physical(problem, r)
        newton = solve(problem, SolverSettings(method="newton"))
        assert abs(r.objective - newton.objective) <= 1e-9 * abs(newton.objective)


def test_pinch_optimum_in_closed_form() -> None:
    from problems import pinch_optimum

    problem = pinch_problem(mass=0.5, mu=0.5)
    r = solve_clarabel(problem)
    assert r.status == Status.OPTIMAL
    # an interior-point optimum at a gap tolerance of 1e-10: the cost to ~1e-10, the forces to ~ its root
    assert r.c[2] == pytest.approx(pinch_optimum(0.5, 0.5), rel=1e-5)
    assert r.c[5] == pytest.approx(r.c[2], rel=1e-8)
    assert r.objective == pytest.approx(solve(problem, SolverSettings(method="newton")).objective, rel=1e-10)


# -- infeasible steps and statuses -------------------------------------------------------------------------
@pytest.mark.parametrize(
    "problem",
    [pinch_problem(limit=0.2), pinch_problem("sfc", limit=0.2), replace(two_hand_box(), h_e=30 * two_hand_box().h_e)],
    ids=["pinch-pcwf", "pinch-sfc", "box-overloaded"],
)
def test_infeasible_step_has_nan_forces_and_the_margin(problem) -> None:
    r = solve_clarabel(problem)
    assert r.status == Status.INFEASIBLE
    assert np.all(np.isnan(r.c)) and np.all(np.isnan(r.tau)) and np.isnan(r.objective)
    assert not r.feasible
    margin = feasibility_margin(problem)
    assert r.lambda_min == pytest.approx(margin.margin, rel=1e-9) and r.lambda_min < 0
    assert r.limiting == margin.limiting and r.limiting.contacts


def _is_margin(q: np.ndarray) -> bool:
    """The margin problem of :func:`feasibility_margin`: maximise t, the last variable."""
    return bool(q[-1] == -1.0 and not np.any(q[:-1]))


class _FakeStatus:
    def __init__(self, name: str):
        self.name = name

    def __str__(self) -> str:
        return self.name


class _FakeSolution:
    def __init__(self, status: str, x: np.ndarray):
        self.status, self.x, self.iterations, self.solve_time = _FakeStatus(status), x, 7, 1e-4


def _fake_clarabel(monkeypatch, status: str, x: np.ndarray | None = None, raises: bool = False) -> None:
    """Clarabel returns ``status`` and ``x`` for the SOCP of eq. (18); the margin problem (one variable
    more than c) is still solved by the real Clarabel."""
    import clarabel

    real = clarabel.DefaultSolver

    class FakeSolver:
        def __init__(self, P, q, A, b, cones, settings):
            self.real = real(P, q, A, b, cones, settings) if _is_margin(q) else None
            if self.real is None and raises:
                raise RuntimeError("factorisation failed")
            self.n = q.size

        def solve(self):
            if self.real is not None:
                return self.real.solve()
            return _FakeSolution(status, np.zeros(self.n) if x is None else x)

    monkeypatch.setattr(clarabel, "DefaultSolver", FakeSolver)


@pytest.fixture(scope="module")
def box_and_optimum():
    problem = two_hand_box()
    A, b, q, _ = socp_data(problem)
    r = solve_clarabel(problem)
    assert r.status == Status.OPTIMAL
    x = np.zeros(q.size)
    x[: problem.nm] = r.c
    return problem, x, r


@pytest.mark.parametrize(
    ("status", "good_point", "expected", "has_forces"),
    [
        ("Solved", True, Status.OPTIMAL, True),
        ("AlmostSolved", True, Status.OPTIMAL, True),
        ("AlmostSolved", False, Status.MAX_ITERATIONS, False),
        ("MaxIterations", True, Status.MAX_ITERATIONS, True),
        ("MaxTime", False, Status.MAX_ITERATIONS, False),
        ("Solved", False, Status.NUMERICAL_ERROR, False),
        ("NumericalError", True, Status.NUMERICAL_ERROR, False),
        ("InsufficientProgress", True, Status.NUMERICAL_ERROR, False),
        ("DualInfeasible", True, Status.NUMERICAL_ERROR, False),
        ("AlmostPrimalInfeasible", True, Status.NUMERICAL_ERROR, False),  # the margin says feasible
    ],
)
def test_status_mapping(monkeypatch, box_and_optimum, status, good_point, expected, has_forces) -> None:
    problem, x, _ = box_and_optimum
    point = x if good_point else np.zeros_like(x)  # c = 0 is not balanced (the box has weight)
    _fake_clarabel(monkeypatch, status, point)
    r = solve_clarabel(problem)
    assert r.status == expected, r.message
    assert r.info["clarabel_status"] == status
    if has_forces:
        assert_physical(problem, r)
    else:
        assert np.all(np.isnan(r.c)) and np.isnan(r.objective)


def test_point_outside_the_cones_is_never_optimal(monkeypatch, box_and_optimum) -> None:
    problem, x, _ = box_and_optimum
    cost = Cost(problem)
    # balanced but outside the cones: the optimum plus a large internal (null-space) squeeze in reverse
    null = np.linalg.svd(problem.G)[2][6:].T
    bad = x.copy()
    for k in range(null.shape[1]):
        bad[: problem.nm] = x[: problem.nm] + 50.0 * null[:, k]
        if not cost.is_interior(bad[: problem.nm]):
            break
    assert not cost.is_interior(bad[: problem.nm])
    _fake_clarabel(monkeypatch, "Solved", bad)
    r = solve_clarabel(problem)
    assert r.status == Status.NUMERICAL_ERROR and "strictly feasible" in r.message
    assert np.all(np.isnan(r.c))


def test_clarabel_exception_is_a_numerical_error(monkeypatch) -> None:
    _fake_clarabel(monkeypatch, "Solved", raises=True)
    r = solve_clarabel(two_hand_box())
    assert r.status == Status.NUMERICAL_ERROR and "factorisation failed" in r.message
    assert np.all(np.isnan(r.c))


# -- through solve(), SequenceSolver and the CLI -----------------------------------------------------------
def test_solve_dispatches_and_ignores_warm_starts() -> None:
    settings = SolverSettings(method="clarabel")
    assert settings.tolerance == DEFAULT_TOL["clarabel"] == 1e-10
    problems = [two_hand_box(load_angle=a) for a in np.linspace(0.0, 0.3, 4)]
    seq = SequenceSolver(settings)
    results = [seq.solve(p) for p in problems]
    for p, r in zip(problems, results, strict=True):
        assert r.status == Status.OPTIMAL and r.solver == "clarabel"
        assert_physical(p, r)
        assert r.objective == pytest.approx(solve(p, SolverSettings(method="newton")).objective, rel=1e-8)
    # a warm start candidate changes nothing: Clarabel starts itself
    again = solve(problems[-1], settings, c_start=results[-2].c)
    np.testing.assert_allclose(again.c, results[-1].c, rtol=0, atol=1e-12)


def test_run_clarabel_on_the_n6_case_study(tmp_path: Path) -> None:
    out = tmp_path / "n6.h5"
    res = CliRunner().invoke(
        cli, ["run", str(SCENARIOS / "bottle-pouring-n6.yaml"), "--solver", "clarabel", "--steps", "5", "-o", str(out)]
    )
    assert res.exit_code == 0, res.output
    with h5py.File(out, "r") as f:
        assert f.attrs["solver"] == "clarabel"
        assert int(f.attrs["steps_done"]) == 5
        assert np.all(f["solver/status"][:5] == Status.OPTIMAL)
        c = f["contact/wrench"][:5].reshape(5, -1)
        G, h_e = f["problem/grasp_matrix"][:5], f["problem/wrench"][:5]
        assert np.max(np.abs(np.einsum("kij,kj->ki", G, c) - h_e)) < 1e-8
        assert np.all(f["joint/residual"][:5] > 0)
        assert np.all(f["solver/lambda_min"][:5] > 0)
    assert "5 optimal" in res.output
