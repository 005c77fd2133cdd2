"""The warm-up (gfocli/solvers/warmup.py): what the first run compiles, and how (issue 22)."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from gfocli.model.cost import Cost
from gfocli.model.solve_result import Status
from gfocli.solvers import kernels, warmup

ROOT = Path(__file__).resolve().parents[1]


def _python(code: str, **env: str) -> str:
    """``code`` in a new interpreter on this worktree's gfocli; its stdout."""
    full_env = {**os.environ, "PYTHONPATH": str(ROOT), **env}
    done = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True,
                          env=full_env, timeout=900, check=True)
    return done.stdout


def test_the_pinch_start_is_strictly_feasible():
    """The optimiser's kernels compile from PINCH_START without phase I only if it is strictly feasible
    (else the step would take phase I, in this process): balanced, inside both friction cones, within the
    torque limits."""
    problem = warmup._pinch()
    c = warmup.PINCH_START
    assert np.allclose(problem.G @ c, problem.h_e, atol=1e-12)
    cost = Cost(problem)
    assert cost.is_interior(c) and cost.lambda_min(c) >= 0.49
    assert np.all(problem.residuals(c) > 0)


def test_the_optimiser_compiles_without_phase_one(monkeypatch):
    """The warm-up's own part (while the helper compiles phase I) never calls phase I, and takes the full
    step and the warm step: both optimal, the second warm."""
    def no_phase_one(*args, **kwargs):
        raise AssertionError("phase I called")

    monkeypatch.setattr(kernels, "phase_one_packed", no_phase_one)
    seen = []
    from gfocli.solvers import sequence

    real = sequence.SequenceSolver.solve

    def solve(self, problem):
        result = real(self, problem)
        seen.append(result)
        return result

    monkeypatch.setattr(sequence.SequenceSolver, "solve", solve)
    warmup._compile_optimiser(warmup._pinch(), "newton")
    assert [r.status for r in seen] == [Status.OPTIMAL, Status.OPTIMAL]
    assert all(r.info["initial_point"] == "warm" for r in seen)
    assert np.allclose(seen[1].c, seen[0].c, rtol=1e-9)


def test_a_cold_cache_starts_a_helper_that_fills_it(monkeypatch, tmp_path):
    """With phase I missing from the cache, the warm-up starts a helper process, waits for it, and then
    solves the pinch; the helper leaves no process behind. (Here the cache is warm, so the helper only
    loads: the point is the protocol, not the time.)"""
    started = []
    real = warmup._start_helper

    def start(work):
        proc = real(work)
        started.append((work, proc))
        return proc

    monkeypatch.setattr(warmup, "_needs_compile", lambda dispatcher: True)
    monkeypatch.setattr(warmup, "_start_helper", start)
    warmup._solve_a_pinch("newton", ("gfocli.build.state_kernel:compile_block",))
    assert len(started) == 1 and started[0][1] is not None
    assert started[0][1].returncode == 0
    assert "compile_phase_one()" in started[0][0] and "compile_block()" in started[0][0]
    with pytest.raises(ValueError, match="expected 'module:function'"):
        warmup._helper_work(["os; import shutil:rmtree"])


def test_the_cache_probe_tells_a_cold_cache_from_a_warm_one(tmp_path):
    """``_needs_compile`` reads numba's index: True for an empty cache folder, False once the kernel has
    been compiled into it (here: in this test session's cache, phase I by an earlier solve)."""
    cold = _python("""
        from gfocli.solvers import kernels, warmup
        print(warmup._needs_compile(kernels.phase_one_packed), warmup._needs_compile(kernels.solve_newton))
    """, NUMBA_CACHE_DIR=str(tmp_path))
    assert cold.split() == ["True", "True"]
    warmup.compile_phase_one()
    assert not warmup._needs_compile(kernels.phase_one_packed)


@pytest.mark.parametrize("method", ["newton", "gradient-flow"])
def test_a_run_compiles_only_its_own_kernels_once(method):
    """A run's warm-up compiles (or loads) one specialisation of each kernel it calls and none of the
    other method's: Newton never compiles the flow; no kernel twice for read-only and writable arrays."""
    out = _python(f"""
        from gfocli.solvers import kernels, warmup
        warmup.warm_up({method!r})
        for name in ("solve_newton", "warm_step_newton", "warm_block_newton", "solve_flow", "warm_step_flow",
                     "phase_one_packed"):
            print(name, len(getattr(kernels, name).signatures))
    """)
    counts = dict(line.split() for line in out.splitlines())
    newton = method == "newton"
    expected = {"solve_newton": 1 if newton else 0, "warm_step_newton": 1 if newton else 0,
                "warm_block_newton": 1 if newton else 0,
                "solve_flow": 0 if newton else 1, "warm_step_flow": 0 if newton else 1, "phase_one_packed": 1}
    assert {k: int(v) for k, v in counts.items()} == expected


@pytest.mark.skipif(not sys.platform.startswith(("linux", "darwin")), reason="SIGKILL and getppid: POSIX")
def test_the_helper_ends_when_its_parent_is_killed(tmp_path):
    """``gfo run`` SIGKILLed while its helper compiles phase I: the helper does not outlive it (here the
    helper sleeps instead of compiling, so that it is surely still running when its parent dies)."""
    import signal
    import time

    parent = subprocess.Popen([sys.executable, "-c", textwrap.dedent("""
        import time
        from gfocli.solvers import warmup
        helper = warmup._start_helper("import time; time.sleep(120)")
        print(helper.pid, flush=True)
        time.sleep(120)
    """)], stdout=subprocess.PIPE, text=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
    try:
        helper = int(parent.stdout.readline())
        time.sleep(1.0)  # armed or not yet, the helper ends (it checks its parent after arming)
        os.kill(helper, 0)  # alive
    finally:
        parent.send_signal(signal.SIGKILL)
        parent.wait()
    deadline = time.monotonic() + 30.0
    while time.monotonic() < deadline:
        try:
            os.kill(helper, 0)
        except ProcessLookupError:
            break
        # a zombie of init's is gone as soon as reaped; /proc says whether it still runs
        stat = Path(f"/proc/{helper}/stat")
        if stat.exists() and stat.read_text().split(") ")[-1].startswith("Z"):
            break
        time.sleep(0.1)
    else:
        os.kill(helper, signal.SIGKILL)
        pytest.fail("the helper outlived its SIGKILLed parent")
