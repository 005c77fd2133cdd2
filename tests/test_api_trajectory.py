"""The batch API (``gfocli.solve_trajectory``): the per-step path's answers (a ``GraspOptimizer`` called step
after step) on the case studies, infeasible steps and changing limits included; the physics of its forces;
one-line errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from test_sequence import rotating_load
from test_solvers import assert_physics

import gfocli
from gfocli.exceptions import ProblemError
from gfocli.inputs import load_scenario, make_builder
from gfocli.model.problem import GraspProblem
from gfocli.model.solve_result import Status
from gfocli.scenario.overrides import parse_override

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


def _problems(name: str, steps: int, *overrides: str) -> list[GraspProblem]:
    builder = make_builder(load_scenario(SCENARIOS / f"{name}.yaml", [parse_override(o) for o in overrides]))
    return [builder.problem(k) for k in range(min(steps, builder.steps))]


def _stacked(ps: list[GraspProblem]) -> dict[str, np.ndarray]:
    out = {name: np.stack([getattr(p, name) for p in ps]) for name in ("G", "J", "h_e", "tau_e")}
    out["tau_lower"] = np.stack([p.tau_L for p in ps])
    out["tau_upper"] = np.stack([p.tau_H for p in ps])
    return out


def _batch_and_steps(ps: list[GraspProblem], **kw):
    """solve_trajectory on the stacked steps, and the per-step path: a GraspOptimizer called once a step."""
    p0 = ps[0]
    res = gfocli.solve_trajectory(p0.contacts, **_stacked(ps), weights=p0.weights, **kw)
    opt = gfocli.GraspOptimizer(p0.contacts, weights=p0.weights, **kw)
    sols = [opt.solve(p.G, p.J, p.h_e, p.tau_e, p.tau_L, p.tau_H) for p in ps]
    return res, sols


def assert_same_as_per_step(res, sols) -> None:
    """Status and iterations equal, forces, torques and objective within 1e-12 relative (NaN where the
    per-step path has NaN), margins of infeasible steps within 1e-12 relative."""
    status = np.array([s.status_code for s in sols])
    np.testing.assert_array_equal(res.status, status)
    np.testing.assert_array_equal(res.iterations, [s.iterations for s in sols])
    for got, want in ((res.forces, [s.forces for s in sols]), (res.torques, [s.torques for s in sols]),
                      (res.residuals, [s.residuals for s in sols])):
        want = np.array(want)
        np.testing.assert_array_equal(np.isnan(got), np.isnan(want))
        scale = np.nanmax(np.abs(want), axis=1, keepdims=True, initial=1e-300)
        np.testing.assert_array_less(np.nan_to_num(np.abs(got - want)), np.broadcast_to(1e-12 * scale, got.shape))
    np.testing.assert_allclose(res.objective, [s.objective for s in sols], rtol=1e-12, atol=0)
    np.testing.assert_allclose(res.margin, [s.margin for s in sols], rtol=1e-12, atol=0)
    assert np.isnan(res.margin[status != Status.INFEASIBLE]).all()


@pytest.fixture(scope="module")
def n10():
    return _problems("bottle-pouring-n10", 500)


def test_the_n10_case_study_gives_the_per_step_answers_from_the_block(n10):
    res, sols = _batch_and_steps(n10)
    assert res.steps == len(n10) == 500
    assert_same_as_per_step(res, sols)
    assert res.ok.all()
    # only the cold first step went back to Python: the other 499 were warm steps of the block
    np.testing.assert_array_equal(np.flatnonzero(res.per_step), [0])
    for k in (1, 250, 499):  # the block's forces are a solution of their step
        assert_physics(n10[k], sols[k].result)
        np.testing.assert_allclose(n10[k].G @ res.forces[k], n10[k].h_e, rtol=0, atol=1e-9 * np.abs(n10[k].h_e).max())


def test_the_n6_case_study_gives_the_per_step_answers():
    ps = _problems("bottle-pouring-n6", 500)
    res, sols = _batch_and_steps(ps)
    assert_same_as_per_step(res, sols)
    assert res.ok.all() and res.per_step.sum() == 1


def test_infeasible_steps_go_to_the_per_step_path_and_the_block_resumes_after_them():
    # tight limits: the tri-Allegro ball is infeasible at both ends of its trajectory, feasible between
    ps = _problems("tri-allegro-ball", 126, "torque_limits.default=0.017")
    res, sols = _batch_and_steps(ps)
    assert_same_as_per_step(res, sols)
    infeasible = res.status == Status.INFEASIBLE
    assert infeasible[0] and infeasible[-1] and res.ok[~infeasible].all()
    assert (res.margin[infeasible] <= 0).all() and np.isnan(res.forces[infeasible]).all()
    assert res.per_step[infeasible].all()  # never taken by the block
    first = int(np.argmax(~infeasible))  # the cold start after the first infeasible run
    assert 0 < first and res.per_step[first]
    # then the block again: the feasible steps by the per-step path are the cold starts (the next step's
    # too: the last optimum, so near the boundary, is not strictly feasible there) and a few refreshes of G^+
    feasible = np.flatnonzero(~infeasible)
    assert res.per_step[feasible].sum() <= 0.12 * feasible.size


def test_limits_that_change_per_step_restart_the_block_at_the_change():
    ps = rotating_load(3, steps=30)
    lo, hi = np.stack([p.tau_L for p in ps]), np.stack([p.tau_H for p in ps])
    hi[15:] += 0.5 * (hi[15:] - lo[15:])  # wider upper limits: a new structure from step 15
    moved = [GraspProblem(p.contacts, p.G, p.J, p.h_e, p.tau_e, lo[k], hi[k], weights=p.weights)
             for k, p in enumerate(ps)]
    res, sols = _batch_and_steps(moved)
    assert_same_as_per_step(res, sols)
    assert res.ok.all()
    assert res.per_step[[0, 15]].all() and res.per_step.sum() == 2


@pytest.mark.parametrize("options", [{"method": "gradient-flow"}, {"sigma_tau": 0.5}])
def test_other_methods_and_the_constraint_selection_take_the_per_step_path(options):
    ps = rotating_load(4, steps=12)
    res, sols = _batch_and_steps(ps, **options)
    assert_same_as_per_step(res, sols)
    assert res.per_step.all()


def test_the_names_are_exported_lazily():
    assert {"solve_trajectory", "TrajectorySolution"} <= set(gfocli.__all__)
    assert gfocli.solve_trajectory.__doc__ and "TrajectorySolution" in repr(gfocli.TrajectorySolution)


def test_bad_arrays_are_one_line_errors():
    ps = rotating_load(5, steps=3)
    p0 = ps[0]
    good = _stacked(ps)
    cases = [
        ({"G": good["G"][:, :5]}, "G has shape (3, 5, 18), expected (T, 6, 18)"),
        ({"J": good["J"][:2]}, "J has shape (2, 18, 18), expected (3, 18, N)"),
        ({"h_e": good["h_e"][:, :3]}, "h_e has shape (3, 3), expected (3, 6)"),
        ({"tau_e": good["tau_e"][:, :4]}, "tau_e has shape (3, 4), expected (3, 18)"),
        ({"tau_lower": good["tau_lower"][:, :4]}, "tau_lower has shape (3, 4), expected a scalar, (18,) or (3, 18)"),
        ({"tau_upper": np.full(18, np.nan)}, "tau_upper has NaN entries"),
        ({"G": np.where(np.arange(3)[:, None, None] == 2, np.inf, good["G"])}, "G has 108 non-finite entries"),
        ({"h_e": "x"}, "h_e: expected an array of numbers"),
    ]
    for change, message in cases:
        with pytest.raises(ProblemError) as err:
            gfocli.solve_trajectory(p0.contacts, **{**good, **change}, weights=p0.weights)
        text = str(err.value)
        assert message in text and "\n" not in text and text.startswith("solve_trajectory: ")
    with pytest.raises(ProblemError, match=r"^solve_trajectory: step 0: .*lower torque limit .* not below"):
        gfocli.solve_trajectory(p0.contacts, **{**good, "tau_lower": good["tau_upper"]}, weights=p0.weights)


def test_the_documented_example_runs_as_written(capsys):
    """docs/python-api.md, "A whole trajectory at once": its python block, run as written."""
    import re

    text = (Path(__file__).resolve().parents[1] / "docs" / "python-api.md").read_text(encoding="utf-8")
    section = text[text.index("\n## A whole trajectory at once"):]
    (block,) = re.findall(r"```python\n(.*?)```", section, flags=re.S)
    exec(compile(block, "python-api.md", "exec"), {})
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "TrajectorySolution(1000 steps: 1000 optimal; 1 by the per-step path)"
    # the pinch is symmetric: the two fingers' torques are equal (the printed line, as the docs show it)
    assert out[1].startswith("(1000, 6) [0.4168 0.4168] [0 0 0 0 0]")


def test_the_block_kernel_is_the_warm_step_in_a_loop_and_stops_with_the_state_as_it_was():
    """kernels.warm_block_newton against kernels.warm_step_newton called once a step on the same
    arrays: the same outputs and state, bitwise; at a step whose limits changed it returns that step's
    index and code, with the state the steps before left."""
    from gfocli.solvers import SequenceSolver, SolverSettings, kernels
    from gfocli.solvers.solve import _warm_options

    ps = rotating_load(6, steps=20)
    seq = SequenceSolver(SolverSettings(method="newton"))
    seq.solve(ps[0])
    seq.solve(ps[1])  # a history of two: the prediction is a candidate
    ws = seq.workspace
    w = ws.warm_arrays(seq.settings, _warm_options)
    steps = {k: np.stack([getattr(p, k) for p in ps]) for k in ("G", "h_e", "J", "tau_e", "tau_L", "tau_H")}
    steps["tau_H"][12:] += 1.0  # a new structure from step 12
    for a in steps.values():
        a.setflags(write=False)
    args = [steps[k] for k in ("G", "h_e", "J", "tau_e", "tau_L", "tau_H")]
    nm, N = ps[0].nm, ps[0].N
    out, stats = np.full((20, nm + 3 * N), np.nan), np.full((20, 5), np.nan)
    state = ws.state.copy()
    stop, code = kernels.warm_block_newton(w.config, w.ints, state, *args, ps[0].active, 2, out, stats)
    assert (stop, code) == (12, kernels.STRUCTURE_CHANGED)
    one = ws.state.copy()
    for k in range(2, 12):
        o = np.empty(nm + 3 * N)
        used, st, iters, phi, kkt, lam = kernels.warm_step_newton(w.config, w.ints, one, *(a[k] for a in args),
                                                                  ps[0].active, o)
        assert used >= 0
        np.testing.assert_array_equal(out[k], o)
        np.testing.assert_array_equal(stats[k], [st, iters, phi, kkt, lam])
    np.testing.assert_array_equal(state, one)  # step 12 left the history of step 11
    assert np.isnan(stats[12:]).all() and np.isnan(out[12:]).all()
