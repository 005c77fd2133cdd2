"""Steps in sequence: warm starts, the self-evaluation walk (29)-(33), dynamic constraint selection (VI-B)."""

from __future__ import annotations

import numpy as np
import pytest
from problems import pinch_problem, random_grasp
from test_solvers import assert_physics

from gfocli.model.problem import GraspProblem
from gfocli.model.solve_result import Status
from gfocli.solvers import SequenceSolver, SolverSettings, solve
from gfocli.solvers.self_evaluation import self_evaluate, virtual_problem
from gfocli.solvers.sequence import select_constraints
from gfocli.solvers.solve import warm_solve


def rotating_load(seed: int, n: int = 6, steps: int = 40, degrees: float = 15.0) -> list[GraspProblem]:
    """A grasp whose load turns slowly about the object's x axis, limits fixed (as a bottle poured)."""
    base = random_grasp(np.random.default_rng(seed), n, "pcwf", N=3 * n, limits="random")
    out = []
    for k in range(steps):
        a = np.deg2rad(degrees) * k / (steps - 1)
        R = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
        h = np.concatenate([R @ base.h_e[:3], R @ base.h_e[3:]])
        out.append(GraspProblem(base.contacts, base.G, base.J, h, base.tau_e, base.tau_L, base.tau_H,
                                weights=base.weights))
    return out


def test_select_constraints_reads_sigma_tau_as_documented():
    tau_range = np.array([2.0, 2.0, 2.0, np.inf])
    # residuals [lower; upper]: joint 0 at mid-range, joint 1 near its upper limit, joint 2 near lower
    res = np.array([1.0, 1.9, 0.05, np.inf, 1.0, 0.1, 1.95, np.inf])
    a0 = select_constraints(res, tau_range, 0.0, 0.0, None)
    # sigma 0: the nearer limit of every limited joint (ties go to the lower), none for the free joint
    np.testing.assert_array_equal(a0, [True, False, True, False, False, True, False, False])
    a5 = select_constraints(res, tau_range, 0.5, 0.0, None)
    np.testing.assert_array_equal(a5, [False, False, True, False, False, True, False, False])
    assert not select_constraints(res, tau_range, 1.0, 0.0, None).any()
    # hysteresis: joint 1 moves to p = 0.86 < 0.9 but stays active within the band
    res2 = res.copy()
    res2[5] = 0.14
    kept = select_constraints(res2, tau_range, 0.9, 0.05, a5)
    assert kept[5] and not select_constraints(res2, tau_range, 0.9, 0.0, a5)[5]


@pytest.mark.parametrize("method", ["newton", "gradient-flow"])
def test_warm_and_cold_runs_reach_the_same_optimum(method):
    problems = rotating_load(3, steps=8)
    tol = 1e-9 if method == "gradient-flow" else None  # c to 1e-6 needs the flow at its rounding floor
    warm = SequenceSolver(SolverSettings(method=method, max_iter=20000, tol=tol))
    cold = SolverSettings(method=method, warm_start=False, max_iter=20000, tol=tol)
    for p in problems:
        a = warm.solve(p)
        b = solve(p, cold)
        assert a.status == b.status == Status.OPTIMAL
        assert_physics(p, a)
        assert a.objective == pytest.approx(b.objective, rel=1e-9)
        assert np.linalg.norm(a.c - b.c) <= 1e-6 * np.linalg.norm(b.c)
    assert a.info["initial_point"] == "warm"


@pytest.mark.parametrize("method", ["newton", "gradient-flow"])
def test_the_one_call_warm_step_gives_what_the_full_path_gives(method, monkeypatch):
    """``warm_solve`` (one kernel call from the workspace's history) is a shortcut, not another solver:
    the same steps through the full path give bit-identical wrenches, costs and iteration counts; a
    load the warm start cannot hold (step 7, three times heavier) falls back to the full path."""
    import gfocli.solvers.sequence as sequence

    problems = rotating_load(5, steps=12)
    p7 = problems[7]
    problems[7] = GraspProblem(p7.contacts, p7.G, p7.J, 3.0 * p7.h_e, p7.tau_e, p7.tau_L, p7.tau_H,
                               weights=p7.weights)
    lean = SequenceSolver(SolverSettings(method=method))
    full = SequenceSolver(SolverSettings(method=method))
    full._warm_path = False
    shortcut: list[bool] = []

    def spy(*args, **kwargs):
        r = warm_solve(*args, **kwargs)
        shortcut.append(r is not None)
        return r

    monkeypatch.setattr(sequence, "warm_solve", spy)
    for p in problems:
        a, b = lean.solve(p), full.solve(p)
        assert a.status == b.status
        np.testing.assert_array_equal(a.c, b.c)
        np.testing.assert_array_equal(a.tau_R, b.tau_R)
        assert (a.objective, a.iterations, a.iterations_initial) == (b.objective, b.iterations,
                                                                      b.iterations_initial)
        assert a.info["initial_point"] == b.info["initial_point"]
        np.testing.assert_array_equal(lean.workspace.nu, full.workspace.nu)
    # the first step has no history (nor a structure): the shortcut is not tried; step 7 and the step
    # after it (from a far optimum) may fall back
    assert len(shortcut) == len(problems) - 1 and sum(shortcut) >= len(problems) - 3
    assert not shortcut[7 - 1], "step 7 was expected to need the full path"


def test_the_warm_step_without_type_dispatch_gives_what_numba_dispatch_gives(monkeypatch):
    """After its first call the warm step's machine code is called directly (``kernels.compiled_for``):
    the same steps through numba's own dispatch give bit-identical results, also for problems made from
    Fortran-ordered and strided arrays (which every problem stores C-contiguous)."""
    import importlib

    from gfocli.solvers import kernels

    solve_module = importlib.import_module("gfocli.solvers.solve")  # the module, not the function

    monkeypatch.setattr(solve_module, "WARM_STEP", solve_module.WarmStepCall())  # as in a new process
    problems = rotating_load(3, steps=8)
    odd = [GraspProblem(p.contacts, np.asfortranarray(p.G), np.asfortranarray(p.J), p.h_e[::-1][::-1],
                        p.tau_e, p.tau_L, p.tau_H, weights=p.weights) for p in problems]
    direct, dispatched = SequenceSolver(SolverSettings()), SequenceSolver(SolverSettings())
    direct.solve(problems[0]), dispatched.solve(problems[0])
    direct.solve(problems[1])  # its first warm step: through the dispatcher, then the machine code kept
    entry = solve_module.WARM_STEP.call
    assert entry is not None and entry is not kernels.warm_step
    dispatched.solve(problems[1])
    for k in range(2, len(problems)):
        solve_module.WARM_STEP.call = entry
        a = direct.solve(odd[k])
        solve_module.WARM_STEP.call = kernels.warm_step
        b = dispatched.solve(problems[k])
        assert a.info["initial_point"] == b.info["initial_point"] == "warm"
        np.testing.assert_array_equal(a.c, b.c)
        np.testing.assert_array_equal(a.tau_R, b.tau_R)
        assert (a.objective, a.iterations, a.kkt_residual) == (b.objective, b.iterations, b.kkt_residual)
        assert_physics(odd[k], a)


def test_a_reused_solver_follows_a_change_of_friction_and_weights():
    """The same shapes with another friction coefficient or other weights are another problem: a solver
    that saw the first must give what a fresh solver gives for the second (the structure it keeps holds
    mu and the weights, and is not reused for other contacts or weights)."""
    from dataclasses import replace

    base = rotating_load(9, steps=2)[1]
    other_mu = replace(base, contacts=replace(base.contacts, mu=1.3 * base.contacts.mu))
    other_w = replace(base, weights=replace(base.weights, w_bF=3.0))
    for second in (other_mu, other_w):
        reused = SequenceSolver(SolverSettings())
        reused.solve(base)
        a = reused.solve(second)
        b = SequenceSolver(SolverSettings()).solve(second)
        assert a.status == b.status == Status.OPTIMAL
        assert_physics(second, a)
        assert a.objective == pytest.approx(b.objective, rel=1e-12)
        assert a.objective != pytest.approx(reused.solve(base).objective, rel=1e-6)


@pytest.mark.parametrize("sigma", [0.0, 0.5, 0.8])
def test_sigma_tau_with_resolve_never_leaves_a_violation(sigma):
    problems = rotating_load(5, steps=30, degrees=40.0)
    seq = SequenceSolver(SolverSettings(method="newton", sigma_tau=sigma))
    full = SolverSettings(method="newton")
    for k, p in enumerate(problems):
        r = seq.solve(p)
        if k == 0:
            assert r.n_active == p.n_active  # the first step has every constraint
        assert r.status == Status.OPTIMAL
        assert np.all(r.tau_R > 0), "a limit is violated in the results"
        np.testing.assert_allclose(p.G @ r.c, p.h_e, atol=1e-9 * np.abs(p.h_e).max())
        assert r.n_active <= p.n_active
        # fewer barriers: the optimum of the reduced problem, not worse in the pressure it applies
        assert r.objective < np.inf and solve(p, full).ok


def test_raw_selection_can_violate_a_deactivated_limit_and_resolve_catches_it():
    """sigma_tau = 1 deactivates every limit not yet reached: the paper's raw behaviour can violate."""
    problems = rotating_load(5, steps=30, degrees=40.0)
    raw = SequenceSolver(SolverSettings(method="newton", sigma_tau=1.0, resolve_violations=False))
    fixed = SequenceSolver(SolverSettings(method="newton", sigma_tau=1.0))
    raw_violations = sum(int(np.any(raw.solve(p).tau_R <= 0)) for p in problems)
    results = [fixed.solve(p) for p in problems]
    assert raw_violations > 0
    assert all(np.all(r.tau_R > 0) for r in results)
    assert sum(r.info["resolves"] for r in results) > 0


@pytest.mark.parametrize("method", ["newton", "gradient-flow"])
def test_self_evaluation_walks_to_a_heavier_load(method):
    """The pinch's optimum at 0.5 kg leaves the friction cone at 0.8 kg: the gamma walk of (29)-(33)."""
    light, heavy = pinch_problem(mass=0.5), pinch_problem(mass=0.8)
    c_light = solve(light, SolverSettings(method="newton")).c
    moved = c_light + np.linalg.pinv(heavy.G) @ (heavy.h_e - heavy.G @ c_light)
    assert not np.all(moved[[2, 5]] > np.abs(moved[[0, 3]]) / 0.5)  # not strictly feasible
    se = self_evaluate(heavy, light, c_light, method=method)
    assert se.c is not None and se.gammas[-1] == 1.0
    assert all(b > a for a, b in zip(se.gammas, se.gammas[1:], strict=False))
    r = solve(heavy, SolverSettings(method=method), c_start=c_light, previous=(light, c_light))
    # the walk is the paper's, for its flow; Newton goes straight to the exact phase I
    assert r.info["initial_point"] == ("self-evaluation" if method == "gradient-flow" else "phase-one") and r.ok
    np.testing.assert_allclose(r.c, solve(heavy, SolverSettings(method="newton")).c, rtol=1e-6, atol=1e-9)
    mid = virtual_problem(light, heavy, 0.5)
    np.testing.assert_allclose(mid.h_e, 0.5 * (light.h_e + heavy.h_e))
