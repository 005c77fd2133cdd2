"""A corruption fuzzer for the readers of the results file (issue 18).

One small results file is written per module (``gfo run`` of the Allegro pinch, 30 steps, geometry and
problem stored); a few hundred corrupted copies of it are made deterministically (seeded), in five
classes:

- ``chunk-flip``: one byte XOR-ed at an offset inside a dataset's stored data: the deflated chunks of
  the compressed datasets, the valid rows of the uncompressed chunks, the contiguous static datasets;
- ``metadata-flip``: one byte XOR-ed in the superblock or elsewhere outside every dataset's data
  (object headers, B-trees and chunk indexes, the global heap of the strings, free space);
- ``truncation``: the file cut at several lengths;
- ``dataset``: a dataset replaced with h5py by one of the wrong type (strings, integers, floats), the
  wrong shape (a scalar, transposed, one row short or long along time), or deleted;
- ``attribute``: root, group and dataset attributes changed (``steps_done`` beyond the data, wrong types,
  deleted).

Every copy goes through every reader: ``gfo report FILE -o DIR --json``, ``gfo export FILE -o OUT.csv``,
``gfo view FILE -o OUT.html`` (in process, click's CliRunner) and, in Python, ``open_results(FILE)`` with
``.to_xarray()``. The contract each reader must keep, on every copy:

- exit 0 with output identical to its output on the pristine file (stdout, the CSV bytes, the HTML page,
  the report's JSON summary and HTML page; the copy's folder stands for the pristine one), or
- (``gfo report`` and ``gfo export``, for a dataset they do not use) exit 0 with that same output but
  for warnings, each ``gfo: warning: ...`` on stderr naming the file and the dataset at fault (and, in
  the report, in its JSON ``warnings`` and its page's "Corrupt data" banner), or
- exit 2 with one line on stderr, ``gfo: error: ...``, naming the file and the dataset or attribute at
  fault (for a flipped superblock or metadata byte, or a truncation, the file);
- never exit 3, never a traceback, never a crash or a hang;
- in Python: ``ResultsFileError`` (a one-line message naming the file and the dataset or attribute), or
  values identical to the pristine file's (``xarray.Dataset.identical``).

A test per class runs its cases, each in a forked child of the test process (the readers are called in
process, no interpreter is started; a segfault or a hang in HDF5 is a failed case, not a dead test
session; two at a time), and fails with one message listing every violation: class, detail, reader, exit
code and how. It prints, per class and reader, how many cases read identically (exit 0), were refused
(exit 2 / ResultsFileError) and broke the contract ("other", which fails the test). CI runs the reduced
set (some 190 cases, about a minute of CPU); the tests marked ``slow`` run a larger one (more
flips per chunk and in the metadata, every dataset of each kind edited; some 600 cases).

Every dataset of the file carries HDF5's Fletcher-32 checksum (layout 2), so a flipped byte in any chunk
is a read error that names the dataset, never a changed value.

``gfo report`` spends most of its time rasterising figures: while the fuzzer runs, ``Figure.savefig``
renders a figure only when its content (the pickled figure, object ids mapped to their order) has not
been rendered before, and otherwise writes the bytes of that earlier render, so the files are those a
real render writes (checked on the pristine file) and a figure that changed is rendered for real.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import pickle
import random
import re
import shutil
import signal
import time
import traceback
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from gfocli.cli import cli
from gfocli.exceptions import ResultsFileError
from gfocli.results import open_results
from gfocli.results.validate import seal

REPO = Path(__file__).resolve().parents[1]
PINCH = REPO / "scenarios" / "allegro-pinch.yaml"
STEPS = 30
SEED = 18
WORKERS = max(2, min(4, os.cpu_count() or 2))
#: a copy's readers take about 1 s of CPU: a child is hung when it has slept (used under a tenth of the
#: time as CPU) for HANG_SLEEP seconds, or after CASE_TIMEOUT seconds whatever it does (HDF5's SWMR open
#: of a file whose superblock checksum fails retries for minutes, asleep)
HANG_SLEEP = 4.0
CASE_TIMEOUT = 60.0
FILE_NAME = "run.h5"
DIR_MARK = "<CASE>"

READERS = ("report", "export", "view", "python")

pytestmark = pytest.mark.skipif(not hasattr(os, "fork"), reason="the fuzzer runs each case in a forked child")


# -- a corrupted copy ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Case:
    """One corrupted copy: ``apply`` corrupts the copy at the path it is given; ``culprits``: the names
    (datasets, attributes) one of which an error must name (empty: naming the file is enough)."""

    cls: str
    detail: str
    apply: Callable[[Path], None] = field(repr=False, compare=False)
    culprits: tuple[str, ...] = ()


def _flip(offset: int, xor: int) -> Callable[[Path], None]:
    def apply(p: Path) -> None:
        with open(p, "r+b") as fh:
            fh.seek(offset)
            b = fh.read(1)
            fh.seek(offset)
            fh.write(bytes([b[0] ^ xor]))

    return apply


def _truncate(length: int) -> Callable[[Path], None]:
    def apply(p: Path) -> None:
        os.truncate(p, length)

    return apply


def _edit(fn: Callable[[h5py.File], None]) -> Callable[[Path], None]:
    def apply(p: Path) -> None:
        with h5py.File(p, "r+") as f:
            fn(f)

    return apply


#: attributes HDF5's dimension scales keep; a dataset replaced with h5py loses them (as a user's would)
_SCALE_LINKS = ("DIMENSION_LIST", "REFERENCE_LIST")


def _replace(name: str, make: Callable[[np.ndarray], Any], dtype: Any = None) -> Callable[[h5py.File], None]:
    """Replace dataset ``name`` by ``make(old values)`` (its attributes kept, not its scale links)."""

    def edit(f: h5py.File) -> None:
        old = f[name]
        values = old.asstr()[()] if h5py.check_string_dtype(old.dtype) else old[()]
        attrs = {k: v for k, v in old.attrs.items() if k not in _SCALE_LINKS}
        del f[name]
        ds = f.create_dataset(name, data=make(values), dtype=dtype)
        for k, v in attrs.items():
            ds.attrs[k] = v

    return edit


def _delete(name: str) -> Callable[[h5py.File], None]:
    def edit(f: h5py.File) -> None:
        del f[name]

    return edit


def _set_attr(obj: str, attr: str, value: Any) -> Callable[[h5py.File], None]:
    def edit(f: h5py.File) -> None:
        a = f[obj].attrs
        if attr in a:
            del a[attr]  # a value of another type or shape cannot be written in place
        a[attr] = value

    return edit


def _del_attr(obj: str, attr: str) -> Callable[[h5py.File], None]:
    def edit(f: h5py.File) -> None:
        del f[obj].attrs[attr]

    return edit


def _both(*edits: Callable[[h5py.File], None]) -> Callable[[h5py.File], None]:
    def edit(f: h5py.File) -> None:
        for e in edits:
            e(f)

    return edit


def _strings(a: np.ndarray) -> np.ndarray:
    return np.array([repr(x) for x in np.ravel(a)], dtype=object).reshape(np.shape(a))


STR = h5py.string_dtype()


# -- the layout of the pristine file ---------------------------------------------------------------------
@dataclass(frozen=True)
class Stored:
    """Where one dataset's data are in the file."""

    name: str
    shape: tuple[int, ...]
    itemsize: int
    compressed: bool
    chunked: bool
    extents: tuple[tuple[int, int], ...]  # (byte offset, size) of each chunk, or of the contiguous data
    scale: bool


def stored_layout(path: Path) -> dict[str, Stored]:
    out: dict[str, Stored] = {}
    with h5py.File(path, "r") as f:

        def visit(name: str, obj: Any) -> None:
            if not isinstance(obj, h5py.Dataset):
                return
            dsid = obj.id
            if obj.chunks is not None:
                extents = []
                for i in range(dsid.get_num_chunks()):
                    info = dsid.get_chunk_info(i)
                    extents.append((int(info.byte_offset), int(info.size)))
            else:
                offset = dsid.get_offset()
                extents = [] if offset is None else [(int(offset), int(dsid.get_storage_size()))]
            out[name] = Stored(
                name, tuple(obj.shape), obj.dtype.itemsize, obj.compression is not None, obj.chunks is not None,
                tuple(extents), obj.attrs.get("CLASS") == b"DIMENSION_SCALE",
            )

        f.visititems(visit)
    return out


# -- the cases of each class -----------------------------------------------------------------------------
#: uncompressed datasets a flip always hits in the reduced set: the issue's (a torque limit read as
#: -0.12501215934753418), the validated ones, a static one
ALWAYS_FLIPPED = ("joint/tau_lower", "joint/torque", "contact/wrench", "time", "solver/status", "contact/mu")


def chunk_flips(layout: dict[str, Stored], done: int, rng: random.Random, full: bool = False) -> list[Case]:
    """Compressed datasets: 2 flips each (``full``: 8) anywhere in their deflated chunks (the checksum
    included); uncompressed datasets (every dataset is chunked, with its Fletcher-32 checksum): one flip in
    the valid rows of 16 of them (:data:`ALWAYS_FLIPPED` among them), of 3 coordinates and of one of the
    groups' copies of ``time`` (which no reader reads); ``full``: 3 flips in each of every one.
    (``tests/test_results.py`` flips a byte in every dataset, read by h5py and ``open_results``.)"""
    scales = sorted(n for n, s in layout.items() if s.scale and not n.endswith("/time") and s.extents)
    time_copies = sorted(n for n, s in layout.items() if s.scale and s.chunked and n.endswith("/time"))
    plain = sorted(n for n, s in layout.items() if not s.compressed and not s.scale and s.extents)
    if full:
        chosen = set(scales) | set(time_copies) | set(plain)
    else:
        rest = [n for n in plain if n not in ALWAYS_FLIPPED]
        chosen = ({*ALWAYS_FLIPPED, *rng.sample(rest, 16 - len(ALWAYS_FLIPPED))} | set(rng.sample(scales, 3))
                  | set(rng.sample(time_copies, 1)))
    cases = []
    for name, s in sorted(layout.items()):
        if not s.extents or (not s.compressed and name not in chosen):
            continue
        offset, size = s.extents[0]
        if s.compressed:
            count, span = (8 if full else 2), size
        elif s.chunked and s.shape and s.shape[0] == STEPS and not s.scale:
            row = s.itemsize * int(np.prod(s.shape[1:], dtype=np.int64))
            count, span = (3 if full else 1), min(size, done * row)
        else:
            count, span = (3 if full else 1), size
        for k in sorted(rng.sample(range(span), min(count, span))):
            xor = rng.randrange(1, 256)
            kind = "deflated" if s.compressed else "chunk" if s.chunked else "contiguous"
            cases.append(Case("chunk-flip", f"{name} ({kind}) byte {k} of {span} ^ 0x{xor:02x}",
                              _flip(offset + k, xor), (name,)))
    return cases


def metadata_flips(layout: dict[str, Stored], size: int, rng: random.Random, full: bool = False) -> list[Case]:
    """8 flips in the superblock (signature, versions, addresses, checksum), 50 (``full``: 150) elsewhere
    outside the datasets' data (object headers with the attributes, B-trees, chunk indexes, the global
    heap of the variable-length strings)."""
    cases = []
    for k in (0, 4, 8, 9, 11, 20, 36, 44):  # superblock v2/v3: signature, version, sizes, base, EOF, root, checksum
        xor = rng.randrange(1, 256)
        cases.append(Case("metadata-flip", f"superblock byte {k} ^ 0x{xor:02x}", _flip(k, xor)))
    data = np.zeros(size, dtype=bool)
    for s in layout.values():
        for off, n in s.extents:
            data[off : off + n] = True
    data[:48] = True
    meta = np.flatnonzero(~data)
    for at in sorted(rng.sample(meta.tolist(), 150 if full else 50)):
        xor = rng.randrange(1, 256)
        cases.append(Case("metadata-flip", f"metadata byte {at} ^ 0x{xor:02x}", _flip(at, xor)))
    return cases


def truncations(size: int) -> list[Case]:
    lengths = sorted({0, 4, 8, 47, 48, 512, 4096, size // 10, size // 4, size // 2, 3 * size // 4,
                      size - 4096, size - 1})
    return [Case("truncation", f"cut at {n} of {size} bytes", _truncate(n)) for n in lengths]


#: per-step float datasets of the file
FLOAT_STEP = (
    "time", "contact/wrench", "contact/drift", "joint/torque", "joint/residual", "joint/tau_lower",
    "joint/tau_upper", "solver/objective", "solver/solve_time", "solver/kkt_residual", "solver/lambda_min",
    "hand/torque_margin_share", "hand/wrench", "hand/load_share",
    "problem/grasp_matrix", "problem/jacobian", "problem/tau_external", "problem/wrench",
    "robot/q", "contact/position_world", "contact/frame_world", "contact/force_world", "object/position",
    "object/rotation",
)
INT_STEP = ("solver/status", "solver/iterations", "solver/iterations_initial", "solver/active_constraints")
#: those with more than the time axis (transposing them changes their shape)
MATRIX_STEP = tuple(n for n in FLOAT_STEP if n not in (
    "time", "solver/objective", "solver/solve_time", "solver/kkt_residual", "solver/lambda_min"))
#: datasets a valid file may lack (files of earlier versions; ``docs/results.md``): never deleted here
OPTIONAL = ("contact/drift", "hand/name")


def dataset_edits(rng: random.Random, full: bool = False) -> list[Case]:
    """Wrong type, wrong shape, deleted: the issue's named cases, then a seeded pick per kind (``full``:
    every dataset of each kind)."""
    def pick(names: tuple[str, ...], k: int, always: tuple[str, ...] = ()) -> list[str]:
        rest = [n for n in names if n not in always]
        return [*always, *sorted(rest if full else rng.sample(rest, k))]

    cases: list[Case] = []

    def add(detail: str, name: str, edit: Callable[[h5py.File], None]) -> None:
        cases.append(Case("dataset", f"{name}: {detail}", _edit(edit), (name,)))

    for name in pick(FLOAT_STEP, 4, ("robot/q", "problem/jacobian")):
        add("strings", name, _replace(name, _strings, STR))
    for name in pick(FLOAT_STEP, 4, ("joint/torque",)):
        add("integers where floats", name, _replace(name, lambda a: np.trunc(a * 10).astype(np.int64)))
    for name in pick(FLOAT_STEP, 3, ("contact/frame_world",)):
        add("a scalar", name, _replace(name, lambda a: np.float64(np.ravel(a)[0])))
    for name in pick(MATRIX_STEP, 3, ("contact/position_world",)):
        add("transposed", name, _replace(name, lambda a: np.ascontiguousarray(a.T)))
    for name in pick(FLOAT_STEP + INT_STEP, 5):
        add("one row short", name, _replace(name, lambda a: a[:-1]))
    for name in pick(FLOAT_STEP + INT_STEP, 2):
        add("one row long", name, _replace(name, lambda a: np.concatenate([a, a[-1:]])))
    for name in pick(tuple(n for n in FLOAT_STEP + INT_STEP if n not in OPTIONAL), 5):
        add("deleted", name, _delete(name))
    # integer and boolean datasets
    add("floats where integers", "solver/status", _replace("solver/status", lambda a: a + 0.5))
    add("strings", "solver/iterations", _replace("solver/iterations", _strings, STR))
    add("floats where booleans", "problem/active", _replace("problem/active", lambda a: a + 0.25))
    add("a scalar", "solver/status", _replace("solver/status", lambda a: np.int32(a[0])))
    # static datasets
    add("integers where strings", "contact/model", _replace("contact/model", lambda a: np.arange(len(a))))
    add("strings", "contact/mu", _replace("contact/mu", _strings, STR))
    add("integers where strings", "robot/joint_name", _replace("robot/joint_name", lambda a: np.arange(len(a))))
    add("integers where strings", "joint/name", _replace("joint/name", lambda a: np.arange(len(a))))
    add("2-D", "contact/name", _replace("contact/name", lambda a: np.array([a, a], dtype=object), STR))
    add("a scalar", "hand/name", _replace("hand/name", lambda a: a[0], STR))
    add("one short", "contact/hand", _replace("contact/hand", lambda a: a[:-1], STR))
    add("one short", "robot/joint_name", _replace("robot/joint_name", lambda a: a[:-1], STR))
    add("floats where strings", "joint/hand", _replace("joint/hand", lambda a: np.zeros(len(a))))
    add("one long", "contact/mu_t", _replace("contact/mu_t", lambda a: np.concatenate([a, a[-1:]])))
    for name in ("contact/name", "joint/name", "contact/mu", "robot/joint_name"):
        add("deleted", name, _delete(name))
    # coordinates (dimension scales)
    add("integers where strings", "joint/joint", _replace("joint/joint", lambda a: np.arange(len(a))))
    add("one short", "contact/contact", _replace("contact/contact", lambda a: a[:-1], STR))
    add("deleted", "joint/constraint", _delete("joint/constraint"))
    add("a group", "joint/torque", _both(_delete("joint/torque"), lambda f: f.create_group("joint/torque")))
    return cases


def attribute_edits(steps: int) -> list[Case]:
    cases: list[Case] = []

    def add(detail: str, attr: str, edit: Callable[[h5py.File], None], obj: str = "/") -> None:
        culprits = (attr,) if obj == "/" else (attr, obj)  # an attribute of a dataset: it, or the dataset
        cases.append(Case("attribute", f"{attr}: {detail}", _edit(edit), culprits))

    root = "/"
    add(f"steps_done = {steps + 5} > steps_total", "steps_done", _set_attr(root, "steps_done", np.int64(steps + 5)))
    add(f"steps_done = steps_total = {steps + 5}, beyond the rows", "steps_done", _both(
        _set_attr(root, "steps_done", np.int64(steps + 5)), _set_attr(root, "steps_total", np.int64(steps + 5))))
    add("-1", "steps_done", _set_attr(root, "steps_done", np.int64(-1)))
    add("a string", "steps_done", _set_attr(root, "steps_done", str(steps)))
    add("a float", "steps_done", _set_attr(root, "steps_done", steps - 0.5))
    add("an array", "steps_done", _set_attr(root, "steps_done", np.array([steps, steps])))
    add("deleted", "steps_done", _del_attr(root, "steps_done"))
    add("a string", "steps_total", _set_attr(root, "steps_total", "thirty"))
    add("deleted", "steps_total", _del_attr(root, "steps_total"))
    add("a string", "complete", _set_attr(root, "complete", "yes"))
    add("deleted", "complete", _del_attr(root, "complete"))
    add("an integer", "gfocli_version", _set_attr(root, "gfocli_version", 12))
    add("deleted", "gfocli_version", _del_attr(root, "gfocli_version"))
    add("an integer", "scenario_yaml", _set_attr(root, "scenario_yaml", 5))
    add("not YAML", "scenario_yaml", _set_attr(root, "scenario_yaml", "name: [unclosed\n  robot: {"))
    add("deleted", "scenario_yaml", _del_attr(root, "scenario_yaml"))
    add("an integer", "solver", _set_attr(root, "solver", 3))
    add("an integer", "created_utc", _set_attr(root, "created_utc", 0))
    add("a string", "store_problem", _set_attr(root, "store_problem", "no"))
    add("an integer", "scenario_path", _set_attr(root, "scenario_path", 7))
    add("a string", "time_wall", _set_attr(root, "time_wall", "fast"))
    add("deleted", "names", _del_attr("solver/status", "names"), obj="solver/status")
    add("deleted", "codes", _del_attr("solver/status", "codes"), obj="solver/status")
    add("one code short", "codes", _set_attr("solver/status", "codes", np.array([0, 1, 2], dtype=np.int32)),
        obj="solver/status")
    add("integers", "names", _set_attr("solver/status", "names", np.array([0, 1, 2, 3])), obj="solver/status")
    add("deleted", "w_pf", _del_attr("problem", "w_pf"))
    add("a string", "w_bT", _set_attr("problem", "w_bT", "heavy"))
    add("one entry long", "w_pt", _set_attr("problem", "w_pt", np.ones(25)))
    add("a string", "weights_constant", _set_attr("problem", "weights_constant", "maybe"))
    add("an integer", "units", _set_attr("joint/torque", "units", 5), obj="joint/torque")
    add("deleted", "units", _del_attr("contact/wrench", "units"), obj="contact/wrench")
    add("one unit short", "units_by_wrench_axis", _set_attr(
        "problem/wrench", "units_by_wrench_axis", np.array(["N", "N"], dtype=object)))
    add("integers", "hands", _set_attr("hand/load_share", "hands", np.array([1, 2])), obj="hand/load_share")
    add("deleted", "DIMENSION_LIST", _del_attr("joint/torque", "DIMENSION_LIST"), obj="joint/torque")
    add("deleted", "CLASS", _del_attr("joint/joint", "CLASS"), obj="joint/joint")
    return cases


# -- running the readers ---------------------------------------------------------------------------------
def _norm(text: str, case_dir: Path) -> str:
    """The copy's folder written as the pristine file's (DIR_MARK)."""
    return text.replace(str(case_dir), DIR_MARK)


def _norm_bytes(data: bytes, case_dir: Path) -> bytes:
    return data.replace(str(case_dir).encode(), DIR_MARK.encode())


def _first_line(text: str) -> str:
    lines = text.strip().splitlines()
    return lines[0][:200] if lines else ""


@dataclass
class Outcome:
    """What one CLI reader did."""

    exit_code: int
    stdout: str
    stderr: str
    error: str  # an exception that escaped click ("" when none)
    output: bytes | None  # the file it wrote (normalised): the CSV, the view's page, the report's page


def run_cli(reader: str, p: Path, out_dir: Path) -> Outcome:
    """``gfo report|export|view`` of ``p`` in process, writing to ``out_dir``."""
    case_dir = p.parent
    if reader == "report":
        args = ["report", str(p), "-o", str(out_dir / "report"), "--json"]
        target = out_dir / "report" / "report.html"
    elif reader == "export":
        args = ["export", str(p), "-o", str(out_dir / "export.csv")]
        target = out_dir / "export.csv"
    else:
        args = ["view", str(p), "-o", str(out_dir / "view.html")]
        target = out_dir / "view.html"
    result = CliRunner().invoke(cli, args)
    error = ""
    if result.exception is not None and not isinstance(result.exception, SystemExit):
        error = f"{type(result.exception).__name__}: {result.exception}"
    output = _norm_bytes(target.read_bytes(), case_dir) if target.exists() else None
    return Outcome(result.exit_code, _norm(result.stdout, case_dir), _norm(result.stderr, case_dir), error, output)


@dataclass
class PyOutcome:
    """What the Python reader did."""

    error: str  # "" when it succeeded
    error_type: str
    xarray: Any = None


def run_python(p: Path) -> PyOutcome:
    """``open_results(p).to_xarray()``: the Dataset (its ``source`` attribute, the path, left out) or the
    error."""
    try:
        with open_results(p) as rf:
            ds = rf.to_xarray()
    except Exception as err:  # noqa: BLE001 - which exception is what the fuzzer checks
        return PyOutcome(str(err), type(err).__name__ if not isinstance(err, ResultsFileError) else "ResultsFileError")
    ds.attrs.pop("source", None)
    return PyOutcome("", "", ds)


@dataclass
class Baseline:
    """The pristine file and what every reader makes of it."""

    path: Path  # the pristine file
    root: Path  # where the copies go
    layout: dict[str, Stored]
    size: int
    done: int
    cli: dict[str, Outcome]
    python: PyOutcome


def _names_culprit(message: str, case: Case) -> bool:
    return not case.culprits or any(c in message for c in case.culprits)


_CORRUPT_BANNER = re.compile(rb"<div class=\"banner corrupt\">.*?</div>\n", re.S)  # a line of the page


def without_warnings(reader: str, got: Outcome, p: Path, case: Case) -> Outcome | str | None:
    """``got`` with its warnings about corrupt datasets taken out (None when it has none), or how they
    break the contract: only report and export warn, each warning on one line naming the file and the
    dataset at fault, and nothing else on stderr."""
    warnings = [line for line in got.stderr.splitlines() if line.startswith("gfo: warning: ")]
    if not warnings:
        return None
    if reader not in ("report", "export"):
        return f"exit 0 with a warning from {reader}: {warnings[0][:200]}"
    if len(warnings) != len(got.stderr.strip().splitlines()):
        return f"exit 0 with warnings and other lines on stderr: {_first_line(got.stderr)}"
    for line in warnings:
        if str(p) not in line.replace(DIR_MARK, str(p.parent)) or "corrupt" not in line:
            return f"exit 0, a warning that does not name the file as corrupt: {line[:200]}"
        if not _names_culprit(line, case):
            return f"exit 0, a warning that does not name {' or '.join(case.culprits)}: {line[:200]}"
    stdout, output = got.stdout, got.output
    if reader == "report":
        doc = json.loads(stdout)
        if len(doc.get("warnings", [])) != len(warnings):
            return f"exit 0, {len(warnings)} warnings on stderr but {len(doc.get('warnings', []))} in the JSON"
        doc["warnings"] = []
        stdout = json.dumps(doc)
        if output is None or len(_CORRUPT_BANNER.findall(output)) != 1:
            return "exit 0 with warnings, but the page has no Corrupt data banner"
        output = _CORRUPT_BANNER.sub(b"", output)
    return Outcome(0, stdout, "", got.error, output)


def check_cli(reader: str, got: Outcome, want: Outcome, p: Path, case: Case) -> str | None:
    """None when ``got`` keeps the contract, else how it does not."""
    if got.error or "Traceback" in got.stderr or "Traceback" in got.stdout:
        return f"exit {got.exit_code}: uncaught {got.error or 'traceback'}"[:300]
    if got.exit_code == 0:
        bare = without_warnings(reader, got, p, case)
        if isinstance(bare, str):
            return bare
        if bare is not None:  # compared without its warnings
            got = bare
            if reader == "report":
                want = Outcome(0, json.dumps(json.loads(want.stdout)), want.stderr, want.error, want.output)
        diffs = [what for what, a, b in (
            ("stdout", got.stdout, want.stdout), ("stderr", got.stderr, want.stderr),
            ("output file", got.output, want.output),
        ) if a != b]
        if diffs:
            first = _first_line(got.stderr) if "stderr" in diffs else ""
            return f"exit 0 with changed {', '.join(diffs)}" + (f" ({first})" if first else "")
        return None
    lines = got.stderr.strip().splitlines()
    first = _first_line(got.stderr)
    if got.exit_code != 2:
        return f"exit {got.exit_code}: {first}"
    if len(lines) != 1 or not lines[0].startswith("gfo: error: "):
        return f"exit 2 but {len(lines)} lines on stderr: {first}"
    if str(p) not in lines[0].replace(DIR_MARK, str(p.parent)):
        return f"exit 2, message does not name the file: {first}"
    if not _names_culprit(lines[0], case):
        return f"exit 2, message does not name {' or '.join(case.culprits)}: {first}"
    return None


def check_python(got: PyOutcome, want: PyOutcome, p: Path, case: Case) -> str | None:
    if got.error_type:
        first = " ".join(got.error.split())[:200]
        if got.error_type != "ResultsFileError":
            return f"raises {got.error_type}: {first}"
        if "\n" in got.error.strip():
            return f"ResultsFileError of several lines: {first}"
        if str(p) not in got.error:
            return f"ResultsFileError not naming the file: {first}"
        if not _names_culprit(got.error, case):
            return f"ResultsFileError not naming {' or '.join(case.culprits)}: {first}"
        return None
    if not got.xarray.identical(want.xarray):
        a, b = got.xarray, want.xarray
        changed = sorted(
            k for k in set(a.variables) | set(b.variables)
            if k not in a.variables or k not in b.variables or not a[k].identical(b[k])
        )
        if a.attrs != b.attrs:
            changed.append("attrs: " + ", ".join(
                sorted(k for k in set(a.attrs) | set(b.attrs) if not _same(a.attrs.get(k), b.attrs.get(k)))))
        return f"to_xarray() succeeds with other values: {', '.join(changed)[:200] or '(dims/encoding)'}"
    return None


def _same(a: Any, b: Any) -> bool:
    try:
        return bool(np.array_equal(a, b, equal_nan=True))
    except TypeError:
        return bool(np.array_equal(a, b))


def run_case(case: Case, base: Baseline, case_dir: Path) -> list[dict[str, Any]]:
    """The corrupted copy in ``case_dir`` through every reader: the violations of the contract (and, in
    ``_TALLY``, what each reader did: ``identical``, exit 0 / values as the pristine file's; ``warned``,
    exit 0 with the pristine output and warnings naming the culprit; ``refused``, exit 2 /
    ResultsFileError naming the file and the culprit; ``other``, a violation)."""
    case_dir.mkdir(parents=True)
    p = case_dir / FILE_NAME
    shutil.copyfile(base.path, p)
    case.apply(p)
    out = []
    for reader in READERS:
        t0 = time.process_time()
        refused = warned = False
        try:
            if reader == "python":
                got_py = run_python(p)
                how = check_python(got_py, base.python, p, case)
                code = f"raises {got_py.error_type}" if got_py.error_type else "returns"
                refused = bool(got_py.error_type)
            else:
                got = run_cli(reader, p, case_dir / "out")
                how = check_cli(reader, got, base.cli[reader], p, case)
                code = f"exit {got.exit_code}"
                refused = got.exit_code != 0
                warned = got.exit_code == 0 and "gfo: warning: " in got.stderr
        except Exception as err:  # noqa: BLE001 - the harness's own error, reported with the case
            how, code = f"fuzzer error: {type(err).__name__}: {err} {traceback.format_exc()[-300:]}", "?"
        if how is not None:
            out.append({"reader": reader, "exit": code, "how": how})
        _TALLY[reader] = (
            "other" if how is not None else "refused" if refused else "warned" if warned else "identical"
        )
        _CPU[reader] = time.process_time() - t0
    return out


#: CPU time of each reader [s]: of the case a child ran (``run_case``), summed per class in the parent
_CPU: dict[str, float] = {}
CPU_BY_CLASS: dict[str, dict[str, float]] = {}
#: what each reader did with the case a child ran, counted per class and reader in the parent
_TALLY: dict[str, str] = {}
TALLY_BY_CLASS: dict[str, dict[str, dict[str, int]]] = {}


def fork_map(cases: list[Case], base: Baseline, tag: str) -> list[list[dict[str, Any]]]:
    """``run_case`` for every case, each in a forked child, ``WORKERS`` at a time; a child that crashes or
    hangs is a violation of every reader of its case."""
    results: dict[int, list[dict[str, Any]]] = {}
    pending = list(range(len(cases)))
    running: dict[int, tuple[int, float, Path]] = {}
    report_dir = base.root / f"results-{tag}"
    report_dir.mkdir(exist_ok=True)
    while pending or running:
        while pending and len(running) < WORKERS:
            i = pending.pop(0)
            out = report_dir / f"{i}.json"
            pid = os.fork()
            if pid == 0:  # the child: never returns into pytest
                try:
                    res = run_case(cases[i], base, base.root / f"{tag}-{i:03d}")
                except BaseException as err:  # noqa: BLE001
                    res = [{"reader": "fuzzer", "exit": "?", "how": f"{type(err).__name__}: {err}"}]
                try:
                    tmp = out.with_suffix(".part")
                    tmp.write_text(json.dumps({"violations": res, "cpu": _CPU, "tally": _TALLY}))
                    os.replace(tmp, out)
                finally:
                    os._exit(0)
            running[pid] = (i, time.monotonic(), out)
        for pid, (i, started, out) in list(running.items()):
            done, status = os.waitpid(pid, os.WNOHANG)
            if done:
                del running[pid]
                if os.WIFSIGNALED(status) or not out.exists():
                    sig = os.WTERMSIG(status) if os.WIFSIGNALED(status) else None
                    how = f"crashed ({signal.Signals(sig).name})" if sig else "child died without a result"
                    results[i] = [{"reader": "all", "exit": "killed", "how": how}]
                else:
                    doc = json.loads(out.read_text())
                    results[i] = doc["violations"]
                    spent = CPU_BY_CLASS.setdefault(tag, {})
                    for reader, seconds in doc["cpu"].items():
                        spent[reader] = spent.get(reader, 0.0) + seconds
                    tally = TALLY_BY_CLASS.setdefault(tag, {})
                    for reader, what in doc["tally"].items():
                        counts = tally.setdefault(reader, {"identical": 0, "warned": 0, "refused": 0, "other": 0})
                        counts[what] += 1
            else:
                wall = time.monotonic() - started
                cpu = _cpu_seconds(pid) if wall > HANG_SLEEP else None
                asleep = cpu is not None and cpu < 0.1 * wall
                if asleep or wall > CASE_TIMEOUT:
                    os.kill(pid, signal.SIGKILL)
                    os.waitpid(pid, 0)
                    del running[pid]
                    how = f"hangs: no result after {wall:.0f} s" + (f", {cpu:.1f} s of it on a CPU" if asleep else "")
                    results[i] = [{"reader": "all", "exit": "hang", "how": how}]
        if running:
            time.sleep(0.002)
    return [results[i] for i in range(len(cases))]


def _cpu_seconds(pid: int) -> float | None:
    """User + system CPU time of a running process [s] (Linux ``/proc``; None elsewhere)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


# -- figures: rendered once per distinct content ----------------------------------------------------------
#: an object id in a pickle (LONG1 of 5 or 6 bytes: a CPython address); matplotlib's transforms keep their
#: parents in a dict keyed by id(), the one part of a figure's pickle that differs between equal figures
_PICKLED_ID = re.compile(rb"\x8a\x06.{6}|\x8a\x05.{5}", re.S)


def _figure_key(fig: Any, args: tuple[Any, ...], kwargs: dict[str, Any]) -> str | None:
    """A digest of a figure's content and savefig arguments: its pickle with every id replaced by the
    order of its first appearance (equal for equal figures, measured deterministic over runs)."""
    try:
        data = pickle.dumps(fig, protocol=4)
    except Exception:  # noqa: BLE001 - an unpicklable figure is rendered for real
        return None
    ids: dict[bytes, int] = {}
    norm = _PICKLED_ID.sub(lambda m: b"\x8a\x06" + ids.setdefault(m.group(), len(ids)).to_bytes(6, "little"), data)
    return hashlib.sha256(repr((args, sorted(kwargs.items()))).encode() + norm).hexdigest()


@dataclass
class Memo:
    real: Callable[..., Any]  # matplotlib's savefig
    rendered: dict[str, bytes]


@pytest.fixture(scope="module")
def memo_savefig() -> Iterator[Memo]:
    from matplotlib.figure import Figure

    real = Figure.savefig
    rendered: dict[str, bytes] = {}

    def savefig(self: Any, fname: Any, *args: Any, **kwargs: Any) -> Any:
        key = _figure_key(self, args, kwargs)
        if key is not None and key in rendered:
            data = rendered[key]
        else:
            buf = io.BytesIO()
            real(self, buf, *args, **kwargs)
            data = buf.getvalue()
            if key is not None:
                rendered[key] = data
        if isinstance(fname, str | os.PathLike):
            Path(fname).write_bytes(data)
        else:
            fname.write(data)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(Figure, "savefig", savefig)
        yield Memo(real, rendered)


# -- the pristine file -----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def baseline(tmp_path_factory: pytest.TempPathFactory, memo_savefig: Memo) -> Baseline:
    root = tmp_path_factory.mktemp("corruption")
    src = root / "source" / FILE_NAME
    src.parent.mkdir()
    result = CliRunner().invoke(cli, ["-q", "run", str(PINCH), "--steps", str(STEPS), "-o", str(src)])
    assert result.exit_code == 0, result.output
    with h5py.File(src, "r+") as f:  # the measured times fixed: the same file, byte for byte, every session
        done = int(f.attrs["steps_done"])
        assert done == STEPS and "contact/frame_world" in f and "problem/jacobian" in f
        f["solver/solve_time"][:done] = 1e-5 * (1 + np.arange(done) % 7)
        for name in ("time_wall", "time_startup", "time_build", "time_solve", "time_write", "time_other",
                     "real_time_factor"):
            f.attrs.modify(name, np.float64(0.25))
        f.attrs.modify("created_utc", "2026-01-01T00:00:00Z")
        seal(f)  # created_utc is text, under the root's checksum of its text attributes
    layout = stored_layout(src)
    assert any(s.compressed for s in layout.values()) and any(s.chunked and not s.compressed for s in layout.values())

    pristine = root / "pristine"
    pristine.mkdir()
    p = pristine / FILE_NAME
    shutil.copyfile(src, p)
    outcomes = {r: run_cli(r, p, pristine / "out") for r in READERS if r != "python"}
    for r, o in outcomes.items():
        assert o.exit_code == 0 and not o.error and o.output, (r, o.stderr)
    # the figures written from memory are those of a real render (a second report, rendered for real)
    from matplotlib.figure import Figure

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(Figure, "savefig", memo_savefig.real)
        real = run_cli("report", p, pristine / "out-real")
    assert real.output is not None and outcomes["report"].output is not None
    assert real.output.replace(b"out-real", b"out") == outcomes["report"].output
    assert real.stdout.replace("out-real", "out") == outcomes["report"].stdout
    py = run_python(p)
    assert not py.error, py.error
    return Baseline(src, root, layout, src.stat().st_size, done, outcomes, py)


# -- the tests -------------------------------------------------------------------------------------------
def cases_of(cls: str, base: Baseline, full: bool = False) -> list[Case]:
    """The cases of a class: the reduced set of CI, or (``full``) the larger one of the slow tests."""
    rng = random.Random(f"{SEED}-{cls}{'-full' if full else ''}")
    if cls == "chunk-flip":
        return chunk_flips(base.layout, base.done, rng, full)
    if cls == "metadata-flip":
        return metadata_flips(base.layout, base.size, rng, full)
    if cls == "truncation":
        return truncations(base.size)
    if cls == "dataset":
        return dataset_edits(rng, full)
    return attribute_edits(base.done)


CLASSES = ("chunk-flip", "metadata-flip", "truncation", "dataset", "attribute")


def test_an_unchanged_copy_reads_the_same(baseline: Baseline) -> None:
    """The harness itself: a copy left as it is keeps the contract with every reader (no false alarm from
    the copy's folder, timestamps or the figures written from memory)."""
    assert fork_map([Case("control", "unchanged copy", lambda p: None)], baseline, "control") == [[]]


@pytest.mark.parametrize("cls", CLASSES)
def test_every_reader_refuses_or_reads_the_same(cls: str, baseline: Baseline) -> None:
    """The reduced fuzzer of CI: some 190 cases, each through the four readers."""
    fuzz(cls, baseline, full=False)


@pytest.mark.slow
@pytest.mark.parametrize("cls", ("chunk-flip", "metadata-flip", "dataset"))
def test_every_reader_refuses_or_reads_the_same_full(cls: str, baseline: Baseline) -> None:
    """The larger fuzzer: more flips per dataset and in the metadata, every dataset of each kind edited."""
    fuzz(cls, baseline, full=True)


def fuzz(cls: str, baseline: Baseline, full: bool) -> None:
    cases = cases_of(cls, baseline, full)
    assert len({c.detail for c in cases}) == len(cases)
    tag = f"{cls}-full" if full else cls
    results = fork_map(cases, baseline, tag)
    tally = TALLY_BY_CLASS.get(tag, {})
    line = f"{tag}: {len(cases)} cases; " + "; ".join(
        f"{r}: {c['identical']} identical, {c['warned']} warned, {c['refused']} refused, {c['other']} other"
        for r, c in sorted(tally.items())
    )
    print(f"\n{line}")
    with open(baseline.root / "tally.txt", "a") as fh:
        fh.write(line + "\n")
    if os.environ.get("GFO_FUZZ_TIMES"):
        cpu = CPU_BY_CLASS.get(tag, {})
        print(f"{tag}: CPU time of each reader [s]:", {r: round(t, 1) for r, t in cpu.items()})
    failures = [(case, v) for case, found in zip(cases, results, strict=True) for v in found]
    if failures:
        by_reader: dict[str, int] = {}
        for _, v in failures:
            by_reader[v["reader"]] = by_reader.get(v["reader"], 0) + 1
        lines = [f"{len({c.detail for c, _ in failures})} of {len(cases)} {cls} cases break the contract "
                 f"({', '.join(f'{r}: {n}' for r, n in sorted(by_reader.items()))}):"]
        lines += [f"  {case.cls} | {case.detail} | {v['reader']} | {v['exit']} | {v['how']}"
                  for case, v in failures]
        pytest.fail("\n".join(lines), pytrace=False)
    if cls == "chunk-flip":  # every flipped chunk byte fails a checksum: report and export say so, always
        for reader in ("report", "export"):
            assert tally[reader]["identical"] == 0 and tally[reader]["warned"] > 0, line
