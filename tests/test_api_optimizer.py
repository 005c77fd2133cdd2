"""The online API (``gfocli.GraspOptimizer``): physics, warm start, reset, infeasible steps, one-line errors,
and the same answers as the per-step path of ``gfo run`` (:class:`SequenceSolver`)."""

from __future__ import annotations

import numpy as np
import pytest
from problems import pinch_optimum, pinch_problem
from test_sequence import rotating_load
from test_solvers import assert_physics

import gfocli
from gfocli.exceptions import GfoError, ProblemError, SolverError
from gfocli.model.problem import GraspProblem
from gfocli.solvers import SequenceSolver, SolverSettings


def _optimizer(p: GraspProblem, **kw) -> gfocli.GraspOptimizer:
    return gfocli.GraspOptimizer(p.contacts, p.tau_L, p.tau_H, weights=p.weights, **kw)


def _arrays(p: GraspProblem) -> tuple[np.ndarray, ...]:
    return np.array(p.G), np.array(p.J), np.array(p.h_e), np.array(p.tau_e)


def test_the_public_names_are_exported_lazily():
    for name in ("GraspOptimizer", "Solution", "problem_from_scenario", "ScenarioProblems", "ContactSet",
                 "Weights", "GraspProblem", "SolverSettings", "open_results"):
        assert name in gfocli.__all__
        assert getattr(gfocli, name) is not None
    with pytest.raises(AttributeError):
        gfocli.NotAName  # noqa: B018


@pytest.mark.parametrize("model", ["pcwf", "sfc"])
def test_a_pinch_from_arrays_has_the_symmetric_optimum(model):
    mass, mu = 0.5, 0.5
    p = pinch_problem(model, mass=mass, mu=mu)  # unlimited joints: the optimum of the cone barriers alone
    sol = _optimizer(p).solve(*_arrays(p))
    assert sol.ok and sol.status == "optimal" and sol.status_code == 0
    assert_physics(p, sol.result)
    N = pinch_optimum(mass, mu)
    for name, block in sol.by_contact().items():
        assert name in ("left_tip", "right_tip")
        np.testing.assert_allclose(block[:3], [mass * 9.81 / 2, 0.0, N], rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(sol.torques, p.J.T @ sol.forces + p.tau_e, atol=1e-12)
    assert np.isposinf(sol.residuals).all()  # no limits: infinite residuals
    assert np.isnan(sol.margin) and sol.binding == "nothing"


def test_contacts_as_mappings_are_the_contact_set():
    p = pinch_problem(mass=0.5, limit=1.0)
    spec = [{"model": "pcwf", "mu": 0.5, "name": "left_tip"}, {"model": "pcwf", "mu": 0.5, "name": "right_tip"}]
    a = gfocli.GraspOptimizer(spec, p.tau_L, p.tau_H, weights={"w_bT": 0.01}).solve(*_arrays(p))
    b = _optimizer(p).solve(*_arrays(p))
    np.testing.assert_allclose(a.forces, b.forces, rtol=1e-12)


def test_every_call_gives_what_the_sequence_solver_gives():
    steps = rotating_load(3, n=6, steps=25)
    opt = _optimizer(steps[0])
    seq = SequenceSolver(SolverSettings())
    for p in steps:
        sol = opt.solve(*_arrays(p))
        ref = seq.solve(p)
        assert sol.status_code == int(ref.status)
        np.testing.assert_allclose(sol.forces, ref.c, rtol=1e-12, atol=0)
        assert sol.objective == pytest.approx(ref.objective, rel=1e-12)
        assert_physics(p, sol.result)


def test_calls_are_warm_started_and_reset_forgets():
    steps = rotating_load(4, n=6, steps=6)
    opt = _optimizer(steps[0])
    first = opt.solve(*_arrays(steps[0]))
    assert first.result.info["initial_point"] != "warm"
    later = [opt.solve(*_arrays(p)) for p in steps[1:]]
    assert all(s.result.info["initial_point"] == "warm" for s in later)
    assert max(s.iterations for s in later) < first.iterations  # from the last optimum: a few Newton steps
    opt.reset()
    again = opt.solve(*_arrays(steps[3]))
    assert again.result.info["initial_point"] != "warm"
    fresh = _optimizer(steps[0]).solve(*_arrays(steps[3]))
    np.testing.assert_allclose(again.forces, fresh.forces, rtol=1e-9)
    np.testing.assert_allclose(again.forces, later[2].forces, rtol=1e-8)  # the same optimum, either start


def test_an_infeasible_step_is_a_status_with_its_margin_and_the_next_call_recovers():
    ok = pinch_problem(mass=0.5, mu=0.5, limit=0.5)
    heavy = pinch_problem(mass=50.0, mu=0.5, limit=0.5)  # the fingers cannot squeeze hard enough
    opt = _optimizer(ok)
    assert opt.solve(*_arrays(ok)).ok
    sol = opt.solve(*_arrays(heavy))
    assert sol.status == "infeasible" and sol.status_code == 2 and not sol.ok
    assert sol.margin <= 0 and np.isfinite(sol.margin)
    assert np.isnan(sol.forces).all() and np.isnan(sol.torques).all() and np.isnan(sol.objective)
    assert "limit" in sol.binding or "contact" in sol.binding
    assert "infeasible" in repr(sol) and "margin=" in repr(sol)
    back = opt.solve(*_arrays(ok))
    assert back.ok
    assert_physics(ok, back.result)


def test_per_call_limits_are_used_and_validated_when_they_change():
    p = pinch_problem(mass=0.5, mu=0.5, limit=1.0)
    opt = gfocli.GraspOptimizer(p.contacts, weights=p.weights)
    with pytest.raises(ProblemError, match="no torque limits"):
        opt.solve(*_arrays(p))
    a = opt.solve(*_arrays(p), np.full(2, -1.0), np.full(2, 1.0))
    template = opt._template
    b = opt.solve(*_arrays(p), [-1.0, -1.0], [1.0, 1.0])  # equal by value: the same structure
    assert opt._template is template
    np.testing.assert_allclose(a.forces, b.forces, rtol=1e-12, atol=1e-12)
    # a tight upper limit on joint 0: its normal force is capped at 0.1 / 0.05 = 2 N, which the
    # optimum's squeeze exceeds: infeasible with the weight needing mu * 2 c_z >= m g
    tight = opt.solve(*_arrays(p), [-1.0, -1.0], [0.1, 1.0])
    assert opt._template is not template
    ref = SequenceSolver(SolverSettings()).solve(
        GraspProblem(p.contacts, p.G, p.J, p.h_e, p.tau_e, [-1.0, -1.0], [0.1, 1.0], weights=p.weights))
    assert tight.status_code == int(ref.status)
    with pytest.raises(ProblemError, match=r"joint 1: lower torque limit 2.0 is not below the upper 1.0"):
        opt.solve(*_arrays(p), [-1.0, 2.0], [1.0, 1.0])


def test_lists_are_accepted_and_the_callers_arrays_are_not_kept():
    steps = rotating_load(5, n=6, steps=4)
    opt = _optimizer(steps[0])
    opt.solve(*_arrays(steps[0]))
    G, J, h, t = _arrays(steps[1])
    sol = opt.solve(G.tolist(), J, h.tolist(), t)
    ref = _optimizer(steps[0])
    ref.solve(*_arrays(steps[0]))
    np.testing.assert_allclose(sol.forces, ref.solve(*_arrays(steps[1])).forces, rtol=1e-12)
    forces = sol.forces.copy()
    h[:] = 1e3  # the caller reuses its buffers: the solution and the next step do not see it
    np.testing.assert_array_equal(sol.forces, forces)
    nxt = opt.solve(*_arrays(steps[2]))
    assert nxt.ok
    assert_physics(steps[2], nxt.result)


def _bad_calls(p: GraspProblem):
    G, J, h, t = _arrays(p)
    nan_h = h.copy()
    nan_h[2] = np.nan
    inf_J = J.copy()
    inf_J[1, 0] = np.inf
    obj_J = J.astype(object)
    obj_J[0, 1] = "x"
    return {
        "G of another contact count": ((G[:, :3], J, h, t), r"G has shape \(6, 3\), expected \(6, 6\)"),
        "J of another joint count": ((G, J[:, :1], h, t), r"J has shape \(6, 1\), expected \(6, 2\)"),
        "h_e with NaN": ((G, J, nan_h, t), r"h_e has 1 non-finite entries \(h_e\[2\] = nan\)"),
        "J with inf": ((G, inf_J, h, t), r"J has 1 non-finite entries \(J\[1, 0\] = inf\)"),
        "tau_e too long": ((G, J, h, np.zeros(3)), r"tau_e has shape \(3,\), expected \(2,\)"),
        "words": ((G, J, ["a"] * 6, t), r"h_e: expected an array of numbers"),
        "an array of strings": ((G, J, np.array(["a"] * 6), t), r"h_e: expected an array of numbers"),
        "an array of objects": ((G, obj_J, h, t), r"J: expected an array of numbers"),
        "complex G": ((G + 1j, J, h, t), r"G is complex; expected real numbers"),
        "complex tau_e": ((G, J, h, t.astype(complex)), r"tau_e is complex; expected real numbers"),
    }


@pytest.mark.parametrize("case", list(_bad_calls(pinch_problem())))
@pytest.mark.parametrize("when", ["first call", "later call"])
def test_bad_inputs_are_one_line_problem_errors(case, when):
    p = pinch_problem(mass=0.5, limit=1.0)
    opt = _optimizer(p)
    if when == "later call":
        assert opt.solve(*_arrays(p)).ok
    args, message = _bad_calls(p)[case]
    with pytest.raises(ProblemError, match=message) as info:
        opt.solve(*args)
    text = str(info.value)
    assert "\n" not in text and text.startswith("GraspOptimizer")
    assert opt.solve(*_arrays(p)).ok  # the optimiser is still usable


@pytest.mark.parametrize("kwargs, error, message", [
    ({"tau_lower": [1.0, 1.0], "tau_upper": [0.5, 0.5]}, ProblemError, "joint 0: lower torque limit 1.0 is not below"),
    ({"tau_lower": [np.nan, 0.0], "tau_upper": [1.0, 1.0]}, ProblemError, "tau_lower has NaN entries"),
    ({"tau_lower": [-1.0, -1.0]}, ProblemError, "give both tau_lower and tau_upper"),
    ({"tau_lower": [-1.0] * 3, "tau_upper": [1.0] * 3}, ProblemError,
     r"J has shape \(6, 2\), expected \(6, 3\) for these 2 contacts and 3 torque limits"),
    ({"method": "simplex"}, SolverError, "method: expected one of gradient-flow, newton, clarabel"),
    ({"tol": -1.0}, SolverError, "tol: expected a finite number > 0"),
    ({"tolerance": 1e-9}, SolverError, "unknown solver setting 'tolerance'"),
    ({"split": "weighted"}, SolverError, "split: the online API solves the whole grasp"),
    ({"weights": {"w_bT": -1.0}}, ProblemError, "weight w_bT must be finite and > 0"),
    ({"weights": {"w_pf": [1.0, 1.0, 1.0]}}, ProblemError, r"weights.w_pf: expected one value or 2"),
    ({"weights": {"w_x": 1.0}}, ProblemError, "unknown weight 'w_x'"),
    ({"joint_names": ("a",)}, ProblemError, "1 joint names for the 2 columns of J"),
])
def test_bad_structures_are_one_line_errors(kwargs, error, message):
    p = pinch_problem(mass=0.5, limit=1.0)
    args = {"tau_lower": p.tau_L, "tau_upper": p.tau_H, **kwargs}
    if set(kwargs) == {"tau_lower"}:  # a lower limit alone
        args.pop("tau_upper")
    with pytest.raises(error, match=message) as info:
        opt = gfocli.GraspOptimizer(p.contacts, **args)
        opt.solve(*_arrays(p))
    assert isinstance(info.value, GfoError) and "\n" not in str(info.value)


def test_bad_contacts_are_one_line_errors():
    with pytest.raises(ProblemError, match=r"contacts\[1\]: expected a mapping with mu"):
        gfocli.GraspOptimizer([{"mu": 0.5}, {"model": "pcwf"}], 0.0, 1.0)
    with pytest.raises(ProblemError, match="unknown contact model 'hard'"):
        gfocli.GraspOptimizer([{"mu": 0.5, "model": "hard"}], 0.0, 1.0)
    with pytest.raises(ProblemError, match="expected a ContactSet or a non-empty list"):
        gfocli.GraspOptimizer([], 0.0, 1.0)


def test_a_problem_is_solved_whole_and_must_have_these_contacts():
    steps = rotating_load(6, n=6, steps=5)
    opt = _optimizer(steps[0])
    seq = SequenceSolver(SolverSettings())
    for p in steps:
        np.testing.assert_allclose(opt.solve(p).forces, seq.solve(p).c, rtol=1e-12)
    other = pinch_problem()
    with pytest.raises(ProblemError, match="the problem has 2 contacts .* expected this optimizer's 6"):
        opt.solve(other)
    with pytest.raises(ProblemError, match="a GraspProblem is solved alone"):
        opt.solve(steps[0], steps[0].J)


def test_the_paper_flow_through_the_api_is_the_flow_of_the_sequence_solver():
    steps = rotating_load(7, n=6, steps=8)
    opt = _optimizer(steps[0], method="gradient-flow")
    seq = SequenceSolver(SolverSettings(method="gradient-flow"))
    for p in steps:
        sol, ref = opt.solve(*_arrays(p)), seq.solve(p)
        assert sol.status_code == int(ref.status)
        np.testing.assert_allclose(sol.forces, ref.c, rtol=1e-12)


def test_warm_up_loads_the_kernels_and_leaves_the_warm_start_alone():
    steps = rotating_load(8, n=6, steps=30)  # 0.5 deg a step: every warm start is strictly feasible
    opt = _optimizer(steps[0])
    opt.warm_up()
    assert opt.solve(*_arrays(steps[0])).result.info["initial_point"] != "warm"  # still a cold first call
    assert opt.solve(*_arrays(steps[1])).result.info["initial_point"] == "warm"
    opt.warm_up()
    assert opt.solve(*_arrays(steps[2])).result.info["initial_point"] == "warm"


def test_the_callers_arrays_stay_writable():
    p = pinch_problem(mass=0.5, limit=1.0)
    opt = _optimizer(p)
    for _ in range(2):  # the first call (the structure's template) and a later one
        arrays = _arrays(p)
        assert opt.solve(*arrays).ok
        assert all(a.flags.writeable for a in arrays)


@pytest.mark.parametrize("bad, message", [
    (([1.0, 1.0], [0.5, 0.5]), "joint 0: lower torque limit 1.0 is not below"),
    (([-1.0] * 3, [1.0] * 3), r"tau_lower has 3 entries, expected 2 \(one per column of J"),
    (([-1.0, -1.0], [1.0] * 3), r"tau_upper has 3 entries, expected 2 \(one per column of J"),
])
def test_bad_per_call_limits_are_not_kept(bad, message):
    p = pinch_problem(mass=0.5, limit=1.0)
    opt = _optimizer(p)
    first = opt.solve(*_arrays(p))
    assert first.ok
    with pytest.raises(ProblemError, match=message) as info:
        opt.solve(*_arrays(p), *bad)
    assert "\n" not in str(info.value)
    again = opt.solve(*_arrays(p))  # the bad limits were refused, not kept
    assert again.ok and again.objective == pytest.approx(first.objective, rel=1e-9)
    assert opt.N == 2


def test_a_call_without_limits_uses_the_constructors():
    p = pinch_problem(mass=0.5, limit=1.0)
    opt = _optimizer(p)
    a = opt.solve(*_arrays(p))
    b = opt.solve(*_arrays(p), [-0.9, -0.9], [0.9, 0.9])  # this call's own, tighter limits
    assert a.ok and b.ok and b.objective != pytest.approx(a.objective, rel=1e-6)
    again = opt.solve(*_arrays(p))
    assert again.objective == pytest.approx(a.objective, rel=1e-9)
    np.testing.assert_allclose(opt._template.tau_H, p.tau_H)


def test_without_constructor_limits_every_call_gives_them():
    p = pinch_problem(mass=0.5, limit=1.0)
    opt = gfocli.GraspOptimizer(p.contacts, weights=p.weights)
    assert opt.solve(*_arrays(p), p.tau_L, p.tau_H).ok
    with pytest.raises(ProblemError, match="no torque limits: pass tau_lower and tau_upper"):
        opt.solve(*_arrays(p))


def test_the_solutions_arrays_are_read_only():
    p = pinch_problem(mass=0.5, limit=1.0)
    opt = _optimizer(p)
    for _ in range(2):
        sol = opt.solve(*_arrays(p))
        for name in ("forces", "torques", "residuals"):
            a = getattr(sol, name)
            with pytest.raises(ValueError, match="read-only"):
                a[0] = 1e9
            b = a.copy()
            b[0] = 1.0  # a copy is the caller's
        assert all(v.flags.writeable for v in sol.by_contact().values())
