"""One summary row per variant of a sweep, from its results file; ``summary.csv`` and ``summary.parquet``.

Columns (docs/sweeps.md): ``variant``, ``state`` (``ran``, ``skipped``: a complete results file of the
same effective scenario was there, ``invalid``: the variant's scenario does not validate, ``failed``: its
run stopped with an error, ``interrupted``), one column per swept key, ``steps``, ``steps_total``, one
``status_<label>`` count per solver status, and

- ``feasible_fraction`` [-]: steps with a solution strictly inside every cone and limit (optimal, or at
  the iteration cap), over the planned steps;
- ``cone_distance_min`` [N]: the smallest ``lambda_min(F_i) = c_z - ||u_i||`` over steps and contacts: how far
  inside its friction cone the solution's closest contact is (not ``gfo check feasibility``'s force margin,
  the largest such distance any balancing wrench could reach);
- ``residual_torque_min`` [N m]: the smallest residual torque ``min(tau - tau_L, tau_H - tau)`` of the
  solution over steps and limited joints (not ``check feasibility``'s torque margin, a fraction of each limit);
- ``min_residual_<hand>`` [N m]: the same per hand (``min_residual_right``, ``min_residual_left``...);
- ``torque_use_peak`` [-]: the largest ``|tau - mid| / half-range`` over steps and limited joints (1: at a
  limit);
- ``friction_use_peak`` [-]: the largest ``||u_i|| / c_z,i`` (``||c_t|| / (mu c_n)`` for a PCWF contact;
  1: on the cone);
- ``solve_time_median_ms``, ``solve_time_p99_ms`` [ms] per step; ``wall_time_s`` [s] of the run;
- ``results`` (the file, relative to the sweep folder), ``error`` (why it is invalid or failed).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..model.solve_result import Status

SUMMARY_CSV = "summary.csv"
SUMMARY_PARQUET = "summary.parquet"

STATUS_COLUMNS = tuple(f"status_{s.label.replace('-', '_')}" for s in Status)
METRIC_COLUMNS = (
    "steps", "steps_total", *STATUS_COLUMNS, "feasible_fraction", "cone_distance_min", "residual_torque_min",
    "torque_use_peak", "friction_use_peak", "solve_time_median_ms", "solve_time_p99_ms", "wall_time_s",
)
#: the per-hand columns ``min_residual_<hand>`` follow ``residual_torque_min``
HAND_PREFIX = "min_residual_"
TAIL_COLUMNS = ("results", "error")

#: columns of older summaries, read under their new names (the same quantities, renamed in issue 19 so that
#: no column is called a margin unless it is ``gfo check feasibility``'s)
RENAMED = {"force_margin_min": "cone_distance_min", "torque_margin_min": "residual_torque_min"}

#: units of the metric columns (the figure axes)
UNITS = {
    "feasible_fraction": "-", "cone_distance_min": "N", "residual_torque_min": "N m", "torque_use_peak": "-",
    "friction_use_peak": "-", "solve_time_median_ms": "ms",
    "solve_time_p99_ms": "ms", "wall_time_s": "s",
}


def columns(keys: Sequence[str], rows: Sequence[dict[str, Any]] = ()) -> list[str]:
    """The summary's columns for a sweep over ``keys``, with a ``min_residual_<hand>`` column for every
    hand of ``rows`` (in order of first appearance)."""
    hands: list[str] = []
    for row in rows:
        hands += [k for k in row if k.startswith(HAND_PREFIX) and k not in hands]
    metrics = list(METRIC_COLUMNS)
    at = metrics.index("residual_torque_min") + 1
    metrics[at:at] = hands
    return ["variant", "state", *keys, *metrics, *TAIL_COLUMNS]


def _min(v: Any) -> float:
    a = np.asarray(v, dtype=float)
    a = a[np.isfinite(a)]
    return float(a.min()) if a.size else math.nan


def _max(v: Any) -> float:
    a = np.asarray(v, dtype=float)
    a = a[np.isfinite(a)]
    return float(a.max()) if a.size else math.nan


def metrics(path: str | Path) -> dict[str, Any]:
    """The metric columns of one results file (every stored step)."""
    from ..report.summary import hand_joint_masks
    from ..results import open_results

    with open_results(path) as r:
        T = r.steps_done
        status = np.asarray(r.status)
        row: dict[str, Any] = {"steps": T, "steps_total": r.steps_total}
        for s, col in zip(Status, STATUS_COLUMNS, strict=True):
            row[col] = int(np.count_nonzero(status == int(s)))
        c = np.asarray(r.c, dtype=float)
        ok = np.isin(status, (int(Status.OPTIMAL), int(Status.MAX_ITERATIONS))) & np.all(np.isfinite(c), axis=1)
        cs = r.contacts
        cext = np.concatenate([c, np.zeros((T, 1))], axis=1)
        p = cext[:, cs.pauli_index] * cs.pauli_scale  # (T, n, 4): z = p[..., 0], u = p[..., 1:]
        z, u = p[..., 0], np.linalg.norm(p[..., 1:], axis=-1)
        residual = np.asarray(r.residual, dtype=float)
        N = residual.shape[1] // 2
        lo, hi = np.asarray(r.tau_lower, dtype=float), np.asarray(r.tau_upper, dtype=float)
        limited = np.isfinite(lo) & np.isfinite(hi)
        tau = np.asarray(r.torque, dtype=float)
        with np.errstate(invalid="ignore", divide="ignore"):
            use = np.where(limited, np.abs(tau - 0.5 * (lo + hi)) / (0.5 * (hi - lo)), np.nan)
            friction_use = u / z
        masks = hand_joint_masks(r)
        res_ok = residual[ok]
        lim2 = np.concatenate([limited, limited], axis=1)[ok] if N else np.zeros((0, 0), dtype=bool)
        res_lim = np.where(lim2, res_ok, np.nan) if N else res_ok
        row.update({
            "feasible_fraction": float(np.count_nonzero(ok)) / r.steps_total if r.steps_total else math.nan,
            "cone_distance_min": _min((z - u)[ok]),
            "residual_torque_min": _min(res_lim),
            **{f"{HAND_PREFIX}{hand}": _min(res_lim[:, np.concatenate([m, m])]) if N else math.nan
               for hand, m in masks.items()},
            "torque_use_peak": _max(use[ok]),
            "friction_use_peak": _max(friction_use[ok]),
        })
        t = np.asarray(r.solve_time, dtype=float) * 1e3
        t = t[np.isfinite(t)]
        row["solve_time_median_ms"] = float(np.median(t)) if t.size else math.nan
        row["solve_time_p99_ms"] = float(np.percentile(t, 99)) if t.size else math.nan
    return row


# -- files ---------------------------------------------------------------------------------------------
def _text(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return "" if math.isnan(v) else repr(v)
    return str(v)


def write_csv(path: Path, rows: Sequence[dict[str, Any]], cols: Sequence[str]) -> Path:
    """Write the rows (missing cells empty, NaN empty) atomically (a temporary file, then a rename)."""
    from ..results.export import write_csv as write_table

    tmp = path.with_name(path.name + ".tmp")
    write_table(tmp, cols, ([_text(row.get(c)) for c in cols] for row in rows))
    tmp.replace(path)
    return path


def read_csv(path: Path) -> list[dict[str, Any]]:
    """The rows of a summary.csv, numbers parsed (empty cells are None), columns of :data:`RENAMED` under
    their new names; [] when there is none."""
    if not path.is_file():
        return []
    with path.open(newline="", encoding="utf-8") as fh:
        return [{RENAMED.get(k, k): _parse(v) for k, v in row.items()} for row in csv.DictReader(fh)]


def _parse(v: str | None) -> Any:
    if v is None or v == "":
        return None
    try:
        x = float(v)
    except ValueError:
        return v
    return int(x) if x.is_integer() and "." not in v and "e" not in v.lower() and "n" not in v.lower() else x


def write_parquet(path: Path, rows: Sequence[dict[str, Any]], cols: Sequence[str]) -> Path | None:
    """The same table as Parquet when pyarrow is installed (``gfocli[sweep]``); None otherwise."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return None
    data: dict[str, list[Any]] = {}
    for c in cols:
        values = [row.get(c) for row in rows]
        numeric = all(v is None or (isinstance(v, int | float) and not isinstance(v, bool)) for v in values)
        if numeric and any(isinstance(v, float) for v in values):
            data[c] = [math.nan if v is None else float(v) for v in values]
        elif numeric:
            data[c] = values
        else:
            data[c] = [None if v is None else str(v) for v in values]
    tmp = path.with_name(path.name + ".tmp")
    pq.write_table(pa.table(data), tmp)
    tmp.replace(path)
    return path


__all__ = ["HAND_PREFIX", "METRIC_COLUMNS", "RENAMED", "STATUS_COLUMNS", "SUMMARY_CSV", "SUMMARY_PARQUET", "UNITS",
           "columns", "metrics", "read_csv", "write_csv", "write_parquet"]
