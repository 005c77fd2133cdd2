"""The per-step table of a results file (one row per step, one column per entry of every per-step quantity)
and its export to CSV or Parquet (``gfo export``); the one CSV writer of gfocli's tables.

pyarrow is optional (extra ``gfocli[parquet]``) and imported only by the Parquet export; CSV needs none of
the optional packages.
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..exceptions import GfoError
from ..text import install_hint
from .tables import ResultsSource, coordinates, labels, quantities

#: export formats of ``gfo export``
FORMATS = ("csv", "parquet")


def write_csv(path: Path, header: Sequence[str], rows: Iterable[Iterable[Any]]) -> Path:
    """Write a table as CSV (UTF-8, the :mod:`csv` module's quoting): the header, then the rows, each cell
    as given (format the cells first); returns the path. Written in place: write to a temporary file and
    rename it for an atomic table."""
    with path.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(rows)
    return path


@dataclass(frozen=True)
class Column:
    """One column of the per-step table: ``joint_torque:right_index_j1 [N m]``."""

    name: str
    units: str
    values: NDArray[Any]

    @property
    def header(self) -> str:
        return f"{self.name} [{self.units}]" if self.units else self.name


def step_columns(results: ResultsSource, *, include_problem: bool = False) -> list[Column]:
    """The per-step table, one column per entry of every per-step quantity (``step``, ``time [s]``,
    ``status``, then ``contact_wrench:right_thumb:x [N]``...), one row per step."""
    coords = coordinates(results)
    names = {v: k for k, v in results.status_codes.items()}
    status = results.status
    cols = [
        Column("step", "", np.arange(results.steps_done)),
        Column("time", "s", np.asarray(results.time)),
        Column("status", "", np.array([names.get(int(s), "unknown") for s in status], dtype=object)),
    ]
    for q in quantities(results, include_problem=include_problem, per_step=True):
        data = q.data
        if data.ndim == 1:
            cols.append(Column(q.name, q.units, data))
            continue
        flat = data.reshape(data.shape[0], -1)
        grids = np.indices(data.shape[1:]).reshape(data.ndim - 1, -1)
        for j in range(flat.shape[1]):
            parts = [str(labels(coords, d)[grids[a, j]]) for a, d in enumerate(q.dims[1:])]
            units = q.units
            if q.units_by is not None and q.units_by[0] in q.dims[1:]:
                units = q.units_by[1][grids[q.dims[1:].index(q.units_by[0]), j]]
            cols.append(Column(":".join([q.name, *parts]), units, flat[:, j]))
    return cols


def _cell(x: Any) -> str:
    if isinstance(x, float | np.floating):
        f = float(x)
        return repr(f) if math.isfinite(f) else ("nan" if math.isnan(f) else ("inf" if f > 0 else "-inf"))
    if isinstance(x, bool | np.bool_):
        return "1" if x else "0"
    return str(x)


def default_export_path(results_path: str | Path, fmt: str) -> Path:
    """``runs/x.h5`` -> ``runs/x.csv`` / ``runs/x.parquet``."""
    return Path(results_path).with_suffix(f".{fmt}")


def export(
    results: ResultsSource, path: str | Path, fmt: str = "csv", *, force: bool = False
) -> tuple[Path, int, int]:
    """Write the per-step table (:func:`step_columns`) to ``path`` as CSV or Parquet; returns
    ``(path, rows, columns)``.

    The file is written to a temporary file beside it and renamed, so a failed export leaves no half file.
    An existing file is kept unless ``force``. Parquet needs pyarrow (``pip install 'gfocli[parquet]'``);
    its columns carry their unit also as field metadata ``units``.
    """
    if fmt not in FORMATS:
        raise GfoError(f"unknown export format {fmt!r}; expected one of {', '.join(FORMATS)}")
    out = Path(path)
    if out.resolve() == Path(results.path).resolve():
        raise GfoError(f"{out}: the export would overwrite the results file; pass another -o")
    if out.exists() and not force:
        raise GfoError(f"{out}: exists; pass --force to overwrite it")
    if out.is_dir():
        raise GfoError(f"{out}: is a directory; pass a file name")
    write = _write_parquet if fmt == "parquet" else _write_csv
    if fmt == "parquet":
        _pyarrow()  # before any file is made
    cols = step_columns(results)
    tmp = out.parent / f".{out.name}.{os.getpid()}.part"  # beside it; created with the usual permissions
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp.unlink(missing_ok=True)
    except OSError as err:
        raise GfoError(f"{out}: cannot write the export: {err.strerror or err}") from err
    try:
        write(cols, tmp, results)
        os.replace(tmp, out)
    except BaseException as err:
        tmp.unlink(missing_ok=True)
        if isinstance(err, OSError):
            raise GfoError(f"{out}: cannot write the export: {err.strerror or err}") from err
        raise
    return out, results.steps_done, len(cols)


def _write_csv(cols: list[Column], path: Path, results: ResultsSource) -> None:
    rows = zip(*(c.values.tolist() for c in cols), strict=True)
    write_csv(path, [c.header for c in cols], ([_cell(x) for x in row] for row in rows))


def _pyarrow() -> Any:
    try:
        import pyarrow
        import pyarrow.parquet  # noqa: F401
    except ImportError as err:
        raise GfoError(f"--format parquet needs pyarrow: {install_hint('parquet')}") from err
    return pyarrow


def _write_parquet(cols: list[Column], path: Path, results: ResultsSource) -> None:
    pa = _pyarrow()
    fields, arrays = [], []
    for c in cols:
        values = c.values.astype(str) if c.values.dtype.kind == "O" else c.values
        array = pa.array(values)
        fields.append(pa.field(c.header, array.type, metadata={"units": c.units}))
        arrays.append(array)
    meta = {"gfocli_version": results.gfocli_version, "source": str(results.path), "solver": results.solver,
            "complete": str(results.complete).lower(), "steps_done": str(results.steps_done)}
    table = pa.Table.from_arrays(arrays, schema=pa.schema(fields, metadata=meta))
    pa.parquet.write_table(table, path)


__all__ = ["FORMATS", "Column", "default_export_path", "export", "step_columns", "write_csv"]
