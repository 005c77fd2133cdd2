"""The checks a results file passes when it is opened, before any reader trusts it (``docs/results.md``,
"Reading"): a gfocli file of a layout this gfocli reads, every required attribute and dataset there, of the
layout's type and shape (:data:`gfocli.results.layout.DATASETS`), counts that are counts, and the per-step
contract (known status codes, finite forces of an optimal step).

Each failed check raises ResultsFileError with one line naming the file and what is wrong.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..analysis.margins import MARGIN_STATUS
from ..exceptions import ResultsFileError
from ..model.solve_result import Status
from ..text import one_line
from .layout import (
    CONTENTS,
    CONTENTS_ATTRIBUTE,
    DATASETS,
    GAP_DATASETS,
    GEOMETRY_DATASETS,
    HAND_DATASET,
    LAYOUT_VERSION,
    MARGIN_DATASETS,
    OLDEST_LAYOUT,
    PROBLEM_DATASETS,
    ROOT_ATTRIBUTES,
    ROOT_DIMENSIONS,
    SIZE_SYMBOLS,
    TIMING_ATTRIBUTES,
    required_datasets,
)

#: the torque limits: (T, N) as written, or (N,) when constant over the run (checked on their own)
LIMITS = ("joint/tau_lower", "joint/tau_upper")

#: the datasets whose type and shape are checked at open: every dataset of the layout (those a file may
#: lack, such as the problem data and the geometry, when present), the limits aside (checked on their own)
CHECKED_AT_OPEN = tuple(name for name in DATASETS if name not in LIMITS)

_KIND_WORDS = {"s": "strings", "f": "numbers", "i": "integers", "b": "booleans"}


def check_file(f: Any, where: str) -> None:
    """Every check at open of the h5py file ``f`` (``where``: the file's name in messages), for every
    reader alike (``gfo report``, ``gfo export``, ``gfo view``, :func:`~gfocli.results.open_results` and
    its tables): attributes, then the type, shape and dimension sizes of every dataset of the layout and of
    every coordinate, then the per-step contract. An HDF5 error while checking (a corrupt object header,
    a chunk that fails its checksum) names the dataset being checked."""
    f = _Lookups(f)
    if "gfocli_version" not in f.attrs:
        raise ResultsFileError(f"{where}: not a gfocli results file (no 'gfocli_version' attribute)")
    check_layout_version(f, where)
    missing = [a for a in ROOT_ATTRIBUTES if a not in f.attrs]
    if missing:
        raise ResultsFileError(f"{where}: missing root attributes: {', '.join(missing)}")
    check_root_attributes(f, where)
    contents = file_contents(f, where)
    missing = [d for d in required_datasets(contents) if d not in f]
    if missing:
        what = " of a margins file" if contents == "margins" else ""
        raise ResultsFileError(f"{where}: missing datasets{what}: {', '.join(missing)}")
    done = count_attr(f, "steps_done", where)
    total = count_attr(f, "steps_total", where)
    if done > total:
        raise ResultsFileError(f"{where}: corrupt: steps_done = {done} is above steps_total = {total}")
    check_are_datasets(f, where, tuple(DATASETS))
    check_complete_groups(f, where)
    check_datasets(f, where, CHECKED_AT_OPEN)
    check_limits(f, where)
    check_time_length(f, where, done)
    dims: dict[str, tuple[str, ...]] = {}
    check_dimensions(f, where, dims)
    check_dataset_attributes(f, where, dims)
    check_rows(f, where, done)
    check_digests(f, where, dims)


class _Lookups:
    """An h5py file whose path lookups (``f[name]``, ``name in f``) are made once: the checks look each
    dataset up several times, and h5py's lookup is most of their cost."""

    def __init__(self, f: Any):
        self._f, self._items, self._has = f, {}, {}
        self.attrs, self.filename = f.attrs, f.filename

    def __getitem__(self, name: str) -> Any:
        if name not in self._items:
            self._items[name] = self._f[name]
        return self._items[name]

    def __contains__(self, name: str) -> bool:
        if name not in self._has:
            self._has[name] = name in self._f
        return self._has[name]

    def visititems(self, fn: Any) -> Any:
        return self._f.visititems(fn)


#: datasets stored all together: the problem data (root attribute ``store_problem``), the world geometry
#: (``store_geometry``, layout 2; in a file without it: when ``robot/joint_name`` is there)
_TOGETHER = {
    "store_problem": PROBLEM_DATASETS,
    "store_geometry": (*GEOMETRY_DATASETS, "robot/joint_name"),
}


def check_complete_groups(f: Any, where: str) -> None:
    """The problem data and the world geometry: every dataset of each when the file says it stores them
    (``store_problem``, ``store_geometry``), so that a deleted one is named rather than left out."""
    for flag, names in _TOGETHER.items():
        stored = py_value(f.attrs[flag]) if flag in f.attrs else None
        if flag == "store_geometry" and stored is None:
            stored = "robot/joint_name" in f
        if stored is True:
            missing = [d for d in names if d not in f]
            if missing:
                raise ResultsFileError(f"{where}: corrupt: missing datasets: {', '.join(missing)} ({flag} is true)")
    present = [d for d in GAP_DATASETS if d in f]
    if present and len(present) < len(GAP_DATASETS):
        missing = [d for d in GAP_DATASETS if d not in f]
        raise ResultsFileError(f"{where}: corrupt: missing datasets: {', '.join(missing)} (written with "
                               f"{', '.join(present)})")


def file_contents(f: Any, where: str) -> str:
    """What the file holds (root attribute ``contents``, :data:`~gfocli.results.layout.CONTENTS`):
    ``forces`` (a run's file; also when the attribute is absent) or ``margins`` (a margins file)."""
    if CONTENTS_ATTRIBUTE not in f.attrs:
        return "forces"
    v = _attr(f, "/", CONTENTS_ATTRIBUTE, where)
    if v not in CONTENTS:
        raise ResultsFileError(
            f"{where}: corrupt: root attribute {CONTENTS_ATTRIBUTE} = {v!r}, expected one of {', '.join(CONTENTS)}"
        )
    return str(v)


def check_layout_version(f: Any, where: str) -> int:
    """The file's ``layout_version``: an integer from 1 to :data:`~gfocli.results.layout.LAYOUT_VERSION`."""
    if "layout_version" not in f.attrs:
        raise ResultsFileError(
            f"{where}: no 'layout_version' attribute: written by a development version of gfocli before "
            f"layout {OLDEST_LAYOUT}, the oldest this gfocli reads; run its scenario again"
        )
    v = py_value(f.attrs["layout_version"])
    if isinstance(v, np.ndarray) and v.size == 1:
        v = v.item()
    if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 1:
        raise ResultsFileError(f"{where}: corrupt: layout_version = {v!r}, expected an integer >= 1")
    if v < OLDEST_LAYOUT:
        raise ResultsFileError(
            f"{where}: layout_version = {v}: written by a development version of gfocli before layout "
            f"{OLDEST_LAYOUT}, the oldest this gfocli reads; run its scenario again"
        )
    if v > LAYOUT_VERSION:
        raise ResultsFileError(
            f"{where}: layout_version = {v} is newer than this gfocli reads ({LAYOUT_VERSION}); update gfocli"
        )
    return int(v)


def count_attr(f: Any, name: str, where: str) -> int:
    """A root attribute that must be a non-negative integer (``steps_done``, ``steps_total``)."""
    v = py_value(f.attrs[name])
    if isinstance(v, np.ndarray) and v.size == 1:
        v = v.item()
    if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 0:
        raise ResultsFileError(f"{where}: corrupt: {name} = {v!r}, expected an integer >= 0")
    return int(v)


def kind(ds: Any) -> str:
    """The layout's kind of an h5py dataset: ``s``, ``f``, ``i``, ``b``, or ``?``."""
    import h5py

    if h5py.check_string_dtype(ds.dtype) is not None or ds.dtype.kind in "SUO":
        return "s"
    return {"f": "f", "i": "i", "u": "i", "b": "b"}.get(ds.dtype.kind, "?")


def check_are_datasets(f: Any, where: str, names: tuple[str, ...]) -> None:
    """Each of ``names`` present in ``f`` is a dataset (not a group)."""
    import h5py

    not_ds = [d for d in names if d in f and not isinstance(f[d], h5py.Dataset)]
    if not_ds:
        raise ResultsFileError(f"{where}: corrupt: not a dataset: {', '.join(not_ds)}")


def check_datasets(f: Any, where: str, names: tuple[str, ...]) -> None:
    """Each of ``names`` present in ``f`` is a dataset of the kind and the dimension sizes of
    :data:`~gfocli.results.layout.DATASETS` (n contacts and N joints from ``contact/name`` and
    ``joint/name``; ``m``: 3 or 4; ``*``: any size)."""
    check_are_datasets(f, where, names)
    present = [d for d in names if d in f]
    n = f["contact/name"].shape[0] if f["contact/name"].ndim == 1 else -1
    N = f["joint/name"].shape[0] if f["joint/name"].ndim == 1 else -1
    sizes = {"n": n, "N": N, "2N": 2 * N}
    for name in present:
        spec = DATASETS[name]
        ds = f[name]
        timed = spec.per_step
        row = tuple(SIZE_SYMBOLS.get(d, d) for d in spec.dims[1 if timed else 0:])
        got = ds.shape[1:] if timed else ds.shape
        ok_row = len(got) == len(row) and all(
            _fits(sym, g, sizes, f) for sym, g in zip(row, got, strict=False)
        )
        if kind(ds) != spec.kind or not ok_row or (timed and ds.ndim == 0):
            shape = ", ".join(["T", *row] if timed else row)
            derived = "".join(
                f", {sym} = {sizes[sym]} from {_SIZE_SOURCES[sym]}" for sym in ("nm", "nq")
                if sym in row and sizes.get(sym, -1) >= 0
            )
            raise ResultsFileError(
                f"{where}: corrupt: {name} has shape {list(ds.shape)} and type {ds.dtype}; expected "
                f"{_KIND_WORDS[spec.kind]} of shape ({shape}) with n = {n} contacts, N = {N} joints{derived}"
            )


#: where the sizes that need a dataset come from (:func:`_derived_size`)
_SIZE_SOURCES = {"nm": "contact/model", "nq": "robot/joint_name"}


def _fits(symbol: str, size: int, sizes: dict[str, int], f: Any) -> bool:
    """Whether an axis of ``size`` fits the dimension size ``symbol`` (:data:`SIZE_SYMBOLS`)."""
    if symbol == "*":
        return True
    if symbol == "m":
        return size in (3, 4)
    if symbol.isdigit():
        return size == int(symbol)
    if symbol not in sizes:
        sizes[symbol] = _derived_size(symbol, f)
    return sizes[symbol] < 0 or sizes[symbol] == size


def _derived_size(symbol: str, f: Any) -> int:
    """The sizes that need a dataset read: ``nm`` (the stacked wrench, from ``contact/model``) and ``nq``
    (``robot/joint_name``); -1 (any) when unknown."""
    if symbol == "nm" and f["contact/model"].ndim == 1 and kind(f["contact/model"]) == "s":
        models = np.asarray(read_data(f, "contact/model", str(f.filename), "str")).tolist()
        return sum(4 if m == "sfc" else 3 for m in models)
    if symbol == "nq" and "robot/joint_name" in f and f["robot/joint_name"].ndim == 1:
        return int(f["robot/joint_name"].shape[0])
    return -1


def read_data(f: Any, name: str, where: str, selection: Any = ()) -> Any:
    """``f[name][selection]``, an HDF5 error (a chunk that fails its Fletcher-32 checksum or does not
    inflate: "filter returned failure", "Can't read data"; a corrupt object header) as a one-line
    ResultsFileError naming the file and the dataset. Every read of a dataset by a reader goes here."""
    try:
        ds = f[name]
        if selection == "str":
            return ds.asstr()[()]
        return ds[selection]
    except (OSError, RuntimeError, KeyError, ValueError, TypeError, UnicodeDecodeError) as err:
        raise ResultsFileError(f"{where}: corrupt: cannot read {name} ({one_line(err)})") from err


#: root attributes of text, of truth values, of numbers (``complete``... checked by :func:`count_attr`)
_STR_ATTRIBUTES = ("gfocli_version", "scenario_yaml", "created_utc", "solver", "scenario_path", CONTENTS_ATTRIBUTE)
_BOOL_ATTRIBUTES = ("complete", "store_problem", "store_geometry")


def check_root_attributes(f: Any, where: str) -> None:
    """The root attributes of the types of ``docs/results.md``: text, truth values, numbers; the scenario
    text YAML."""
    a = f.attrs
    for name in _STR_ATTRIBUTES:
        if name in a and not isinstance(_attr(f, "/", name, where), str):
            raise ResultsFileError(f"{where}: corrupt: root attribute {name} is not a string")
    for name in _BOOL_ATTRIBUTES:
        if name in a and not isinstance(_attr(f, "/", name, where), bool):
            raise ResultsFileError(f"{where}: corrupt: root attribute {name} is not a boolean")
    for name in TIMING_ATTRIBUTES:
        v = _attr(f, "/", name, where) if name in a else 0.0
        if isinstance(v, bool) or not isinstance(v, float | int):
            raise ResultsFileError(f"{where}: corrupt: root attribute {name} is not a number")
    import yaml

    try:  # the text of a variable-length string is outside every checksum: it must at least parse
        yaml.load(a["scenario_yaml"], Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))
    except yaml.YAMLError as err:
        raise ResultsFileError(
            f"{where}: corrupt: root attribute scenario_yaml is not YAML ({one_line(err)})"
        ) from err


def _attr(obj: Any, label: str, name: str, where: str) -> Any:
    """An attribute's value (:func:`py_value`; an HDF5 error names it): of the h5py object ``obj``
    (``label``: its path in messages)."""
    try:
        return py_value(obj.attrs[name])
    except (OSError, RuntimeError, KeyError, ValueError, TypeError, UnicodeDecodeError) as err:
        raise ResultsFileError(f"{where}: corrupt: cannot read attribute {name} of {label} ({one_line(err)})") from err


def check_time_length(f: Any, where: str, done: int) -> None:
    """``time`` holds at least ``steps_done`` rows, and every per-step dataset of the layout as many rows
    as ``time`` (the torque limits stored once aside)."""
    T = f["time"].shape[0] if f["time"].ndim == 1 else -1
    if T < done:
        raise ResultsFileError(f"{where}: corrupt: time has {T} rows, fewer than steps_done = {done}")
    for name, spec in DATASETS.items():
        if spec.per_step and name in f and not constant_limits(f, name) and f[name].shape[0] != T:
            raise ResultsFileError(
                f"{where}: corrupt: {name} has {f[name].shape[0]} rows along time, time has {T}"
            )


#: the dimensions whose coordinates are names (:func:`gfocli.results.layout.coordinates`); ``time`` is in
#: seconds, any other dimension (``<name>_1``...) is indexed 0, 1, ...
_NAMED_DIMENSIONS = (
    "contact", "component", "drift", "joint", "constraint", "hands", "wrench_axis", "xyz", "configuration",
    "frame_axis", "wrench_entry",
)


def dataset_paths(f: Any) -> dict[str, Any]:
    """Every dataset of the file by path, in file order (the h5py objects)."""
    import h5py

    found: dict[str, Any] = {}
    f.visititems(lambda name, obj: found.__setitem__(name, obj) if isinstance(obj, h5py.Dataset) else None)
    return found


def is_scale(f: Any, name: str) -> bool:
    return _is_scale_ds(f[name])


def _is_scale_ds(ds: Any) -> bool:
    return bool(ds.attrs.get("CLASS") == b"DIMENSION_SCALE")


def dims_of(f: Any, name: str, where: str) -> tuple[tuple[str, Any], ...]:
    """(dimension name, coordinate dataset or None for a coordinate's own axis) of each axis of dataset
    ``name``, from its HDF5 dimension scales; an axis without one is a ResultsFileError naming it."""
    try:
        ds = f[name]
        base = name.rpartition("/")[2]
        out = []
        for axis in range(ds.ndim):
            scales = ds.dims[axis]
            scale = scales[len(scales) - 1] if len(scales) else None
            scale_name = scale.name if scale is not None else None
            if scale_name:  # None: a scale that was deleted (a corrupt file)
                out.append((scale_name.rpartition("/")[2], scale))
            elif _is_scale_ds(ds) and axis == 0:
                out.append((base, None))
            else:
                raise ResultsFileError(
                    f"{where}: corrupt: {name} has no dimension scale on axis {axis} (every axis of a "
                    f"results file is a named dimension{_coordinate_hint(name, axis)})"
                )
        return tuple(out)
    except (OSError, RuntimeError, KeyError, ValueError, TypeError, UnicodeDecodeError) as err:
        raise ResultsFileError(f"{where}: corrupt: cannot read the dimensions of {name} ({one_line(err)})") from err


def _coordinate_hint(name: str, axis: int) -> str:
    """``: joint, coordinate joint/joint``: the coordinate a layout dataset's axis should have."""
    spec = DATASETS.get(name)
    if spec is None or axis >= len(spec.dims):
        return ""
    dim = spec.dims[axis]
    group = name.rpartition("/")[0]
    path = dim if dim in ROOT_DIMENSIONS or dim == "time" or not group else f"{group}/{dim}"
    return f": {dim}, coordinate {path}"


def check_dimensions(f: Any, where: str, dims_cache: dict[str, tuple[str, ...]]) -> None:
    """Every axis of every dataset is a named dimension (an HDF5 dimension scale) whose coordinate runs
    along it (1-D, of the axis's size; names for the named dimensions, numbers for ``time`` and the
    indexes); a dimension has one size over the file (what xarray's Dataset needs); the per-step datasets
    of the layout run along ``time`` first (the sizes of their other axes: :func:`check_datasets`)."""
    sizes: dict[str, tuple[int, str]] = {}
    for name, ds in dataset_paths(f).items():
        if _is_scale_ds(ds):
            want = "f" if name.rpartition("/")[2] == "time" else (
                "s" if name.rpartition("/")[2] in _NAMED_DIMENSIONS else "i")
            if ds.ndim != 1 or kind(ds) != want:
                raise ResultsFileError(
                    f"{where}: corrupt: coordinate {name} has shape {list(ds.shape)} and type {ds.dtype}; expected "
                    f"{_KIND_WORDS[want]} of one dimension"
                )
        dims = dims_of(f, name, where)
        dims_cache[name] = tuple(d for d, _ in dims)
        for axis, (dim, scale) in enumerate(dims):
            size = ds.shape[axis]
            if scale is not None and (scale.ndim != 1 or scale.shape[0] != size):
                raise ResultsFileError(
                    f"{where}: corrupt: {name} has {size} entries along {dim}, its coordinate {scale.name.lstrip('/')} "
                    f"{list(scale.shape)}"
                )
            seen = sizes.setdefault(dim, (size, name))
            if seen[0] != size:
                raise ResultsFileError(
                    f"{where}: corrupt: {name} has {size} entries along {dim}, {seen[1]} {seen[0]}"
                )
        if name in DATASETS and DATASETS[name].per_step and not constant_limits(f, name) and dims[0][0] != "time":
            raise ResultsFileError(
                f"{where}: corrupt: {name} does not run along time (its first dimension: {dims[0][0]})"
            )


def check_dataset_attributes(f: Any, where: str, dims_cache: dict[str, tuple[str, ...]]) -> None:
    """The attributes the readers use: ``units`` (and ``description``) text, ``units_by_<dim>`` one unit
    per entry along ``<dim>``, the status codes' ``names`` and ``codes``, the ``hand/`` datasets' ``hands``,
    the weights of the ``problem`` group."""
    for name, ds in dataset_paths(f).items():
        attrs = ds.attrs
        for key in ("units", "description"):
            if key in attrs and not isinstance(_attr(ds, name, key, where), str):
                raise ResultsFileError(f"{where}: corrupt: attribute {key} of {name} is not a string")
        if "units" not in attrs and not _is_scale_ds(ds):
            raise ResultsFileError(f"{where}: corrupt: {name} has no attribute units")
        for key in attrs:
            if not key.startswith("units_by_"):
                continue
            dim = key[len("units_by_"):]
            dims = list(dims_cache[name])
            units = _attr(ds, name, key, where)
            if not _strings(units) or (dim in dims and len(units) != ds.shape[dims.index(dim)]):
                raise ResultsFileError(
                    f"{where}: corrupt: attribute {key} of {name} is not one unit per entry along {dim}"
                )
    margin_codes = {s: i for i, s in enumerate(MARGIN_STATUS)}
    for st, want in (("solver/status", Status.codes()), ("margin/force_status", margin_codes),
                     ("margin/torque_status", margin_codes)):
        if st not in f:
            continue  # required where the file needs it (check_file)
        names = _attr(f[st], st, "names", where) if "names" in f[st].attrs else None
        codes = _attr(f[st], st, "codes", where) if "codes" in f[st].attrs else None
        if (not _strings(names) or not isinstance(codes, np.ndarray) or codes.dtype.kind not in "iu"
                or codes.shape != (len(names),)
                or {str(py_value(x)): int(c) for x, c in zip(names, codes, strict=True)} != want):
            raise ResultsFileError(
                f"{where}: corrupt: attributes names and codes of {st} are not the status codes "
                f"({', '.join(f'{k} {v}' for k, v in want.items())})"
            )
    for name in ("hand/torque_margin_share", "hand/load_share", "hand/wrench"):
        if name not in f:
            continue
        ds = f[name]
        hands = _attr(ds, name, "hands", where) if "hands" in ds.attrs else None
        if hands is not None and (not _strings(hands) or len(hands) != ds.shape[1]):
            raise ResultsFileError(f"{where}: corrupt: attribute hands of {name} is not one name per hand")
    if "problem" in f:
        n, N, problem = f["contact/name"].shape[0], f["joint/name"].shape[0], f["problem"]
        shapes = {"w_pf": (n,), "w_pt": (2 * N,), "w_bF": (n,), "w_bT": (N,)}
        for key, shape in shapes.items():
            if key not in problem.attrs:
                continue  # no weights: refused when they are read (ResultsFile.weights)
            v = _attr(problem, "problem", key, where)
            a = np.asarray(v)
            if a.dtype.kind not in "fiu" or a.shape not in ((), shape):
                raise ResultsFileError(
                    f"{where}: corrupt: attribute {key} of problem is not a number or numbers of shape {shape}"
                )
        if "weights_constant" in problem.attrs and not isinstance(
                _attr(problem, "problem", "weights_constant", where), bool):
            raise ResultsFileError(f"{where}: corrupt: attribute weights_constant of problem is not a boolean")


def _strings(v: Any) -> bool:
    """A 1-D array of strings (an attribute's value)."""
    return isinstance(v, np.ndarray) and v.ndim == 1 and (
        v.dtype.kind == "S" or (v.dtype.kind == "O" and all(isinstance(x, str | bytes) for x in v)))


#: the attribute of the root and of every dataset that holds the CRC-32 of its text attributes and of its
#: dimensions' names (:func:`text_digest`): the part of a file in HDF5's global heap (the text of
#: variable-length strings, the references of the dimension scales), which HDF5 does not checksum
DIGEST_ATTRIBUTE = "gfocli_digest"

#: attributes left out of a digest: HDF5's dimension-scale bookkeeping (in the object headers, which HDF5
#: checksums; the scales a dataset uses are in the digest by their names) and the digest itself
_UNDIGESTED = ("CLASS", "NAME", "DIMENSION_LIST", "REFERENCE_LIST", DIGEST_ATTRIBUTE)


def text_digest(obj: Any, dims: tuple[str, ...] = ()) -> int:
    """CRC-32 of an h5py object's text attributes (names and values, in name order; a list of strings
    joined) and of the names of its dimensions ``dims``."""
    import zlib

    crc = zlib.crc32("\x1e".join(dims).encode())
    for name in sorted(obj.attrs):
        if name in _UNDIGESTED:
            continue
        v = obj.attrs[name]
        if isinstance(v, np.ndarray) and (v.dtype.kind in "OS"):
            text = "\x1f".join(x.decode() if isinstance(x, bytes) else str(x) for x in v.ravel())
        elif isinstance(v, str | bytes):
            text = v.decode() if isinstance(v, bytes) else v
        else:
            continue  # numbers: in the object header
        crc = zlib.crc32(f"\x1d{name}\x1c{text}".encode(), crc)
    return crc


def seal(f: Any) -> None:
    """Store :data:`DIGEST_ATTRIBUTE` on the root and on every dataset of a file open for writing (the
    writer, once the layout is written; a tool that edits a file's text attributes on purpose, after)."""
    where = str(f.filename)
    f.attrs[DIGEST_ATTRIBUTE] = np.int64(text_digest(f))
    for name, ds in dataset_paths(f).items():
        dims = tuple(d for d, _ in dims_of(f, name, where))
        ds.attrs[DIGEST_ATTRIBUTE] = np.int64(text_digest(ds, dims))


def check_digests(f: Any, where: str, dims_cache: dict[str, tuple[str, ...]]) -> None:
    """The root's and every dataset's text attributes and dimension names match their
    :data:`DIGEST_ATTRIBUTE` (when the file has them: layout 2)."""
    def stored(obj: Any, label: str) -> int | None:
        if DIGEST_ATTRIBUTE not in obj.attrs:
            return None
        v = py_value(obj.attrs[DIGEST_ATTRIBUTE])
        if isinstance(v, bool) or not isinstance(v, int):
            raise ResultsFileError(f"{where}: corrupt: attribute {DIGEST_ATTRIBUTE} of {label} is not an integer")
        return int(v)

    want = stored(f, "the root")
    if want is not None and want != text_digest(f):
        raise ResultsFileError(
            f"{where}: corrupt: the root attributes' text (scenario_yaml, solver, gfocli_version, created_utc, "
            f"scenario_path) does not match its checksum {DIGEST_ATTRIBUTE}"
        )
    for name, ds in dataset_paths(f).items():
        want = stored(ds, name)
        if want is not None and want != text_digest(ds, dims_cache[name]):
            raise ResultsFileError(
                f"{where}: corrupt: the text attributes (units, description...) or the dimensions of {name} "
                f"do not match its checksum {DIGEST_ATTRIBUTE}"
            )


def check_limits(f: Any, where: str) -> None:
    """The torque limits: numbers of shape (T, N), or (N,) for limits constant over the run."""
    N = f["joint/name"].shape[0] if f["joint/name"].ndim == 1 else -1
    for name in LIMITS:
        if name not in f:
            continue  # a margins file without the problem data
        ds = f[name]
        if kind(ds) != "f" or ds.shape[-1:] != (N,) or ds.ndim not in (1, 2):
            raise ResultsFileError(f"{where}: corrupt: {name} has shape {list(ds.shape)} and type {ds.dtype}; "
                                   f"expected numbers of shape (T, {N}) or ({N},)")


def constant_limits(f: Any, name: str) -> bool:
    """Torque limits stored once, (N,), rather than per step."""
    return name in LIMITS and f[name].ndim == 1


#: steps checked at a time by :func:`check_rows`: its memory is bounded whatever the run's length
ROWS_BLOCK = 1 << 15


def check_rows(f: Any, where: str, done: int) -> None:
    """The per-step contract: finite times; hands of the contacts among the hands; known status codes (of
    the solver, of the margins); an optimal step has finite wrenches and torques. Read in blocks of
    :data:`ROWS_BLOCK` steps."""
    coded = [(name, np.arange(len(MARGIN_STATUS))) for name in MARGIN_DATASETS if name.endswith("_status")]
    coded = ([("solver/status", np.array([int(s) for s in Status], dtype=np.int64))] + coded)
    coded = [(name, known) for name, known in coded if name in f]
    if any(f[name].dtype.kind not in "iu" for name, _ in coded) or f["time"].dtype.kind != "f":
        raise ResultsFileError(f"{where}: corrupt: the status codes must be integers and time numbers")
    hands = set(np.asarray(read_data(f, HAND_DATASET, where, "str")).tolist())
    stray = sorted(set(np.asarray(read_data(f, "contact/hand", where, "str")).tolist()) - hands)
    if stray:
        raise ResultsFileError(
            f"{where}: corrupt: contact/hand names {', '.join(map(repr, stray))}, not in {HAND_DATASET} "
            f"({', '.join(sorted(hands))})"
        )
    for a in range(0, done, ROWS_BLOCK):
        z = min(done, a + ROWS_BLOCK)
        t = np.asarray(read_data(f, "time", where, slice(a, z)), dtype=np.float64)
        bad_t = np.flatnonzero(~np.isfinite(t))
        if bad_t.size:
            raise ResultsFileError(f"{where}: corrupt: time of step {a + int(bad_t[0])} is {t[bad_t[0]]}")
        for name, known in coded:
            status = np.asarray(read_data(f, name, where, slice(a, z)))
            bad = np.flatnonzero(~np.isin(status, known))
            if bad.size:
                k = int(bad[0])
                raise ResultsFileError(
                    f"{where}: corrupt: unknown status code {int(status[k])} at step {a + k} of {name}; known "
                    f"codes: {', '.join(str(c) for c in known)}"
                )
        if "solver/status" not in f:
            continue  # a margins file: no forces
        status = np.asarray(read_data(f, "solver/status", where, slice(a, z)))
        optimal = status == int(Status.OPTIMAL)
        if not optimal.any():
            continue
        for name in ("contact/wrench", "joint/torque"):
            rows = np.asarray(read_data(f, name, where, slice(a, z)), dtype=np.float64).reshape(z - a, -1)
            broken = np.flatnonzero(optimal & ~np.all(np.isfinite(rows), axis=1))
            if broken.size:
                raise ResultsFileError(
                    f"{where}: corrupt: step {a + int(broken[0])} is marked optimal but its {name} is not "
                    "finite"
                )


def py_value(v: Any) -> Any:
    """An attribute's value as a Python value (bytes decoded, numpy scalars unwrapped)."""
    if isinstance(v, bytes):
        return v.decode()
    if isinstance(v, np.generic):
        return v.item()
    return v


__all__ = [
    "CHECKED_AT_OPEN", "DIGEST_ATTRIBUTE", "LIMITS", "check_are_datasets", "check_dataset_attributes", "check_datasets",
    "check_dimensions", "check_file", "check_layout_version", "check_limits", "check_root_attributes", "file_contents",
    "check_rows", "check_time_length", "constant_limits", "count_attr", "dataset_paths", "dims_of", "is_scale",
    "check_digests", "kind", "py_value", "read_data", "seal", "text_digest",
]
