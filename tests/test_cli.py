"""The ``gfo`` command line: commands, exit codes, files written, error text, interruption.

Two kinds of tests:

- with a stand-in problem builder (:class:`PinchBuilder`, a two-finger pinch whose load varies in time,
  from ``tests/problems.py``), patched in for :func:`gfocli.inputs.make_builder`: these exercise the
  CLI and the run loop without a robot model, and always run;
- on the shipped scenarios (``scenarios/allegro-pinch.yaml``, ``scenarios/bottle-pouring-n*.yaml``) through
  the real builder.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from dataclasses import replace
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from gfocli import __version__, inputs, step_ranges
from gfocli import run as run_loop
from gfocli.cli import cli
from gfocli.cli.results import default_report_dir
from gfocli.cli.run import format_run_summary
from gfocli.model.solve_result import Status
from gfocli.solvers import SolverSettings

sys.path.insert(0, str(Path(__file__).parent))
from problems import pinch_problem  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
SCENARIOS = REPO / "scenarios"
DT = 0.01


# -- a stand-in builder ----------------------------------------------------------------------------------
class PinchBuilder:
    """T steps of the pinch of ``tests/problems.py``; the mass varies smoothly in time [kg], and the
    torque limits of the steps in ``infeasible`` are far too small to hold it."""

    joint_names = ("finger_l", "finger_r")

    def __init__(self, steps: int = 12, infeasible: tuple[int, ...] = (), delay: float = 0.0):
        self.steps = steps
        self.times = DT * np.arange(steps)
        self.infeasible = set(infeasible)
        self.delay = delay
        self.contact_set = self.problem(0).contacts

    def problem(self, k: int):
        if self.delay:
            time.sleep(self.delay)
        mass = 0.5 + 0.1 * np.sin(2 * np.pi * self.times[k])
        limit = 0.01 if k in self.infeasible else 1.0
        return replace(pinch_problem(mass=mass, limit=limit), joint_names=self.joint_names)


MINI_SCENARIO = """\
name: mini-pinch
robot:
  example_robot_data: none-needed
object:
  mass: 0.5
  pose: {position: [0, 0, 0], rpy: [0, 0, 0]}
contacts:
  - {name: left_tip, frame: left_tip, mu: 0.5, normal: {axis: z}}
  - {name: right_tip, frame: right_tip, mu: 0.5, normal: {axis: z}}
trajectory:
  generator: constant
  duration: 0.1
solver:
  method: gradient-flow
  step_rule: dikin
"""


@pytest.fixture
def mini(tmp_path: Path) -> Path:
    """A scenario file that validates; its problems come from the patched-in builder."""
    path = tmp_path / "mini.yaml"
    path.write_text(MINI_SCENARIO)
    return path


@pytest.fixture
def use_builder(monkeypatch: pytest.MonkeyPatch):
    """Patch in a :class:`PinchBuilder` with the given arguments for the scenario loaded by the CLI."""

    def use(**kwargs):
        monkeypatch.setattr(inputs, "make_builder", lambda scenario: PinchBuilder(**kwargs))

    return use


def invoke(*args: str, **kwargs):
    return CliRunner().invoke(cli, [str(a) for a in args], **kwargs)


def one_line_error(result) -> str:
    """The stderr of a failed command, asserted to be one ``gfo: error:`` line."""
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("gfo: error: "), lines[0]
    return lines[0]


def read(path: Path, name: str) -> np.ndarray:
    with h5py.File(path, "r") as f:
        return f[name][: int(f.attrs["steps_done"])]


def attrs(path: Path) -> dict:
    with h5py.File(path, "r") as f:
        return dict(f.attrs)


# -- the group -------------------------------------------------------------------------------------------
def test_version():
    result = invoke("--version")
    assert result.exit_code == 0
    assert result.stdout.strip() == f"gfo {__version__}"


@pytest.mark.parametrize(
    "args", [[], ["run"], ["check"], ["check", "feasibility"], ["report"], ["export"]],
    ids=lambda a: " ".join(a) or "gfo",
)
def test_help_has_an_example(args):
    result = invoke(*args, "--help")
    assert result.exit_code == 0
    assert "Examples:" in result.stdout and "gfo " in result.stdout.split("Examples:")[1]


def test_usage_errors_exit_2(mini):
    assert invoke("run").exit_code == 2  # missing argument
    assert invoke("run", mini, "--solver", "simplex").exit_code == 2
    assert invoke("run", mini, "--steps", "0").exit_code == 2
    assert invoke("frobnicate").exit_code == 2


# -- gfo run ---------------------------------------------------------------------------------------------
def test_run_all_optimal(mini, use_builder):
    use_builder(steps=12)
    result = invoke("run", mini)
    assert result.exit_code == 0, result.output
    out = mini.with_suffix(".h5")  # default: next to the scenario, named after it
    assert out.exists()
    a = attrs(out)
    assert a["steps_done"] == a["steps_total"] == 12 and bool(a["complete"])
    assert a["scenario_yaml"] == MINI_SCENARIO
    assert a["solver"] == "gradient-flow/dikin"
    assert np.all(read(out, "solver/status") == Status.OPTIMAL)
    np.testing.assert_allclose(read(out, "time"), DT * np.arange(12))
    # balance G c = h_e, from the stored problem, for every step
    c = read(out, "contact/wrench").reshape(12, -1)
    G, h_e = read(out, "problem/grasp_matrix"), read(out, "problem/wrench")
    assert np.max(np.abs(np.einsum("kij,kj->ki", G, c) - h_e)) < 1e-8
    assert "mini-pinch: 12 steps solved with gradient-flow/dikin" in result.stdout
    assert "status: 12 optimal" in result.stdout
    assert "building problems" in result.stdout and "solving" in result.stdout and "writing" in result.stdout


def test_run_options_override_the_scenario(mini, use_builder, tmp_path):
    use_builder(steps=20)
    out = tmp_path / "sub" / "newton.h5"
    result = invoke(
        "run",
        mini,
        "-o",
        out,
        "--solver",
        "newton",
        "--steps",
        "5",
        "--no-store-problem",
        "--tol",
        "1e-9",
        "--no-torque-limits",
    )
    assert result.exit_code == 0, result.output
    a = attrs(out)
    assert a["solver"] == "newton" and a["steps_total"] == a["steps_done"] == 5
    with h5py.File(out, "r") as f:
        assert "problem/grasp_matrix" not in f
        assert not np.any(f["problem/active"][:5])  # --no-torque-limits: no active constraint
    assert "5 steps solved with newton" in result.stdout


def test_run_infeasible_steps_exit_1(mini, use_builder):
    use_builder(steps=12, infeasible=(3, 4, 5, 8))
    result = invoke("run", mini)
    assert result.exit_code == 1, result.output
    out = mini.with_suffix(".h5")
    status = read(out, "solver/status")
    assert list(np.flatnonzero(status == Status.INFEASIBLE)) == [3, 4, 5, 8]
    assert np.all(np.isnan(read(out, "contact/wrench")[[3, 4, 5, 8]]))
    assert np.all(status[[0, 1, 2, 6, 7, 9, 10, 11]] == Status.OPTIMAL)  # the run went on
    assert bool(attrs(out)["complete"])
    assert "status: 8 optimal, 4 infeasible" in result.stdout
    assert "infeasible at t = 0.03-0.05, 0.08 s" in result.stdout


def test_run_quiet_prints_nothing(mini, use_builder):
    use_builder(steps=3)
    result = invoke("-q", "run", mini)
    assert result.exit_code == 0
    assert result.stdout == "" and result.stderr == ""


def test_run_warm_start(mini, use_builder, tmp_path):
    use_builder(steps=6)
    warm, cold = tmp_path / "warm.h5", tmp_path / "cold.h5"
    assert invoke("run", mini, "-o", warm).exit_code == 0
    assert invoke("run", mini, "-o", cold, "--no-warm-start").exit_code == 0
    # a warm start skips the initial-point flow after the first step
    assert np.all(read(warm, "solver/iterations_initial")[1:] == 0)
    assert np.all(read(cold, "solver/iterations_initial") > 0)
    np.testing.assert_allclose(read(warm, "contact/wrench"), read(cold, "contact/wrench"), atol=1e-6)


def test_run_missing_file_exit_2(tmp_path):
    result = invoke("run", tmp_path / "nope.yaml")
    assert result.exit_code == 2
    line = one_line_error(result)
    assert "nope.yaml" in line and "cannot read" in line


def test_run_bad_key_exit_2(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(MINI_SCENARIO.replace("contacts:", "contactz:"))
    result = invoke("run", path)
    assert result.exit_code == 2
    line = one_line_error(result)
    assert "contactz" in line and "bad.yaml" in line
    assert not path.with_suffix(".h5").exists()


def test_run_bad_solver_setting_exit_2(mini, use_builder):
    use_builder(steps=3)
    mini.write_text(MINI_SCENARIO.replace("step_rule: dikin", "step_rule: dikin\n  tol: -1"))
    result = invoke("run", mini)
    assert result.exit_code == 2
    assert "mini.yaml:16: solver.tol: expected a finite number > 0" in one_line_error(result)


@pytest.mark.parametrize("value", ["inf", "nan", "0.5"])
def test_run_tol_option_is_range_checked(mini, use_builder, value):
    use_builder(steps=3)
    result = invoke("run", mini, "--tol", value, "-o", mini.with_name("t.h5"))
    assert result.exit_code == 2
    assert "--tol: expected a finite number > 0 and <= 0.01" in one_line_error(result)
    assert not mini.with_name("t.h5").exists()


def test_internal_error_exit_3_and_debug(mini, monkeypatch):
    def broken(scenario):
        raise RuntimeError("kaputt")

    monkeypatch.setattr(inputs, "make_builder", broken)
    result = invoke("run", mini)
    assert result.exit_code == 3
    lines = result.stderr.strip().splitlines()
    assert lines == ["gfo: internal error: RuntimeError: kaputt; run with --debug for the traceback"]
    result = invoke("--debug", "run", mini)
    assert isinstance(result.exception, RuntimeError)  # --debug lets the traceback through


def test_gfo_error_with_debug_raises(tmp_path):
    from gfocli.exceptions import ScenarioError

    result = invoke("--debug", "run", tmp_path / "nope.yaml")
    assert isinstance(result.exception, ScenarioError)


# -- a closed output pipe (``gfo report X.h5 | head -1``) --------------------------------------------------
def _with_closed(stream: str, *args: str) -> tuple[int, str]:
    """``gfo ARGS`` in a subprocess whose stdout (or stderr) pipe is closed before it writes anything, so that
    its first write meets the closed pipe (deterministic, unlike a real ``| head -1``); its return code and
    what it wrote on the other stream."""
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.Popen([sys.executable, "-m", "gfocli.cli", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, cwd=REPO, env=env)
    closed, other = (proc.stdout, proc.stderr) if stream == "stdout" else (proc.stderr, proc.stdout)
    closed.close()
    said = other.read().decode()
    return proc.wait(timeout=120), said


def test_a_closed_stdout_pipe_is_a_quiet_exit_141(mini, use_builder, tmp_path):
    use_builder(steps=3)
    out = tmp_path / "r.h5"
    assert invoke("run", mini, "-o", out).exit_code == 0
    for args in (["report", str(out), "--out", str(tmp_path / "rep")], ["--help"], ["check", "--help"]):
        rc, stderr = _with_closed("stdout", *args)
        assert (rc, stderr) == (141, ""), args  # no "internal error: BrokenPipeError", no "Exception ignored"
    rc, stdout = _with_closed("stderr", "report", str(out), "--out", str(tmp_path / "rep"))
    assert rc == 0 and "report:" in stdout  # nothing went to stderr: nothing closed was written to
    # an error line that cannot be written: the exit code still says what happened
    assert _with_closed("stderr", "report", str(tmp_path / "none.h5")) == (2, "")


def test_a_broken_pipe_inside_a_command_exits_141(mini, monkeypatch):
    def closed(scenario):
        raise BrokenPipeError(32, "Broken pipe")

    monkeypatch.setattr(inputs, "make_builder", closed)
    for args in (["run", mini], ["--debug", "run", mini]):
        result = invoke(*args)
        assert result.exit_code == 141 and result.stderr == "", args


# -- the run loop ----------------------------------------------------------------------------------------
def test_run_loop_interrupt_keeps_completed_steps(mini, tmp_path):
    """A KeyboardInterrupt inside the loop (what SIGINT/SIGTERM raise) closes the file as partial."""
    scenario = inputs.load_scenario(mini)
    out = tmp_path / "partial.h5"

    def stop_after_7(k, t, result):
        if k == 6:
            raise KeyboardInterrupt

    stats = run_loop.run(
        scenario,
        SolverSettings(),
        run_loop.RunOptions(out, flush_every_steps=3),
        on_step=stop_after_7,
        builder=PinchBuilder(steps=20),
    )
    assert stats.interrupted and stats.steps_done == 7 and stats.steps_total == 20
    assert not stats.all_optimal
    a = attrs(out)
    assert a["steps_done"] == 7 and not bool(a["complete"])
    run_loop.run(
        scenario, SolverSettings(), run_loop.RunOptions(tmp_path / "full.h5", steps=7), builder=PinchBuilder(steps=20)
    )
    np.testing.assert_allclose(
        read(out, "contact/wrench"), read(tmp_path / "full.h5", "contact/wrench"), rtol=0, atol=1e-9
    )


def test_signal_during_a_write_waits_for_the_step(mini, tmp_path, monkeypatch):
    """SIGINT arriving while a step is written (here: the flush of steps 3-5) lands after the write."""
    from gfocli.results import ResultsWriter

    write_step = ResultsWriter.write_step

    def write_step_then_signal(self, k, t, problem, result, **kwargs):
        if k == 5:
            signal.raise_signal(signal.SIGINT)  # handled (deferred) before the write below starts
        write_step(self, k, t, problem, result, **kwargs)

    monkeypatch.setattr(ResultsWriter, "write_step", write_step_then_signal)
    out, full = tmp_path / "partial.h5", tmp_path / "full.h5"
    scenario = inputs.load_scenario(mini)
    stats = run_loop.run(
        scenario, SolverSettings(), run_loop.RunOptions(out, flush_every_steps=3), builder=PinchBuilder(steps=20)
    )
    assert stats.interrupted and stats.steps_done == 6 and stats.status_counts == {"optimal": 6}
    assert attrs(out)["steps_done"] == 6
    monkeypatch.setattr(ResultsWriter, "write_step", write_step)
    run_loop.run(scenario, SolverSettings(), run_loop.RunOptions(full, steps=6), builder=PinchBuilder(steps=20))
    np.testing.assert_allclose(read(out, "contact/wrench"), read(full, "contact/wrench"), rtol=0, atol=1e-9)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # handlers restored
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_stops_the_run_loop_called_from_python(mini, tmp_path, sig):
    """``gfocli.run.run`` outside the CLI keeps its policy: SIGINT and SIGTERM alike stop it after the step
    they arrive in, the file is partial, and the caller's handlers are back."""

    def signal_at_step_4(k, t, result):
        if k == 4:
            signal.raise_signal(sig)

    out = tmp_path / "stopped.h5"
    stats = run_loop.run(
        inputs.load_scenario(mini), SolverSettings(), run_loop.RunOptions(out, flush_every_steps=3),
        on_step=signal_at_step_4, builder=PinchBuilder(steps=20),
    )
    assert stats.interrupted and stats.steps_done == 5 and stats.steps_total == 20
    a = attrs(out)
    assert a["steps_done"] == 5 and not bool(a["complete"])
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL


def test_the_run_loop_warms_the_solver_up_during_start_up(mini, use_builder, tmp_path, monkeypatch):
    """``run`` warms the method's kernels up itself, before the first problem, and counts it as start-up;
    so a variant of ``gfo sweep`` (``run_variant``) warms up too."""
    import gfocli.solvers
    from gfocli.sweep.runner import run_variant

    calls = []

    def slow_warm_up(method, notice=None, also=()):
        calls.append(method)
        time.sleep(0.2)

    monkeypatch.setattr(gfocli.solvers, "warm_up", slow_warm_up)
    stats = run_loop.run(
        inputs.load_scenario(mini), SolverSettings(method="newton"), run_loop.RunOptions(tmp_path / "w.h5"),
        builder=PinchBuilder(steps=3),
    )
    assert calls == ["newton"]
    assert stats.startup_time >= 0.2 and stats.wall_time >= stats.startup_time + stats.solve_time
    use_builder(steps=3)
    row = run_variant(str(mini), (), str(tmp_path / "v.h5"), "v")
    assert row["state"] == "ran", row
    assert calls == ["newton", "gradient-flow"]  # the scenario's method


def test_run_stats_and_summary(mini, tmp_path):
    scenario = inputs.load_scenario(mini)
    stats = run_loop.run(
        scenario,
        SolverSettings(),
        run_loop.RunOptions(tmp_path / "r.h5"),
        builder=PinchBuilder(steps=10, infeasible=(0, 9)),
    )
    assert stats.steps_done == stats.steps_total == 10 and not stats.interrupted
    assert stats.status_counts == {"optimal": 8, "infeasible": 2}
    assert stats.not_optimal == {"infeasible": [(0.0, 0.0), (0.09, 0.09)]}
    assert stats.not_optimal_steps == (0, 9)
    assert min(stats.build_time, stats.solve_time, stats.write_time) > 0
    assert stats.build_time + stats.solve_time + stats.write_time <= stats.wall_time
    text = format_run_summary("x", stats)
    assert "infeasible at t = 0, 0.09 s" in text


def test_run_stores_the_time_split_and_the_real_time_factor(mini, tmp_path):
    import h5py

    from gfocli.results import TIMING_ATTRIBUTES

    started = time.perf_counter() - 0.25  # as if start-up had taken 0.25 s
    out = tmp_path / "r.h5"
    stats = run_loop.run(
        inputs.load_scenario(mini), SolverSettings(), run_loop.RunOptions(out, started=started),
        builder=PinchBuilder(steps=10),
    )
    assert stats.startup_time >= 0.25 and stats.wall_time >= stats.startup_time + stats.solve_time
    parts = stats.startup_time + stats.build_time + stats.solve_time + stats.write_time + stats.other_time
    assert parts == pytest.approx(stats.wall_time, rel=1e-9)
    assert stats.trajectory_time == pytest.approx(9 * DT)
    assert stats.real_time_factor == pytest.approx(9 * DT / stats.wall_time)
    with h5py.File(out, "r") as f:
        stored = {k: float(f.attrs[k]) for k in TIMING_ATTRIBUTES}
    # stored just before the file is closed: all but the closing itself
    assert stored["time_startup"] == stats.startup_time and stored["time_build"] == stats.build_time
    assert stored["time_solve"] == stats.solve_time and stored["trajectory_time"] == stats.trajectory_time
    assert 0 < stored["time_write"] <= stats.write_time and 0 < stored["time_wall"] <= stats.wall_time
    assert stored["real_time_factor"] == pytest.approx(stats.trajectory_time / stored["time_wall"])
    text = format_run_summary("x", stats)
    assert "start-up 0.2" in text and "other " in text
    assert f"real-time factor: {stats.real_time_factor:.3g} (0.09 s of trajectory in" in text


def test_solver_overrides(mini):
    from gfocli.solvers.settings import DEFAULT_TOL

    sc = inputs.load_scenario(mini)
    s = inputs.solver_settings(sc, method="newton", step_rule=None, tol=None, warm_start=False)
    assert s.method == "newton" and s.tolerance == DEFAULT_TOL["newton"] and not s.warm_start
    assert s.step_rule == "dikin"  # not given: the scenario's
    assert inputs.solver_settings(sc, method="newton", tol=1e-5).tolerance == 1e-5
    mini.write_text(MINI_SCENARIO.replace("step_rule: dikin", "step_rule: dikin\n  tol: 1.0e-6"))
    sc = inputs.load_scenario(mini)
    assert inputs.solver_settings(sc, method="newton").tolerance == 1e-6  # the scenario's own tol stays


def test_ranges():
    assert step_ranges.index_ranges([8, 0, 1, 2, 5, 7]) == [(0, 2), (5, 5), (7, 8)]
    assert step_ranges.index_ranges([]) == []
    assert step_ranges.time_ranges([0.0, 0.1, 0.2, 0.3], [1, 2]) == [(0.1, 0.2)]
    assert step_ranges.time_ranges(np.array([0.0, 0.1, 0.2, 0.3]), [1, 2]) == [(0.1, 0.2)]
    assert step_ranges.format_ranges([(0.1, 0.2), (0.5, 0.5)]) == "0.1-0.2, 0.5 s"
    assert run_loop.default_output("scenarios/x.yaml") == Path("scenarios/x.h5")
    assert default_report_dir("runs/x.h5") == Path("runs/x-report")


# -- interruption by a signal, in a subprocess -----------------------------------------------------------
DRIVER = """\
import sys
sys.path[:0] = [{repo!r}, {tests!r}]
from gfocli import inputs
from test_cli import PinchBuilder
inputs.make_builder = lambda scenario: PinchBuilder(steps={steps}, delay={delay})
from gfocli.cli import main
sys.argv = ["gfo"] + sys.argv[1:]
main()
"""


def _steps_done_while_written(path: Path) -> int:
    """``steps_done`` of a file another process is writing (as a SWMR reader, or without file locking
    if the writer is not in SWMR mode yet); 0 when it cannot be read at this moment."""
    for kwargs in ({"swmr": True}, {"locking": False}):
        try:
            with h5py.File(path, "r", **kwargs) as f:
                return int(f.attrs["steps_done"])
        except (OSError, KeyError, ValueError):  # created but not yet flushed, or mid-flush
            continue
    return 0


def _wait_for_steps(proc: subprocess.Popen, out: Path, timeout: float = 240.0) -> int:
    """Poll the results file (read-only, without HDF5 file locking) until it shows steps_done > 0."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.communicate()
        if out.exists():
            done = _steps_done_while_written(out)
            if done > 0:
                return done
        time.sleep(0.05)
    proc.kill()
    raise AssertionError("no steps on disk in time")


def _interrupt(cmd: list[str], out: Path, sig: int, env: dict | None = None) -> tuple[int, str]:
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO, env=env)
    try:
        _wait_for_steps(proc, out)
        proc.send_signal(sig)
        _, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    return proc.returncode, stderr


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_signal_leaves_readable_partial_file(mini, tmp_path, sig):
    driver = tmp_path / "driver.py"
    driver.write_text(DRIVER.format(repo=str(REPO), tests=str(REPO / "tests"), steps=100_000, delay=0.002))
    out = tmp_path / "interrupted.h5"
    code, stderr = _interrupt(
        [sys.executable, str(driver), "run", str(mini), "-o", str(out), "--flush-every", "5"], out, sig
    )
    assert code == 130, stderr
    from gfocli.results import open_results

    with open_results(out) as rf:
        done = rf.steps_done
        assert 0 < done < 100_000 and rf.partial and rf.steps_total == 100_000
        c = rf.read("contact/wrench")
    assert f"saved {done} of 100000 steps" in stderr
    # the completed steps are those of a full run of as many steps
    full = tmp_path / "full.h5"
    scenario = inputs.load_scenario(mini)
    # with the CLI's settings (the scenario's solver block), not the defaults: two methods agree only to
    # their tolerances, and the flow's (1e-8) is wider than this comparison
    settings = inputs.solver_settings(scenario)
    run_loop.run(scenario, settings, run_loop.RunOptions(full, steps=done), builder=PinchBuilder(steps=100_000))
    np.testing.assert_allclose(c, read(full, "contact/wrench"), rtol=0, atol=1e-9)


# -- results files: never lost, never two writers, never over an input -----------------------------------
def test_run_replaces_an_earlier_results_file_and_says_so(mini, use_builder, tmp_path):
    use_builder(steps=3)
    out = tmp_path / "r.h5"
    first = invoke("run", mini, "-o", out)
    assert first.exit_code == 0 and "replaced" not in first.stdout
    again = invoke("run", mini, "-o", out)
    assert again.exit_code == 0, again.output
    assert f"-> {out} (replaced the earlier results file)" in again.stdout


def test_run_never_overwrites_an_input_or_a_foreign_file(tmp_path, use_builder):
    use_builder(steps=3)
    traj = tmp_path / "traj.csv"
    traj.write_text("t,finger_l,finger_r\n0,0,0\n")
    scenario = tmp_path / "s.yaml"
    scenario.write_text(MINI_SCENARIO.replace("generator: constant\n  duration: 0.1", "file: traj.csv"))
    for target, why in ((traj, "is an input of the scenario"), (scenario, "is an input of the scenario"),
                        (tmp_path / "notes.txt", "is not a gfocli results file")):
        if not target.exists():
            target.write_text("my notes")
        before = target.read_bytes()
        result = invoke("run", scenario, "-o", target)
        assert result.exit_code == 2, result.output
        assert f"{target}: {why}" in one_line_error(result) and "refusing to overwrite" in result.stderr
        assert target.read_bytes() == before


def test_two_runs_on_one_file(mini, tmp_path):
    """The second writer is refused at once; the first one goes on, and its file is whole."""
    driver = tmp_path / "driver.py"
    driver.write_text(DRIVER.format(repo=str(REPO), tests=str(REPO / "tests"), steps=100_000, delay=0.002))
    out = tmp_path / "shared.h5"
    cmd = [sys.executable, str(driver), "run", str(mini), "-o", str(out), "--flush-every", "5"]
    first = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO)
    try:
        _wait_for_steps(first, out)
        second = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO, timeout=60)
        before = _steps_done_while_written(out)
        assert first.poll() is None  # still writing
        first.send_signal(signal.SIGINT)
        _, first_err = first.communicate(timeout=60)
    finally:
        if first.poll() is None:
            first.kill()
    assert second.returncode == 2, second.stderr
    lines = second.stderr.strip().splitlines()
    assert len(lines) == 1 and f"{out}: another gfo run (process {first.pid}) is writing this file" in lines[0]
    assert first.returncode == 130, first_err
    from gfocli.results import open_results

    with open_results(out) as rf:
        assert rf.steps_done >= before > 0 and np.all(rf.status == Status.OPTIMAL)
        assert f"saved {rf.steps_done} of 100000 steps" in first_err


def test_full_disk_saves_what_fits(mini, tmp_path):
    """A file-size limit (as ``prlimit --fsize``) ends the run with one line saying how many steps were
    saved, exit 2, and a readable file holding exactly those steps."""
    import resource

    driver = tmp_path / "driver.py"
    driver.write_text(DRIVER.format(repo=str(REPO), tests=str(REPO / "tests"), steps=100_000, delay=0.0))
    out = tmp_path / "full.h5"
    limit = 250_000

    def cap() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    proc = subprocess.run(
        [sys.executable, str(driver), "run", str(mini), "-o", str(out), "--flush-every", "20"],
        capture_output=True, text=True, cwd=REPO, timeout=300, preexec_fn=cap,
    )
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith(f"gfo: error: {out}: cannot write the results (File too large); saved ")
    saved = int(lines[0].split("saved ")[1].split(" of ")[0])
    # the writer hands steps over in blocks of half the flush period: what is saved is whole blocks
    assert saved > 0 and saved % 10 == 0 and f"saved {saved} of 100000 steps (partial file)" in lines[0]
    assert out.stat().st_size <= limit
    from gfocli.results import open_results

    with open_results(out) as rf:
        assert rf.steps_done == saved and rf.partial
        assert np.all(rf.status == Status.OPTIMAL) and np.all(np.isfinite(rf.c))
    assert not out.with_name("full.h5.lock").exists()


def test_no_room_for_the_file_at_all(mini, tmp_path):
    import resource

    driver = tmp_path / "driver.py"
    driver.write_text(DRIVER.format(repo=str(REPO), tests=str(REPO / "tests"), steps=10, delay=0.0))
    out = tmp_path / "none.h5"

    def cap() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (20_000, 20_000))

    proc = subprocess.run([sys.executable, str(driver), "run", str(mini), "-o", str(out)],
                          capture_output=True, text=True, cwd=REPO, timeout=120, preexec_fn=cap)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.strip() == (
        f"gfo: error: {out}: cannot create results file: no room for it (File too large); saved 0 steps"
    )
    assert not out.exists() and not out.with_name("none.h5.lock").exists()


def test_report_on_a_truncated_file_exits_2(mini, use_builder, tmp_path):
    use_builder(steps=30)
    out = tmp_path / "whole.h5"
    assert invoke("run", mini, "-o", out).exit_code == 0
    half = tmp_path / "half.h5"
    half.write_bytes(out.read_bytes()[: out.stat().st_size // 2])
    result = invoke("report", half, "--out", tmp_path / "rep")
    assert result.exit_code == 2
    assert "half.h5: not a complete HDF5 file (truncated" in one_line_error(result)


def test_report_unwritable_folder_and_corrupt_count_exit_2(mini, use_builder, tmp_path, monkeypatch):
    use_builder(steps=3)
    out = tmp_path / "r.h5"
    assert invoke("run", mini, "-o", out).exit_code == 0
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    result = invoke("report", out, "--out", blocker / "sub")
    assert result.exit_code == 2
    assert "cannot write the report" in one_line_error(result)

    import gfocli.report as report_pkg

    def read_only(*args, **kwargs):
        raise PermissionError(13, "Permission denied", str(tmp_path / "ro" / "report.html"))

    monkeypatch.setattr(report_pkg, "make_figures", read_only)  # the report's writing, not its reading
    result = invoke("report", out, "--out", tmp_path / "ro")
    assert result.exit_code == 2
    assert "ro/report.html: cannot write the report: Permission denied" in one_line_error(result)

    with h5py.File(out, "a") as f:
        f.attrs["steps_done"] = "many"
    result = invoke("report", out, "--out", tmp_path / "rep")
    assert result.exit_code == 2
    assert "steps_done = 'many', expected an integer >= 0" in one_line_error(result)


def test_warnings_never_follow_a_bad_input(mini, use_builder, monkeypatch):
    import warnings

    from gfocli.exceptions import ScenarioError

    def warn_then_fail(path, *args, **kwargs):
        warnings.warn("overflow encountered in multiply", RuntimeWarning, stacklevel=1)
        raise ScenarioError(str(path), "object.mass", "out of range", 3)

    monkeypatch.setattr(inputs, "load_scenario", warn_then_fail)
    result = invoke("run", mini)
    assert result.exit_code == 2
    assert "object.mass: out of range" in one_line_error(result)  # the only line: no warning

    monkeypatch.undo()
    use_builder(steps=2)
    real_run = run_loop.run

    def warn_twice(*args, **kwargs):
        for _ in range(2):
            warnings.warn("something odd", UserWarning, stacklevel=1)
        return real_run(*args, **kwargs)

    monkeypatch.setattr(run_loop, "run", warn_twice)
    result = invoke("run", mini)
    assert result.exit_code == 0
    assert result.stderr.strip().splitlines() == ["gfo: warning: UserWarning: something odd"]


@pytest.mark.parametrize("gap", [0.0, 0.05], ids=["at-once", "50ms"])
def test_double_ctrl_c_still_exits_130(mini, tmp_path, gap):
    driver = tmp_path / "driver.py"
    driver.write_text(DRIVER.format(repo=str(REPO), tests=str(REPO / "tests"), steps=100_000, delay=0.002))
    out = tmp_path / "twice.h5"
    proc = subprocess.Popen(
        [sys.executable, str(driver), "run", str(mini), "-o", str(out), "--flush-every", "5"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO,
    )
    try:
        _wait_for_steps(proc, out)
        proc.send_signal(signal.SIGINT)
        time.sleep(gap)
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
        _, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, stderr
    from gfocli.results import open_results

    with open_results(out) as rf:
        assert rf.partial and f"saved {rf.steps_done} of 100000 steps" in stderr


def test_after_an_interruption_further_signals_are_ignored(mini, monkeypatch):
    """The CLI's exit path after an interruption ignores SIGINT/SIGTERM: a late second Ctrl-C while the
    process winds down cannot kill it (Python would otherwise die of it with rc -2)."""
    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(inputs, "load_scenario", interrupted)
    try:
        result = invoke("run", mini)
        assert result.exit_code == 130 and "gfo: interrupted" in result.stderr
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
        assert signal.getsignal(signal.SIGTERM) is signal.SIG_IGN
    finally:
        for s, h in before.items():
            signal.signal(s, h)


class DriftingBuilder(PinchBuilder):
    """The pinch whose fingertips slide apart on the box, 2 mm per step each."""

    def problem(self, k: int):
        return replace(pinch_problem(half_width=0.04 + 0.002 * k, limit=1.0), joint_names=self.joint_names)


def test_contact_drift_warns_once_and_is_stored(mini, monkeypatch, tmp_path):
    monkeypatch.setattr(inputs, "make_builder", lambda scenario: DriftingBuilder(steps=10))
    out = tmp_path / "drift.h5"
    result = invoke("run", mini, "-o", out)
    assert result.exit_code == 0, result.output
    warnings = [line for line in result.stderr.splitlines() if line.startswith("gfo: warning:")]
    assert len(warnings) == 1, result.stderr
    assert "contact left_tip drifts on the object: 6 mm and 0 deg" in warnings[0]
    assert "at t = 0.03 s (tolerances 5 mm, 5 deg)" in warnings[0]
    from gfocli.results import open_results

    with open_results(out) as rf:
        np.testing.assert_allclose(rf.drift[:, :, 0], 0.002 * np.arange(10)[:, None] * np.ones((1, 2)), atol=1e-12)
        np.testing.assert_allclose(rf.drift[:, :, 1], 0.0, atol=1e-7)
        assert rf.units("contact/drift") == "m"  # per component: units_by_drift = [m, rad]
    # a grasp that holds still: no warning, zero drift
    monkeypatch.setattr(inputs, "make_builder", lambda scenario: PinchBuilder(steps=5))
    result = invoke("run", mini, "-o", out)
    assert "warning" not in result.stderr
    with open_results(out) as rf:
        np.testing.assert_allclose(rf.drift, 0.0, atol=1e-12)


# -- gfo check feasibility -------------------------------------------------------------------------------
def _pinch_margins(k: int, limit: float) -> tuple[float, float]:
    """The pinch's force and torque margins by hand: each fingertip carries half the weight m g
    tangentially, so its cone needs c_z >= m g (mu = 0.5); the joint torque is 0.05 c_z <= limit. Force
    margin: c_z at the limit minus m g [N]; torque margin: 1 - 0.05 m g / limit [-]."""
    weight = (0.5 + 0.1 * np.sin(2 * np.pi * DT * k)) * 9.81
    return limit / 0.05 - weight, 1.0 - 0.05 * weight / limit


def test_check_feasible(mini, use_builder):
    use_builder(steps=8)
    result = invoke("check", "feasibility", mini)
    assert result.exit_code == 0, result.output
    assert "mini-pinch: 8 of 8 steps feasible" in result.stdout
    out = result.stdout
    assert "force margin (how far inside the friction cones, within the torque limits): worst " in out
    assert "torque margin (fraction of each torque limit left, inside the friction cones): worst " in out
    # the heaviest step is the worst; the upper limits bind, before the contacts
    force, torque = _pinch_margins(7, 1.0)
    assert f"worst {force:.4g} N at t = 0.07 s (step 7)" in out
    assert f"worst {torque:.4g} of each limit at t = 0.07 s (step 7)" in out
    assert "binding: joint finger_l (upper limit), joint finger_r (upper limit), contact" in out
    assert "lower limit" not in out


def test_check_infeasible_text_and_json(mini, use_builder):
    use_builder(steps=10, infeasible=(2, 3, 7))
    result = invoke("check", "feasibility", mini)
    assert result.exit_code == 1, result.output
    assert "7 of 10 steps feasible" in result.stdout
    assert "infeasible at t = 0.02-0.03, 0.07 s" in result.stdout
    assert "joint finger_l (upper limit)" in result.stdout

    result = invoke("check", "feasibility", mini, "--json", "--steps", "5")
    assert result.exit_code == 1
    data = json.loads(result.stdout)
    assert data["steps"] == 5 and data["feasible_steps"] == 3 and data["feasible"] is False
    assert data["failing_ranges"] == [[0.02, 0.03]]
    assert data["worst"]["force"]["step"] == 3 and data["worst"]["torque"]["step"] == 3
    assert len(data["per_step"]) == 5
    for k, s in enumerate(data["per_step"]):
        assert s["t"] == pytest.approx(DT * k)
        assert s["feasible"] == (k not in (2, 3))
        force, torque = _pinch_margins(k, 0.01 if k in (2, 3) else 1.0)
        assert s["force"]["margin"] == pytest.approx(force, rel=1e-6, abs=1e-6)
        assert s["torque"]["margin"] == pytest.approx(torque, rel=1e-6, abs=1e-6)
        assert s["force"]["status"] == s["torque"]["status"] == "solved"
        # most binding first: the torque limits while they can be met, the cones otherwise
        first = {"contact left_tip", "contact right_tip"} if k in (2, 3) else {
            "joint finger_l (upper limit)", "joint finger_r (upper limit)"}
        assert set(s["torque"]["binding"][:2]) == first and len(s["torque"]["binding"]) == 4
        assert not any("lower limit" in b for b in s["force"]["binding"] + s["torque"]["binding"])


def test_check_unbounded_and_no_limits(mini, use_builder):
    use_builder(steps=3)
    result = invoke("check", "feasibility", mini, "--no-torque-limits")
    assert result.exit_code == 0, result.output
    assert "force margin: unbounded (no torque limit stops an ever harder squeeze)" in result.stdout
    assert "torque margin: none (no torque limits)" in result.stdout
    data = json.loads(invoke("check", "feasibility", mini, "--no-torque-limits", "--json").stdout)
    assert data["worst"]["force"]["margin"] is None and data["worst"]["force"]["status"] == "unbounded"
    assert data["per_step"][0]["torque"] == {"margin": None, "status": "no-limits", "binding": []}


def test_check_verbose_table_and_quiet(mini, use_builder):
    use_builder(steps=4, infeasible=(1,))
    result = invoke("-v", "-v", "check", "feasibility", mini)
    assert result.exit_code == 1
    rows = [line.split() for line in result.stdout.splitlines() if line.strip()[:1].isdigit()]
    assert [int(r[0]) for r in rows] == [0, 1, 2, 3]
    assert float(rows[1][2]) < 0 < float(rows[0][2])
    assert float(rows[1][3]) < 0 < float(rows[0][3])
    result = invoke("-q", "check", "feasibility", mini)
    assert result.exit_code == 1 and result.stdout == ""


def test_run_verbose_names_the_failing_steps(mini, use_builder):
    use_builder(steps=4, infeasible=(2,))
    result = invoke("-vv", "run", mini)
    assert result.exit_code == 1
    assert "step 2 (t = 0.02 s): infeasible: no strictly feasible contact wrenches" in result.stderr


def test_check_missing_file_exit_2(tmp_path):
    result = invoke("check", "feasibility", tmp_path / "nope.yaml", "--json")
    assert result.exit_code == 2
    assert "nope.yaml" in one_line_error(result)
    assert result.stdout == ""


# -- gfo report ------------------------------------------------------------------------------------------
def test_report_writes_html_and_png(mini, use_builder, tmp_path):
    use_builder(steps=10, infeasible=(4,))
    a, b = tmp_path / "a.h5", tmp_path / "b.h5"
    assert invoke("run", mini, "-o", a).exit_code == 1
    assert invoke("run", mini, "-o", b, "--solver", "newton").exit_code == 1
    result = invoke("report", a, b, "--label", "dikin", "--label", "newton")
    assert result.exit_code == 0, result.output
    out = tmp_path / "a-report"  # default: next to the first file
    htmls = list(out.glob("*.html"))
    pngs = list(out.rglob("*.png"))
    assert len(htmls) == 1 and pngs
    assert str(htmls[0]) in result.stdout
    assert all(str(p) in result.stdout for p in pngs)

    other = tmp_path / "elsewhere"
    result = invoke("report", a, "--out", other)
    assert result.exit_code == 0, result.output
    assert list(other.glob("*.html")) and list(other.rglob("*.png"))


def test_report_partial_file(mini, tmp_path):
    out = tmp_path / "partial.h5"

    def stop(k, t, result):
        if k == 4:
            raise KeyboardInterrupt

    run_loop.run(
        inputs.load_scenario(mini),
        SolverSettings(),
        run_loop.RunOptions(out),
        on_step=stop,
        builder=PinchBuilder(steps=20),
    )
    result = invoke("report", out)
    assert result.exit_code == 0, result.output
    assert "partial" in result.stdout.lower()


def test_report_errors_exit_2(tmp_path):
    result = invoke("report", tmp_path / "missing.h5")
    assert result.exit_code == 2
    assert "missing.h5" in one_line_error(result)
    not_h5 = tmp_path / "x.h5"
    not_h5.write_text("hello")
    result = invoke("report", not_h5)
    assert result.exit_code == 2
    one_line_error(result)
    assert invoke("report", not_h5, "--label", "a", "--label", "b").exit_code == 2


# -- the shipped scenarios, through the real builder ------------------------------------------------------
def _first_scenario(longest: bool = False) -> Path:
    """The shipped scenario tests run through the real builder: the shortest, or the longest."""
    return SCENARIOS / ("bottle-pouring-n10.yaml" if longest else "allegro-pinch.yaml")

PATH_KEYS = (("robot", "urdf"), ("trajectory", "file"), ("wrench", "table"))


def _copy_scenario(src: Path, dst: Path, edit=None) -> Path:
    """Copy a scenario elsewhere with its relative file paths made absolute, optionally edited."""
    data = yaml.safe_load(src.read_text())
    for block, key in PATH_KEYS:
        value = (data.get(block) or {}).get(key)
        if isinstance(value, str) and not Path(value).is_absolute():
            data[block][key] = str((src.parent / value).resolve())
    dirs = (data.get("robot") or {}).get("package_dirs")
    if dirs:
        dirs = [dirs] if isinstance(dirs, str) else dirs
        data["robot"]["package_dirs"] = [str((src.parent / d).resolve()) for d in dirs]
    if edit:
        edit(data)
    dst.write_text(yaml.safe_dump(data, sort_keys=False))
    return dst


def test_real_run_few_steps(tmp_path):
    src = _first_scenario()
    out = tmp_path / "real.h5"
    result = invoke("run", src, "-o", out, "--steps", "5")
    assert result.exit_code in (0, 1), result.output
    a = attrs(out)
    assert a["steps_done"] == 5 and bool(a["complete"])
    from gfocli.results import open_results

    with open_results(out) as rf:
        assert (result.exit_code == 0) == bool(np.all(rf.status == Status.OPTIMAL))
        for k in np.flatnonzero(rf.status == Status.OPTIMAL):
            problem = rf.problem(int(k))
            scale = max(1.0, float(np.max(np.abs(problem.h_e))))
            assert np.max(np.abs(problem.G @ rf.c[k] - problem.h_e)) < 1e-6 * scale  # balance, eq. (1)
            assert np.all(problem.residuals(rf.c[k])[problem.active] > 0)  # strictly inside the limits


def test_real_tiny_torque_limits_exit_1(tmp_path):
    def squash(data):
        data["torque_limits"] = {"default": 1e-6}

    path = _copy_scenario(_first_scenario(), tmp_path / "weak.yaml", squash)
    result = invoke("run", path, "--steps", "3")
    assert result.exit_code == 1, result.output
    assert np.all(read(path.with_suffix(".h5"), "solver/status") == Status.INFEASIBLE)
    assert "infeasible at t = " in result.stdout

    result = invoke("check", "feasibility", path, "--steps", "3", "--json")
    assert result.exit_code == 1
    data = json.loads(result.stdout)
    assert data["feasible_steps"] == 0 and data["failing_ranges"]


def test_real_bad_key(tmp_path):
    def typo(data):
        data["trajectorie"] = data.pop("trajectory")

    path = _copy_scenario(_first_scenario(), tmp_path / "typo.yaml", typo)
    result = invoke("check", "feasibility", path)
    assert result.exit_code == 2
    assert "trajectorie" in one_line_error(result)


def test_real_check_feasibility(tmp_path):
    result = invoke("check", "feasibility", _first_scenario(), "--steps", "3", "--json")
    assert result.exit_code in (0, 1), result.output
    data = json.loads(result.stdout)
    assert data["steps"] == 3 and len(data["per_step"]) == 3


@pytest.mark.slow
def test_real_sigint_partial_file_matches_full_run(tmp_path):
    src = _first_scenario(longest=True)
    out = tmp_path / "interrupted.h5"
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    code, stderr = _interrupt(
        [sys.executable, "-m", "gfocli.cli", "run", str(src), "-o", str(out), "--flush-every", "2"],
        out,
        signal.SIGINT,
        env=env,
    )
    if code == 0:
        pytest.skip("the run finished before the interrupt; the scenario is too short for this test")
    assert code == 130, stderr
    from gfocli.results import open_results

    with open_results(out) as rf:
        done = rf.steps_done
        assert done > 0 and rf.partial
        c = rf.read("contact/wrench")
    full = tmp_path / "full.h5"
    result = invoke("run", src, "-o", full, "--steps", str(done))
    assert result.exit_code in (0, 1), result.output
    np.testing.assert_allclose(c, read(full, "contact/wrench"), rtol=0, atol=1e-9)


def test_mini_scenario_text_is_valid():
    """The stand-in scenario is valid YAML for the real loader (guards the tests above)."""
    from gfocli.scenario import Scenario

    sc = Scenario.from_text(textwrap.dedent(MINI_SCENARIO), "mini.yaml")
    assert sc.name == "mini-pinch"


def test_run_section_vi_options_reach_the_settings(tmp_path):
    """Every Section VI switch of `gfo run` lands in the solver settings and the run writes its file."""
    from gfocli.results import open_results

    sc = inputs.load_scenario(SCENARIOS / "allegro-pinch.yaml")
    s = inputs.solver_settings(
        sc, sigma_tau=0.5, hysteresis=0.1, resolve_violations=False, self_evaluation=False, predictor=False,
        affine_decomposition=True,
    )
    assert (s.sigma_tau, s.hysteresis, s.resolve_violations, s.self_evaluation, s.predictor) == (
        0.5, 0.1, False, False, False
    )
    assert s.affine_decomposition
    out = tmp_path / "vi.h5"
    res = CliRunner().invoke(cli, [
        "-q", "run", str(SCENARIOS / "allegro-pinch.yaml"), "-o", str(out), "--steps", "5",
        "--solver", "newton", "--sigma-tau", "0.5", "--hysteresis", "0.1", "--no-resolve",
        "--no-self-evaluation", "--no-predictor",
    ])
    assert res.exit_code in (0, 1), res.output
    with open_results(out) as r:
        assert r.steps_done == 5


# -- conventions: global options anywhere, --json, -o, unwritable outputs, ETA ------------------------------
def test_global_options_after_the_subcommand(mini, use_builder, tmp_path):
    use_builder(steps=3, infeasible=(1,))
    result = invoke("run", mini, "-q", "-o", tmp_path / "q.h5")
    assert result.exit_code == 1 and result.stdout == "" and result.stderr == ""
    result = invoke("run", mini, "-o", tmp_path / "v.h5", "-v")
    assert "step 1 (t = 0.01 s): infeasible" in result.stderr  # -v after the subcommand: per-step lines
    result = invoke("check", "feasibility", mini, "-q")
    assert result.exit_code == 1 and result.stdout == ""
    result = invoke("run", tmp_path / "nope.yaml", "--debug")
    from gfocli.exceptions import ScenarioError

    assert isinstance(result.exception, ScenarioError)  # --debug after the subcommand lets it through


def test_run_json(mini, use_builder, tmp_path):
    use_builder(steps=6, infeasible=(2, 3))
    out = tmp_path / "r.h5"
    result = invoke("run", mini, "-o", out, "--json")
    assert result.exit_code == 1
    doc = json.loads(result.stdout)  # the whole stdout is one JSON document
    assert doc["scenario"] == "mini-pinch" and doc["output"] == str(out)
    assert doc["status_counts"] == {"optimal": 4, "infeasible": 2} and doc["steps_done"] == 6
    assert doc["not_optimal"] == {"infeasible": [[0.02, 0.03]]} and doc["all_optimal"] is False
    assert doc["wall_time"] >= doc["solve_time"] >= 0


def test_report_json_output_alias_and_format(mini, use_builder, tmp_path, monkeypatch):
    from gfocli.report import figures

    monkeypatch.setattr(figures, "FIGURES", {"norms": figures.FIGURES["norms"]})  # one figure is enough here
    use_builder(steps=6)
    a = tmp_path / "a.h5"
    invoke("run", mini, "-o", a)
    result = invoke("report", a, "-o", tmp_path / "rep", "--format", "svg", "--json")
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout)
    assert doc["html"] == str(tmp_path / "rep" / "report.html")
    assert doc["figures"] and all(f.endswith(".svg") for f in doc["figures"])
    assert doc["summaries"][0]["status_counts"]["optimal"] == 6
    assert doc["summaries"][0]["min_residual"] is not None


def test_unwritable_output_is_exit_2(mini, use_builder, tmp_path):
    use_builder(steps=3)
    a = tmp_path / "a.h5"
    invoke("run", mini, "-o", a)
    blocker = tmp_path / "file"
    blocker.write_text("")
    for args in (("report", a, "-o", blocker / "rep"), ("export", a, "-o", blocker / "a.csv")):
        result = invoke(*args)
        assert result.exit_code == 2, (args, result.output)
        assert str(blocker) in one_line_error(result)


def test_export_command(mini, use_builder, tmp_path):
    use_builder(steps=5)
    a = tmp_path / "a.h5"
    invoke("run", mini, "-o", a)
    result = invoke("export", a)
    assert result.exit_code == 0, result.output
    csv_path = tmp_path / "a.csv"
    assert "5 steps x" in result.stdout and str(csv_path) in result.stdout
    header = csv_path.read_text().splitlines()[0].split(",")
    assert "joint_torque:finger_l [N m]" in header and "solver_solve_time [s]" in header
    result = invoke("export", a)  # never overwrites without --force
    assert result.exit_code == 2 and "exists; pass --force" in one_line_error(result)
    result = invoke("export", a, "--force", "--format", "parquet", "-o", tmp_path / "t" / "a.parquet", "--json")
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout)
    assert doc["rows"] == 5 and doc["format"] == "parquet" and Path(doc["output"]).exists()


def test_eta_waits_for_a_window_of_steps():
    from gfocli.cli.progress import Eta

    eta = Eta(total=1000, window=5.0, min_steps=10, min_seconds=1.0)
    assert eta.update(1, now=0.0) is None  # the first step (model loading, compiling) takes 30 s
    assert eta.update(2, now=30.0) is None
    # then 10 ms per step
    left = [eta.update(k, now=30.0 + 0.01 * (k - 2)) for k in range(3, 600)]
    assert all(x is None for x in left[:7])  # fewer than 10 steps in the window
    assert left[-1] == pytest.approx((1000 - 599) * 0.01, rel=1e-6)  # the recent rate, not the mean of 30 s


def test_a_slow_warm_up_says_it_is_compiling(monkeypatch):
    """Issue 22: the first run's compile is announced (and timed), a cache load says nothing."""
    import time as _time

    from gfocli.solvers import warmup

    lines: list[str] = []
    monkeypatch.setattr(warmup, "COMPILING_AFTER_S", 0.05)
    monkeypatch.setattr(warmup, "PROGRESS_EVERY_S", 0.05)
    monkeypatch.setattr(warmup, "_solve_a_pinch", lambda method, also=(), blocks=True: _time.sleep(0.3))
    warmup.warm_up("newton", lines.append)
    assert lines[0].startswith("compiling the solver's kernels once")
    assert any("still compiling" in line for line in lines[1:-1])
    assert lines[-1].startswith("  compiled in")
    lines.clear()
    monkeypatch.setattr(warmup, "COMPILING_AFTER_S", 5.0)
    monkeypatch.setattr(warmup, "_solve_a_pinch", lambda method, also=(), blocks=True: None)
    warmup.warm_up("newton", lines.append)
    assert lines == []
