"""``gfo bench solvers``: newton, the paper's gradient flow (Dikin) and Clarabel (the SOCP form of eq. 18) on
the same steps, cold and warm, on the case studies and on synthetic bottle grasps of any size
(:mod:`gfocli.bench.problems`); process CPU time and wall time per step."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..model.problem import GraspProblem
from ..model.solve_result import SolveResult, Status
from ..solvers.settings import SolverSettings
from .case_studies import build_problems, cell, scenario_paths

#: the methods ``gfo bench solvers`` compares, in the order they solve each step; each with its defaults
SOLVER_SETTINGS: dict[str, SolverSettings] = {
    "newton": SolverSettings(method="newton"),
    "gradient-flow": SolverSettings(method="gradient-flow", step_rule="dikin"),
    "clarabel": SolverSettings(method="clarabel"),
}
#: the baseline of the ratios
BASELINE = "clarabel"
#: default sizes n of the random bottle grasps (N = 3n joints)
RANDOM_SIZES = (6, 10, 20, 40, 80)
#: default steps: case studies, random grasps; cold solves on this many of them (evenly spaced)
SOLVER_STEPS, RANDOM_STEPS, COLD_STEPS = 200, 50, 10
#: solves of the infeasible step per method
INFEASIBLE_REPEATS = 3


@dataclass(frozen=True)
class SolverRow:
    """One solver and start on one scenario of ``gfo bench solvers``.

    Args:
        scenario: ``n10``, ``n6`` (case studies), ``random`` (bottle grasps of
            :mod:`gfocli.bench.problems`) or ``<name>-infeasible`` (a step of it with its load scaled up
            until infeasible).
        n, N: contacts and joints; n_active: active torque constraints (of the first step).
        solver: ``newton``, ``gradient-flow`` or ``clarabel``; start: ``cold`` (a fresh solve, no warm
            start) or ``warm`` (the method's own :class:`SequenceSolver`, carrying its own warm start;
            the first step of the sequence, a cold start, is not counted).
        median_us, p90_us, max_us: process CPU time per step [us] (``time.process_time_ns`` around the
            solve); wall_median_us, wall_p90_us, wall_max_us: the same in wall time.
        steps: steps timed; optimal, infeasible: of those, how many ended with that status.
        max_rel_cost_gap: largest ``(Phi - Phi_best) / |Phi_best|`` over the steps, ``Phi_best`` the
            smallest cost any method and start reached at that step (inf when this one found no forces
            where another did; None for the infeasible step).
        iterations_median: median optimisation iterations per step (initial point included).
        first_call_us: CPU time of the untimed warm-up solve of the scenario's first step (the first call's
            extra cost: imports, compilation, caches), cold rows only.
        core_median_us: clarabel only: median CPU time of Clarabel itself (setup and solve, without
            building the SOCP and checking the result).
        blas_threads: BLAS threads during the run (None: not limited, see :func:`solver_benchmark`).
    """

    scenario: str
    n: int
    N: int
    n_active: int
    solver: str
    start: str
    median_us: float
    p90_us: float
    max_us: float
    wall_median_us: float
    wall_p90_us: float
    wall_max_us: float
    steps: int
    optimal: int
    infeasible: int
    max_rel_cost_gap: float | None
    iterations_median: float
    first_call_us: float | None = None
    core_median_us: float | None = None
    blas_threads: int | None = None


@dataclass
class _Timed:
    """The solves of one method and start: per step index, CPU and wall time [ns] and the result."""

    cpu: list[int]
    wall: list[int]
    results: dict[int, SolveResult]


def _timed_solve(solve_once: Callable[[], SolveResult], timed: _Timed, k: int) -> None:
    import time

    w0, c0 = time.perf_counter_ns(), time.process_time_ns()
    result = solve_once()
    c1, w1 = time.process_time_ns(), time.perf_counter_ns()
    timed.cpu.append(c1 - c0)
    timed.wall.append(w1 - w0)
    timed.results[k] = result


def cold_indices(steps: int, cold_steps: int) -> list[int]:
    """``cold_steps`` step indices spread evenly over ``steps`` (all when fewer)."""
    if cold_steps >= steps:
        return list(range(steps))
    return sorted({int(round(x)) for x in np.linspace(0, steps - 1, max(cold_steps, 1))})


def _quantiles(ns: Sequence[int]) -> tuple[float, float, float]:
    if not ns:
        return math.nan, math.nan, math.nan
    a = np.asarray(ns, dtype=float) / 1e3
    return float(np.median(a)), float(np.percentile(a, 90)), float(a.max())


def time_solvers(
    problems: Sequence[GraspProblem],
    methods: dict[str, SolverSettings] | None = None,
    cold: Sequence[int] | None = None,
    warm: bool = True,
) -> dict[tuple[str, str], _Timed]:
    """Solve the steps in order, interleaved: at each step every method in turn, warm (its own
    :class:`SequenceSolver`) and, at the steps in ``cold`` (default: all), cold. Returns the timings by
    ``(method, start)``."""
    from functools import partial

    from ..solvers.sequence import SequenceSolver
    from ..solvers.solve import solve

    methods = SOLVER_SETTINGS if methods is None else methods
    cold_set = set(range(len(problems)) if cold is None else cold)
    seqs = {m: SequenceSolver(replace(s, warm_start=True, sigma_tau=None, split=None)) for m, s in methods.items()}
    out = {(m, start): _Timed([], [], {}) for m in methods for start in ("cold", "warm")}
    for k, p in enumerate(problems):
        for m, s in methods.items():
            # each solve gets its own copy of the step, built before the clock starts: what one solve
            # caches on the problem (G^+) must not make the next one cheaper
            if k in cold_set:
                _timed_solve(partial(solve, replace(p), s), out[(m, "cold")], k)
            if warm:
                _timed_solve(partial(seqs[m].solve, replace(p)), out[(m, "warm")], k)
    for m in methods:
        warm_t = out[(m, "warm")]
        if warm_t.cpu:  # the sequence's first step is a cold start: not a warm time
            warm_t.cpu.pop(0)
            warm_t.wall.pop(0)
            warm_t.results.pop(0)
    return out


def _best_costs(timed: dict[tuple[str, str], _Timed]) -> dict[int, float]:
    best: dict[int, float] = {}
    for t in timed.values():
        for k, r in t.results.items():
            if r.feasible and math.isfinite(r.objective):
                best[k] = min(best.get(k, math.inf), r.objective)
    return best


def _rows(
    scenario: str, first: GraspProblem, timed: dict[tuple[str, str], _Timed], first_call: dict[str, float],
    gaps: bool = True, blas_threads: int | None = None,
) -> list[SolverRow]:
    best = _best_costs(timed) if gaps else {}
    rows = []
    for (m, start), t in timed.items():
        if not t.cpu:
            continue
        results = [t.results[k] for k in sorted(t.results)]
        gap: float | None = None
        if gaps:
            g = [
                (r.objective - best[k]) / abs(best[k]) if r.feasible and math.isfinite(r.objective) else math.inf
                for k, r in t.results.items() if k in best
            ]
            gap = max(g) if g else math.nan
        core = [r.info["clarabel_cpu_time"] * 1e6 for r in results if "clarabel_cpu_time" in r.info]
        cpu, wall = _quantiles(t.cpu), _quantiles(t.wall)
        rows.append(SolverRow(
            scenario=scenario, n=first.n, N=first.N, n_active=first.n_active, solver=m, start=start,
            median_us=cpu[0], p90_us=cpu[1], max_us=cpu[2],
            wall_median_us=wall[0], wall_p90_us=wall[1], wall_max_us=wall[2],
            steps=len(t.cpu), optimal=sum(r.status == Status.OPTIMAL for r in results),
            infeasible=sum(r.status == Status.INFEASIBLE for r in results),
            max_rel_cost_gap=gap,
            iterations_median=float(np.median([r.iterations_initial + r.iterations for r in results])),
            first_call_us=first_call.get(m) if start == "cold" else None,
            core_median_us=float(np.median(core)) if core else None,
            blas_threads=blas_threads,
        ))
    return rows


def _first_calls(problem: GraspProblem, methods: dict[str, SolverSettings]) -> dict[str, float]:
    """CPU time [us] of one untimed-in-the-table solve per method (the first call's extra cost); then, untimed,
    two steps of a sequence, so that the warm rows do not pay the first warm step's kernel load either."""
    import time

    from ..solvers.sequence import SequenceSolver
    from ..solvers.solve import solve

    out = {}
    for m, s in methods.items():
        fresh = replace(problem)
        c0 = time.process_time_ns()
        solve(fresh, s)
        out[m] = (time.process_time_ns() - c0) / 1e3
        # and a warm step, untimed: the kernel of a warm step is loaded (or compiled) here, not in the table
        seq = SequenceSolver(replace(s, warm_start=True, sigma_tau=None, split=None))
        for _ in range(2):
            seq.solve(replace(problem))
    return out


def bench_solvers_on(
    scenario: str,
    problems: Sequence[GraspProblem],
    *,
    cold_steps: int = COLD_STEPS,
    methods: dict[str, SolverSettings] | None = None,
    infeasible: bool = True,
    repeats: int = INFEASIBLE_REPEATS,
    blas_threads: int | None = None,
) -> list[SolverRow]:
    """The rows of one scenario: warm and cold on its steps, then (``infeasible``) its first step with the
    load scaled up until infeasible (:func:`gfocli.bench.problems.overloaded`), solved cold ``repeats``
    times by each method."""
    from .problems import overloaded

    methods = SOLVER_SETTINGS if methods is None else methods
    first_call = _first_calls(problems[0], methods)
    timed = time_solvers(problems, methods, cold=cold_indices(len(problems), cold_steps))
    rows = _rows(scenario, problems[0], timed, first_call, blas_threads=blas_threads)
    if "newton" in methods and len(problems) > 2:
        rows.append(block_row(scenario, problems, methods["newton"], _best_costs(timed), blas_threads))
    if infeasible:
        bad = overloaded(problems[0])
        t_inf = time_solvers([bad] * repeats, methods, warm=False)
        rows += _rows(f"{scenario}-infeasible", bad, t_inf, {}, gaps=False, blas_threads=blas_threads)
    return rows


#: passes over the steps of the ``block`` row (each from a fresh sequence)
BLOCK_PASSES = 5


def block_row(scenario: str, problems: Sequence[GraspProblem], settings: SolverSettings, best: dict[int, float],
              blas_threads: int | None = None, passes: int = BLOCK_PASSES) -> SolverRow:
    """Newton's warm steps as ``gfo run`` takes them, in compiled blocks (start ``block``): the steps stacked
    once, then ``passes`` passes (after an untimed one), each from a fresh sequence whose first step (a
    cold start, untimed) is solved by itself; a pass's CPU and wall time over its other steps (the
    compiled calls and the steps they hand back) per step, its median, p90 and max over the passes.
    Compare with Clarabel's ``warm`` row of the same steps (:func:`solver_ratios`)."""
    import time

    from ..solvers.sequence import SequenceSolver
    from ..solvers.solve import status_of

    T = len(problems)
    steps = []
    for name in ("G", "h_e", "J", "tau_e", "tau_L", "tau_H"):
        a = np.ascontiguousarray(np.stack([getattr(p, name) for p in problems]), dtype=float)
        a.setflags(write=False)
        steps.append(a)
    stacked = tuple(steps)
    cpu, wall = [], []
    out = np.empty((T, problems[0].nm + 3 * problems[0].N))
    stats = np.full((T, 5), np.nan)
    for i in range(max(1, passes) + 1):  # the first pass untimed: it loads the block's kernel
        seq = SequenceSolver(replace(settings, warm_start=True, sigma_tau=None, split=None))
        template = replace(problems[0])
        seq.solve(template)
        stats[:] = np.nan
        w0, c0 = time.perf_counter_ns(), time.process_time_ns()
        k = 1
        taken = []  # (first, stop) of each compiled call; the other steps by themselves (their results)
        alone = {}
        while k < T:
            stop = seq.solve_block(template, stacked, k, out, stats)
            if stop == k:  # the step the block cannot take: by itself, as gfo run takes it
                template = replace(problems[k])
                alone[k] = seq.solve(template)
                stop = k + 1
            else:
                taken.append((k, stop))
            k = stop
        c1, w1 = time.process_time_ns(), time.perf_counter_ns()
        if i:
            cpu.append((c1 - c0) / (T - 1))
            wall.append((w1 - w0) / (T - 1))
    codes = np.zeros(T, dtype=np.int8)
    for a, b in taken:
        codes[a:b] = status_of(stats[a:b, 0])
    for k, r in alone.items():
        codes[k] = int(r.status)
        stats[k, 1:] = r.iterations, r.objective, r.kkt_residual, r.lambda_min
    codes = codes[1:]
    gaps = [(stats[k, 2] - best[k]) / abs(best[k]) for k in range(1, T) if k in best and np.isfinite(stats[k, 2])]
    c, w = _quantiles(cpu), _quantiles(wall)
    first = problems[0]
    return SolverRow(
        scenario=scenario, n=first.n, N=first.N, n_active=first.n_active, solver="newton", start="block",
        median_us=c[0], p90_us=c[1], max_us=c[2], wall_median_us=w[0], wall_p90_us=w[1], wall_max_us=w[2],
        steps=T - 1, optimal=int(np.count_nonzero(codes == Status.OPTIMAL)),
        infeasible=int(np.count_nonzero(codes == Status.INFEASIBLE)),
        max_rel_cost_gap=max(gaps) if gaps else math.nan,
        iterations_median=float(np.nanmedian(stats[1:, 1])), blas_threads=blas_threads,
    )


def _blas_limit(threads: int | None) -> Any:
    """A context limiting BLAS threads (threadpoolctl), or a null context when not installed / None."""
    from contextlib import nullcontext

    if threads is None:
        return nullcontext(None)
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        return nullcontext(None)
    import scipy.linalg  # noqa: F401  # load scipy's own BLAS first: only loaded libraries are limited

    return threadpool_limits(limits=threads, user_api="blas")


def solver_benchmark(
    *,
    scenarios: Sequence[str] = ("n10", "n6"),
    random_sizes: Sequence[int] = RANDOM_SIZES,
    steps: int = SOLVER_STEPS,
    random_steps: int = RANDOM_STEPS,
    cold_steps: int = COLD_STEPS,
    infeasible_repeats: int = INFEASIBLE_REPEATS,
    seed: int = 0,
    blas_threads: int | None = 1,
    scenario_dir: Path | None = None,
    on_rows: Callable[[list[SolverRow]], None] | None = None,
) -> list[SolverRow]:
    """``gfo bench solvers``: per-step time of newton, gradient-flow and clarabel on the same steps.

    Args:
        scenarios: case studies (:data:`SCENARIOS`), each on its first ``steps`` steps (every torque
            constraint active).
        random_sizes: n of the random bottle grasps (:func:`gfocli.bench.problems.bottle_sequence`,
            N = 3n, block-sparse J, every torque constraint active), each ``random_steps`` steps of a load
            turning 1 mrad per step.
        cold_steps: cold solves on this many of each scenario's steps (evenly spaced; cold solves are
            slow); warm solves on every step.
        infeasible_repeats: solves of the infeasible step per method (0: no infeasible step).
        seed: seed of the random grasps (size n uses ``seed + n``).
        blas_threads: limit the BLAS threads to this many during the run (needs ``threadpoolctl``,
            ``pip install gfocli[bench]``; without it the limit is not applied and the rows say None);
            None: leave them. With threads, process CPU time counts every thread's work, including the
            spinning of idle BLAS threads on a busy machine.
        on_rows: called with each scenario's rows as soon as they are measured (progress).

    An infeasible step (the load of the first step scaled up) is timed for each case study and for the
    random size n = 10 (or the smallest one when 10 is not among them).
    """
    from .problems import bottle_sequence

    paths = scenario_paths(scenarios, scenario_dir)
    with _blas_limit(blas_threads) as limiter:
        threads = blas_threads if limiter is not None else None
        rows: list[SolverRow] = []
        for name, path in paths.items():
            problems, _ = build_problems(path, steps)
            block = bench_solvers_on(
                name, problems, cold_steps=cold_steps, infeasible=infeasible_repeats > 0,
                repeats=infeasible_repeats, blas_threads=threads,
            )
            rows += block
            if on_rows is not None:
                on_rows(block)
        sizes = list(random_sizes)
        infeasible_n = 10 if 10 in sizes else (min(sizes) if sizes else None)
        for n in sizes:
            problems = bottle_sequence(int(n), random_steps, seed=seed + int(n))
            block = bench_solvers_on(
                "random", problems, cold_steps=cold_steps, infeasible=infeasible_repeats > 0 and n == infeasible_n,
                repeats=infeasible_repeats, blas_threads=threads,
            )
            rows += block
            if on_rows is not None:
                on_rows(block)
    return rows


def time_slope(rows: Sequence[SolverRow], solver: str = "newton", start: str = "warm") -> float:
    """Least-squares slope of log(median CPU time) against log(n) over the random-grasp rows (NaN with
    fewer than two sizes)."""
    pts = [(r.n, r.median_us) for r in rows if r.scenario == "random" and r.solver == solver and r.start == start]
    pts = [(n, t) for n, t in pts if t > 0 and math.isfinite(t)]
    if len({n for n, _ in pts}) < 2:
        return math.nan
    x = np.log([n for n, _ in pts])
    y = np.log([t for _, t in pts])
    return float(np.polyfit(x, y, 1)[0])


def solver_ratios(rows: Sequence[SolverRow]) -> list[tuple[str, int, str, str, float, float]]:
    """``(scenario, n, solver, start, median / clarabel's median, median / Clarabel's own median)`` for
    every non-baseline row, against the clarabel row of the same scenario, n and start (``warm`` for the
    ``block`` row)."""
    out = []
    for r in rows:
        if r.solver == BASELINE:
            continue
        start = "warm" if r.start == "block" else r.start  # a block of warm steps against Clarabel's steps
        base = next(
            (b for b in rows if b.solver == BASELINE and (b.scenario, b.n, b.start) == (r.scenario, r.n, start)),
            None,
        )
        if base is None:
            continue
        core = base.core_median_us or math.nan
        out.append((r.scenario, r.n, r.solver, r.start, r.median_us / base.median_us, r.median_us / core))
    return out


def format_solver_table(rows: Sequence[SolverRow]) -> str:
    """The rows as text, the ratios to Clarabel and the slope of warm Newton time against n."""
    lines = [
        f"  {'scenario':<18}{'n':>4}{'N':>5}{'act':>5} {'solver':<14}{'start':<6}{'median':>10}{'p90':>10}"
        f"{'max':>10}{'core':>8}  |{'wall med':>10}{'wall p90':>10}  |{'steps':>6}{'opt':>5}{'infeas':>7}"
        f"{'iters':>7}{'max gap':>10}",
    ]
    for r in rows:
        gap = "-" if r.max_rel_cost_gap is None else cell(r.max_rel_cost_gap, ".1e")
        if r.max_rel_cost_gap == math.inf:
            gap = "inf"
        lines.append(
            f"  {r.scenario:<18}{r.n:>4}{r.N:>5}{r.n_active:>5} {r.solver:<14}{r.start:<6}"
            f"{cell(r.median_us, '.0f'):>10}{cell(r.p90_us, '.0f'):>10}{cell(r.max_us, '.0f'):>10}"
            f"{cell(r.core_median_us, '.0f'):>8}  |"
            f"{cell(r.wall_median_us, '.0f'):>10}{cell(r.wall_p90_us, '.0f'):>10}  |"
            f"{r.steps:>6}{r.optimal:>5}{r.infeasible:>7}{cell(r.iterations_median, '.0f'):>7}{gap:>10}"
        )
    lines.append(
        "  times: per step [us], median/p90/max of process CPU time, then wall time; core: clarabel's median CPU time"
        " in\n  Clarabel itself (setup and solve; without building the SOCP and checking the result); opt/infeas:"
        " steps optimal /\n  infeasible; iters: median iterations (initial point included); max gap: largest relative"
        " cost gap to the best\n  of all methods and starts at that step; warm rows leave out the sequence's first"
        " (cold) step."
    )
    ratios = solver_ratios(rows)
    if ratios:
        lines.append("")
        lines.append(
            "  median CPU time / clarabel's median (same scenario, n and start); in brackets: / Clarabel's own:"
        )
        for scenario, n, solver, start, ratio, ratio_core in ratios:
            lines.append(
                f"  {scenario:<18}{n:>4} {solver:<14}{start:<6}{ratio:>10.3f}   ({cell(ratio_core, '.3f')})"
            )
    slope = time_slope(rows)
    if math.isfinite(slope):
        sizes = sorted({r.n for r in rows if r.scenario == "random"})
        lines.append("")
        lines.append(f"  log-log slope of warm newton CPU time against n (random grasps, n = {sizes}): {slope:.2f}")
    return "\n".join(lines)


__all__ = [
    "BASELINE", "COLD_STEPS", "INFEASIBLE_REPEATS", "RANDOM_SIZES", "RANDOM_STEPS", "SOLVER_SETTINGS", "SOLVER_STEPS",
    "SolverRow", "bench_solvers_on", "cold_indices", "format_solver_table", "solver_benchmark", "solver_ratios",
    "time_slope", "time_solvers",
]
