"""``gfo run`` block by block (:mod:`gfocli.run_blocks`): the file a run step by step writes, bitwise (but
the solve times), on the case studies, with infeasible stretches, without torque limits; the warm steps
taken by the compiled block; the steps done kept when a block is interrupted or a step fails; the writer's
blocks of rows mixed with single steps."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest

import gfocli.run as run_loop
from gfocli import inputs
from gfocli.build.builder import ProblemBuilder
from gfocli.results import ResultsWriter
from gfocli.results.step_rows import StepRows
from gfocli.scenario.overrides import parse_override
from gfocli.solvers.sequence import SequenceSolver

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
#: what differs between two runs of the same steps: the times
TIMES = ("solver/solve_time",)


def _run(tmp_path: Path, name: str, tag: str, *overrides: str, per_step: bool = False, monkeypatch=None,
         **options):
    scenario = inputs.load_scenario(SCENARIOS / f"{name}.yaml", [parse_override(o) for o in overrides])
    out = tmp_path / f"{name}-{tag}.h5"
    if per_step:
        monkeypatch.setattr(run_loop, "_block_runner", lambda *a, **k: None)
    try:
        stats = run_loop.run(scenario, inputs.solver_settings(scenario), run_loop.RunOptions(out, **options))
    finally:
        if per_step:
            monkeypatch.undo()
    return out, stats


def _datasets(path: Path) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    with h5py.File(path, "r") as f:
        f.visititems(lambda n, o: out.__setitem__(n, o[()]) if isinstance(o, h5py.Dataset) else None)
    return out


def assert_same_file(a: Path, b: Path) -> None:
    """Every dataset equal bitwise (NaN where NaN), but the solve times; steps_done and complete equal."""
    da, db = _datasets(a), _datasets(b)
    assert da.keys() == db.keys()
    for name in da:
        if name in TIMES:
            continue
        x, y = da[name], db[name]
        if x.dtype.kind == "f":
            np.testing.assert_array_equal(x, y, err_msg=name)  # NaN equals NaN here
        else:
            assert np.array_equal(x, y), name
    with h5py.File(a, "r") as fa, h5py.File(b, "r") as fb:
        for key in ("steps_done", "complete", "steps_total", "solver"):
            assert fa.attrs[key] == fb.attrs[key], key


@pytest.mark.parametrize(("name", "overrides", "options"), [
    ("bottle-pouring-n10", (), {"steps": 700, "flush_every_steps": 300}),  # blocks of 128 across writer blocks of 150
    ("tri-allegro-ball", ("object.mass=1.0", "solver.method=newton"), {}),  # 82 of 126 infeasible, in stretches
    ("tri-allegro-ball", ("solver.method=newton",), {"torque_limits": False}),
    ("tri-allegro-ball", (), {}),  # the gradient flow: every step one by one, the writer's blocks all the same
    ("bottle-pouring-n6", ("object.mass=1.3",), {"steps": 400}),  # overloaded: infeasible, a cold start after each
], ids=["n10", "tri-allegro-overloaded", "tri-allegro-no-limits", "tri-allegro-flow", "n6-overloaded"])
def test_the_block_path_writes_the_per_step_file(tmp_path, monkeypatch, name, overrides, options):
    calls = {"solve": 0}
    solve = SequenceSolver.solve

    def counted(self, problem):
        calls["solve"] += problem.n > 2  # not the warm-up's pinch
        return solve(self, problem)

    monkeypatch.setattr(SequenceSolver, "solve", counted)
    blocks, sb = _run(tmp_path, name, "blocks", *overrides, **options)
    one_by_one = calls["solve"]
    steps, ss = _run(tmp_path, name, "steps", *overrides, per_step=True, monkeypatch=monkeypatch, **options)
    assert sb.status_counts == ss.status_counts and sb.steps_done == ss.steps_done
    assert sb.not_optimal_steps == ss.not_optimal_steps
    assert_same_file(blocks, steps)
    # the warm steps went through the compiled block: one by one only a cold start, a changed G and the like
    optimal = sb.status_counts.get("optimal", 0)
    if name == "bottle-pouring-n10":
        assert one_by_one <= 3, one_by_one
    if "flow" not in sb.solver:
        assert one_by_one <= sb.steps_done - optimal + 1 + sb.steps_done // 20, (one_by_one, sb.status_counts)


def test_an_interrupted_block_keeps_its_steps_done(tmp_path, monkeypatch):
    """A KeyboardInterrupt in the middle of a block (in the compiled block's second call): the file holds
    every step solved before it, as a run of that many steps writes them."""
    calls = {"n": 0}
    solve_block = SequenceSolver.solve_block

    def interrupted(self, template, steps, start, out, stats):
        calls["n"] += steps[0].shape[0] > 2  # not the warm-up's block of two steps
        if calls["n"] == 2:
            raise KeyboardInterrupt
        return solve_block(self, template, steps, start, out, stats)

    monkeypatch.setattr(SequenceSolver, "solve_block", interrupted)
    partial, stats = _run(tmp_path, "bottle-pouring-n10", "partial", steps=300, flush_every_steps=300)
    monkeypatch.undo()
    assert stats.interrupted and stats.steps_done == 128  # the first block: step 0 by itself, then 1..127
    with h5py.File(partial, "r") as f:
        assert f.attrs["steps_done"] == 128 and not f.attrs["complete"]
    full, _ = _run(tmp_path, "bottle-pouring-n10", "full", steps=128, flush_every_steps=300)
    a, b = _datasets(partial), _datasets(full)
    for name in ("contact/wrench", "joint/torque", "solver/status", "hand/load_share"):
        np.testing.assert_array_equal(a[name][:128], b[name], err_msg=name)


def test_an_interrupt_at_a_blocks_progress_call_keeps_the_block(tmp_path):
    """The progress callback at the end of a compiled block (``(k, t, None)``) raising KeyboardInterrupt
    (what a signal there raises) ends the run with that block's steps saved."""
    seen: list[tuple[int, object]] = []

    def stop_at_first_block(k, t, result):
        seen.append((k, result))
        if result is None:
            raise KeyboardInterrupt

    scenario = inputs.load_scenario(SCENARIOS / "bottle-pouring-n10.yaml")
    out = tmp_path / "stopped.h5"
    stats = run_loop.run(scenario, inputs.solver_settings(scenario), run_loop.RunOptions(out, steps=500),
                         on_step=stop_at_first_block)
    assert seen[0][0] == 0 and seen[0][1] is not None  # the first step, solved by itself: its result
    assert seen[-1] == (127, None)
    assert stats.interrupted and stats.steps_done == 128


def test_a_failing_step_in_a_block_keeps_the_steps_before(tmp_path, monkeypatch):
    """An error raised by a step (here the third solved one by one) propagates, and the file keeps the two
    steps before it, marked partial."""
    calls = {"n": 0}
    solve = SequenceSolver.solve

    def failing(self, problem):
        calls["n"] += problem.n > 2  # not the warm-up's pinch
        if calls["n"] == 3:
            raise RuntimeError("a step failed")
        return solve(self, problem)

    monkeypatch.setattr(SequenceSolver, "solve", failing)
    monkeypatch.setattr(SequenceSolver, "solve_block", lambda self, template, steps, start, out, stats: start)
    scenario = inputs.load_scenario(SCENARIOS / "bottle-pouring-n10.yaml")
    out = tmp_path / "failed.h5"
    with pytest.raises(RuntimeError, match="a step failed"):
        run_loop.run(scenario, inputs.solver_settings(scenario), run_loop.RunOptions(out, steps=50))
    with h5py.File(out, "r") as f:
        assert f.attrs["steps_done"] == 2 and not f.attrs["complete"]
        assert np.isfinite(f["contact/wrench"][:2]).any(axis=(1, 2)).all()


def test_write_block_between_single_steps_writes_the_same_file(tmp_path):
    """The writer's blocks of rows (split where the writer's own blocks end) mixed with single steps: the
    file that single steps alone write, bitwise."""
    scenario = inputs.load_scenario(SCENARIOS / "bottle-pouring-n10.yaml")
    builder = ProblemBuilder(scenario)
    seq = SequenceSolver(inputs.solver_settings(scenario))
    steps = []
    for k in range(40):
        p = builder.problem(k)
        steps.append((float(builder.times[k]), p, seq.solve(p), builder.geometry(k), None, None))

    def writer(path):
        return ResultsWriter(
            path, scenario_text=scenario.text, solver_name="newton", contacts=builder.contact_set,
            joint_names=builder.joint_names, steps_total=40, flush_every_steps=14,
            robot_joint_names=builder.robot_joint_names,
        )

    with writer(tmp_path / "steps.h5") as w:
        for k, s in enumerate(steps):
            w.write_step(k, s[0], s[1], s[2], geometry=s[3])
    with writer(tmp_path / "mixed.h5") as w:
        for k in range(3):
            w.write_step(k, steps[k][0], steps[k][1], steps[k][2], geometry=steps[k][3])
        w.write_block(3, StepRows.of_steps(steps[3:25]), steps[3][1].weights)  # over two writer blocks of 7
        w.write_step(25, steps[25][0], steps[25][1], steps[25][2], geometry=steps[25][3])
        w.write_block(26, StepRows.of_steps(steps[26:40]), steps[26][1].weights)
        with pytest.raises(ValueError, match="expected step 40"):
            w.write_block(39, StepRows.of_steps(steps[39:40]), steps[39][1].weights)
    a, b = _datasets(tmp_path / "steps.h5"), _datasets(tmp_path / "mixed.h5")
    assert a.keys() == b.keys()
    for name in a:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)


def test_a_short_flush_period_makes_short_blocks(tmp_path):
    """``flush_every_steps`` 4: the run's blocks are of 2 steps (the writer hands over every 2), so a step
    is on disk as soon as a run step by step would put it there; the progress calls say so."""
    ends: list[int] = []
    scenario = inputs.load_scenario(SCENARIOS / "bottle-pouring-n10.yaml")
    run_loop.run(scenario, inputs.solver_settings(scenario),
                 run_loop.RunOptions(tmp_path / "short.h5", steps=12, flush_every_steps=4),
                 on_step=lambda k, t, result: ends.append(k) if result is None else None)
    assert ends == [1, 3, 5, 7, 9, 11]  # 0-1 (step 0 by itself, a cold start), 2-3, 4-5, ...


def test_the_steps_of_a_compiled_block_get_their_own_solve_times(tmp_path):
    """``solver/solve_time`` of a block's warm steps: the call's wall time split by each step's cycles
    (the kernel's counter), so they differ from step to step and add up to the run's solve time; equal
    shares where there is no counter."""
    from gfocli.run_blocks import _shares

    out, stats = _run(tmp_path, "bottle-pouring-n10", "times", steps=600)
    with h5py.File(out, "r") as f:
        times = f["solver/solve_time"][()]
    assert (times > 0).all()
    assert times.sum() == pytest.approx(stats.solve_time, rel=0.05)  # (steps by themselves time inside solve)
    block = times[1:128]  # the first compiled call: steps 1..127
    assert np.unique(block).size > 64  # not one share for all
    np.testing.assert_allclose(_shares(1.0, np.zeros(4)), 0.25)
    np.testing.assert_allclose(_shares(2.0, np.array([1.0, 3.0])), [0.5, 1.5])
