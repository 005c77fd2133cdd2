"""HDF5 storage helpers of the results writer: text as the file keeps it (attributes, fixed-length dataset
strings), the small chunked datasets without time axis, and the dimension scales on every axis
(netCDF-4 conventions)."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from .layout import DIMENSIONS, ROOT_DIMENSIONS, Spec


def attr_strings(values: tuple[str, ...] | list[str]) -> NDArray[Any]:
    """Variable-length strings: for attributes (in the object headers, which HDF5 checksums; their text in
    the global heap)."""
    import h5py

    return np.array(list(values), dtype=h5py.string_dtype())


def fixed_strings(values: tuple[str, ...] | list[str]) -> NDArray[Any]:
    """Fixed-length UTF-8 strings (at least 1 byte): for datasets, whose bytes are then in their chunks,
    under the Fletcher-32 checksum (variable-length strings keep theirs in the global heap, unchecked)."""
    import h5py

    encoded = [v.encode() for v in values]
    return np.array(encoded, dtype=h5py.string_dtype("utf-8", max([1, *map(len, encoded)])))


def small_dataset(f: Any, path: str, data: NDArray[Any]) -> Any:
    """A dataset without time axis (names, friction coefficients, coordinates): one chunk with the
    Fletcher-32 checksum, like every dataset of the file (``docs/results.md``, "Checksums"); strings
    fixed-length, marked UTF-8 for netCDF readers (``_Encoding``)."""
    shape = data.shape
    chunks = tuple(max(1, s) for s in shape) or None
    ds = f.create_dataset(
        path, data=data, chunks=chunks, fletcher32=bool(shape),
        maxshape=tuple(None if s == 0 else s for s in shape) if shape else None,
    )
    if data.dtype.kind == "S":
        ds.attrs["_Encoding"] = "utf-8"
    return ds


def attach_dimension_scales(
    f: Any, coords: dict[str, tuple[NDArray[Any], str, str]], static_dims: dict[str, tuple[str, ...]],
    specs: dict[str, Spec], steps_total: int,
) -> list[str]:
    """HDF5 dimension scales on every axis of every dataset of ``f`` (netCDF-4 conventions): each group that
    holds per-step data gets its own ``time`` coordinate (a copy of ``/time``, written at each flush) and
    a coordinate dataset for every other dimension it uses (``joint/joint``: the joint names). ``coords``:
    each named dimension's values, units and description; ``static_dims``: the dimensions of the datasets
    without time axis; ``specs``: the per-step datasets. Returns the paths of the time copies."""
    scales: dict[str, Any] = {}
    time_copies: list[str] = []
    T = steps_total

    def scale(group: str, dim: str, size: int) -> Any:
        if dim in ROOT_DIMENSIONS:
            group = ""
        path = f"{group}/{dim}" if group else dim
        if path in scales:
            return scales[path]
        if dim == "time":
            if path != "time":
                src = f["time"]
                ds = f.create_dataset(
                    path, shape=(T,), maxshape=(None,), dtype=np.float64, chunks=src.chunks, fillvalue=np.nan,
                    fletcher32=True,
                )
                ds.attrs["units"] = "s"
                ds.attrs["description"] = "time of the step (a copy of /time)"
                time_copies.append(path)
        else:
            values, units, description = coords.get(dim, (np.arange(size, dtype=np.int64), "-", "index"))
            ds = small_dataset(f, path, values)
            ds.attrs["units"] = units
            ds.attrs["description"] = description
        ds = f[path]
        ds.make_scale(dim)
        scales[path] = ds
        return ds

    def fits(group: str, dim: str, size: int) -> bool:
        """A dimension of that name can label an axis of that size (else the axis gets a generic name)."""
        if dim in ROOT_DIMENSIONS:
            group = ""
        path = f"{group}/{dim}" if group else dim
        if path in scales:
            return scales[path].shape[0] == size
        if path in f:  # a data variable of that name: not a coordinate
            return False
        return dim not in coords or len(coords[dim][0]) == size

    targets: list[tuple[str, tuple[str, ...]]] = list(static_dims.items())
    for name, spec in specs.items():
        group, _, base = name.rpartition("/")
        named = spec.dims or DIMENSIONS.get(name, ())
        if len(named) != len(spec.row):
            named = ("",) * len(spec.row)
        rest = tuple(
            dim if dim and fits(group, dim, size) and named.index(dim) == i else f"{base}_{i + 1}"
            for i, (dim, size) in enumerate(zip(named, spec.row, strict=True))
        )
        targets.append((name, ("time", *rest)))
    for name, dims in targets:
        ds = f[name]
        group = name.rpartition("/")[0]
        for axis, dim in enumerate(dims):
            if name == "time":
                break  # the root time coordinate itself
            if dim != "time" and not fits(group, dim, ds.shape[axis]):
                dim = f"{name.rpartition('/')[2]}_{axis}"
            ds.dims[axis].attach_scale(scale(group, dim, ds.shape[axis]))
    f["time"].make_scale("time")
    return time_copies


__all__ = ["attach_dimension_scales", "attr_strings", "fixed_strings", "small_dataset"]
