"""A results file as labelled data: an xarray Dataset, a long pandas DataFrame.

Generic over the file: every dataset with a time axis is a quantity (datasets added to the layout later
appear without changes here), named ``<group>_<name>`` (``joint/torque`` -> ``joint_torque``), along the
dimensions of its HDF5 dimension scales (:meth:`gfocli.results.reader.ResultsFile.dims`), with its
``units``. xarray and pandas are optional (extra ``gfocli[data]``) and imported only by the function that
needs them.

The file is read through :class:`ResultsSource` (what :class:`~gfocli.results.reader.ResultsFile`
offers), and :class:`LabelledData` gives the reader its ``to_xarray()`` and ``to_dataframe()``: this
module does not import the reader, the reader builds on it.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from ..exceptions import GfoError
from ..text import install_hint

#: groups left out of the per-step tables by default: the problem matrices (G, J, ...) are nm x N per step
PROBLEM_GROUP = "problem"


class ResultsSource(Protocol):
    """What the labelled views read of a results file."""

    path: Path

    @property
    def attrs(self) -> dict[str, Any]: ...
    @property
    def gfocli_version(self) -> str: ...
    @property
    def solver(self) -> str: ...
    @property
    def complete(self) -> bool: ...
    @property
    def steps_done(self) -> int: ...
    @property
    def time(self) -> NDArray[np.float64]: ...
    @property
    def status(self) -> NDArray[np.int32]: ...
    @property
    def status_codes(self) -> dict[str, int]: ...
    def dataset_names(self) -> list[str]: ...
    def dataset_attrs(self, name: str) -> dict[str, Any]: ...
    def dims(self, name: str) -> tuple[str, ...]: ...
    def read(self, name: str) -> NDArray[Any]: ...
    def read_rows(self, name: str, start: int, stop: int) -> NDArray[Any]: ...
    def shape(self, name: str) -> tuple[int, ...]: ...
    def units(self, name: str) -> str: ...


class LabelledData:
    """The labelled views of a results file, mixed into :class:`~gfocli.results.reader.ResultsFile`."""

    def to_xarray(self: ResultsSource, *, include_problem: bool = True) -> Any:
        """Every dataset as one ``xarray.Dataset`` with named dims, coordinates and units (needs the extra
        ``gfocli[data]``); see :func:`gfocli.results.tables.to_xarray`."""
        return to_xarray(self, include_problem=include_problem)

    def to_dataframe(self: ResultsSource, *, include_problem: bool = False, quantities: Any = None) -> Any:
        """The per-step data as a long ``pandas.DataFrame`` (``step, time, quantity, contact, joint, ...,
        value, units``; needs ``gfocli[data]``); see :func:`gfocli.results.tables.to_dataframe`."""
        return to_dataframe(self, include_problem=include_problem, quantities_=quantities)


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


def _is_scale(results: ResultsSource, path: str) -> bool:
    return results.dataset_attrs(path).get("CLASS") == b"DIMENSION_SCALE"


def coordinates(results: ResultsSource, *, time: bool = True) -> dict[str, NDArray[Any]]:
    """Values of every named dimension of the file (``time`` truncated to ``steps_done``, left out
    without ``time``: a table streamed in blocks reads its times with its rows; ``joint``: the joint
    names...); a dimension without stored coordinate is indexed 0, 1, ..."""
    out: dict[str, NDArray[Any]] = {"time": np.asarray(results.time)} if time else {}
    for path in results.dataset_names():
        if _is_scale(results, path):
            dim = path.rpartition("/")[2]
            if dim not in out and dim != "time":
                out[dim] = results.read(path)
    for path in results.dataset_names():
        for axis, dim in enumerate(results.dims(path)):
            if dim not in out and dim != "time":  # only in a file whose coordinate was deleted: the index
                out[dim] = np.arange(results.shape(path)[axis])
    return out


def quantities(
    results: ResultsSource, *, include_problem: bool = True, per_step: bool | None = None, read: bool = True
) -> list[Quantity]:
    """The file's datasets as :class:`Quantity` (coordinates left out), in file order.

    Args:
        include_problem: include the ``problem/`` group (G, J, tau_e, h_e, the active set).
        per_step: True only per-step datasets, False only static ones, None both.
        read: read the data; False: each ``data`` an empty array of the dataset's shape with no rows
            (a table streamed in blocks reads its rows itself, ``results.read_rows``).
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
        attrs = {k: _attr(v) for k, v in results.dataset_attrs(path).items()
                 if k not in ("DIMENSION_LIST", "CLASS", "NAME", "REFERENCE_LIST", "units", "_Encoding")}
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
        data = results.read(path) if read else np.empty((0, *results.shape(path)[1:]))
        out.append(Quantity(path.replace("/", "_"), path, dims, data, results.units(path), attrs, units_by))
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
        raise GfoError(f"results as xarray need xarray: {install_hint('data')}") from err
    return xarray


def _pandas() -> Any:
    try:
        import pandas
    except ImportError as err:
        raise GfoError(f"results as a DataFrame need pandas: {install_hint('data')}") from err
    return pandas


def to_xarray(results: ResultsSource, *, include_problem: bool = True) -> Any:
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


def labels(coords: dict[str, NDArray[Any]], dim: str) -> NDArray[Any]:
    """The coordinate values of ``dim`` as labels (strings for names)."""
    v = coords[dim]
    return v.astype(str) if v.dtype.kind in "OSU" else v


def to_dataframe(
    results: ResultsSource, *, include_problem: bool = False, quantities_: Iterable[str] | None = None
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
    categories = {d: pd.Index(labels(coords, d)) for d in dims}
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


__all__ = ["LabelledData", "Quantity", "ResultsSource", "coordinates", "labels", "quantities", "to_dataframe",
           "to_xarray"]
