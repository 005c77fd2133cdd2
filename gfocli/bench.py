"""``gfo bench``: the paper's Table I (time per step) and Section VII-B (flops of Q and Qbar), re-measured.

No click here (the CLI, :mod:`gfocli.cli`, parses options and prints). :func:`table1` builds each case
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
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from .model.problem import GraspProblem
from .model.solve_result import SolveResult, Status
from .solvers.settings import SolverSettings

#: Table I's cases, in the paper's order, then the split
CASES = ("all", "sigma0", "sigma0.5", "sigma0.8", "none", "all-cold", "split", "split-2workers")

#: the case studies: short name -> scenario file in the repository's ``scenarios/``
SCENARIOS = {"n10": "bottle-pouring-n10.yaml", "n6": "bottle-pouring-n6.yaml"}

#: Table I of the paper: average time per step [ms] (MATLAB, Intel i7 dual core 2.8 GHz)
PAPER_MS: dict[str, dict[str, float]] = {
    "n10": {"all": 23.7, "sigma0": 18.1, "sigma0.5": 4.21, "sigma0.8": 0.56, "none": 0.30, "all-cold": 31.0},
    "n6": {"all": 6.64, "sigma0": 5.64, "sigma0.5": 1.53, "sigma0.8": 0.48, "none": 0.29, "all-cold": 11.5},
}

#: ratios to ``all`` the paper states only in words (Section VII-E): "up to 50% less" with the split and
#: "about 70% less again" with two threads; approximate
PAPER_APPROX_RATIO = {"split": 0.5, "split-2workers": 0.15}

#: Section VII-B: Mflop of Q (eq. 23) and Qbar (eq. 28), n = 10, N = 30
PAPER_MFLOP = {"Q": 3.54, "Qbar": 3.02, "Qbar-constant-G": 3.01}


def default_scenario_dir() -> Path:
    """The repository's ``scenarios/`` folder (beside the package)."""
    return Path(__file__).resolve().parents[1] / "scenarios"


def scenario_paths(names: Sequence[str], folder: Path | None = None) -> dict[str, Path]:
    """The scenario file of each case study in ``names`` (:data:`SCENARIOS`) in ``folder`` (default: the
    repository's); ValueError naming the first unknown one."""
    unknown = [name for name in names if name not in SCENARIOS]
    if unknown:
        raise ValueError(f"unknown case study {unknown[0]!r}; expected one of {', '.join(SCENARIOS)}")
    folder = folder or default_scenario_dir()
    return {name: folder / SCENARIOS[name] for name in names}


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

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in d.items()}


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
    from .solvers.sequence import SequenceSolver
    from .solvers.split import SplitSolver

    if settings.split:
        with SplitSolver(settings) as split:
            return [split.solve(p) for p in problems]
    seq = SequenceSolver(settings)
    return [seq.solve(p) for p in problems]


def full_objectives(problems: Sequence[GraspProblem], results: Sequence[SolveResult]) -> list[float]:
    """Phi of each result's wrenches on the problem with every torque constraint active (eq. 18), so that
    cases with fewer active constraints (sigma_tau) or the split compare on the same cost."""
    from .model.cost import Cost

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


def build_problems(path: Path, steps: int | None) -> tuple[list[GraspProblem], str]:
    """The first ``steps`` problems of a scenario (all when None), built once; and the scenario's name."""
    from .build.builder import ProblemBuilder
    from .scenario import load_scenario

    scenario = load_scenario(path)
    builder = ProblemBuilder(scenario)
    total = builder.steps if steps is None else min(int(steps), builder.steps)
    return [builder.problem(k) for k in range(total)], scenario.name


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
    from .solvers.split import step_solver_label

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


def _num(x: float | None, fmt: str) -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, fmt)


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
            paper_ratio = _num(r.paper_ratio, ".3f") + ("~" if r.paper_approx else "")
            phi = r.objective_mean / ref.objective_mean if ref is not None and ref.objective_mean else math.nan
            phi_txt = "-" if r.case == "none" else _num(phi, ".4f")  # another problem: no torque terms
            lines.append(
                f"  {r.case:<15}{_num(r.mean_ms, '.3f'):>9}{_num(r.median_ms, '.3f'):>9}{r.steps:>7}"
                f"{r.not_optimal:>8}{r.infeasible:>8}{r.violations:>7}{_num(r.resolves, 'd'):>8}"
                f"{_num(r.iterations_mean, '.1f'):>8}{phi_txt:>9}{_num(r.ratio, '.3f'):>8}  |"
                f"{_num(r.paper_ms, '.2f'):>9}{paper_ratio:>8}"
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


# -- flops of the projectors, Section VII-B ----------------------------------------------------------------
def _matmul(a: int, b: int, c: int) -> float:
    """(a x b)(b x c): 2abc."""
    return 2.0 * a * b * c


def _cholesky(p: int) -> float:
    return p**3 / 3.0


def _cho_solve(p: int, k: int) -> float:
    """Two triangular solves with k right-hand sides: 2 p^2 k."""
    return 2.0 * p * p * k


def _gram_projector(rows: int, cols: int) -> dict[str, float]:
    """``I - W A^T (A W A^T)^-1 A`` for A (rows x cols), W diagonal: the count of each operation."""
    return {
        "W A^T": float(rows * cols),
        "A (W A^T)": _matmul(rows, cols, rows),
        "Cholesky": _cholesky(rows),
        "(A W A^T)^-1 A": _cho_solve(rows, cols),
        "(W A^T)(...)": _matmul(cols, rows, cols),
        "I - ...": float(cols * cols),
    }


def flop_counts(n: int = 10, N: int = 30, m: int = 3) -> dict[str, dict[str, float]]:
    """Flops of forming each projector once, every torque constraint active (2N of them).

    Convention (standard dense counts, no use of symmetry or sparsity): product (a x b)(b x c) 2abc;
    diagonal scaling of an a x b matrix ab; Cholesky of p x p p^3/3; a Cholesky solve with k right-hand
    sides 2 p^2 k; adding or subtracting a p x q matrix pq. The inverse of a Gram matrix is a Cholesky
    factorisation and a solve (the code uses a symmetric eigendecomposition for rank safety, which costs
    more; it is counted as Cholesky here).

    - ``Q`` (eq. 23): ``I - M A^T (A M A^T)^-1 A``, A (6 + 2N) x (nm + 2N);
    - ``Qbar`` (eq. 28) as :func:`gfocli.solvers.projection.decomposed_Qbar` forms it:
      ``(I - G# G)`` (6 x nm Gram), the full ``I - A_tau# A_tau`` with A_tau 2N x (nm + 2N), then the
      product with its first nm rows; ``Qbar-constant-G`` without the ``(I - G# G)`` part;
    - ``FlowProjector`` (this implementation's reduced projector, nm x nm):
      ``K = J[:, active] sign``, ``H = M_G^-1 + K K^T``, Cholesky of H, ``H^-1 G^T`` and ``H^-1`` by
      Cholesky solves, the 6 x 6 Gram, ``Pi = H^-1 - H^-1 G^T (G H^-1 G^T)^-1 G H^-1``, symmetrised.
    Returns ``{matrix: {operation: flops, ..., "total": flops}}``.
    """
    nm, a = n * m, 2 * N
    q = nm + a
    Q = _gram_projector(6 + a, q)
    grasp = {f"G: {k}": v for k, v in _gram_projector(6, nm).items()}
    tau = {f"A_tau: {k}": v for k, v in _gram_projector(a, q).items()}
    final = {"(I - G# G) Q_tau[:nm]": _matmul(nm, nm, q)}
    flow = {
        "K = J[:, act] sign": float(nm * a),
        "K K^T": _matmul(nm, a, nm),
        "H = M_G^-1 + K K^T": float(nm),
        "Cholesky H": _cholesky(nm),
        "H^-1 G^T": _cho_solve(nm, 6),
        "H^-1": _cho_solve(nm, nm),
        "G (H^-1 G^T)": _matmul(6, nm, 6),
        "Cholesky 6x6": _cholesky(6),
        "(.)^-1 (H^-1 G^T)^T": _cho_solve(6, nm),
        "(H^-1 G^T)(...)": _matmul(nm, 6, nm),
        "H^-1 - ...": float(nm * nm),
        "symmetrise": 2.0 * nm * nm,
    }
    out = {
        "Q": Q,
        "Qbar": {**grasp, **tau, **final},
        "Qbar-constant-G": {**tau, **final},
        "FlowProjector": flow,
    }
    for parts in out.values():
        parts["total"] = sum(parts.values())
    return out


def format_flops(n: int = 10, N: int = 30, m: int = 3) -> str:
    """The flop table beside the paper's Section VII-B."""
    counts = flop_counts(n, N, m)
    q = counts["Q"]["total"]
    labels = {
        "Q": "Q, eq. (23), A (6+2N) x (nm+2N)",
        "Qbar": "Qbar, eq. (28), G varying",
        "Qbar-constant-G": "Qbar, eq. (28), G constant",
        "FlowProjector": "FlowProjector Pi (nm x nm)",
    }
    lines = [
        f"Flops of forming one projector, n = {n} (m = {m}), N = {N}, all 2N torque constraints active",
        f"  {'matrix':<36}{'Mflop':>8}{'vs Q':>7}  |{'paper':>7}{'vs Q':>7}",
    ]
    for key, label in labels.items():
        total = counts[key]["total"]
        paper = PAPER_MFLOP.get(key)
        paper_txt = "-" if paper is None else f"{paper:.2f}"
        paper_ratio = "-" if paper is None else f"{paper / PAPER_MFLOP['Q']:.3f}"
        lines.append(f"  {label:<36}{total / 1e6:>8.3f}{total / q:>7.3f}  |{paper_txt:>7}{paper_ratio:>7}")
    lines.append(
        "  counting: (a x b)(b x c) = 2abc; Cholesky p^3/3; Cholesky solve with k right-hand sides 2p^2 k;"
        " diagonal scaling\n  and matrix sums one flop per entry; no symmetry or sparsity used"
        " (gfocli.bench.flop_counts lists every term)."
    )
    return "\n".join(lines)


# -- the whole run against the kinematics it needs ---------------------------------------------------------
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
        startup_floor_s: wall time of ``python -m gfocli.startup_floor`` in a child process, best of
            ``repeat``: the imports every run makes and the load of the warm kernel from its cache [s].
        floor_ratio: ``(startup_floor_s + kinematics_s) / kinematics_s``: the least ``ratio`` any run can
            have, with building, solving and writing free.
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

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in d.items()}


def kinematics_pass(path: Path, steps: int | None = None, repeat: int = 3) -> tuple[float, int]:
    """The floor of building a scenario's problems: wall time [s] (best of ``repeat``) of a bare pinocchio
    pass over its first ``steps`` steps (forward kinematics, frame placements, joint Jacobians, the frame
    Jacobian of every contact frame, RNEA; nothing else), and the number of steps."""
    import time

    import pinocchio as pin

    from .build.builder import ProblemBuilder
    from .scenario import load_scenario

    builder = ProblemBuilder(load_scenario(path))
    robot = builder.robot
    traj = builder.trajectory
    total = builder.steps if steps is None else min(int(steps), builder.steps)
    Q, V, A = robot.pinocchio_states(traj.q[:total], np.asarray(traj.qd)[:total], np.asarray(traj.qdd)[:total])
    model = robot.model
    data = model.createData()
    frames = [robot.frame_id(c.frame) for c in builder.scenario.contacts]
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    best = math.inf
    for _ in range(max(1, repeat)):
        t0 = time.perf_counter()
        for k in range(total):
            q = Q[k]
            pin.forwardKinematics(model, data, q)
            pin.updateFramePlacements(model, data)
            pin.computeJointJacobians(model, data, q)
            for f in frames:
                pin.getFrameJacobian(model, data, f, lwa)
            pin.rnea(model, data, q, V[k], A[k])
        best = min(best, time.perf_counter() - t0)
    return best, total


def whole_run(path: Path, output: Path, steps: int | None = None, method: str | None = None) -> float:
    """Wall time [s] of ``gfo run`` on a scenario in a child process (problem stored, quiet), from the
    child's start to its exit; the results file is ``output``. RuntimeError if the run fails."""
    import subprocess
    import sys
    import time

    cmd = [sys.executable, "-m", "gfocli.cli", "-q", "run", str(path), "-o", str(output)]
    if steps is not None:
        cmd += ["--steps", str(int(steps))]
    if method is not None:
        cmd += ["--solver", method]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode not in (0, 1):  # 1: some step not optimal, still a whole run
        raise RuntimeError(f"gfo run {path} failed (exit {proc.returncode}): {proc.stderr.strip()[-500:]}")
    return wall


def startup_floor() -> float:
    """Wall time [s] of ``python -m gfocli.startup_floor`` in a child process, from its start to its exit
    (:mod:`gfocli.startup_floor`: the imports every ``gfo run`` makes and the load of the warm kernel from
    numba's cache). RuntimeError if it fails."""
    import subprocess
    import sys
    import time

    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "gfocli.startup_floor"], capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"python -m gfocli.startup_floor failed (exit {proc.returncode}): "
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

    from .results import open_results

    paths = scenario_paths(scenarios, scenario_dir)
    rows: list[RunRow] = []
    startup_floor()  # untimed: compiles the warm kernel if its cache is missing (the runs would)
    with tempfile.TemporaryDirectory(prefix="gfo-bench-run-") as tmp:
        for name, path in paths.items():
            out = Path(tmp) / f"{name}.h5"
            kin = wall = floor = math.inf
            a: dict[str, Any] = {}
            optimal, solver, total = 0, "", 0
            for _ in range(max(1, repeat)):  # interleaved: the machine's load falls on all alike
                kin_r, total = kinematics_pass(path, steps, 1)
                kin = min(kin, kin_r)
                floor = min(floor, startup_floor())
                wall_r = whole_run(path, out, steps, method)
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
            )
            rows.append(row)
            out.unlink()
            if on_row is not None:
                on_row(row)
    return rows


def format_run_table(rows: Sequence[RunRow]) -> str:
    """``gfo bench run``'s table: the whole run, its split, the kinematics floor and their ratio."""
    lines = [
        f"  {'case':<6}{'steps':>7}  {'run s':>7}{'start':>7}{'build':>7}{'solve':>7}{'write':>7}{'other':>7}"
        f"{'RTF':>7}  {'kin. s':>7}{'us/step':>8}  {'run/kin':>7}{'build/kin':>10}  {'floor s':>7}"
        f"{'floor/kin':>10}  solver",
    ]
    for r in rows:
        per_step = r.kinematics_s / max(r.steps, 1) * 1e6
        lines.append(
            f"  {r.scenario:<6}{r.steps:>7}  {r.run_s:>7.2f}{_num(r.startup_s, '.2f'):>7}{_num(r.build_s, '.2f'):>7}"
            f"{_num(r.solve_s, '.2f'):>7}{_num(r.write_s, '.2f'):>7}{_num(r.other_s, '.2f'):>7}"
            f"{_num(r.real_time_factor, '.3g'):>7}  {r.kinematics_s:>7.3f}{per_step:>8.1f}"
            f"  {r.ratio:>7.2f}{_num(r.build_ratio, '.2f'):>10}  {_num(r.startup_floor_s, '.2f'):>7}"
            f"{_num(r.floor_ratio, '.2f'):>10}  {r.solver}"
        )
    lines.append(
        "  run: wall time of `gfo run` (a child process, problem stored) from its start to its exit; start .. other:"
        " its own\n  split (results file attributes); RTF: trajectory seconds per wall second; kin.: the bare"
        " pinocchio pass over\n  the same steps in this process (forward kinematics, frame placements, joint"
        " Jacobians, one frame Jacobian per\n  contact, RNEA), best of the repeats; run/kin: the whole run"
        " over it (the issue's target: <= 4).\n  floor: the start-up no run can avoid (`python -m"
        " gfocli.startup_floor` in a child process: the imports every run\n  makes and the warm kernel's"
        " load from numba's cache); floor/kin: (floor + kin.) / kin., the least run/kin of any run."
    )
    return "\n".join(lines)


__all__ = [
    "CASES", "PAPER_APPROX_RATIO", "PAPER_MFLOP", "PAPER_MS", "SCENARIOS", "CaseRow", "RunRow", "case_settings",
    "flop_counts", "format_flops", "format_run_table", "format_table", "kinematics_pass", "run_bench",
    "scenario_paths", "solve_case", "startup_floor", "summarise", "table1", "whole_run", "with_ratios",
]


# -- gfo bench solvers: newton, gradient-flow and clarabel on the same steps -------------------------------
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
            :mod:`gfocli.bench_problems`) or ``<name>-infeasible`` (a step of it with its load scaled up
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

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in d.items()}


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

    from .solvers.sequence import SequenceSolver
    from .solvers.solve import solve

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

    from .solvers.sequence import SequenceSolver
    from .solvers.solve import solve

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
    load scaled up until infeasible (:func:`gfocli.bench_problems.overloaded`), solved cold ``repeats``
    times by each method."""
    from .bench_problems import overloaded

    methods = SOLVER_SETTINGS if methods is None else methods
    first_call = _first_calls(problems[0], methods)
    timed = time_solvers(problems, methods, cold=cold_indices(len(problems), cold_steps))
    rows = _rows(scenario, problems[0], timed, first_call, blas_threads=blas_threads)
    if infeasible:
        bad = overloaded(problems[0])
        t_inf = time_solvers([bad] * repeats, methods, warm=False)
        rows += _rows(f"{scenario}-infeasible", bad, t_inf, {}, gaps=False, blas_threads=blas_threads)
    return rows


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
        random_sizes: n of the random bottle grasps (:func:`gfocli.bench_problems.bottle_sequence`,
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
    from .bench_problems import bottle_sequence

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
    every non-baseline row, against the clarabel row of the same scenario, n and start."""
    out = []
    for r in rows:
        if r.solver == BASELINE:
            continue
        base = next(
            (b for b in rows if b.solver == BASELINE and (b.scenario, b.n, b.start) == (r.scenario, r.n, r.start)),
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
        gap = "-" if r.max_rel_cost_gap is None else _num(r.max_rel_cost_gap, ".1e")
        if r.max_rel_cost_gap == math.inf:
            gap = "inf"
        lines.append(
            f"  {r.scenario:<18}{r.n:>4}{r.N:>5}{r.n_active:>5} {r.solver:<14}{r.start:<6}"
            f"{_num(r.median_us, '.0f'):>10}{_num(r.p90_us, '.0f'):>10}{_num(r.max_us, '.0f'):>10}"
            f"{_num(r.core_median_us, '.0f'):>8}  |"
            f"{_num(r.wall_median_us, '.0f'):>10}{_num(r.wall_p90_us, '.0f'):>10}  |"
            f"{r.steps:>6}{r.optimal:>5}{r.infeasible:>7}{_num(r.iterations_median, '.0f'):>7}{gap:>10}"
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
                f"  {scenario:<18}{n:>4} {solver:<14}{start:<6}{ratio:>10.3f}   ({_num(ratio_core, '.3f')})"
            )
    slope = time_slope(rows)
    if math.isfinite(slope):
        sizes = sorted({r.n for r in rows if r.scenario == "random"})
        lines.append("")
        lines.append(f"  log-log slope of warm newton CPU time against n (random grasps, n = {sizes}): {slope:.2f}")
    return "\n".join(lines)


__all__ += [
    "BASELINE", "RANDOM_SIZES", "SOLVER_SETTINGS", "SolverRow", "bench_solvers_on", "cold_indices",
    "format_solver_table", "solver_benchmark", "solver_ratios", "time_slope", "time_solvers",
]
