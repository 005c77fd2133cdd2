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


#: the special columns before the quantities: the step index, the time, the status label
_STEP, _TIME, _STATUS = "<step>", "time", "<status>"


@dataclass(frozen=True)
class Part:
    """The columns of the per-step table that one source fills: ``step``, ``time``, ``status``, or one
    per-step dataset (``path``), whose flattened row gives the columns ``headers`` in order."""

    path: str
    columns: tuple[tuple[str, str], ...]  # (name, units) of each column


def table_parts(results: ResultsSource, *, include_problem: bool = False) -> list[Part]:
    """The layout of the per-step table (:func:`step_columns`) without reading its data: one
    :class:`Part` per source, in column order."""
    coords = coordinates(results, time=False)
    parts = [Part(_STEP, (("step", ""),)), Part(_TIME, (("time", "s"),))]
    if _has_status(results):  # a margins file (gfo check feasibility -o) has no solver status
        parts.append(Part(_STATUS, (("status", ""),)))
    for q in quantities(results, include_problem=include_problem, per_step=True, read=False):
        row = q.data.shape[1:]
        if not row:
            parts.append(Part(q.path, ((q.name, q.units),)))
            continue
        grids = np.indices(row).reshape(len(row), -1)
        cols = []
        for j in range(grids.shape[1]):
            names = [str(labels(coords, d)[grids[a, j]]) for a, d in enumerate(q.dims[1:])]
            units = q.units
            if q.units_by is not None and q.units_by[0] in q.dims[1:]:
                units = q.units_by[1][grids[q.dims[1:].index(q.units_by[0]), j]]
            cols.append((":".join([q.name, *names]), units))
        parts.append(Part(q.path, tuple(cols)))
    return parts


def _has_status(results: ResultsSource) -> bool:
    return "solver/status" in results.dataset_names()


def _status_names(results: ResultsSource) -> dict[int, str]:
    """Status label of each code (none for a margins file)."""
    return {v: k for k, v in results.status_codes.items()} if _has_status(results) else {}


def _part_rows(results: ResultsSource, part: Part, start: int, stop: int, names: dict[int, str]) -> NDArray[Any]:
    """The values of a part's columns for steps ``start:stop``, as (rows, columns)."""
    if part.path == _STEP:
        return np.arange(start, stop)[:, None]
    if part.path == _STATUS:
        status = results.read_rows("solver/status", start, stop)
        return np.array([names.get(int(s), "unknown") for s in status], dtype=object)[:, None]
    data = results.read_rows(part.path, start, stop)
    return data.reshape(data.shape[0], int(np.prod(data.shape[1:], dtype=np.int64)))


def step_columns(results: ResultsSource, *, include_problem: bool = False) -> list[Column]:
    """The per-step table, one column per entry of every per-step quantity (``step``, ``time [s]``,
    ``status``, then ``contact_wrench:right_thumb:x [N]``...), one row per step (read whole; ``gfo
    export`` streams it in blocks, :func:`table_blocks`)."""
    names = _status_names(results)
    cols = []
    for part in table_parts(results, include_problem=include_problem):
        values = _part_rows(results, part, 0, results.steps_done, names)
        cols += [Column(name, units, values[:, j]) for j, (name, units) in enumerate(part.columns)]
    return cols


def table_blocks(
    results: ResultsSource, parts: list[Part], rows: int
) -> Iterable[tuple[int, list[NDArray[Any]]]]:
    """The per-step table in blocks of ``rows`` steps: (first step, one (rows, columns) array per part)
    of each block; memory bounded by the block, whatever the run's length."""
    names = _status_names(results)
    for start in range(0, results.steps_done, max(1, rows)):
        stop = min(start + rows, results.steps_done)
        yield start, [_part_rows(results, part, start, stop, names) for part in parts]


#: cells of a block of the streamed export: CSV formats every cell in Python (2^18 cells: ~30 MB), Parquet
#: converts arrays (2^21 cells: 16 MB of float64, and its row groups)
CSV_BLOCK_CELLS = 1 << 18
PARQUET_BLOCK_CELLS = 1 << 21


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
    parts = table_parts(results)
    tmp = out.parent / f".{out.name}.{os.getpid()}.part"  # beside it; created with the usual permissions
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp.unlink(missing_ok=True)
    except OSError as err:
        raise GfoError(f"{out}: cannot write the export: {err.strerror or err}") from err
    try:
        write(parts, tmp, results)
        os.replace(tmp, out)
    except BaseException as err:
        tmp.unlink(missing_ok=True)
        if isinstance(err, OSError):
            raise GfoError(f"{out}: cannot write the export: {err.strerror or err}") from err
        raise
    return out, results.steps_done, sum(len(p.columns) for p in parts)


def _headers(parts: list[Part]) -> list[str]:
    return [Column(name, units, np.empty(0)).header for p in parts for name, units in p.columns]


def _write_csv(parts: list[Part], path: Path, results: ResultsSource) -> None:
    """The table as CSV, streamed: a block of steps at a time is read, formatted and written."""
    width = sum(len(p.columns) for p in parts)

    def rows() -> Iterable[list[str]]:
        for _, block in table_blocks(results, parts, max(1, CSV_BLOCK_CELLS // width)):
            columns = [a[:, j].tolist() for a in block for j in range(a.shape[1])]
            for row in zip(*columns, strict=True):
                yield [_cell(x) for x in row]

    write_csv(path, _headers(parts), rows())


def _pyarrow() -> Any:
    try:
        import pyarrow
        import pyarrow.parquet  # noqa: F401
    except ImportError as err:
        raise GfoError(f"--format parquet needs pyarrow: {install_hint('parquet')}") from err
    return pyarrow


def _write_parquet(parts: list[Part], path: Path, results: ResultsSource) -> None:
    """The table as Parquet, streamed: one row group per block of steps."""
    pa = _pyarrow()
    headers = _headers(parts)
    units = [u for p in parts for _, u in p.columns]
    meta = {"gfocli_version": results.gfocli_version, "source": str(results.path), "solver": results.solver,
            "complete": str(results.complete).lower(), "steps_done": str(results.steps_done)}
    writer = None
    rows = max(1, PARQUET_BLOCK_CELLS // max(1, len(headers)))
    blocks = table_blocks(results, parts, rows) if results.steps_done else iter([(0, [
        _part_rows(results, p, 0, 0, {}) for p in parts])])
    try:
        for _, block in blocks:
            arrays = []
            for a in block:
                for j in range(a.shape[1]):
                    values = a[:, j]
                    arrays.append(pa.array(values.astype(str) if values.dtype.kind == "O" else values))
            if writer is None:
                fields = [pa.field(h, arr.type, metadata={"units": u})
                          for h, arr, u in zip(headers, arrays, units, strict=True)]
                schema = pa.schema(fields, metadata=meta)
                writer = pa.parquet.ParquetWriter(path, schema)
            writer.write_table(pa.Table.from_arrays(arrays, schema=schema))
    finally:
        if writer is not None:
            writer.close()


__all__ = [
    "CSV_BLOCK_CELLS", "FORMATS", "PARQUET_BLOCK_CELLS", "Column", "Part", "default_export_path", "export",
    "step_columns", "table_blocks", "table_parts", "write_csv",
]
