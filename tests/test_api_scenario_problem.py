"""``gfocli.problem_from_scenario``: a step's problem from the robot's state by the pinocchio pass of ``gfo
run``, and the online API's answers equal to those of ``gfo run`` on the n = 10 case study."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import gfocli
from gfocli.build.builder import ProblemBuilder
from gfocli.exceptions import ProblemError, ScenarioError
from gfocli.inputs import load_scenario, solver_settings
from gfocli.run import RunOptions, run

ROOT = Path(__file__).resolve().parents[1]
N10 = ROOT / "scenarios" / "bottle-pouring-n10.yaml"
STEPS = 200


@pytest.fixture(scope="module")
def n10() -> gfocli.ScenarioProblems:
    return gfocli.problem_from_scenario(N10)


@pytest.fixture(scope="module")
def run_file(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("n10") / "n10.h5"
    scenario = load_scenario(N10)
    run(scenario, solver_settings(scenario), RunOptions(output=out, steps=STEPS))
    return out


def test_a_state_gives_the_problem_of_gfo_run(n10):
    builder = ProblemBuilder(n10.scenario)
    assert n10.joint_names == builder.joint_names and n10.contacts.names == builder.contact_set.names
    for k in (0, 1, 57, 199, 4000):
        s = n10.state(k)
        p = n10.problem(s.q, s.qd, s.qdd, h_e=s.h_e, object_pose=s.object_pose)
        ref = builder.problem(k)
        for name in ("G", "J", "tau_e"):
            a, b = getattr(p, name), getattr(ref, name)
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * max(1.0, float(np.abs(b).max())))
        np.testing.assert_array_equal(p.h_e, ref.h_e)
        np.testing.assert_array_equal(p.tau_L, ref.tau_L)


def test_the_optimizer_gives_the_run_files_answers(n10, run_file):
    builder = ProblemBuilder(n10.scenario)
    from_arrays, from_states = n10.optimizer(), n10.optimizer()
    with gfocli.open_results(run_file) as r:
        status, c = r.status, r.c
    assert status.shape == (STEPS,) and (status == 0).all()
    worst = 0.0
    for k in range(STEPS):
        p = builder.problem(k)
        a = from_arrays.solve(np.array(p.G), np.array(p.J), np.array(p.h_e), np.array(p.tau_e))
        s = n10.state(k)
        b = from_states.solve(n10.problem(s.q, s.qd, s.qdd, h_e=s.h_e, object_pose=s.object_pose))
        assert a.status_code == b.status_code == int(status[k])
        scale = float(np.abs(c[k]).max())
        np.testing.assert_allclose(a.forces, c[k], rtol=0, atol=1e-12 * scale)
        worst = max(worst, float(np.abs(b.forces - c[k]).max()) / scale)
    assert worst <= 1e-12, f"forces from the robot states differ from the run's by {worst:.2e} (relative)"


def test_zero_velocity_and_acceleration_by_default_give_the_gravity_torques(n10):
    s = n10.state(10)
    still = n10.problem(s.q, h_e=s.h_e, object_pose=s.object_pose)
    moving = n10.problem(s.q, s.qd, s.qdd, h_e=s.h_e, object_pose=s.object_pose)
    np.testing.assert_array_equal(still.G, moving.G)
    np.testing.assert_array_equal(still.J, moving.J)
    zero = n10.problem(s.q, np.zeros_like(s.qd), np.zeros_like(s.qdd), h_e=s.h_e, object_pose=s.object_pose)
    np.testing.assert_array_equal(still.tau_e, zero.tau_e)


@pytest.mark.parametrize("change, message", [
    ({"q": np.zeros(3)}, r"problem: q has shape \(3,\), expected \(\d+,\) \(the robot's independent joints\)"),
    ({"qd": "fast"}, r"problem: qd: expected \d+ numbers"),
    ({"h_e": [0.0] * 5}, r"problem: h_e has shape \(5,\), expected \(6,\)"),
    ({"h_e": [np.nan] + [0.0] * 5}, r"problem: h_e has non-finite entries"),
    ({"object_pose": None}, r"takes the object pose from its trajectory .* pass object_pose=\(R, p\)"),
    ({"object_pose": (np.eye(3) * 2, np.zeros(3))}, r"object_pose: R is not a rotation"),
    ({"object_pose": (np.eye(3), np.zeros(2))}, r"object_pose p has shape \(2,\), expected \(3,\)"),
])
def test_bad_states_are_one_line_problem_errors(n10, change, message):
    s = n10.state(0)
    args = {"q": s.q, "qd": s.qd, "qdd": s.qdd, "h_e": s.h_e, "object_pose": s.object_pose, **change}
    with pytest.raises(ProblemError, match=message) as info:
        n10.problem(args.pop("q"), args.pop("qd"), args.pop("qdd"), **args)
    assert "\n" not in str(info.value)
    with pytest.raises(ProblemError, match=r"state: step -1 out of range 0\.\.10000"):
        n10.state(-1)


def test_a_bad_scenario_is_a_scenario_error_naming_the_key(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(N10.read_text().replace("mu: 1.0, normal", "mu: -1.0, normal", 1))
    with pytest.raises(ScenarioError, match=r"bad.yaml:\d+: contacts\[0\]\.mu"):
        gfocli.problem_from_scenario(bad)


@pytest.mark.parametrize("k, message", [
    (1.5, r"state: step 1\.5 \(float\): expected an integer in 0\.\.10000"),
    ("3", r"state: step '3' \(str\): expected an integer in 0\.\.10000"),
    (10001, r"state: step 10001 out of range 0\.\.10000"),
])
def test_a_bad_step_is_a_one_line_problem_error(n10, k, message):
    with pytest.raises(ProblemError, match=message) as info:
        n10.state(k)
    assert "\n" not in str(info.value)
    assert n10.state(np.int64(10000)).t == n10.state(10000).t


def test_a_single_override_string_is_one_override():
    grasp = gfocli.problem_from_scenario(N10, "solver.method=gradient-flow")
    assert grasp.settings.method == "gradient-flow"
