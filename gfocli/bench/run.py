"""``gfo bench run``: the whole ``gfo run`` of each case study against the bare pinocchio pass over its steps
(the kinematics no run can do without), and the start-up floor (:mod:`gfocli.bench.startup_floor`)."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .case_studies import cell, scenario_paths

#: the programs timed in child processes (``python -m MODULE``): ``gfo`` itself, and the start-up floor
GFO = "gfocli.cli"
STARTUP_FLOOR = "gfocli.bench.startup_floor"


@dataclass(frozen=True)
class RunRow:
    """``gfo bench run``: one case study's whole run beside the bare pinocchio pass over its steps.

    Args:
        scenario: ``n10`` or ``n6``; steps: steps solved; solver: the run's solver label.
        run_s: wall time of ``gfo run`` in a child process, from its start to its exit, best of ``repeat``
            (start-up, reading the scenario, building, solving, writing and closing the results file,
            problem stored) [s].
        startup_s, build_s, solve_s, write_s, other_s: the run's own time split (results file
            attributes) [s]; real_time_factor: trajectory seconds per wall second of the run [-].
        kinematics_s: the bare pinocchio pass over the same steps, in this process (best of ``repeat``) [s]:
            per step forwardKinematics, updateFramePlacements, computeJointJacobians, getFrameJacobian of
            each contact frame and rnea.
        ratio: run_s / kinematics_s; build_ratio: build_s / kinematics_s.
        status_optimal: steps with status optimal.
        startup_floor_s: wall time of ``python -m gfocli.bench.startup_floor`` in a child process, best of
            ``repeat``: the imports every run makes and the load of the warm kernel from its cache [s].
        floor_ratio: ``(startup_floor_s + kinematics_s) / kinematics_s``: the least ``ratio`` any run can
            have, with building, solving and writing free.
        marginal_us: the marginal CPU time of a step of ``gfo run`` (user + system of the child, every
            thread): ``(CPU of the whole run - CPU of a run of :data:`SHORT_STEPS` steps) / (steps -
            SHORT_STEPS)``, each the least of ``repeat`` runs [us]; NaN for ``steps <= SHORT_STEPS``.
        kinematics_cpu_us: the kinematics pass's CPU time per step (least of ``repeat``) [us].
        marginal_ratio: ``marginal_us / kinematics_cpu_us`` (issue 22's target: <= 3).
    """

    scenario: str
    steps: int
    solver: str
    run_s: float
    startup_s: float
    build_s: float
    solve_s: float
    write_s: float
    other_s: float
    real_time_factor: float
    kinematics_s: float
    ratio: float
    build_ratio: float
    status_optimal: int
    startup_floor_s: float = math.nan
    floor_ratio: float = math.nan
    marginal_us: float = math.nan
    kinematics_cpu_us: float = math.nan
    marginal_ratio: float = math.nan


#: the steps of the short run whose CPU time ``gfo bench run`` takes from the whole run's (its start-up,
#: the first steps, the file's creation and closing): the rest is the marginal cost of the other steps
SHORT_STEPS = 10


def kinematics_pass(path: Path, steps: int | None = None, repeat: int = 3) -> tuple[float, int]:
    """The floor of building a scenario's problems: wall time [s] (best of ``repeat``) of a bare pinocchio
    pass over its first ``steps`` steps (forward kinematics, frame placements, joint Jacobians, the frame
    Jacobian of every contact frame, RNEA; nothing else), and the number of steps."""
    wall, _, total = kinematics_times(path, steps, repeat)
    return wall, total


def kinematics_times(path: Path, steps: int | None = None, repeat: int = 3) -> tuple[float, float, int]:
    """:func:`kinematics_pass` with its CPU time: (wall [s], CPU [s], each the least of ``repeat``,
    steps)."""
    import time

    import pinocchio as pin

    from ..build.builder import ProblemBuilder
    from ..scenario import load_scenario

    builder = ProblemBuilder(load_scenario(path))
    robot = builder.robot
    traj = builder.trajectory
    total = builder.steps if steps is None else min(int(steps), builder.steps)
    Q, V, A = robot.pinocchio_states(traj.q[:total], np.asarray(traj.qd)[:total], np.asarray(traj.qdd)[:total])
    model = robot.model
    data = model.createData()
    frames = [robot.frame_id(c.frame) for c in builder.scenario.contacts]
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    best = best_cpu = math.inf
    for _ in range(max(1, repeat)):
        t0, c0 = time.perf_counter(), time.process_time()
        for k in range(total):
            q = Q[k]
            pin.forwardKinematics(model, data, q)
            pin.updateFramePlacements(model, data)
            pin.computeJointJacobians(model, data, q)
            for f in frames:
                pin.getFrameJacobian(model, data, f, lwa)
            pin.rnea(model, data, q, V[k], A[k])
        best = min(best, time.perf_counter() - t0)
        best_cpu = min(best_cpu, time.process_time() - c0)
    return best, best_cpu, total


def whole_run(path: Path, output: Path, steps: int | None = None, method: str | None = None) -> float:
    """Wall time [s] of ``gfo run`` on a scenario in a child process (problem stored, quiet), from the
    child's start to its exit; the results file is ``output``. RuntimeError if the run fails."""
    return whole_run_times(path, output, steps, method)[0]


def whole_run_times(path: Path, output: Path, steps: int | None = None,
                    method: str | None = None) -> tuple[float, float]:
    """:func:`whole_run` with the child's CPU time (user + system, all its threads; NaN where the platform
    does not tell): (wall [s], CPU [s])."""
    import subprocess
    import sys
    import time

    try:
        import resource
    except ImportError:  # not POSIX
        resource = None  # type: ignore[assignment]

    cmd = [sys.executable, "-m", GFO, "-q", "run", str(path), "-o", str(output)]
    if steps is not None:
        cmd += ["--steps", str(int(steps))]
    if method is not None:
        cmd += ["--solver", method]
    before = resource.getrusage(resource.RUSAGE_CHILDREN) if resource is not None else None
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    cpu = math.nan
    if resource is not None and before is not None:
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if proc.returncode not in (0, 1):  # 1: some step not optimal, still a whole run
        raise RuntimeError(f"gfo run {path} failed (exit {proc.returncode}): {proc.stderr.strip()[-500:]}")
    return wall, cpu


def startup_floor() -> float:
    """Wall time [s] of ``python -m gfocli.bench.startup_floor`` in a child process, from its start to its exit
    (:mod:`gfocli.bench.startup_floor`: the imports every ``gfo run`` makes and the load of the warm kernel from
    numba's cache). RuntimeError if it fails."""
    import subprocess
    import sys
    import time

    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", STARTUP_FLOOR], capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"python -m {STARTUP_FLOOR} failed (exit {proc.returncode}): "
                           f"{proc.stderr.strip()[-500:]}")
    return wall


def run_bench(
    *,
    steps: int | None = None,
    method: str | None = None,
    scenarios: Sequence[str] = ("n10", "n6"),
    scenario_dir: Path | None = None,
    repeat: int = 3,
    on_row: Callable[[RunRow], None] | None = None,
) -> list[RunRow]:
    """The whole run of each case study against the bare pinocchio pass over the same steps.

    Args:
        steps: the first ``steps`` steps (None: all, 10001 for the case studies).
        method: solver method (None: the scenario's, as ``gfo run`` without ``--solver``).
        scenarios: short names of :data:`SCENARIOS`.
        scenario_dir: where the scenario files are (default: the repository's ``scenarios/``).
        repeat: the kinematics pass and the run are each timed this many times, interleaved, and the best
            of each kept (the run's split is that of its best run).
        on_row: called with each case study's row when it is done.
    """
    import tempfile

    from ..results import open_results

    paths = scenario_paths(scenarios, scenario_dir)
    rows: list[RunRow] = []
    startup_floor()  # untimed: compiles the warm kernel if its cache is missing (the runs would)
    with tempfile.TemporaryDirectory(prefix="gfo-bench-run-") as tmp:
        for name, path in paths.items():
            out = Path(tmp) / f"{name}.h5"
            whole_run_times(path, out, 2, method)  # untimed: every kernel of a run compiled (a first run) or cached
            kin = kin_cpu = wall = floor = cpu = cpu_short = math.inf
            a: dict[str, Any] = {}
            optimal, solver, total = 0, "", 0
            for _ in range(max(1, repeat)):  # interleaved: the machine's load falls on all alike
                kin_r, kin_cpu_r, total = kinematics_times(path, steps, 1)
                kin, kin_cpu = min(kin, kin_r), min(kin_cpu, kin_cpu_r)
                floor = min(floor, startup_floor())
                if total > SHORT_STEPS:
                    cpu_short = min(cpu_short, whole_run_times(path, out, SHORT_STEPS, method)[1])
                wall_r, cpu_r = whole_run_times(path, out, steps, method)
                cpu = min(cpu, cpu_r)
                if wall_r < wall:  # the best run, with its own split
                    wall = wall_r
                    with open_results(out) as r:
                        a = dict(r.attrs)
                        optimal = int(np.count_nonzero(r.status == 0))
                        solver = r.solver
            row = RunRow(
                scenario=name, steps=total, solver=solver, run_s=wall,
                startup_s=float(a.get("time_startup", math.nan)), build_s=float(a.get("time_build", math.nan)),
                solve_s=float(a.get("time_solve", math.nan)), write_s=float(a.get("time_write", math.nan)),
                other_s=float(a.get("time_other", math.nan)),
                real_time_factor=float(a.get("real_time_factor", math.nan)),
                kinematics_s=kin, ratio=wall / kin, build_ratio=float(a.get("time_build", math.nan)) / kin,
                status_optimal=optimal, startup_floor_s=floor, floor_ratio=(floor + kin) / kin,
                **_marginal(cpu, cpu_short, kin_cpu, total),
            )
            rows.append(row)
            out.unlink()
            if on_row is not None:
                on_row(row)
    return rows


def _marginal(cpu: float, cpu_short: float, kin_cpu: float, steps: int) -> dict[str, float]:
    """The marginal CPU time of a step [us], the kinematics pass's per step [us] and their ratio."""
    marginal = (cpu - cpu_short) / (steps - SHORT_STEPS) * 1e6 if steps > SHORT_STEPS else math.nan
    kin = kin_cpu / max(steps, 1) * 1e6
    if not (math.isfinite(marginal) and math.isfinite(kin) and kin > 0):
        return {"marginal_us": marginal, "kinematics_cpu_us": kin, "marginal_ratio": math.nan}
    return {"marginal_us": marginal, "kinematics_cpu_us": kin, "marginal_ratio": marginal / kin}


def format_run_table(rows: Sequence[RunRow]) -> str:
    """``gfo bench run``'s table: the whole run, its split, the kinematics floor and their ratio."""
    lines = [
        f"  {'case':<6}{'steps':>7}  {'run s':>7}{'start':>7}{'build':>7}{'solve':>7}{'write':>7}{'other':>7}"
        f"{'RTF':>7}  {'kin. s':>7}{'us/step':>8}  {'run/kin':>7}{'build/kin':>10}  {'floor s':>7}"
        f"{'floor/kin':>10}  {'marg us':>8}{'marg/kin':>9}  solver",
    ]
    for r in rows:
        per_step = r.kinematics_s / max(r.steps, 1) * 1e6
        lines.append(
            f"  {r.scenario:<6}{r.steps:>7}  {r.run_s:>7.2f}{cell(r.startup_s, '.2f'):>7}{cell(r.build_s, '.2f'):>7}"
            f"{cell(r.solve_s, '.2f'):>7}{cell(r.write_s, '.2f'):>7}{cell(r.other_s, '.2f'):>7}"
            f"{cell(r.real_time_factor, '.3g'):>7}  {r.kinematics_s:>7.3f}{per_step:>8.1f}"
            f"  {r.ratio:>7.2f}{cell(r.build_ratio, '.2f'):>10}  {cell(r.startup_floor_s, '.2f'):>7}"
            f"{cell(r.floor_ratio, '.2f'):>10}  {cell(r.marginal_us, '.1f'):>8}{cell(r.marginal_ratio, '.2f'):>9}"
            f"  {r.solver}"
        )
    lines.append(
        "  run: wall time of `gfo run` (a child process, problem stored) from its start to its exit; start .. other:"
        " its own\n  split (results file attributes); RTF: trajectory seconds per wall second; kin.: the bare"
        " pinocchio pass over\n  the same steps in this process (forward kinematics, frame placements, joint"
        " Jacobians, one frame Jacobian per\n  contact, RNEA), best of the repeats; run/kin: the whole run"
        " over it (the issue's target: <= 4).\n  floor: the start-up no run can avoid (`python -m"
        f" {STARTUP_FLOOR}` in a child process: the imports every\n  run makes and the warm kernel's"
        " load from numba's cache); floor/kin: (floor + kin.) / kin., the least run/kin of any run.\n"
        f"  marg us: the marginal CPU time of a step of `gfo run` (user + system, every thread): the whole run's"
        f" less a\n  {SHORT_STEPS}-step run's, over the other steps; marg/kin: over the kinematics pass's CPU"
        " time per step (issue 22's\n  target: <= 3). Each the least of the repeats; the machine's load"
        " moves both."
    )
    return "\n".join(lines)


__all__ = [
    "GFO", "SHORT_STEPS", "STARTUP_FLOOR", "RunRow", "format_run_table", "kinematics_pass", "kinematics_times",
    "run_bench", "startup_floor", "whole_run", "whole_run_times",
]
