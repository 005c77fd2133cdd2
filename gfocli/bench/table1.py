"""``gfo bench table1``: the paper's Table I (time per step), re-measured.

No click here (the CLI, :mod:`gfocli.cli.bench`, parses options and prints). :func:`table1` builds each case
study's problems once (the robot model and kinematics are not timed) and solves the same list of steps
for every case; the time of a step is its :attr:`SolveResult.solve_time`.

Cases (Table I, plus the single-hand split of Section VI-D):

- ``all``: every torque constraint active (sigma_tau unset), warm start;
- ``sigma0``, ``sigma0.5``, ``sigma0.8``: the dynamic constraint selection of Section VI-B with that
  sigma_tau (re-solve of violated limits on);
- ``none``: no torque constraint (``GraspProblem.without_torque_limits``);
- ``all-cold``: every constraint, no warm start (initial-point flow at every step);
- ``split``, ``split-2workers``: the weighted single-hand split, one process or two workers.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..model.problem import GraspProblem
from ..model.solve_result import SolveResult, Status
from ..solvers.settings import SolverSettings
from .case_studies import SCENARIOS, build_problems, cell, scenario_paths

#: Table I's cases, in the paper's order, then the split
CASES = ("all", "sigma0", "sigma0.5", "sigma0.8", "none", "all-cold", "split", "split-2workers")

#: Table I of the paper: average time per step [ms] (MATLAB, Intel i7 dual core 2.8 GHz)
PAPER_MS: dict[str, dict[str, float]] = {
    "n10": {"all": 23.7, "sigma0": 18.1, "sigma0.5": 4.21, "sigma0.8": 0.56, "none": 0.30, "all-cold": 31.0},
    "n6": {"all": 6.64, "sigma0": 5.64, "sigma0.5": 1.53, "sigma0.8": 0.48, "none": 0.29, "all-cold": 11.5},
}

#: ratios to ``all`` the paper states only in words (Section VII-E): "up to 50% less" with the split and
#: "about 70% less again" with two threads; approximate
PAPER_APPROX_RATIO = {"split": 0.5, "split-2workers": 0.15}


@dataclass(frozen=True)
class CaseRow:
    """One case of Table I on one case study.

    Args:
        scenario: ``n10`` or ``n6``; case: one of :data:`CASES`.
        mean_ms, median_ms: average and median solve time per step [ms].
        steps: steps solved.
        violations: steps where some residual torque ``tau_R`` (any of the 2N limits, active or not) is < 0.
        not_optimal: steps whose status is not optimal; infeasible: of those, infeasible ones.
        resolves: re-solves of the sigma_tau selection (``result.info["resolves"]``), None when not reported.
        iterations_mean: average optimisation iterations per step (sum over the hands for the split).
        objective_mean: average Phi over the feasible steps, of the problem with every torque
            constraint active (for ``none``: of the problem without torque constraints, which it solves).
        ratio: ``mean_ms`` over the ``all`` row's.
        paper_ms: the paper's Table I value [ms], None if it has none; paper_ratio: its ratio to the
            paper's ``all``; paper_approx: the ratio is the paper's approximate wording, not a measurement.
        solver: solver label.
        hands_sum_ms, hands_max_ms: split cases only: the mean over the steps of the sum and of the
            larger of the two hands' solve times [ms] (what one process does one after the other, and
            what two workers can at best bring a step down to); None otherwise.
    """

    scenario: str
    case: str
    mean_ms: float
    median_ms: float
    steps: int
    violations: int
    not_optimal: int
    infeasible: int
    resolves: int | None
    iterations_mean: float
    objective_mean: float
    ratio: float
    paper_ms: float | None
    paper_ratio: float | None
    paper_approx: bool
    solver: str
    hands_sum_ms: float | None = None
    hands_max_ms: float | None = None


def case_settings(base: SolverSettings, case: str) -> SolverSettings:
    """The settings of a case from the base settings (method, step rule, tolerances)."""
    if case not in CASES:
        raise ValueError(f"unknown case {case!r}; expected one of {', '.join(CASES)}")
    common = replace(base, sigma_tau=None, warm_start=True, split=None, workers=1, resolve_violations=True)
    if case in ("all", "none"):
        return common
    if case.startswith("sigma"):
        return replace(common, sigma_tau=float(case[len("sigma"):]))
    if case == "all-cold":
        return replace(common, warm_start=False)
    if case == "split":
        return replace(common, split="weighted")
    return replace(common, split="weighted", workers=2)  # split-2workers


def solve_case(problems: Sequence[GraspProblem], settings: SolverSettings) -> list[SolveResult]:
    """Solve the steps in order with the step solver the settings call for (split or not)."""
    from ..solvers.sequence import SequenceSolver
    from ..solvers.split import SplitSolver

    if settings.split:
        with SplitSolver(settings) as split:
            return [split.solve(p) for p in problems]
    seq = SequenceSolver(settings)
    return [seq.solve(p) for p in problems]


def full_objectives(problems: Sequence[GraspProblem], results: Sequence[SolveResult]) -> list[float]:
    """Phi of each result's wrenches on the problem with every torque constraint active (eq. 18), so that
    cases with fewer active constraints (sigma_tau) or the split compare on the same cost."""
    from ..model.cost import Cost

    return [Cost(p).value(r.c) if r.feasible else math.nan for p, r in zip(problems, results, strict=True)]


def summarise(
    scenario: str, case: str, results: Sequence[SolveResult], solver: str, objectives: Sequence[float] | None = None
) -> CaseRow:
    """A :class:`CaseRow` from a case's results (ratios left for :func:`with_ratios`); ``objectives``
    replaces the results' own Phi (see :func:`full_objectives`)."""
    times = [r.solve_time * 1e3 for r in results]
    violations = sum(bool(np.any(np.asarray(r.tau_R) < 0)) for r in results)  # NaN compares False
    resolves = [int(r.info["resolves"]) for r in results if "resolves" in r.info]
    phis = [r.objective for r in results] if objectives is None else list(objectives)
    phis = [phi for r, phi in zip(results, phis, strict=True) if r.feasible and math.isfinite(phi)]
    paper = PAPER_MS.get(scenario, {})
    hand_times = [list(r.info["hand_time"].values()) for r in results if "hand_time" in r.info]
    return CaseRow(
        scenario=scenario,
        case=case,
        mean_ms=statistics.fmean(times) if times else math.nan,
        median_ms=statistics.median(times) if times else math.nan,
        steps=len(results),
        violations=int(violations),
        not_optimal=sum(r.status != Status.OPTIMAL for r in results),
        infeasible=sum(r.status == Status.INFEASIBLE for r in results),
        resolves=sum(resolves) if resolves else None,
        iterations_mean=statistics.fmean(r.iterations for r in results) if results else math.nan,
        objective_mean=statistics.fmean(phis) if phis else math.nan,
        ratio=math.nan,
        paper_ms=paper.get(case),
        paper_ratio=None,
        paper_approx=case in PAPER_APPROX_RATIO,
        solver=solver,
        hands_sum_ms=statistics.fmean(sum(t) for t in hand_times) * 1e3 if hand_times else None,
        hands_max_ms=statistics.fmean(max(t) for t in hand_times) * 1e3 if hand_times else None,
    )


def with_ratios(rows: Sequence[CaseRow]) -> list[CaseRow]:
    """Each row's ratio to the ``all`` row of its scenario, measured and the paper's."""
    out = []
    for row in rows:
        ref = next((r for r in rows if r.scenario == row.scenario and r.case == "all"), None)
        ratio = row.mean_ms / ref.mean_ms if ref is not None and ref.mean_ms > 0 else math.nan
        paper_all = PAPER_MS.get(row.scenario, {}).get("all")
        if row.case in PAPER_APPROX_RATIO:
            paper_ratio: float | None = PAPER_APPROX_RATIO[row.case]
        elif row.paper_ms is not None and paper_all:
            paper_ratio = row.paper_ms / paper_all
        else:
            paper_ratio = None
        out.append(replace(row, ratio=ratio, paper_ratio=paper_ratio))
    return out


def base_settings(method: str) -> SolverSettings:
    """Table I's solver: the gradient flow with Dikin steps (eq. 25), or Newton."""
    return SolverSettings(method=method, step_rule="dikin")


def table1(
    *,
    steps: int | None = 1000,
    method: str = "gradient-flow",
    scenarios: Sequence[str] = ("n10", "n6"),
    cases: Sequence[str] = CASES,
    scenario_dir: Path | None = None,
    on_case: Callable[[CaseRow], None] | None = None,
) -> list[CaseRow]:
    """Table I re-measured: every case on every case study, the same problems for every case.

    Args:
        steps: solve the first ``steps`` steps of each trajectory (None: all).
        method: ``gradient-flow`` (Dikin steps, the paper's algorithm) or ``newton``.
        scenarios: short names of :data:`SCENARIOS`.
        cases: the cases to run (of :data:`CASES`); ``all`` is needed for the ratios.
        scenario_dir: where the scenario files are (default: the repository's ``scenarios/``).
        on_case: called with each row as soon as its case is done (progress).
    """
    from ..solvers.split import step_solver_label

    paths = scenario_paths(scenarios, scenario_dir)
    base = base_settings(method)
    rows: list[CaseRow] = []
    for name, path in paths.items():
        problems, _ = build_problems(path, steps)
        unlimited: list[GraspProblem] | None = None
        for case in cases:
            settings = case_settings(base, case)
            if case == "none":
                unlimited = unlimited or [p.without_torque_limits() for p in problems]
                results = solve_case(unlimited, settings)
                phis = [r.objective for r in results]  # violated limits: Phi of all would be infinite
            else:
                results = solve_case(problems, settings)
                phis = full_objectives(problems, results)
            row = summarise(name, case, results, step_solver_label(settings), phis)
            rows.append(row)
            if on_case is not None:
                on_case(with_ratios([*rows])[-1])
    return with_ratios(rows)


def format_table(rows: Sequence[CaseRow]) -> str:
    """Table I as text: one block per case study, measured beside the paper."""
    lines: list[str] = []
    for name in dict.fromkeys(r.scenario for r in rows):
        block = [r for r in rows if r.scenario == name]
        n = {"n10": 10, "n6": 6}.get(name, "?")
        solver = block[0].solver.split("/", 1)[-1] if block[0].solver.startswith("split") else block[0].solver
        lines.append(f"Table I, n = {n} ({SCENARIOS.get(name, name)}, first {block[0].steps} steps, {solver})")
        lines.append(
            f"  {'case':<15}{'mean ms':>9}{'median':>9}{'steps':>7}{'not opt':>8}{'infeas.':>8}{'viol.':>7}"
            f"{'resolv.':>8}{'iters':>8}{'Phi/all':>9}{'ratio':>8}  |{'paper ms':>9}{'ratio':>8}"
        )
        ref = next((r for r in block if r.case == "all"), None)
        for r in block:
            paper_ratio = cell(r.paper_ratio, ".3f") + ("~" if r.paper_approx else "")
            phi = r.objective_mean / ref.objective_mean if ref is not None and ref.objective_mean else math.nan
            phi_txt = "-" if r.case == "none" else cell(phi, ".4f")  # another problem: no torque terms
            lines.append(
                f"  {r.case:<15}{cell(r.mean_ms, '.3f'):>9}{cell(r.median_ms, '.3f'):>9}{r.steps:>7}"
                f"{r.not_optimal:>8}{r.infeasible:>8}{r.violations:>7}{cell(r.resolves, 'd'):>8}"
                f"{cell(r.iterations_mean, '.1f'):>8}{phi_txt:>9}{cell(r.ratio, '.3f'):>8}  |"
                f"{cell(r.paper_ms, '.2f'):>9}{paper_ratio:>8}"
            )
        for r in block:
            if r.hands_sum_ms is not None and r.hands_max_ms is not None:
                lines.append(
                    f"  {r.case}: hands' solves {r.hands_sum_ms:.3f} ms (sum), {r.hands_max_ms:.3f} ms (larger) per "
                    f"step; split overhead (sharing, problems, transfer, composing) "
                    f"{r.mean_ms - (r.hands_sum_ms if r.case == 'split' else r.hands_max_ms):.3f} ms"
                )
        lines.append("")
    lines.append(
        "  mean/median: SolveResult.solve_time per step [ms]; not opt / infeas.: steps not optimal / infeasible;"
        " viol.: steps with a\n  residual torque < 0 (any of the 2N limits); resolv.: re-solves of the sigma_tau"
        " selection; iters: optimisation\n  iterations per step (split: both hands); Phi/all: mean cost (eq. 18,"
        " every limit's barrier) relative to the 'all' row\n  (> 1: suboptimal); ratio: mean time over the"
        " 'all' row's; ~: the paper states this ratio only in words ('up to\n  50% less', 'about 70% less"
        " again')."
    )
    return "\n".join(lines)


__all__ = [
    "CASES", "PAPER_APPROX_RATIO", "PAPER_MS", "CaseRow", "base_settings", "case_settings", "format_table",
    "full_objectives", "solve_case", "summarise", "table1", "with_ratios",
]
