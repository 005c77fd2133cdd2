"""``gfo bench latency``: CPU time per call of the online API (:class:`gfocli.GraspOptimizer`) on the case
studies and on a random bottle grasp, warm, as a control loop calls it; beside it, in the same process,
the per-step path of ``gfo run`` (:class:`~gfocli.solvers.sequence.SequenceSolver`) on the same problems,
whose answers the API must give (status equal, forces to 1e-12 relative). The ``<case>-state`` rows time
a control loop that brings the robot's state: ``ScenarioProblems.problem(q, qd, qdd, h_e=...,
object_pose=...)`` and the solve of that problem, per call."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..model.problem import GraspProblem
from .case_studies import build_problems, scenario_paths
from .solvers import _blas_limit

#: default steps of each case study and of the random grasp; the random grasp's size n (N = 3n)
LATENCY_STEPS, RANDOM_STEPS, RANDOM_N = 1000, 1000, 10


@dataclass(frozen=True)
class LatencyRow:
    """The online API on one scenario of ``gfo bench latency``.

    Args:
        scenario: ``n10``, ``n6`` (the case studies' first steps), ``n10-state``, ``n6-state`` (the same
            steps from the robot states: the problem built and solved per call) or ``random`` (a bottle
            grasp of :mod:`gfocli.bench.problems`, its load turning 1 mrad per step).
        n, N: contacts and joints.
        calls: warm calls timed (every step but the first, a cold start).
        p50_us, p99_us, max_us: process CPU time per call of ``GraspOptimizer.solve(G, J, h_e, tau_e)``
            [us] (``time.process_time_ns`` around the call; the arrays were built before); on a state
            row of ``ScenarioProblems.problem(q, qd, qdd, ...)`` and ``GraspOptimizer.solve(problem)``.
        wall_p50_us: the median in wall time.
        sequence_p50_us: median CPU time of ``SequenceSolver.solve(problem)`` (``gfo run``'s per-step
            path) on the same steps in the same process; ratio: ``p50_us / sequence_p50_us``.
        first_call_us: CPU time of the first (cold) call: phase I and Newton.
        optimal: calls that ended optimal; same_status: the statuses equal the sequence solver's at every
            step; max_rel_diff: largest ``max|c - c_ref| / max|c_ref|`` over the steps.
        blas_threads: BLAS threads during the run (None: not limited).
        problem_p50_us: on a state row, the median CPU time of the ``problem(...)`` part of a call (None
            on the other rows).
    """

    scenario: str
    n: int
    N: int
    calls: int
    p50_us: float
    p99_us: float
    max_us: float
    wall_p50_us: float
    sequence_p50_us: float
    ratio: float
    first_call_us: float
    optimal: int
    same_status: bool
    max_rel_diff: float
    blas_threads: int | None = None
    problem_p50_us: float | None = None


def _warm_up(problems: Sequence[GraspProblem]) -> None:
    """Untimed: the kernels loaded (or compiled) and the compiled warm step found, by both paths."""
    from ..api.optimizer import GraspOptimizer
    from ..solvers.sequence import SequenceSolver
    from ..solvers.settings import SolverSettings

    p0 = problems[0]
    opt = GraspOptimizer(p0.contacts, p0.tau_L, p0.tau_H, weights=p0.weights)
    seq = SequenceSolver(SolverSettings())
    for p in problems[:3]:
        opt.solve(np.array(p.G), np.array(p.J), np.array(p.h_e), np.array(p.tau_e))
        seq.solve(p)


def latency_on(scenario: str, problems: Sequence[GraspProblem], blas_threads: int | None = None) -> LatencyRow:
    """Time the online API over ``problems`` in order (one optimizer, warm from call to call), then the
    sequence solver over the same problems; compare their answers."""
    from ..api.optimizer import GraspOptimizer

    _warm_up(problems)
    p0 = problems[0]
    steps = [(np.array(p.G), np.array(p.J), np.array(p.h_e), np.array(p.tau_e)) for p in problems]
    opt = GraspOptimizer(p0.contacts, p0.tau_L, p0.tau_H, weights=p0.weights)
    cpu, wall, sols = [], [], []
    clock, cpu_clock = time.perf_counter_ns, time.process_time_ns
    for G, J, h_e, tau_e in steps:
        w0, c0 = clock(), cpu_clock()
        sol = opt.solve(G, J, h_e, tau_e)
        c1, w1 = cpu_clock(), clock()
        cpu.append(c1 - c0)
        wall.append(w1 - w0)
        sols.append(sol)
    return _row(scenario, problems, cpu, wall, sols, blas_threads)


def latency_on_states(scenario: str, path: Path, steps: int, blas_threads: int | None = None) -> LatencyRow:
    """Time a control loop that brings the robot's state: per call ``problem_from_scenario(path).problem(q,
    qd, qdd, h_e=..., object_pose=...)`` of the scenario's step k (its states taken out before) and the
    optimizer's solve of it, over the first ``steps`` steps in order; then the sequence solver on ``gfo
    run``'s problems of the same steps, and their answers compared."""
    from ..api.optimizer import GraspOptimizer
    from ..api.scenario_problem import problem_from_scenario
    from ..build.builder import ProblemBuilder

    grasp = problem_from_scenario(path)
    run = ProblemBuilder(grasp.scenario)  # gfo run's problems of the same steps, the reference
    problems = [run.problem(k) for k in range(min(steps, grasp.steps))]
    _warm_up(problems)
    states = []
    for k in range(len(problems)):
        s = grasp.state(k)
        R, p = s.object_pose
        states.append((np.array(s.q), np.array(s.qd), np.array(s.qdd), np.array(s.h_e), (np.array(R), np.array(p))))
    for q, qd, qdd, h_e, pose in states[:3]:  # untimed: the state kernel loaded (or compiled)
        grasp.problem(q, qd, qdd, h_e=h_e, object_pose=pose)
    p0 = problems[0]
    opt = GraspOptimizer(p0.contacts, p0.tau_L, p0.tau_H, weights=p0.weights)
    cpu, wall, sols, build = [], [], [], []
    clock, cpu_clock = time.perf_counter_ns, time.process_time_ns
    for q, qd, qdd, h_e, pose in states:
        w0, c0 = clock(), cpu_clock()
        problem = grasp.problem(q, qd, qdd, h_e=h_e, object_pose=pose)
        cm = cpu_clock()
        sol = opt.solve(problem)
        c1, w1 = cpu_clock(), clock()
        cpu.append(c1 - c0)
        build.append(cm - c0)
        wall.append(w1 - w0)
        sols.append(sol)
    row = _row(scenario, problems, cpu, wall, sols, blas_threads)
    built = np.asarray(build[1:], dtype=float) / 1e3
    return replace(row, problem_p50_us=float(np.median(built)) if built.size else math.nan)


def _row(scenario: str, problems: Sequence[GraspProblem], cpu: list[int], wall: list[int], sols: list[Any],
         blas_threads: int | None) -> LatencyRow:
    """The row of the timed calls (CPU and wall times [ns] and solutions per step), after the sequence
    solver has solved the same problems in this process (its median, statuses and forces compared)."""
    from ..solvers.sequence import SequenceSolver
    from ..solvers.settings import SolverSettings

    p0 = problems[0]
    clock = time.process_time_ns
    seq = SequenceSolver(SolverSettings())
    seq_cpu, refs = [], []
    for p in problems:
        c0 = clock()
        r = seq.solve(p)
        seq_cpu.append(clock() - c0)
        refs.append(r)
    same = all(s.status_code == int(r.status) for s, r in zip(sols, refs, strict=True))
    diffs = [
        float(np.max(np.abs(s.forces - r.c)) / np.max(np.abs(r.c)))
        for s, r in zip(sols, refs, strict=True) if r.feasible
    ]
    a = np.asarray(cpu[1:], dtype=float) / 1e3
    aw = np.asarray(wall[1:], dtype=float) / 1e3
    seq_p50 = float(np.median(np.asarray(seq_cpu[1:], dtype=float))) / 1e3 if len(seq_cpu) > 1 else math.nan
    p50 = float(np.median(a)) if a.size else math.nan
    return LatencyRow(
        scenario=scenario, n=p0.n, N=p0.N, calls=int(a.size), p50_us=p50,
        p99_us=float(np.percentile(a, 99)) if a.size else math.nan, max_us=float(a.max()) if a.size else math.nan,
        wall_p50_us=float(np.median(aw)) if aw.size else math.nan, sequence_p50_us=seq_p50,
        ratio=p50 / seq_p50 if seq_p50 > 0 else math.nan, first_call_us=cpu[0] / 1e3,
        optimal=sum(s.ok for s in sols[1:]), same_status=same, max_rel_diff=max(diffs) if diffs else math.nan,
        blas_threads=blas_threads,
    )


def latency_benchmark(
    *,
    scenarios: Sequence[str] = ("n10", "n6"),
    states: bool = True,
    random_n: int | None = RANDOM_N,
    steps: int = LATENCY_STEPS,
    random_steps: int = RANDOM_STEPS,
    seed: int = 0,
    blas_threads: int | None = 1,
    scenario_dir: Path | None = None,
    on_row: Callable[[LatencyRow], None] | None = None,
    on_note: Callable[[str], None] | None = None,
) -> list[LatencyRow]:
    """``gfo bench latency``: one row per case study (their first ``steps`` steps), with ``states`` one
    more per case study from its robot states (``<case>-state``: the problem built and solved per call)
    and, unless ``random_n`` is None, one for a random bottle grasp of ``random_n`` contacts
    (``random_steps`` steps, seed ``seed + random_n``). BLAS limited to ``blas_threads`` as in ``gfo bench
    solvers``. A case study with fewer than ``steps`` steps is measured on all of its steps, and
    ``on_note`` told so (one line per case study)."""
    from .problems import bottle_sequence

    paths = scenario_paths(scenarios, scenario_dir)
    rows: list[LatencyRow] = []
    with _blas_limit(blas_threads) as limiter:
        threads = blas_threads if limiter is not None else None
        work: list[tuple[str, Path | int]] = []
        for name, path in paths.items():
            work.append((name, path))
            if states:
                work.append((f"{name}-state", path))
        if random_n is not None:
            work.append(("random", int(random_n)))
        capped: set[Path] = set()
        for name, source in work:
            if name.endswith("-state") and isinstance(source, Path):
                row = latency_on_states(name, source, steps, threads)
            else:
                problems = (build_problems(source, steps)[0] if isinstance(source, Path)
                            else bottle_sequence(int(source), random_steps, seed=seed + int(source)))
                row = latency_on(name, problems, threads)
            rows.append(row)
            if isinstance(source, Path) and row.calls + 1 < steps and source not in capped:
                capped.add(source)  # every step but the first (cold) one is timed
                if on_note is not None:
                    on_note(f"{name.removesuffix('-state')}: the scenario has {row.calls + 1} steps, fewer than "
                            f"the {steps} asked: measured on all {row.calls + 1}")
            if on_row is not None:
                on_row(row)
    return rows


def format_latency_table(rows: Sequence[LatencyRow]) -> str:
    """The rows as text."""
    from .case_studies import cell

    lines = [
        f"  {'scenario':<11}{'n':>4}{'N':>5}{'calls':>7}{'p50':>8}{'p99':>8}{'max':>8}{'wall p50':>10}"
        f"{'problem':>9}{'run p50':>9}{'ratio':>7}{'first':>8}{'opt':>6}  {'same':<5}{'max diff':>9}",
    ]
    for r in rows:
        lines.append(
            f"  {r.scenario:<11}{r.n:>4}{r.N:>5}{r.calls:>7}{cell(r.p50_us, '.1f'):>8}{cell(r.p99_us, '.1f'):>8}"
            f"{cell(r.max_us, '.0f'):>8}{cell(r.wall_p50_us, '.1f'):>10}{cell(r.problem_p50_us, '.1f'):>9}"
            f"{cell(r.sequence_p50_us, '.1f'):>9}{cell(r.ratio, '.2f'):>7}{cell(r.first_call_us, '.0f'):>8}"
            f"{r.optimal:>6}  {'yes' if r.same_status else 'NO':<5}{cell(r.max_rel_diff, '.1e'):>9}"
        )
    lines.append(
        "  CPU time per call [us] of GraspOptimizer.solve(G, J, h_e, tau_e), warm (the first, cold, call apart:"
        " 'first');\n  <case>-state: of ScenarioProblems.problem(q, qd, qdd, h_e=..., object_pose=...) and the solve"
        " of that problem\n  (problem: its median of the problem part);"
        " run p50: SequenceSolver.solve (gfo run's per-step path) on the same steps, same process;\n"
        "  ratio: p50 / run p50; same: statuses equal at every step; max diff: largest relative force difference"
        " to gfo run's path."
    )
    return "\n".join(lines)


__all__ = ["LATENCY_STEPS", "LatencyRow", "RANDOM_N", "RANDOM_STEPS", "format_latency_table", "latency_benchmark",
           "latency_on", "latency_on_states"]
