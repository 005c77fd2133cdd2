"""A results file as labelled data: an xarray Dataset, a long pandas DataFrame, a per-step CSV/Parquet table.

Generic over the file: every dataset with a time axis is a quantity (datasets added to the layout later
appear without changes here), named ``<group>_<name>`` (``joint/torque`` -> ``joint_torque``), along the
dimensions of its HDF5 dimension scales (:meth:`gfocli.results.ResultsFile.dims`), with its ``units``.
xarray, pandas and pyarrow are optional (extras ``gfocli[data]``, ``gfocli[parquet]``) and imported only by
the function that needs them; CSV needs none of them.
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from .exceptions import GfoError
from .results import COMPONENTS, LEGACY_NAMES, WRENCH_AXES

if TYPE_CHECKING:
    from .results import ResultsFile

#: export formats of ``gfo export``
FORMATS = ("csv", "parquet")

#: groups left out of the per-step tables by default: the problem matrices (G, J, ...) are nm x N per step
PROBLEM_GROUP = "problem"


@dataclass(frozen=True)
class Quantity:
    """One dataset of a results file, read and labelled.

    Args:
        name: ``<group>_<name>`` (``joint_torque``), the dataset path with ``/`` as ``_``.
        path: the dataset's path in the file (``joint/torque``).
        dims: dimension names, ``time`` first for a per-step dataset.
        data: the values (per-step data truncated to ``steps_done``).
        units: one unit (``N m``); ``units_by`` gives the unit of each entry of a mixed axis.
        attrs: the remaining attributes (``description``, status ``flag_values``...).
    """

    name: str
    path: str
    dims: tuple[str, ...]
    data: NDArray[Any]
    units: str
    attrs: dict[str, Any] = field(default_factory=dict)
    units_by: tuple[str, tuple[str, ...]] | None = None

    @property
    def per_step(self) -> bool:
        return bool(self.dims) and self.dims[0] == "time"


def _name(path: str) -> str:
    for new, old in LEGACY_NAMES.items():
        if path == old:
            path = new
    return path.replace("/", "_")


def _is_scale(results: ResultsFile, path: str) -> bool:
    return results._file[path].attrs.get("CLASS") == b"DIMENSION_SCALE"


def coordinates(results: ResultsFile) -> dict[str, NDArray[Any]]:
    """Values of every named dimension of the file (``time`` truncated to ``steps_done``; ``joint``: the
    joint names...); a dimension without stored coordinate is indexed 0, 1, ..."""
    out: dict[str, NDArray[Any]] = {"time": np.asarray(results.time)}
    for path in results.dataset_names():
        if _is_scale(results, path):
            dim = path.rpartition("/")[2]
            if dim not in out:
                out[dim] = results.read(path)
    for path in results.dataset_names():
        ds = results._file[path]
        for dim, size in zip(results.dims(path), ds.shape, strict=True):
            if dim not in out:
                out[dim] = np.arange(size)
    # files written before the dimension scales: the labels the writer gives them today
    joints, contacts = results.joint_names, results.contact_names
    m_max = results.wrench.shape[2] if results.wrench.ndim == 3 else 3
    legacy = {
        "contact": contacts,
        "joint": joints,
        "component": COMPONENTS[:m_max],
        "constraint": [f"{j}:lower" for j in joints] + [f"{j}:upper" for j in joints],
        "hands": results.hands,
        "hand": results.hands,  # the name of that dimension in files of the first layout with scales
        "wrench_axis": WRENCH_AXES,
        "wrench_entry": [f"{c}:{COMPONENTS[j]}" for c, model in zip(contacts, results.contact_models, strict=True)
                         for j in range(4 if model == "sfc" else 3)],
    }
    for dim, labels in legacy.items():
        if dim in out and out[dim].dtype.kind not in "OSU" and len(labels) == len(out[dim]):
            out[dim] = np.array(list(labels), dtype=object)
    return out


def quantities(results: ResultsFile, *, include_problem: bool = True, per_step: bool | None = None) -> list[Quantity]:
    """The file's datasets as :class:`Quantity` (coordinates left out), in file order.

    Args:
        include_problem: include the ``problem/`` group (G, J, tau_e, h_e, the active set).
        per_step: True only per-step datasets, False only static ones, None both.
    """
    out = []
    for path in results.dataset_names():
        if _is_scale(results, path):
            continue
        if not include_problem and path.partition("/")[0] == PROBLEM_GROUP and "/" in path:
            continue
        dims = results.dims(path)
        q_per_step = bool(dims) and dims[0] == "time"
        if per_step is not None and q_per_step != per_step:
            continue
        if path in ("time", "contact/name", "joint/name"):  # the coordinates time, contact and joint
            continue
        ds = results._file[path]
        attrs = {k: _attr(v) for k, v in ds.attrs.items() if k not in ("DIMENSION_LIST", "CLASS", "NAME",
                                                                          "REFERENCE_LIST", "units")}
        units_by = None
        for k in list(attrs):
            if k.startswith("units_by_"):
                units_by = (k[len("units_by_"):], tuple(str(u) for u in attrs.pop(k)))
        if path == "solver/status":
            codes = results.status_codes
            attrs.pop("names", None)
            attrs.pop("codes", None)
            attrs["flag_values"] = np.array(list(codes.values()), dtype=np.int32)
            attrs["flag_meanings"] = " ".join(codes)
        data = results.read(path)
        out.append(Quantity(_name(path), path, dims, data, results.units(path), attrs, units_by))
    return out


def _attr(v: Any) -> Any:
    if isinstance(v, bytes):
        return v.decode()
    if isinstance(v, np.ndarray) and v.dtype.kind in "OS":
        return [x.decode() if isinstance(x, bytes) else str(x) for x in v]
    if isinstance(v, np.generic):
        return v.item()
    return v


def _xarray() -> Any:
    try:
        import xarray
    except ImportError as err:
        raise GfoError("results as xarray need xarray: pip install 'gfocli[data]'") from err
    return xarray


def _pandas() -> Any:
    try:
        import pandas
    except ImportError as err:
        raise GfoError("results as a DataFrame need pandas: pip install 'gfocli[data]'") from err
    return pandas


def to_xarray(results: ResultsFile, *, include_problem: bool = True) -> Any:
    """One ``xarray.Dataset``: every dataset of the file with named dims and coordinates, units in attrs.

    Coordinates: ``time`` [s], ``contact``, ``joint``, ``component``, ``constraint``... (the names), plus the
    static per-contact and per-joint data (``contact_hand``, ``contact_mu``, ``joint_hand``...). Data
    variables: the per-step datasets (``contact_wrench``, ``joint_torque``, ``solver_status``...). Dataset
    attributes: the file's root attributes (``scenario_yaml``, ``steps_done``, ``complete``...).
    """
    xr = _xarray()
    coords_values = coordinates(results)
    qs = quantities(results, include_problem=include_problem)
    used = {d for q in qs for d in q.dims}
    coords: dict[str, Any] = {}
    for dim in used:
        values = coords_values[dim]
        if values.dtype.kind == "O":
            values = values.astype(str)
        coord_attrs = {"units": "s", "description": "time of the step"} if dim == "time" else {}
        coords[dim] = xr.Variable((dim,), values, coord_attrs)
    data_vars: dict[str, Any] = {}
    for q in qs:
        attrs: dict[str, Any] = {"units": q.units, **q.attrs}
        if q.units_by is not None:
            attrs[f"units_by_{q.units_by[0]}"] = list(q.units_by[1])
        values = q.data.astype(str) if q.data.dtype.kind == "O" else q.data
        var = xr.Variable(q.dims, values, attrs)
        if q.per_step:
            data_vars[q.name] = var
        else:
            coords[q.name] = var
    root: dict[str, Any] = {k: (int(v) if isinstance(v, bool | np.bool_) else v) for k, v in results.attrs.items()}
    root["source"] = str(results.path)
    return xr.Dataset(data_vars, coords=coords, attrs=root)


def _labels(coords: dict[str, NDArray[Any]], dim: str) -> NDArray[Any]:
    v = coords[dim]
    return v.astype(str) if v.dtype.kind in "OSU" else v


def to_dataframe(
    results: ResultsFile, *, include_problem: bool = False, quantities_: Iterable[str] | None = None
) -> Any:
    """The per-step data in long format, one row per value: ``step``, ``time`` [s], ``quantity``, one column
    per other dimension (``contact``, ``component``, ``joint``, ``constraint``, ``hand``...; empty where a
    quantity has no such axis), ``value`` (float64) and ``units``.

    Args:
        include_problem: also the ``problem/`` matrices (long: nm x N values per step for J).
        quantities_: only these quantities (``joint_torque``...).
    """
    pd = _pandas()
    coords = coordinates(results)
    qs = [q for q in quantities(results, include_problem=include_problem, per_step=True)]
    if quantities_ is not None:
        wanted = set(quantities_)
        unknown = wanted - {q.name for q in qs}
        if unknown:
            raise GfoError(f"{results.path}: no quantity {', '.join(sorted(unknown))}; "
                           f"have {', '.join(q.name for q in qs)}")
        qs = [q for q in qs if q.name in wanted]
    dims = [d for d in dict.fromkeys(d for q in qs for d in q.dims[1:])]
    categories = {d: pd.Index(_labels(coords, d)) for d in dims}
    time = np.asarray(results.time)
    frames = []
    for q in qs:
        shape = q.data.shape
        size = int(np.prod(shape))
        inner = size // shape[0] if shape[0] else 0
        cols: dict[str, Any] = {
            "step": np.repeat(np.arange(shape[0]), inner),
            "time": np.repeat(time[: shape[0]], inner),
            "quantity": pd.Categorical([q.name] * size) if size else pd.Categorical([]),
        }
        for d in dims:
            if d in q.dims:
                codes = np.indices(shape)[q.dims.index(d)].ravel()
            else:
                codes = np.full(size, -1)  # no such axis: missing
            cols[d] = pd.Categorical.from_codes(codes, categories=categories[d])
        cols["value"] = q.data.astype(np.float64).ravel()
        if q.units_by is not None and q.units_by[0] in q.dims:
            axis = q.dims.index(q.units_by[0])
            units = np.asarray(q.units_by[1], dtype=object)[np.indices(shape)[axis].ravel()]
            cols["units"] = pd.Categorical(units)
        else:
            cols["units"] = pd.Categorical([q.units] * size) if size else pd.Categorical([])
        frames.append(pd.DataFrame(cols))
    if not frames:
        return pd.DataFrame(columns=["step", "time", "quantity", *dims, "value", "units"])
    df = pd.concat(frames, ignore_index=True)
    df["quantity"] = df["quantity"].astype("category")
    df["units"] = df["units"].astype("category")
    return df


# -- per-step tables ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Column:
    """One column of the per-step table: ``joint_torque:right_index_j1 [N m]``."""

    name: str
    units: str
    values: NDArray[Any]

    @property
    def header(self) -> str:
        return f"{self.name} [{self.units}]" if self.units else self.name


def step_columns(results: ResultsFile, *, include_problem: bool = False) -> list[Column]:
    """The per-step table, one column per entry of every per-step quantity (``step``, ``time [s]``,
    ``status``, then ``contact_wrench:right_thumb:x [N]``...), one row per step."""
    coords = coordinates(results)
    labels = {v: k for k, v in results.status_codes.items()}
    status = results.status
    cols = [
        Column("step", "", np.arange(results.steps_done)),
        Column("time", "s", np.asarray(results.time)),
        Column("status", "", np.array([labels.get(int(s), "unknown") for s in status], dtype=object)),
    ]
    for q in quantities(results, include_problem=include_problem, per_step=True):
        data = q.data
        if data.ndim == 1:
            cols.append(Column(q.name, q.units, data))
            continue
        flat = data.reshape(data.shape[0], -1)
        grids = np.indices(data.shape[1:]).reshape(data.ndim - 1, -1)
        for j in range(flat.shape[1]):
            parts = [str(_labels(coords, d)[grids[a, j]]) for a, d in enumerate(q.dims[1:])]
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


def export(results: ResultsFile, path: str | Path, fmt: str = "csv", *, force: bool = False) -> tuple[Path, int, int]:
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


def _write_csv(cols: list[Column], path: Path, results: ResultsFile) -> None:
    with path.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow([c.header for c in cols])
        rows = zip(*(c.values.tolist() for c in cols), strict=True)
        w.writerows([_cell(x) for x in row] for row in rows)


def _pyarrow() -> Any:
    try:
        import pyarrow
        import pyarrow.parquet  # noqa: F401
    except ImportError as err:
        raise GfoError("--format parquet needs pyarrow: pip install 'gfocli[parquet]'") from err
    return pyarrow


def _write_parquet(cols: list[Column], path: Path, results: ResultsFile) -> None:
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
