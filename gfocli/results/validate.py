"""The checks a results file passes when it is opened, before any reader trusts it (``docs/results.md``,
"Reading"): a gfocli file of a layout this gfocli reads, every required attribute and dataset there, of the
layout's type and shape (:data:`gfocli.results.layout.DATASETS`), counts that are counts, and the per-step
contract (known status codes, finite forces of an optimal step).

Each failed check raises ResultsFileError with one line naming the file and what is wrong.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..exceptions import ResultsFileError
from ..model.solve_result import Status
from .layout import (
    DATASETS,
    HAND_DATASET,
    LAYOUT_VERSION,
    REQUIRED_DATASETS,
    ROOT_ATTRIBUTES,
    SIZE_SYMBOLS,
    STEP_DATASETS,
)

#: the torque limits: (T, N) as written, or (N,) when constant over the run (checked on their own)
LIMITS = ("joint/tau_lower", "joint/tau_upper")

#: the datasets whose type and shape are checked at open: the ones every file has
CHECKED_AT_OPEN = tuple(name for name in DATASETS if name in REQUIRED_DATASETS and name not in LIMITS)

_KIND_WORDS = {"s": "strings", "f": "numbers", "i": "integers", "b": "booleans"}


def check_file(f: Any, where: str) -> None:
    """Every check at open of the h5py file ``f`` (``where``: the file's name in messages)."""
    if "gfocli_version" not in f.attrs:
        raise ResultsFileError(f"{where}: not a gfocli results file (no 'gfocli_version' attribute)")
    check_layout_version(f, where)
    missing = [a for a in ROOT_ATTRIBUTES if a not in f.attrs]
    if missing:
        raise ResultsFileError(f"{where}: missing root attributes: {', '.join(missing)}")
    missing = [d for d in REQUIRED_DATASETS if d not in f]
    if missing:
        raise ResultsFileError(f"{where}: missing datasets: {', '.join(missing)}")
    done = count_attr(f, "steps_done", where)
    total = count_attr(f, "steps_total", where)
    if done > total:
        raise ResultsFileError(f"{where}: corrupt: steps_done = {done} is above steps_total = {total}")
    check_are_datasets(f, where, REQUIRED_DATASETS)
    check_datasets(f, where, CHECKED_AT_OPEN)
    check_limits(f, where)
    short = [d for d in STEP_DATASETS if f[d].shape[0] < done and not constant_limits(f, d)]
    if short:
        raise ResultsFileError(f"{where}: fewer rows than steps_done = {done} in: {', '.join(short)}")
    check_rows(f, where, done)


def check_layout_version(f: Any, where: str) -> int:
    """The file's ``layout_version``: an integer from 1 to :data:`~gfocli.results.layout.LAYOUT_VERSION`."""
    if "layout_version" not in f.attrs:
        raise ResultsFileError(
            f"{where}: no 'layout_version' attribute: written by a development version of gfocli before "
            f"layout {LAYOUT_VERSION}, which this gfocli reads; run its scenario again"
        )
    v = py_value(f.attrs["layout_version"])
    if isinstance(v, np.ndarray) and v.size == 1:
        v = v.item()
    if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 1:
        raise ResultsFileError(f"{where}: corrupt: layout_version = {v!r}, expected an integer >= 1")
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
            raise ResultsFileError(
                f"{where}: corrupt: {name} has shape {list(ds.shape)} and type {ds.dtype}; expected "
                f"{_KIND_WORDS[spec.kind]} of shape ({shape}) with n = {n} contacts, N = {N} joints"
            )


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
    if symbol == "nm" and f["contact/model"].ndim == 1:
        return sum(4 if m == "sfc" else 3 for m in np.asarray(f["contact/model"].asstr()[()]).tolist())
    if symbol == "nq" and "robot/joint_name" in f and f["robot/joint_name"].ndim == 1:
        return int(f["robot/joint_name"].shape[0])
    return -1


def check_limits(f: Any, where: str) -> None:
    """The torque limits: numbers of shape (T, N), or (N,) for limits constant over the run."""
    N = f["joint/name"].shape[0] if f["joint/name"].ndim == 1 else -1
    for name in LIMITS:
        ds = f[name]
        if kind(ds) != "f" or ds.shape[-1:] != (N,) or ds.ndim not in (1, 2):
            raise ResultsFileError(f"{where}: corrupt: {name} has shape {list(ds.shape)} and type {ds.dtype}; "
                                   f"expected numbers of shape (T, {N}) or ({N},)")


def constant_limits(f: Any, name: str) -> bool:
    """Torque limits stored once, (N,), rather than per step."""
    return name in LIMITS and f[name].ndim == 1


def check_rows(f: Any, where: str, done: int) -> None:
    """The per-step contract: finite times; hands of the contacts among the hands; known status codes; an
    optimal step has finite wrenches and torques."""
    if f["solver/status"].dtype.kind not in "iu" or f["time"].dtype.kind != "f":
        raise ResultsFileError(f"{where}: corrupt: solver/status must be integers and time numbers")
    t = np.asarray(f["time"][:done], dtype=np.float64)
    bad_t = np.flatnonzero(~np.isfinite(t))
    if bad_t.size:
        raise ResultsFileError(f"{where}: corrupt: time of step {int(bad_t[0])} is {t[bad_t[0]]}")
    hands = set(np.asarray(f[HAND_DATASET].asstr()[()]).tolist())
    stray = sorted(set(np.asarray(f["contact/hand"].asstr()[()]).tolist()) - hands)
    if stray:
        raise ResultsFileError(
            f"{where}: corrupt: contact/hand names {', '.join(map(repr, stray))}, not in {HAND_DATASET} "
            f"({', '.join(sorted(hands))})"
        )
    status = np.asarray(f["solver/status"][:done])
    known = np.array([int(s) for s in Status], dtype=np.int64)
    bad = np.flatnonzero(~np.isin(status, known))
    if bad.size:
        k = int(bad[0])
        raise ResultsFileError(
            f"{where}: corrupt: unknown status code {int(status[k])} at step {k} "
            f"({bad.size} steps); known codes: {', '.join(str(c) for c in known)}"
        )
    optimal = status == int(Status.OPTIMAL)
    if optimal.any():
        for name in ("contact/wrench", "joint/torque"):
            rows = np.asarray(f[name][:done], dtype=np.float64).reshape(done, -1)
            broken = np.flatnonzero(optimal & ~np.all(np.isfinite(rows), axis=1))
            if broken.size:
                raise ResultsFileError(
                    f"{where}: corrupt: step {int(broken[0])} is marked optimal but its {name} is not "
                    f"finite ({broken.size} such steps)"
                )


def py_value(v: Any) -> Any:
    """An attribute's value as a Python value (bytes decoded, numpy scalars unwrapped)."""
    if isinstance(v, bytes):
        return v.decode()
    if isinstance(v, np.generic):
        return v.item()
    return v


__all__ = [
    "CHECKED_AT_OPEN", "LIMITS", "check_are_datasets", "check_datasets", "check_file", "check_layout_version",
    "check_limits", "check_rows", "constant_limits", "count_attr", "kind", "py_value",
]
