"""The numbers of a run: what ``gfo report`` prints and tabulates (statistics over every step); of a margins
file (``gfo check feasibility -o``), its margins only."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..model.solve_result import Status
from ..results import ResultsFile
from ..units import unit_label
from .intervals import Interval, describe_intervals, intervals
from .margin_summary import MarginSummary, margin_rows, summarise_margins

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Stats:
    """Order statistics of a per-step quantity over the steps where it is finite (NaN when none is)."""

    min: float = np.nan
    median: float = np.nan
    p90: float = np.nan
    max: float = np.nan
    count: int = 0

    @classmethod
    def of(cls, values: NDArray[Any]) -> Stats:
        v = np.asarray(values, dtype=np.float64).ravel()
        v = v[np.isfinite(v)]
        if v.size == 0:
            return cls()
        lo, med, p90, hi = np.percentile(v, [0, 50, 90, 100])
        return cls(float(lo), float(med), float(p90), float(hi), int(v.size))


def unsolved_intervals(results: ResultsFile, status: Status) -> tuple[Interval, ...]:
    """The runs of consecutive steps of ``status``, each with its worst margin and what binds there."""
    return intervals(status.label, np.asarray(results.status) == int(status), np.asarray(results.time, dtype=float),
                     np.asarray(results.lambda_min, dtype=np.float64), results.binding)


@dataclass(frozen=True)
class Summary:
    """Summary of one results file.

    Norms are taken per step over all contacts (the stacked ``c``) and all joints; infeasible steps (NaN)
    are left out of the statistics. Residual torques ``[tau - tau_L; tau_H - tau]`` count only limited
    joints; a violation is a residual < 0.
    """

    label: str
    path: str
    scenario: str
    solver: str
    created_utc: str
    gfocli_version: str
    steps_done: int
    steps_total: int
    complete: bool
    status_counts: dict[str, int]
    wrench_norm: Stats  # [N, N m]
    torque_norm: Stats  # [N m]
    min_residual: float  # [N m], over every step and limited joint
    min_residual_per_hand: dict[str, float]  # [N m]
    violation_steps: int  # steps with a residual < 0
    violation_joints: int  # joints with a residual < 0 at some step
    violating_joints: tuple[str, ...]
    load_share: dict[str, Stats]  # [-], the share of the load each hand carries
    hand_force: dict[str, Stats]  # [N], |f_h| of each hand
    torque_margin_share: dict[str, Stats]  # [-], the paper's coefficient (35)
    solve_time_ms: Stats  # [ms]
    iterations: Stats
    iterations_initial: Stats
    active_constraints: Stats
    units: dict[str, str] = field(default_factory=dict)
    #: the runs of consecutive infeasible (then numerical-error) steps, with their margins and binding sets
    unsolved: tuple[Interval, ...] = ()

    @property
    def solved_steps(self) -> int:
        """Steps with forces (optimal or at the iteration cap)."""
        return self.status_counts.get(Status.OPTIMAL.label, 0) + self.status_counts.get(
            Status.MAX_ITERATIONS.label, 0)
    #: the file still carries HDF5's "open for write" flag (its run is going on, or was killed): other
    #: HDF5 tools open it with ``swmr=True`` or after ``h5clear -s`` (``docs/results.md``)
    open_for_write: bool = False
    #: what the file holds (``forces``; ``margins``: a margins file, whose force statistics are empty)
    contents: str = "forces"
    #: the stored margins (``gfo run --margins``, ``gfo check feasibility -o``), None without
    margins: MarginSummary | None = None

    @property
    def partial(self) -> bool:
        return not self.complete

    def to_dict(self) -> dict[str, Any]:
        """Plain values (JSON-ready; NaN stays NaN)."""
        d = asdict(self)
        d["partial"] = self.partial
        return d


#: what a report says of a file that keeps HDF5's "open for write" flag (a running or killed run)
OPEN_FOR_WRITE_NOTE = (
    "the file is still marked open for write (its run is going on or was killed): plain h5py.File(path) "
    "and other HDF5 tools refuse it; open it with h5py.File(path, 'r', swmr=True), or clear the flag "
    "with 'h5clear -s FILE' once no run writes it"
)


def min_residual_per_step(residual: Array) -> Array:
    """Smallest residual torque of each step over the limited joints (T,) [N m]; NaN when there is none."""
    if residual.shape[1] == 0:
        return np.full(residual.shape[0], np.nan)
    out = np.where(np.isfinite(residual), residual, np.inf).min(axis=1)
    out[np.isinf(out)] = np.nan  # no limited joint, or an infeasible step (NaN residuals)
    return out


def hand_joint_masks(results: ResultsFile) -> dict[str, NDArray[np.bool_]]:
    """Joints of each hand (N,) from the file's ``joint/hand`` (a joint of several hands counts for each);
    joints with no recorded hand fall back to their name (``right...``), see
    :attr:`ResultsFile.joint_hand_masks`."""
    return dict(zip(results.hands, results.joint_hand_masks, strict=True))


def _min(values: NDArray[Any]) -> float:
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    return float(v.min()) if v.size else float("nan")


def summarise(results: ResultsFile, label: str | None = None) -> Summary:
    """The summary of a results file (statistics over every stored step, never subsampled)."""
    if not results.has_forces:
        return _margins_file_summary(results, label)
    T = results.steps_done
    N = len(results.joint_names)
    status = results.status
    counts = {s.label: int(np.count_nonzero(status == int(s))) for s in Status}
    unknown = int(T - sum(counts.values()))
    if unknown:
        counts["unknown"] = unknown
    c = results.c
    tau = results.torque
    residual = results.residual
    finite = np.isfinite(residual)
    violated = finite & (residual < 0)
    per_joint = violated[:, :N] | violated[:, N:]
    bad_joints = np.flatnonzero(per_joint.any(axis=0))
    masks = hand_joint_masks(results)
    per_hand = {h: _min(residual[:, np.concatenate([m, m])]) for h, m in masks.items()}
    several = len(results.hands) > 1
    shares, margin_shares = results.load_share, results.torque_margin_share
    hand_force = np.linalg.norm(results.hand_wrench[:, :, :3], axis=-1)
    sfc = any(m == "sfc" for m in results.contact_models)
    effort = unit_label(results.effort_units)  # N m; N for prismatic joints (N, N m for both)
    return Summary(
        label=label if label is not None else results.path.stem,
        path=str(results.path),
        scenario=results.scenario_name,
        solver=results.solver,
        created_utc=results.created_utc,
        gfocli_version=results.gfocli_version,
        steps_done=T,
        steps_total=results.steps_total,
        complete=results.complete,
        status_counts=counts,
        wrench_norm=Stats.of(np.linalg.norm(c, axis=1)),
        torque_norm=Stats.of(np.linalg.norm(tau, axis=1)),
        min_residual=_min(residual),
        min_residual_per_hand=per_hand,
        violation_steps=int(np.count_nonzero(violated.any(axis=1))),
        violation_joints=int(bad_joints.size),
        violating_joints=tuple(results.joint_names[j] for j in bad_joints),
        load_share={h: Stats.of(shares[:, i]) for i, h in enumerate(results.hands)} if several else {},
        hand_force={h: Stats.of(hand_force[:, i]) for i, h in enumerate(results.hands)} if several else {},
        torque_margin_share={h: Stats.of(margin_shares[:, i]) for i, h in enumerate(results.hands)} if several
        else {},
        solve_time_ms=Stats.of(results.solve_time * 1e3),
        iterations=Stats.of(results.iterations),
        iterations_initial=Stats.of(results.iterations_initial),
        active_constraints=Stats.of(results.active_constraints),
        units={
            "wrench_norm": "N, N m" if sfc else "N", "torque_norm": effort, "min_residual": effort,
            "load_share": "-", "hand_force": "N", "torque_margin_share": "-", "solve_time_ms": "ms",
        },
        unsolved=unsolved_intervals(results, Status.INFEASIBLE) + unsolved_intervals(results, Status.NUMERICAL_ERROR),
        open_for_write=bool(getattr(results, "opened_swmr", False)),
        margins=summarise_margins(results),
    )


def _margins_file_summary(results: ResultsFile, label: str | None) -> Summary:
    """The summary of a margins file: its margins; no forces, so no statistics of them."""
    empty = Stats()
    return Summary(
        label=label if label is not None else results.path.stem, path=str(results.path),
        scenario=results.scenario_name, solver=results.solver, created_utc=results.created_utc,
        gfocli_version=results.gfocli_version, steps_done=results.steps_done, steps_total=results.steps_total,
        complete=results.complete, status_counts={}, wrench_norm=empty, torque_norm=empty,
        min_residual=float("nan"), min_residual_per_hand={}, violation_steps=0, violation_joints=0,
        violating_joints=(), load_share={}, hand_force={}, torque_margin_share={}, solve_time_ms=empty,
        iterations=empty, iterations_initial=empty, active_constraints=empty,
        open_for_write=bool(getattr(results, "opened_swmr", False)), contents="margins",
        margins=summarise_margins(results),
    )


def _g(x: float) -> str:
    return "nan" if not np.isfinite(x) else f"{x:.4g}"


def _i(x: float) -> str:
    return "nan" if not np.isfinite(x) else f"{x:.0f}"


def state_line(s: Summary) -> str:
    """``1000/1000 steps, complete`` or ``3/10 steps, PARTIAL (interrupted)``."""
    what = "check" if s.contents == "margins" else "run"
    state = "complete" if s.complete else f"PARTIAL (the {what} did not finish)"
    return f"{s.steps_done}/{s.steps_total} steps, {state}"


def summary_rows(s: Summary) -> list[tuple[str, str]]:
    """(quantity, value) rows: the terminal text and the HTML table show the same numbers."""
    u = s.units
    status = ", ".join(f"{k} {v}" for k, v in s.status_counts.items())
    hands = ", ".join(f"{h} {_g(v)}" for h, v in s.min_residual_per_hand.items())
    viol = f"{s.violation_steps} steps, {s.violation_joints} joints"
    if s.violating_joints:
        names = ", ".join(s.violating_joints[:5]) + (" ..." if len(s.violating_joints) > 5 else "")
        viol += f" ({names})"

    def mmm(st: Stats) -> str:
        return f"min {_g(st.min)}  median {_g(st.median)}  max {_g(st.max)}"

    if s.contents == "margins":
        rows = [("steps", state_line(s)), ("contents", "margins only (gfo check feasibility -o): no forces")]
        return rows + (margin_rows(s.margins, intervals_too=True, shown=SHOWN_INTERVALS) if s.margins else [])
    unsolved = _unsolved_rows(s)
    if s.margins is not None:
        unsolved += margin_rows(s.margins, intervals_too=False, shown=SHOWN_INTERVALS)
    if s.steps_done and s.solved_steps == 0:  # nothing to take statistics of: say so, not rows of nan
        return [("steps", state_line(s)), ("status", status), *unsolved, *_solver_rows(s)]
    return [
        ("steps", state_line(s)),
        ("status", status),
        *unsolved,
        (f"contact wrench norm [{u['wrench_norm']}]", mmm(s.wrench_norm)),
        (f"joint torque norm [{u.get('torque_norm', 'N m')}]", mmm(s.torque_norm)),
        (f"min residual torque [{u.get('min_residual', 'N m')}]", f"{_g(s.min_residual)} (per hand: {hands})"),
        ("limit violations (residual < 0)", viol),
        *[(f"load share, {h} hand [-]", f"{mmm(st)}  (force [N]: median {_g(s.hand_force[h].median)}, max "
           f"{_g(s.hand_force[h].max)})") for h, st in s.load_share.items()],
        *[(f"torque-margin share (35), {h} hand [-]", mmm(st)) for h, st in s.torque_margin_share.items()],
        *_solver_rows(s),
    ]


def _solver_rows(s: Summary) -> list[tuple[str, str]]:
    return [
        (
            "solve time per step [ms]",
            f"median {_g(s.solve_time_ms.median)}  p90 {_g(s.solve_time_ms.p90)}  max {_g(s.solve_time_ms.max)}",
        ),
        (
            "iterations",
            f"median {_i(s.iterations.median)}  max {_i(s.iterations.max)}  (initial point: median "
            f"{_i(s.iterations_initial.median)}, max {_i(s.iterations_initial.max)})",
        ),
        (
            "active torque constraints",
            f"{_i(s.active_constraints.min)} at every step" if s.active_constraints.min == s.active_constraints.max
            else f"min {_i(s.active_constraints.min)}  median {_i(s.active_constraints.median)}  "
            f"max {_i(s.active_constraints.max)}",
        ),
    ]


#: intervals listed in the summary before "(+k more)"
SHOWN_INTERVALS = 5


def _unsolved_rows(s: Summary) -> list[tuple[str, str]]:
    """One row per status of unsolved steps: its intervals, each with its worst margin and binding set; for
    a run with no solved step, first one sentence that says so."""
    rows: list[tuple[str, str]] = []
    if s.steps_done and s.solved_steps == 0:
        worst = min((i for i in s.unsolved if np.isfinite(i.margin)), key=lambda i: i.margin, default=None)
        if s.status_counts.get(Status.INFEASIBLE.label, 0) == s.steps_done:
            sentence = (f"every step of {s.steps_done} is infeasible: no contact forces balance the load inside "
                        "the friction cones and the torque limits")
        else:
            sentence = f"no step of {s.steps_done} has forces ({', '.join(i.status for i in s.unsolved[:1])}...)"
        if worst is not None:
            sentence += f" (worst margin {worst.margin:.4g} N at step {worst.worst}; binding there: {worst.binding})"
        rows.append(("verdict", sentence))
    for label in dict.fromkeys(i.status for i in s.unsolved):
        rows.append((f"{label} steps", describe_intervals([i for i in s.unsolved if i.status == label],
                                                          SHOWN_INTERVALS)))
    return rows


def format_summary(summary: Summary) -> str:
    """The summary as aligned text for the terminal."""
    s = summary
    head = f"{s.label}: {s.path}"
    meta = f"scenario {s.scenario or '-'}, solver {s.solver or '-'}, created {s.created_utc}"
    rows = summary_rows(s)
    width = max(len(k) for k, _ in rows)
    lines = [head, "  " + meta]
    if s.partial:
        lines.append(f"  WARNING: partial results, {s.steps_done} of {s.steps_total} steps")
    if s.open_for_write:
        lines.append(f"  WARNING: {OPEN_FOR_WRITE_NOTE}")
    lines += [f"  {k:<{width}}  {v}" for k, v in rows]
    return "\n".join(lines)
