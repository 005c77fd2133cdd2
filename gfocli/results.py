"""The HDF5 results file: one row per time step of a run (writer and reader).

The layout is a contract documented in ``docs/results.md``. The writer keeps completed steps in memory and
writes them in blocks; between two flushes it makes no HDF5 call at all, so a process killed at any moment
outside a flush leaves the file exactly as it was at the last flush: readable, with ``steps_done`` telling
how many rows are valid.
"""

from __future__ import annotations

import datetime as _dt
import errno
import os
import signal
import struct
import threading
import time as _time
import zlib
from collections.abc import Iterable
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from types import FrameType, TracebackType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import __version__
from .analysis.drift import DriftTracker
from .analysis.hands import (
    HANDS,
    LEGACY_HANDS,
    contact_hand_names,
    hand_rows,
    hands_by_name,
    joint_hand_labels,
    joint_hands,
    joint_hands_from_rows,
    load_sharing,
    masks_from_labels,
)
from .exceptions import GfoError, ResultsFileError
from .model.contacts import ContactSet
from .model.geometry import StepGeometry, force_world
from .model.problem import GraspProblem, Weights
from .model.solve_result import SolveResult, Status

Array = NDArray[np.float64]

#: the hands' names (M,), in the column order of ``load_sharing`` (files written before hands had names
#: lack it: their hands are :data:`gfocli.analysis.hands.LEGACY_HANDS`)
HAND_DATASET = "hand/name"

#: root attributes every results file has
ROOT_ATTRIBUTES = (
    "gfocli_version", "scenario_yaml", "created_utc", "solver", "steps_total", "steps_done", "complete",
)

#: root attributes of the run's time split [s] and real-time factor [-], written when the run ends (NaN in a
#: file whose writer was killed, or written by :class:`ResultsWriter` without :meth:`ResultsWriter.record_timing`)
TIMING_ATTRIBUTES = (
    "time_wall", "time_startup", "time_build", "time_solve", "time_write", "time_other", "trajectory_time",
    "real_time_factor",
)

#: datasets with one row per time step that every results file has
STEP_DATASETS = (
    "time",
    "contact/wrench",
    "joint/tau_lower",
    "joint/tau_upper",
    "joint/torque",
    "joint/residual",
    "problem/active",
    "solver/status",
    "solver/objective",
    "solver/iterations",
    "solver/iterations_initial",
    "solver/solve_time",
    "solver/kkt_residual",
    "solver/active_constraints",
    "solver/lambda_min",
    "load_sharing",
)

#: per-step datasets written only with ``store_problem=True``: enough to re-solve any step
PROBLEM_DATASETS = ("problem/grasp_matrix", "problem/jacobian", "problem/tau_external", "problem/wrench")

#: per-step world geometry (robot, contacts, object; drawn by ``gfo view``), written with the problem data
#: when the writer is given the robot's joints
GEOMETRY_DATASETS = (
    "robot/q", "contact/position_world", "contact/frame_world", "contact/force_world", "object/position",
    "object/rotation",
)

#: static datasets (no time axis)
STATIC_DATASETS = (
    "contact/name", "contact/hand", "contact/model", "contact/mu", "contact/mu_t", "joint/name", "joint/hand",
)

REQUIRED_DATASETS = STATIC_DATASETS + STEP_DATASETS

#: datasets renamed since an earlier layout: new name -> old name (readers accept either). ``solver/time``
#: held the solve time until the groups got their own time coordinate of that name.
LEGACY_NAMES = {"solver/solve_time": "solver/time"}

#: named dimensions of the per-step datasets after their first axis, ``time`` (HDF5 dimension scales, so that
#: netCDF readers such as ``xr.open_dataset(file, group="joint")`` get named dims and coordinates). A per-step
#: dataset missing here gets generic dimensions ``<name>_1``, ``<name>_2``... indexed 0, 1, ...
DIMENSIONS: dict[str, tuple[str, ...]] = {
    "time": (),
    "contact/wrench": ("contact", "component"),
    "contact/drift": ("contact", "drift"),
    "joint/tau_lower": ("joint",),
    "joint/tau_upper": ("joint",),
    "joint/torque": ("joint",),
    "joint/residual": ("constraint",),
    "problem/grasp_matrix": ("wrench_axis", "wrench_entry"),
    "problem/jacobian": ("wrench_entry", "joint"),
    "problem/tau_external": ("joint",),
    "problem/wrench": ("wrench_axis",),
    "problem/active": ("constraint",),
    "load_sharing": ("hands",),
    # world-frame data of the 3D view (when the writer stores them)
    "robot/q": ("configuration",),
    "contact/position_world": ("contact", "xyz"),
    "contact/force_world": ("contact", "xyz"),
    "contact/frame_world": ("contact", "xyz", "frame_axis"),
    "object/position": ("xyz",),
    "object/rotation": ("xyz", "frame_axis"),
}

#: dimensions of static datasets that are not simply their group's (``contact/mu`` runs along ``contact``)
STATIC_DIMENSIONS: dict[str, tuple[str, ...]] = {HAND_DATASET: ("hands",), "robot/joint_name": ("configuration",)}
#: dimensions whose coordinate is in the root group, for every group (``/hand`` is the group of the hands'
#: names, so the hands' dimension is ``hands``)
ROOT_DIMENSIONS = ("hands",)

#: names of the components of a contact wrench c_i = [c_x, c_y, c_z(, c_t)] and of an object wrench
COMPONENTS = ("x", "y", "z", "t")
WRENCH_AXES = ("force_x", "force_y", "force_z", "moment_x", "moment_y", "moment_z")

#: the weights stored as attributes of the ``problem`` group
WEIGHT_NAMES = ("w_pf", "w_pt", "w_bF", "w_bT")

# The file is written in HDF5's single-writer/multiple-reader (SWMR) mode from the first step on: SWMR
# orders the metadata writes so that the file on disk is consistent at every moment (a concurrent reader,
# or the reader after a kill -9, sees the state of the last flush) and it never reuses the space of a chunk
# that the on-disk metadata may still point to. Without it, a kill during a flush was seen to leave chunk
# addresses past the end of the file. SWMR needs the 1.10 file format.
_LIBVER = "latest"
_CHUNK_BYTES = 4 << 20  # cap on a chunk's size [B], for large problems
_GZIP_LEVEL = 1  # zlib's level 4 compresses J 2 % better at ~20 % more time (ISA-L has levels 0-3 only)

_isal_compress: Any = None
try:  # ISA-L's deflate: zlib streams as zlib's (any HDF5 reads them), five times faster at level 1
    from isal.isal_zlib import compress as _isal_compress
except ImportError:  # a platform without its wheel: the standard library's, the same format
    pass


def _zlib_compress(data: Any, level: int) -> bytes:
    """A zlib stream of ``data`` at ``level``: by ISA-L (levels 0-3) when installed, else by zlib."""
    if _isal_compress is not None and level <= 3:
        return _isal_compress(data, level)
    return zlib.compress(data, level)


@dataclass(frozen=True)
class _Spec:
    """One per-step dataset: row shape, dtype, units, whether it is gzip-compressed."""

    row: tuple[int, ...]
    dtype: type
    units: str
    compress: bool = False
    description: str = ""
    #: with HDF5's shuffle filter before deflate (only when ``compress``): better for smooth values; worse
    #: and slower for mostly-zero or matrix-valued rows (J deflates 11x unshuffled, 8.6x shuffled)
    shuffle: bool = True
    #: names of the axes after time (default: :data:`DIMENSIONS`, else generic names)
    dims: tuple[str, ...] = ()
    #: for a dataset that mixes units along one axis: (that axis's dimension, the unit of each entry);
    #: ``units`` is then the unit of the first entry
    units_by: tuple[str, tuple[str, ...]] | None = None

    @property
    def fill(self) -> Any:
        if self.dtype is np.float64:
            return np.nan
        if self.dtype is np.bool_:
            return False
        return -1


# ---------------------------------------------------------------------------------------------------------
# the output file: one writer at a time, never a foreign file, never a truncated file opened with SWMR

#: the 8-byte signature every HDF5 file starts with (at offset 0, or 512, 1024, ... after a user block)
HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"


def _superblock_end(path: str | Path) -> tuple[int, int | None] | str:
    """(file size, end-of-file address from the superblock, or None when unknown) [B], or why the file
    is not HDF5."""
    try:
        with open(path, "rb") as fh:
            size = os.fstat(fh.fileno()).st_size
            offset = 0
            while offset + 8 <= size:
                fh.seek(offset)
                head = fh.read(96)
                if head[:8] == HDF5_SIGNATURE:
                    break
                offset = 512 if offset == 0 else 2 * offset
            else:
                return "not an HDF5 file"
    except OSError as err:
        return f"cannot read it ({err.strerror or err})"
    version = head[8] if len(head) > 8 else -1
    try:
        if version in (0, 1):
            size_o = head[13]
            at_base = 24 if version == 0 else 28  # then: base, free-space, end-of-file addresses
        elif version in (2, 3):
            size_o = head[9]
            at_base = 12  # then: base, superblock-extension, end-of-file addresses
        else:
            return size, None  # a future superblock: let HDF5 judge
        fmt = {2: "<H", 4: "<I", 8: "<Q"}[size_o]
        base = struct.unpack_from(fmt, head, at_base)[0]
        eof = struct.unpack_from(fmt, head, at_base + 2 * size_o)[0]
    except (KeyError, struct.error, IndexError):
        return "not a complete HDF5 file (its superblock is cut short)"
    if eof == (1 << (8 * size_o)) - 1:  # undefined address
        return size, None
    return size, offset + base + eof if base == 0 else base + eof


def hdf5_end(path: str | Path) -> int | None:
    """Where an HDF5 file ends according to its superblock [B] (None when not known)."""
    found = _superblock_end(path)
    return None if isinstance(found, str) else found[1]


def hdf5_problem(path: str | Path) -> str | None:
    """Why ``path`` is not a complete HDF5 file (``"not an HDF5 file"``, ``"truncated: ..."``), or None.

    Reads the superblock only: its end-of-file address is compared with the file's size, so that a
    truncated copy is recognised before HDF5 opens it (a SWMR open of a truncated file does not return).
    """
    found = _superblock_end(path)
    if isinstance(found, str):
        return found
    size, end = found
    if end is not None and size < end:
        return f"not a complete HDF5 file (truncated: {size} of {end} bytes)"
    return None


def results_file_problem(path: str | Path) -> str | None:
    """Why an existing file may not be replaced by a results file, or None when it is an earlier gfocli
    results file (which a new run replaces)."""
    import h5py

    p = Path(path)
    if not p.is_file():
        return "is not a regular file"
    why = hdf5_problem(p)
    if why is not None:
        return f"is not a gfocli results file ({why})"
    try:
        try:
            f = h5py.File(p, "r", locking=False)
        except OSError:  # a killed writer's file keeps its SWMR-writer flag
            f = h5py.File(p, "r", locking=False, swmr=True)
        with f:
            ok = "gfocli_version" in f.attrs and "steps_done" in f.attrs
    except (OSError, ValueError, KeyError) as err:
        return f"is not a readable gfocli results file ({_one_line(err)})"
    return None if ok else "is an HDF5 file but not a gfocli results file (no 'gfocli_version' attribute)"


def _one_line(err: BaseException) -> str:
    return " ".join(str(err).split()) or type(err).__name__


def check_output(path: str | Path, inputs: Iterable[str | Path] = ()) -> bool:
    """Refuse (ResultsFileError) to write a results file over an input of the run or over a file that is
    not a gfocli results file; True when an earlier results file would be replaced."""
    path = Path(path)
    target = path.resolve()
    for p in inputs:
        if Path(p).resolve() == target:
            raise ResultsFileError(
                f"{path}: is an input of the scenario; refusing to overwrite it (choose another -o)"
            )
    if not os.path.lexists(path):
        return False
    if path.is_file() and not OutputLock.held_by_us(path):
        OutputLock(path).release()  # refused at once when another writer holds it
    why = results_file_problem(path)
    if why is not None:
        raise ResultsFileError(f"{path}: {why}; refusing to overwrite it (remove it or choose another -o)")
    return True


class OutputLock:
    """An exclusive lock on a results file for the whole run: ``flock`` on the sidecar ``<name>.lock``.

    A second writer of the same file is refused at once (ResultsFileError). The sidecar is removed on
    release; a writer that locked a sidecar another one was removing retries on the new one.
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.lock_path = self.path.with_name(self.path.name + ".lock")
        self._fd: int | None = None
        try:
            import fcntl
        except ImportError:  # no flock on this platform: no lock
            return
        while True:
            try:
                fd = os.open(self.lock_path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as err:
                raise ResultsFileError(
                    f"{self.path}: cannot create the lock file {self.lock_path}: {err.strerror or err}"
                ) from err
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = _read_pid(fd)
                os.close(fd)
                raise ResultsFileError(
                    f"{self.path}: another gfo run{holder} is writing this file; wait for it to finish or "
                    "choose another -o"
                ) from None
            except OSError as err:
                os.close(fd)
                raise ResultsFileError(
                    f"{self.path}: cannot lock {self.lock_path}: {err.strerror or err}"
                ) from err
            try:
                same = os.stat(self.lock_path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)  # its holder removed it as we locked it: lock the current one
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self._fd = fd
        OutputLock._held[self.path.resolve()] = self

    #: lock files this process holds, by results-file path
    _held: dict[Path, OutputLock] = {}

    @classmethod
    def held_by_us(cls, path: str | Path) -> bool:
        return Path(path).resolve() in cls._held

    def release(self) -> None:
        OutputLock._held.pop(self.path.resolve(), None)
        if self._fd is None:
            return
        fd, self._fd = self._fd, None
        try:
            os.unlink(self.lock_path)  # while still holding the lock
        except OSError:
            pass
        os.close(fd)


def _read_pid(fd: int) -> str:
    try:
        text = os.pread(fd, 32, 0).decode().strip()
    except (OSError, UnicodeDecodeError):
        return ""
    return f" (process {text})" if text.isdigit() else ""



def _utc_now() -> str:
    return _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


def _str_array(values: tuple[str, ...] | list[str]) -> NDArray[Any]:
    import h5py

    return np.array(list(values), dtype=h5py.string_dtype())


#: a step as :meth:`ResultsWriter.write_step` keeps it until its block is filled: time, problem, result,
#: geometry, drift
_Step = tuple[float, GraspProblem, SolveResult, StepGeometry | None, Array | None]


class ResultsWriter:
    """Writes a run's results file step by step (layout: ``docs/results.md``).

    Args:
        path: file to write; parent directories are created. An earlier gfocli results file there is
            replaced (``replaced`` is then True); any other file is refused (ResultsFileError), and so is
            a file another writer holds (lock on ``<path>.lock``, held until :meth:`close`). The file is
            written in place, so partial output is visible while the run goes on.
        scenario_text: the full scenario YAML, stored as the root attribute ``scenario_yaml``.
        solver_name: root attribute ``solver``.
        contacts: the n contacts of the run (fixed over the run).
        joint_names: names of the N actuated joints.
        steps_total: number of time steps the run will write, T.
        store_problem: also store G, J, tau_e, h_e per step (gzip-compressed), so that any step can be
            re-solved from the file alone.
        flush_every_steps: write buffered rows and flush the file at least every this many steps.
        flush_every_seconds: ... and at least this often [s] (checked at each ``write_step``).
        inputs: files of the run (scenario, trajectory, wrench table, URDF) that must not be overwritten.
        robot_joint_names: the robot's independent joints; given (and with ``store_problem``), the world
            geometry of every step is stored too (``GEOMETRY_DATASETS``, ``robot/joint_name``) and
            :meth:`write_step` needs its ``geometry``.
        scenario_path: the scenario file, stored as the root attribute ``scenario_path`` (absolute), so
            that a reader can resolve the scenario's relative paths (``gfo view`` loads the robot).
        drift_tracker: computes ``contact/drift`` of the steps written without ``drift=``, a block at a
            time (:meth:`DriftTracker.update_block`); without it such steps get NaN.

    Use it as a context manager: leaving the block normally closes the file as complete (when every step
    was written); leaving it by an exception (KeyboardInterrupt from SIGINT, or SIGTERM, which the block
    turns into ``SystemExit(130)``, gfocli's one exit code of an interruption, when no other handler is
    installed) closes it as partial with every
    completed step. A process killed outright (SIGKILL) leaves the steps of the last flush.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        scenario_text: str,
        solver_name: str,
        contacts: ContactSet,
        joint_names: tuple[str, ...] | list[str],
        steps_total: int,
        store_problem: bool = True,
        flush_every_steps: int = 1000,
        flush_every_seconds: float = 5.0,
        inputs: Iterable[str | Path] = (),
        robot_joint_names: tuple[str, ...] | list[str] | None = None,
        scenario_path: str | Path | None = None,
        drift_tracker: DriftTracker | None = None,
    ):
        import h5py

        if steps_total < 0:
            raise ValueError(f"steps_total must be >= 0, got {steps_total}")
        if flush_every_steps < 1:
            raise ValueError(f"flush_every_steps must be >= 1, got {flush_every_steps}")
        self.path = Path(path)
        self.contacts = contacts
        self.joint_names = tuple(joint_names)
        self.steps_total = int(steps_total)
        self.store_problem = bool(store_problem)
        self.flush_every_steps = int(flush_every_steps)
        self.flush_every_seconds = float(flush_every_seconds)
        self.robot_joint_names = (
            tuple(robot_joint_names) if robot_joint_names is not None and self.store_problem else None
        )
        self._scenario_path = None if scenario_path is None else str(Path(scenario_path).resolve())

        n, nm, N = contacts.n, contacts.nm, len(self.joint_names)
        self._m = int(contacts.m.max()) if n else 3
        self._specs = self._make_specs(n, nm, N)
        # where each entry of c goes in a (n, m_max) row: PCWF contacts leave their 4th slot at 0
        self._wrench_index = np.concatenate(
            [i * self._m + np.arange(int(mi)) for i, mi in enumerate(contacts.m)]
        ).astype(np.int64) if n else np.zeros(0, dtype=np.int64)
        self.hands = contact_hand_names(contacts)
        self._by_name = hands_by_name(self.joint_names, N, self.hands)
        self._hand_rows = hand_rows(contacts, self.hands)
        self._joint_hands = np.zeros((len(self.hands), N), dtype=bool)  # union over steps, stored as joint/hand
        self._joint_hands_written: NDArray[np.bool_] | None = None
        self._weights: Weights | None = None
        self._weights_constant = True
        self._static_dims: dict[str, tuple[str, ...]] = {}

        # Compressed datasets are deflated in a worker thread (zlib runs without the GIL) while the next
        # steps are computed: every half flush period a block of steps is handed over, and the previous
        # block is written when the next is handed over, so that a step is still on disk within
        # flush_every_steps steps (and flush_every_seconds) of its write_step.
        self._deflate_off_thread = self.flush_every_steps >= 2 and any(s.compress for s in self._specs.values())
        split = 2 if self._deflate_off_thread else 1
        self._block_steps = self.flush_every_steps // split
        self._block_seconds = self.flush_every_seconds / split
        rows = self._block_steps
        self._buf: dict[str, NDArray[Any]] = {
            name: np.full((rows, *s.row), s.fill, dtype=s.dtype) for name, s in self._specs.items()
        }
        # only the real entries of each contact are ever written: the padding of PCWF contacts stays 0
        self._buf["contact/wrench"][:] = 0.0
        self._steps: list[_Step] = []
        self._drift_tracker = drift_tracker
        self._c_shape = (nm,)
        self._count = 0  # steps received
        self._submitted = 0  # steps handed to a flush block (the buffer holds steps _submitted.._count-1)
        self._flushed = 0  # steps on disk
        self._pending: _Block | None = None  # a block being deflated, not yet on disk
        self._open_chunks: dict[str, tuple[int, NDArray[Any]]] = {}  # compressed chunks partly filled
        self._executor: Any = None
        self._closed = False
        self._last_flush = _time.monotonic()
        self._old_sigterm: Any = None

        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise ResultsFileError(f"{self.path}: cannot create its folder: {err.strerror or err}") from err
        self._lock = OutputLock(self.path)  # held until close
        try:
            self.replaced = self._check_target(inputs)
            _probe_space(self.path, (1 << 16) + 2048 * len(self._specs), existed=self.replaced)
            self._file = h5py.File(self.path, "w", libver=_LIBVER, rdcc_nbytes=64 << 20)
        except OSError as err:
            self._lock.release()
            raise ResultsFileError(f"{self.path}: cannot create results file: {_one_line(err)}") from err
        except BaseException:
            self._lock.release()
            raise
        try:
            self._layout(h5py, scenario_text, solver_name)
        except BaseException as err:
            try:
                self._file.close()
            finally:
                self._lock.release()
            if isinstance(err, OSError | RuntimeError):  # h5py's errors of a failed write
                raise ResultsFileError(f"{self.path}: cannot create results file: {_one_line(err)}") from err
            raise

    def _check_target(self, inputs: Iterable[str | Path]) -> bool:
        return check_output(self.path, inputs)

    def _layout(self, h5py: Any, scenario_text: str, solver_name: str) -> None:
        """Attributes, static data, pre-allocated per-step datasets; then SWMR mode."""
        contacts = self.contacts
        n, N = contacts.n, len(self.joint_names)
        f = self._file
        self._datasets: dict[str, Any] = {}
        f.attrs["gfocli_version"] = __version__
        f.attrs["scenario_yaml"] = scenario_text
        f.attrs["created_utc"] = _utc_now()
        f.attrs["solver"] = solver_name
        f.attrs["steps_total"] = np.int64(self.steps_total)
        f.attrs["steps_done"] = np.int64(0)
        f.attrs["complete"] = False
        f.attrs["store_problem"] = self.store_problem
        for name in TIMING_ATTRIBUTES:  # created now: SWMR lets a run only modify them later
            f.attrs[name] = np.float64(np.nan)
        if self._scenario_path is not None:
            f.attrs["scenario_path"] = self._scenario_path
        self._static("contact/name", _str_array(contacts.names), "-", "contact names")
        self._static("contact/hand", _str_array(contacts.hands), "-", "hand of each contact")
        self._static("contact/model", _str_array(contacts.models), "-", "contact model (pcwf, sfc)")
        self._static("contact/mu", np.asarray(contacts.mu, dtype=np.float64), "-", "friction coefficient")
        self._static(
            "contact/mu_t", np.asarray(contacts.mu_t, dtype=np.float64), "m",
            "torsional friction coefficient (1 for pcwf contacts, unused)",
        )
        self._static("joint/name", _str_array(self.joint_names), "-", "actuated joint names")
        if self.robot_joint_names is not None:
            self._static(
                "robot/joint_name", _str_array(self.robot_joint_names), "-", "independent joints of robot/q"
            )
        self._static(HAND_DATASET, _str_array(self.hands), "-", "the hands, in the column order of load_sharing")
        # fixed-length strings: rewritten during the run, in place; long enough for every hand at once
        self._hand_label_bytes = max(5, len("+".join(self.hands).encode()))
        self._hand_dtype = hand_dtype = h5py.string_dtype("utf-8", self._hand_label_bytes)
        self._static(
            "joint/hand", np.array([b""] * N, dtype=hand_dtype), "-",
            "hand of each joint: a hand name, hands joined by '+' (a joint of several hands) or ''",
        )
        for name, s in self._specs.items():
            # one chunk per block of steps, so that a chunk is written once in a run flushed by steps
            chunk_rows = max(1, min(self._block_steps, _CHUNK_BYTES // max(1, int(np.prod(s.row)) * 8)))
            ds = f.create_dataset(
                name, shape=(self.steps_total, *s.row), maxshape=(None, *s.row), dtype=s.dtype,
                chunks=(chunk_rows, *s.row), fillvalue=s.fill,
                **({"compression": "gzip", "compression_opts": _GZIP_LEVEL, "shuffle": s.shuffle}
                   if s.compress else {}),
            )
            ds.attrs["units"] = s.units
            if s.description:
                ds.attrs["description"] = s.description
            if s.units_by is not None:
                ds.attrs[f"units_by_{s.units_by[0]}"] = _str_array(list(s.units_by[1]))
            self._datasets[name] = ds
        st = f["solver/status"]
        codes = Status.codes()
        st.attrs["names"] = _str_array(list(codes))
        st.attrs["codes"] = np.array(list(codes.values()), dtype=np.int32)
        f["load_sharing"].attrs["hands"] = _str_array(list(self.hands))
        # weights: known at the first step; stored at their full sizes, so that they are written in place
        self._weight_shapes = {"w_pf": (n,), "w_pt": (2 * N,), "w_bF": (n,), "w_bT": (N,)}
        for name, shape in self._weight_shapes.items():
            f["problem"].attrs[name] = np.full(shape, np.nan)
        f["problem"].attrs["weights_constant"] = True
        self._dimension_scales()
        # From here on only data and fixed-size attribute values are written (what SWMR allows).
        f.swmr_mode = True
        f.flush()

    # -- layout --------------------------------------------------------------------------------------
    def _make_specs(self, n: int, nm: int, N: int) -> dict[str, _Spec]:
        M = len(contact_hand_names(self.contacts))
        f8, i4, i8, b = np.float64, np.int32, np.int64, np.bool_
        specs = {
            "time": _Spec((), f8, "s", description="time of the step"),
            "contact/wrench": _Spec(
                (n, self._m), f8, "N",
                description="contact-frame wrench c_i = [c_x, c_y, c_z(, c_t)]; pcwf contacts padded with 0",
                units_by=("component", ("N", "N", "N", "N m")) if self._m == 4 else None,
            ),
            "contact/drift": _Spec(
                (n, 2), f8, "m",
                description="drift of each contact on the object since step 0: position [m], normal [rad]",
                units_by=("drift", ("m", "rad")),
            ),
            "joint/tau_lower": _Spec((N,), f8, "N m", description="lower torque limit tau_L (-inf: none)"),
            "joint/tau_upper": _Spec((N,), f8, "N m", description="upper torque limit tau_H (inf: none)"),
            "joint/torque": _Spec((N,), f8, "N m", description="tau = J^T c + tau_e, eq. (4)"),
            "joint/residual": _Spec((2 * N,), f8, "N m", description="[tau - tau_L, tau_H - tau], eq. (10)"),
        }
        if self.store_problem:
            specs |= {
                "problem/grasp_matrix": _Spec(
                    (6, nm), f8, "-", True, "grasp map G, eq. (1)", shuffle=False,
                    units_by=("wrench_axis", ("-", "-", "-", "m", "m", "m")),
                ),
                "problem/jacobian": _Spec(
                    (nm, N), f8, "m", True, "hand Jacobian J, eq. (4) (per rad)", shuffle=False,
                    units_by=("wrench_entry", tuple(
                        "m" if j < 3 else "-" for mi in self.contacts.m for j in range(int(mi))
                    )),
                ),
                "problem/tau_external": _Spec((N,), f8, "N m", False, "tau_e = M qdd + C qd + g, eq. (4)"),
                "problem/wrench": _Spec(
                    (6,), f8, "N", True, "h_e, the wrench G c must equal, eq. (1)",
                    units_by=("wrench_axis", ("N", "N", "N", "N m", "N m", "N m")),
                ),
            }
        if self.robot_joint_names is not None:
            nq = len(self.robot_joint_names)
            specs |= {
                "robot/q": _Spec((nq,), f8, "rad", False, "independent joint positions (m for a prismatic joint)"),
                "contact/position_world": _Spec((n, 3), f8, "m", True, "contact points, world frame"),
                "contact/frame_world": _Spec(
                    (n, 3, 3), f8, "-", True, "contact frames [x y z] (z: inward normal), world frame",
                    shuffle=False,
                ),
                "contact/force_world": _Spec(
                    (n, 3), f8, "N", False, "force part of the contact wrench, world frame (NaN: infeasible)"
                ),
                "object/position": _Spec((3,), f8, "m", True, "object frame origin, world frame"),
                "object/rotation": _Spec((3, 3), f8, "-", True, "object frame orientation, world frame", shuffle=False),
            }
        specs |= {
            "problem/active": _Spec(
                (2 * N,), b, "-", description="active torque constraints [lower; upper]"
            ),
            "solver/status": _Spec((), i4, "-", description="status code, see the attributes names/codes"),
            "solver/objective": _Spec((), f8, "-", description="Phi, eq. (18)"),
            "solver/iterations": _Spec((), i8, "-", description="optimisation iterations"),
            "solver/iterations_initial": _Spec((), i8, "-", description="initial-point iterations"),
            "solver/solve_time": _Spec((), f8, "s", description="wall time of the step's solve"),
            "solver/kkt_residual": _Spec((), f8, "-", description="stopping measure of the solver"),
            "solver/active_constraints": _Spec(
                (), i8, "-", description="number of active torque constraints"
            ),
            "solver/lambda_min": _Spec(
                (), f8, "N", description="smallest eigenvalue of P (its cone blocks in N, its torque blocks in N m)"
            ),
            "load_sharing": _Spec(
                (M,), f8, "-", description="delta_h / (delta_1 + ... + delta_M) per hand, columns as hand/name"
            ),
        }
        return specs

    def _static(self, name: str, data: NDArray[Any], units: str, description: str) -> None:
        """A dataset without time axis; a 1-D one in group ``g`` runs along dimension ``g`` (``contact/mu``
        along ``contact``)."""
        ds = self._file.create_dataset(name, data=data)
        ds.attrs["units"] = units
        ds.attrs["description"] = description
        group = name.rpartition("/")[0]
        if ds.ndim == 1 and group:
            self._static_dims[name] = STATIC_DIMENSIONS.get(name, (group,))

    def _coordinates(self) -> dict[str, tuple[NDArray[Any], str, str]]:
        """Values, units and description of each named dimension's coordinate."""
        contacts, joints = self.contacts, self.joint_names
        m = self._m
        return {
            "contact": (_str_array(contacts.names), "-", "contact names"),
            "component": (_str_array(list(COMPONENTS[:m])), "-", "components of a contact wrench c_i"),
            "drift": (_str_array(["position", "normal"]), "-", "the two drifts of a contact on the object"),
            "joint": (_str_array(joints), "-", "actuated joint names"),
            "constraint": (
                _str_array([f"{j}:lower" for j in joints] + [f"{j}:upper" for j in joints]), "-",
                "torque constraints [lower; upper] of the joints, as in joint/residual and problem/active",
            ),
            "hands": (_str_array(list(self.hands)), "-", "the hands, in the column order of load_sharing"),
            "wrench_axis": (_str_array(list(WRENCH_AXES)), "-", "components of the object wrench h_e"),
            "xyz": (_str_array(["x", "y", "z"]), "-", "world axes (rows of a rotation matrix)"),
            **({"configuration": (_str_array(self.robot_joint_names), "-", "independent joints of robot/q")}
               if self.robot_joint_names is not None else {}),
            "frame_axis": (_str_array(["x", "y", "z"]), "-", "axes of a frame (columns of a rotation matrix)"),
            "wrench_entry": (
                _str_array([f"{name}:{COMPONENTS[j]}" for name, mi in zip(contacts.names, contacts.m,
                                                                           strict=True) for j in range(int(mi))]),
                "-", "entries of the stacked contact wrench c (contact:component)",
            ),
        }

    def _dimension_scales(self) -> None:
        """HDF5 dimension scales on every axis of every dataset (netCDF-4 conventions): each group that
        holds per-step data gets its own ``time`` coordinate (a copy of ``/time``, written at each flush) and
        a coordinate dataset for every other dimension it uses (``joint/joint``: the joint names)."""
        f = self._file
        coords = self._coordinates()
        scales: dict[str, Any] = {}
        self._time_copies: list[str] = []
        T = self.steps_total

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
                        path, shape=(T,), maxshape=(None,), dtype=np.float64, chunks=src.chunks, fillvalue=np.nan
                    )
                    ds.attrs["units"] = "s"
                    ds.attrs["description"] = "time of the step (a copy of /time)"
                    self._time_copies.append(path)
            else:
                values, units, description = coords.get(dim, (np.arange(size, dtype=np.int64), "-", "index"))
                ds = f.create_dataset(path, data=values)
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

        targets: list[tuple[str, tuple[str, ...]]] = list(self._static_dims.items())
        for name, spec in self._specs.items():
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

    # -- writing -------------------------------------------------------------------------------------
    @property
    def steps_written(self) -> int:
        """Steps received by :meth:`write_step` so far."""
        return self._count

    @property
    def steps_flushed(self) -> int:
        """Steps on disk (the file's ``steps_done``)."""
        return self._flushed

    def write_step(
        self, k: int, time: float, problem: GraspProblem, result: SolveResult,
        geometry: StepGeometry | None = None, drift: Array | None = None,
    ) -> None:
        """Record step ``k`` (steps come in order 0, 1, ...) at ``time`` [s], with its world ``geometry``
        when the file stores it (``robot_joint_names`` given); ``drift``: the contacts' drift on the
        object (n, 2) [m, rad] (:mod:`gfocli.analysis.drift`); when not given, the ``drift_tracker``'s (computed
        from G), else NaN.

        The step is kept as it is (its arrays are not copied: they must not change afterwards) and put
        into the buffers with the other steps of its block when the block is handed over, all at once:
        a step costs the interpreter a few attribute reads, not two dozen small copies.
        """
        if self._closed:
            raise ValueError(f"{self.path}: results file is closed")
        if k != self._count:
            raise ValueError(f"steps must be written in order: expected step {self._count}, got {k}")
        if k >= self.steps_total:
            raise ValueError(f"step {k} is beyond steps_total = {self.steps_total}")
        if self.robot_joint_names is not None and geometry is None:
            raise ValueError(f"{self.path}: step {k}: this file stores the geometry; pass geometry=")
        if result.c.shape != self._c_shape:
            raise ValueError(f"{self.path}: step {k}: wrenches of shape {result.c.shape}, expected {self._c_shape}")
        self._steps.append((time, problem, result, geometry, drift))
        weights = problem.weights
        if self._weights is None:
            self._store_weights(weights)
        elif self._weights_constant and weights is not self._weights:
            self._weights_constant = _same_weights(weights, self._weights)
        self._count += 1
        now = _time.monotonic()
        if self._count - self._submitted >= self._block_steps or now - self._last_flush >= self._block_seconds:
            self._write_pending()  # the previous block: deflated while these steps were computed
            self._submit()
        elif self._pending is not None and now - self._pending.submitted >= self._block_seconds:
            self._write_pending()

    def _fill(self) -> None:
        """Put the steps received since the last block into the buffers, vectorised over the steps.

        Should a step not fit (an array of another shape), the steps since the last block are dropped
        (they are not counted, so no file ever claims rows that were not filled) and the error raised."""
        steps, self._steps = self._steps, []
        if not steps:
            return
        try:
            self._fill_rows(steps)
        except BaseException:
            self._count = self._submitted
            raise

    def _fill_rows(self, steps: list[_Step]) -> None:
        B = len(steps)
        b = self._buf
        times, problems, results, geometries, drifts = zip(*steps, strict=True)
        infeasible = np.fromiter((r.status == Status.INFEASIBLE for r in results), dtype=bool, count=B)
        b["time"][:B] = times
        # contact/drift: as given with the step, else the tracker's (from G), else NaN
        untracked = np.array([d is None for d in drifts])
        tracker = self._drift_tracker if untracked.any() else None
        G = _rows([p.G for p in problems]) if self.store_problem or tracker is not None else None
        drift = b["contact/drift"]
        if not untracked.all():
            drift[:B][~untracked] = _rows([d for d in drifts if d is not None])
        if tracker is not None:
            assert G is not None
            every = bool(untracked.all())  # the run's case: no copy of G
            drift[:B][untracked] = tracker.update_block(
                np.asarray(times, dtype=float)[untracked], G if every else G[untracked], self.contacts.offsets
            )
        else:
            drift[:B][untracked] = np.nan
        c = _rows([r.c for r in results])
        tau = _rows([r.tau for r in results])
        tau_R = _rows([r.tau_R for r in results])
        if infeasible.any():
            c[infeasible] = np.nan
            tau[infeasible] = np.nan
            tau_R[infeasible] = np.nan
        b["contact/wrench"][:B].reshape(B, -1)[:, self._wrench_index] = c
        b["joint/torque"][:B] = tau
        b["joint/residual"][:B] = tau_R
        b["joint/tau_lower"][:B] = _rows([p.tau_L for p in problems])
        b["joint/tau_upper"][:B] = _rows([p.tau_H for p in problems])
        J = _rows([p.J for p in problems])
        if self.store_problem:
            b["problem/grasp_matrix"][:B] = G
            b["problem/jacobian"][:B] = J
            b["problem/tau_external"][:B] = _rows([p.tau_e for p in problems])
            b["problem/wrench"][:B] = _rows([p.h_e for p in problems])
        if self.robot_joint_names is not None:
            frames = _rows([g.contact_frame for g in geometries])
            b["robot/q"][:B] = _rows([g.q for g in geometries])
            b["contact/position_world"][:B] = _rows([g.contact_position for g in geometries])
            b["contact/frame_world"][:B] = frames
            b["contact/force_world"][:B] = force_world(frames, b["contact/wrench"][:B])
            b["object/position"][:B] = _rows([g.object_position for g in geometries])
            b["object/rotation"][:B] = _rows([g.object_rotation for g in geometries])
        b["problem/active"][:B] = _rows([p.active for p in problems])
        b["solver/status"][:B] = [int(r.status) for r in results]
        b["solver/objective"][:B] = [r.objective for r in results]
        b["solver/iterations"][:B] = [r.iterations for r in results]
        b["solver/iterations_initial"][:B] = [r.iterations_initial for r in results]
        b["solver/solve_time"][:B] = [r.solve_time for r in results]
        b["solver/kkt_residual"][:B] = [r.kkt_residual for r in results]
        b["solver/active_constraints"][:B] = [r.n_active for r in results]
        b["solver/lambda_min"][:B] = [r.lambda_min for r in results]
        hands = joint_hands_from_rows(J, self._hand_rows, self._by_name)  # (B, M, N)
        self._joint_hands |= hands.any(axis=0)
        b["load_sharing"][:B] = load_sharing(tau_R, hands)

    def _store_weights(self, weights: Weights) -> None:
        self._weights = weights
        attrs = self._file["problem"].attrs
        for name, shape in self._weight_shapes.items():
            value = np.asarray(getattr(weights, name), dtype=np.float64)
            try:
                attrs.modify(name, np.broadcast_to(value, shape))
            except ValueError as err:
                raise ValueError(f"weight {name} of shape {value.shape} does not fit {shape}") from err

    def flush(self) -> None:
        """Write the buffered steps, update ``steps_done`` and flush the file to the OS."""
        if self._closed:
            return
        self._write_pending()
        self._submit()
        self._write_pending()

    def _submit(self) -> None:
        """Hand the buffered steps over as a block: the rows of the uncompressed datasets are copied, the
        chunks of the compressed ones assembled (with the rows of a chunk that an earlier block began)
        and deflated in the worker thread. Written to the file by :meth:`_write_pending`."""
        assert self._pending is None
        self._fill()
        a, z = self._submitted, self._count
        self._last_flush = _time.monotonic()
        block = _Block(a, z, self._last_flush, self._joint_hands.copy(), self._weights_constant)
        for name, spec in self._specs.items():
            buf = self._buf[name]
            if not spec.compress:
                block.rows[name] = buf[: z - a].copy()
                continue
            C = self._datasets[name].chunks[0]
            for c in range(a // C, (z - 1) // C + 1) if z > a else ():
                lo, hi = max(a, c * C), min(z, (c + 1) * C)
                chunk_open = self._open_chunks.pop(name, None)
                if chunk_open is not None and chunk_open[0] == c:
                    chunk = chunk_open[1]  # the block that began it is on disk: no one reads it now
                else:
                    chunk = np.full((C, *spec.row), spec.fill, dtype=spec.dtype)
                chunk[lo - c * C : hi - c * C] = buf[lo - a : hi - a]
                block.chunks.append((name, (c * C,) + (0,) * len(spec.row), chunk))
                if hi < (c + 1) * C:
                    self._open_chunks[name] = (c, chunk)
        self._submitted = z
        if block.chunks:
            if self._executor is None:
                from concurrent.futures import ThreadPoolExecutor

                self._executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="gfo-deflate")
            block.future = self._executor.submit(
                _deflate, [(c, self._specs[name].shuffle) for name, _, c in block.chunks], _GZIP_LEVEL
            )
        self._pending = block
        if not self._deflate_off_thread:
            self._write_pending()

    def _write_pending(self) -> None:
        """Put the pending block on disk (waiting for its deflation), then ``steps_done``."""
        block = self._pending
        if block is None:
            return
        self._pending = None
        f = self._file
        deflated = block.future.result() if block.future is not None else []
        self._reserve_space(block, deflated)
        for name, rows in block.rows.items():
            if block.stop > block.start:
                self._datasets[name][block.start : block.stop] = rows
        for (name, offset, _), data in zip(block.chunks, deflated, strict=True):
            self._datasets[name].id.write_direct_chunk(offset, data)
        if block.stop > block.start:
            for name in self._time_copies:
                f[name][block.start : block.stop] = block.rows["time"]
        written = self._joint_hands_written
        if written is None or not np.array_equal(block.joint_hands, written):
            labels = [lab.encode() for lab in joint_hand_labels(block.joint_hands, self.hands)]
            f["joint/hand"][:] = np.array(labels, dtype=self._hand_dtype)
            self._joint_hands_written = block.joint_hands
        if not block.weights_constant:
            f["problem"].attrs.modify("weights_constant", False)
        # data first, then the count: a kill between the two flushes leaves the previous count
        f.flush()
        f.attrs.modify("steps_done", np.int64(block.stop))
        f.flush()
        self._flushed = block.stop

    def record_timing(self, timing: dict[str, float]) -> None:
        """Store the run's time split (:data:`TIMING_ATTRIBUTES`, [s]; ``real_time_factor`` [-]) as root
        attributes; on disk at the next flush or at :meth:`close`."""
        if self._closed:
            raise ValueError(f"{self.path}: results file is closed")
        unknown = sorted(set(timing) - set(TIMING_ATTRIBUTES))
        if unknown:
            raise ValueError(f"unknown timing attributes {unknown}; expected some of {TIMING_ATTRIBUTES}")
        for name, value in timing.items():
            self._file.attrs.modify(name, np.float64(value))

    def _reserve_space(self, block: _Block, deflated: list[bytes]) -> None:
        """Reserve the disk space of a block before HDF5 writes any of it (OSError when there is none:
        full disk, file-size limit). A write that fails inside HDF5 leaves a file it cannot read back; a
        refused reservation leaves the file as it was at the last flush. The block's size is known: its
        uncompressed rows (whole chunks, bounded) and its deflated chunks, plus the metadata."""
        # chunk indexes, attributes, superblock: at most 12 KiB a flush was measured (n = 10, every 50
        # steps, problem stored); reserved with a margin of several times that
        need = (1 << 15) + 1024 * len(self._datasets)
        for name in block.rows:
            ds = self._datasets[name]
            C = int(ds.chunks[0])
            touched = (block.stop - 1) // C - block.start // C + 1 if block.stop > block.start else 0
            need += touched * int(np.prod(ds.chunks)) * ds.dtype.itemsize
        need += sum(len(d) for d in deflated)
        _reserve(self.path, int(self._file.id.get_filesize()), need)

    def abandon(self) -> int:
        """After a failed write: close without writing the buffered steps. The file keeps the steps of
        the last flush (``steps_done``), marked partial; returns their number."""
        if not self._closed:
            self._closed = True
            self._pending = None
            try:
                if self._executor is not None:
                    self._executor.shutdown(wait=True, cancel_futures=True)
                self._file.close()
                _trim(self.path)
            finally:
                self._lock.release()
        return self._flushed

    def close(self, complete: bool = True) -> None:
        """Flush and close. The file is marked complete only if ``complete`` and every step was written."""
        if self._closed:
            return
        try:
            self.flush()
            self._file.attrs.modify("complete", bool(complete) and self._count == self.steps_total)
        finally:
            self._closed = True
            try:
                if self._executor is not None:
                    self._executor.shutdown(wait=True)
                self._file.close()
                _trim(self.path)
            finally:
                self._lock.release()

    # -- context manager -----------------------------------------------------------------------------
    def __enter__(self) -> ResultsWriter:
        if (
            threading.current_thread() is threading.main_thread()
            and signal.getsignal(signal.SIGTERM) is signal.SIG_DFL
        ):
            self._old_sigterm = signal.signal(signal.SIGTERM, _sigterm_to_exit)
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        try:
            self.close(complete=exc_type is None)
        finally:
            if self._old_sigterm is not None:
                signal.signal(signal.SIGTERM, self._old_sigterm)
                self._old_sigterm = None


class _Block:
    """Steps start..stop-1 on their way to the file: the rows of the uncompressed datasets, the chunks
    (dataset, offset, data) of the compressed ones and the future of their deflation, and the joint
    hands and weights flag as they were when the block was handed over."""

    def __init__(
        self, start: int, stop: int, submitted: float, joint_hands: NDArray[np.bool_], weights_constant: bool
    ):
        self.start, self.stop, self.submitted = start, stop, submitted
        self.joint_hands, self.weights_constant = joint_hands, weights_constant
        self.rows: dict[str, NDArray[Any]] = {}
        self.chunks: list[tuple[str, tuple[int, ...], NDArray[Any]]] = []
        self.future: Any = None


def _rows(arrays: Any) -> NDArray[Any]:
    """Equal-shape arrays stacked along a new first axis: ``np.array`` of the list, which copies in one C
    loop (``np.stack`` is three times slower on the 500 small rows of a block)."""
    return np.array(arrays)


def _deflate(chunks: list[tuple[NDArray[Any], bool]], level: int) -> list[bytes]:
    """The bytes HDF5's filter pipeline of a compressed dataset stores for each chunk: with ``shuffle``
    the shuffle filter (the chunk's bytes regrouped by their place in an element), then the deflate
    filter (a zlib stream, by ISA-L when installed: 14.3 MB for the n = 10 case study's 98 MB of
    compressed datasets in 0.08 s, against zlib's 13.9 MB in 0.42 s). Runs in the writer's worker thread;
    both release the GIL."""
    out = []
    for chunk, shuffle in chunks:
        if shuffle:
            chunk = np.ascontiguousarray(chunk.view(np.uint8).reshape(-1, chunk.dtype.itemsize).T)
        out.append(_zlib_compress(chunk.data, level))
    return out


#: the errors of a disk without room; any other error of a reservation (a file system without
#: fallocate) only means the space cannot be reserved ahead: the run goes on without
_NO_ROOM = (errno.ENOSPC, errno.EFBIG, errno.EDQUOT)


def _reserve(target: Path | int, offset: int, length: int) -> None:
    """``posix_fallocate`` on a path or an open descriptor; OSError only when there is no room."""
    fallocate = getattr(os, "posix_fallocate", None)
    if fallocate is None:  # not on this platform
        return
    fd = os.open(target, os.O_WRONLY) if isinstance(target, Path) else target
    try:
        fallocate(fd, offset, length)
    except OSError as err:
        if err.errno in _NO_ROOM:
            raise
    finally:
        if isinstance(target, Path):
            os.close(fd)


def _probe_space(path: Path, nbytes: int, existed: bool) -> None:
    """Make sure the file's layout fits (full disk, file-size limit) before HDF5 writes it: HDF5 failing
    in the middle of its first writes can take the process down."""
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT, 0o644)
    except OSError as err:
        raise ResultsFileError(f"{path}: cannot create results file: {err.strerror or err}") from err
    try:
        _reserve(fd, 0, nbytes)
    except OSError as err:
        os.close(fd)
        if not existed:
            path.unlink(missing_ok=True)
        raise ResultsFileError(
            f"{path}: cannot create results file: no room for it ({err.strerror or err}); saved 0 steps"
        ) from err
    os.close(fd)


def _trim(path: Path) -> None:
    """Cut the space reserved past the end of the closed file (:meth:`ResultsWriter._reserve_space`)."""
    end = hdf5_end(path)
    try:
        if end is not None and path.stat().st_size > end:
            os.truncate(path, end)
    except OSError:  # the reserved tail is harmless
        pass


def _sigterm_to_exit(signum: int, frame: FrameType | None) -> None:
    raise SystemExit(130)  # what gfo exits with when interrupted, by SIGINT or SIGTERM alike


def _same_weights(a: Weights, b: Weights) -> bool:
    for k in WEIGHT_NAMES:
        x, y = getattr(a, k), getattr(b, k)
        if x is y or (isinstance(x, float) and isinstance(y, float) and x == y):
            continue
        if not np.array_equal(np.asarray(x), np.asarray(y)):
            return False
    return True


# ---------------------------------------------------------------------------------------------------------
# reading


class ResultsFile:
    """A results file opened for reading; per-step arrays are truncated to ``steps_done``.

    Open it with :func:`open_results`. Arrays are read on first access and cached; the problem data
    (G, J, ...) are read one step at a time by :meth:`problem`.
    """

    def __init__(self, path: str | Path):
        import h5py

        self.path = Path(path)
        where = str(self.path)
        if not self.path.exists():
            raise ResultsFileError(f"{where}: no such file")
        if self.path.is_dir():
            raise ResultsFileError(f"{where}: is a directory, not a results file")
        why = hdf5_problem(self.path)  # before any SWMR open, which never returns on a truncated file
        if why is not None:
            raise ResultsFileError(f"{where}: {why}")
        try:
            self._file = h5py.File(self.path, "r")
        except OSError as err:
            if "truncated" in str(err):
                raise ResultsFileError(f"{where}: not a complete HDF5 file ({_one_line(err)})") from err
            # a file whose writer was killed keeps its SWMR-writer flag: open it as a SWMR reader
            try:
                self._file = h5py.File(self.path, "r", swmr=True)
            except OSError:
                raise ResultsFileError(f"{where}: not an HDF5 file or unreadable ({_one_line(err)})") from err
        try:
            self._check()
        except (RuntimeError, OSError) as err:  # HDF5 itself cannot follow what the file points to
            self._file.close()
            raise ResultsFileError(f"{where}: corrupt: HDF5 cannot read it ({_one_line(err)})") from err
        except BaseException:
            self._file.close()
            raise

    def _check(self) -> None:
        f, where = self._file, str(self.path)
        if "gfocli_version" not in f.attrs:
            raise ResultsFileError(f"{where}: not a gfocli results file (no 'gfocli_version' attribute)")
        missing = [a for a in ROOT_ATTRIBUTES if a not in f.attrs]
        if missing:
            raise ResultsFileError(f"{where}: missing root attributes: {', '.join(missing)}")
        missing = [d for d in REQUIRED_DATASETS if self._path(d) not in f]
        if missing:
            raise ResultsFileError(f"{where}: missing datasets: {', '.join(missing)}")
        done = _count_attr(f, "steps_done", where)
        total = _count_attr(f, "steps_total", where)
        if done > total:
            raise ResultsFileError(f"{where}: corrupt: steps_done = {done} is above steps_total = {total}")
        present = [d for d in (*REQUIRED_DATASETS, *_LAYOUT) if d in f]
        not_ds = [d for d in present if not isinstance(f[d], _h5_dataset())]
        if not_ds:
            raise ResultsFileError(f"{where}: corrupt: not a dataset: {', '.join(not_ds)}")
        _check_layout(f, where)
        short = [
            d for d in STEP_DATASETS if f[self._path(d)].shape[0] < done and not _constant_limits(f, d)
        ]
        if short:
            raise ResultsFileError(f"{where}: fewer rows than steps_done = {done} in: {', '.join(short)}")
        self._check_rows(done)

    def _check_rows(self, done: int) -> None:
        """The per-step contract: known status codes; an optimal step has finite wrenches and torques."""
        f, where = self._file, str(self.path)
        if f["solver/status"].dtype.kind not in "iu" or f["time"].dtype.kind != "f":
            raise ResultsFileError(f"{where}: corrupt: solver/status must be integers and time numbers")
        t = np.asarray(f["time"][:done], dtype=np.float64)
        bad_t = np.flatnonzero(~np.isfinite(t))
        if bad_t.size:
            raise ResultsFileError(f"{where}: corrupt: time of step {int(bad_t[0])} is {t[bad_t[0]]}")
        if HAND_DATASET in f and f[HAND_DATASET].ndim == 1:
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

    # -- file ----------------------------------------------------------------------------------------
    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> ResultsFile:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "complete" if self.complete else "partial"
        return f"ResultsFile({str(self.path)!r}, {self.steps_done}/{self.steps_total} steps, {state})"

    # -- attributes ----------------------------------------------------------------------------------
    @cached_property
    def attrs(self) -> dict[str, Any]:
        """Root attributes as Python values."""
        return {k: _py(v) for k, v in self._file.attrs.items()}

    @property
    def gfocli_version(self) -> str:
        return str(self.attrs["gfocli_version"])

    @property
    def scenario_yaml(self) -> str:
        return str(self.attrs["scenario_yaml"])

    @property
    def created_utc(self) -> str:
        return str(self.attrs["created_utc"])

    @property
    def solver(self) -> str:
        return str(self.attrs["solver"])

    @property
    def steps_total(self) -> int:
        return int(self.attrs["steps_total"])

    @property
    def steps_done(self) -> int:
        return int(self.attrs["steps_done"])

    @property
    def complete(self) -> bool:
        return bool(self.attrs["complete"])

    @property
    def partial(self) -> bool:
        """True when the run did not finish (interrupted or killed): fewer steps than planned."""
        return not self.complete

    @property
    def has_problem(self) -> bool:
        """Whether G, J, tau_e, h_e were stored (``store_problem=True``)."""
        return all(d in self._file for d in PROBLEM_DATASETS)

    @property
    def has_geometry(self) -> bool:
        """Whether the per-step world geometry was stored (``GEOMETRY_DATASETS``, ``robot/joint_name``)."""
        return all(d in self._file for d in (*GEOMETRY_DATASETS, "robot/joint_name"))

    @property
    def scenario_path(self) -> str:
        """The scenario file the run read (absolute), or ``""`` (older files)."""
        return str(self.attrs.get("scenario_path", ""))

    @cached_property
    def scenario_name(self) -> str:
        """The scenario's ``name:`` key, or ``""``."""
        try:
            import yaml

            data = yaml.safe_load(self.scenario_yaml)
        except Exception:  # a report must not fail on a scenario it does not need to understand
            return ""
        return str(data.get("name", "")) if isinstance(data, dict) else ""

    # -- data ----------------------------------------------------------------------------------------
    def _path(self, name: str) -> str:
        """``name`` as stored in this file (a file of an earlier layout may use the old name)."""
        old = LEGACY_NAMES.get(name)
        if (
            old is not None and name not in self._file and old in self._file
            and self._file[old].attrs.get("CLASS") != b"DIMENSION_SCALE"  # today's time coordinate
        ):
            return old
        return name

    def read(self, name: str) -> NDArray[Any]:
        """Any dataset by its path; per-step datasets truncated to ``steps_done``."""
        name = self._path(name)
        if name not in self._file:
            raise ResultsFileError(f"{self.path}: no dataset {name!r}")
        ds = self._file[name]
        if ds.dtype.kind == "O" or _is_string(ds):
            return np.array(ds.asstr()[()], dtype=object)
        if self.is_per_step(name):
            return ds[: self.steps_done]
        return ds[()]

    def units(self, name: str) -> str:
        return str(_py(self._file[self._path(name)].attrs.get("units", "")))

    def dataset_names(self) -> list[str]:
        """Every dataset of the file by path (``joint/torque``), coordinates included, in file order."""
        import h5py

        names: list[str] = []
        self._file.visititems(lambda name, obj: names.append(name) if isinstance(obj, h5py.Dataset) else None)
        return names

    def is_per_step(self, name: str) -> bool:
        """Whether dataset ``name`` has one row per time step (its first axis is a ``time`` dimension)."""
        name = self._path(name)
        if _constant_limits(self._file, name):
            return False
        if name in STEP_DATASETS or name in PROBLEM_DATASETS or name in GEOMETRY_DATASETS:
            return True
        if name in LEGACY_NAMES.values() and self._file[name].attrs.get("CLASS") != b"DIMENSION_SCALE":
            return True
        ds = self._file[name]
        return ds.ndim >= 1 and self.dims(name)[0] == "time"

    def dims(self, name: str) -> tuple[str, ...]:
        """Dimension names of a dataset: from its HDF5 dimension scales, else (a file written before they
        were stored) from :data:`DIMENSIONS`, else ``<name>_0``, ``<name>_1``..."""
        name = self._path(name)
        ds = self._file[name]
        base = name.rpartition("/")[2]
        out = []
        for axis in range(ds.ndim):
            scales = ds.dims[axis]
            scale_name = scales[len(scales) - 1].name if len(scales) else None
            if scale_name:  # None: a scale that was deleted (a corrupt file): the layout's name below
                out.append(scale_name.rpartition("/")[2])
            elif ds.attrs.get("CLASS") == b"DIMENSION_SCALE":
                out.append(base)
            else:
                out.append("")
        if all(out):
            return tuple(out)
        # no (or partial) scales: the layout's names
        if name == "time":
            return ("time",)
        known = (*STEP_DATASETS, *PROBLEM_DATASETS, *GEOMETRY_DATASETS, *LEGACY_NAMES.values())
        step = name in known
        if step and not _constant_limits(self._file, name):
            rest = DIMENSIONS.get(name, ())
            if name in LEGACY_NAMES.values():
                rest = ()
            if len(rest) == ds.ndim - 1:
                return ("time", *rest)
            return ("time", *(f"{base}_{i}" for i in range(1, ds.ndim)))
        group = name.rpartition("/")[0]
        if name in STATIC_DIMENSIONS:
            return STATIC_DIMENSIONS[name]
        if ds.ndim == 1 and group in ("contact", "joint"):
            return (group,)
        if _constant_limits(self._file, name):
            return ("joint",)
        return tuple(f"{base}_{i}" for i in range(ds.ndim))

    def _cached(self, name: str) -> NDArray[Any]:
        cache = self.__dict__.setdefault("_arrays", {})
        if name not in cache:
            a = self.read(name)
            a.setflags(write=False)
            cache[name] = a
        return cache[name]

    @property
    def contact_names(self) -> tuple[str, ...]:
        return tuple(self._cached("contact/name"))

    @property
    def contact_hands(self) -> tuple[str, ...]:
        return tuple(self._cached("contact/hand"))

    @property
    def contact_models(self) -> tuple[str, ...]:
        return tuple(self._cached("contact/model"))

    @property
    def mu(self) -> Array:
        return self._cached("contact/mu")

    @property
    def mu_t(self) -> Array:
        return self._cached("contact/mu_t")

    @cached_property
    def contacts(self) -> ContactSet:
        """The run's contact set, rebuilt."""
        try:
            return ContactSet(
                models=self.contact_models, mu=self.mu, mu_t=self.mu_t, names=self.contact_names,
                hands=self.contact_hands,
            )
        except GfoError as err:
            raise ResultsFileError(f"{self.path}: invalid contact data: {err}") from err

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(self._cached("joint/name"))

    @property
    def joint_hands(self) -> tuple[str, ...]:
        """Hand of each joint as stored: a hand name, several joined by ``+`` (``both`` in files written
        before hands had names) or ``""`` (see ``docs/results.md``)."""
        return tuple(self._cached("joint/hand"))

    @cached_property
    def hands(self) -> tuple[str, ...]:
        """The hands, in the column order of :attr:`load_sharing` (``right``, ``left`` in files written
        before hands had names)."""
        if HAND_DATASET in self._file:
            return tuple(str(h) for h in self.read(HAND_DATASET))
        stored = self._file["load_sharing"].attrs.get("hands")
        if stored is not None and len(stored) == self._file["load_sharing"].shape[-1]:
            return tuple(str(_py(h)) for h in stored)
        return LEGACY_HANDS

    @cached_property
    def joint_hand_masks(self) -> NDArray[np.bool_]:
        """Joints of each hand (M, N) over :attr:`hands` from ``joint/hand`` (a joint of several hands
        counts for each); a joint with no recorded hand falls back to its name (``right...``)."""
        masks = masks_from_labels(self.joint_hands, self.hands)
        free = ~masks.any(axis=0)
        if free.any():
            by_name = hands_by_name(self.joint_names, len(self.joint_names), self.hands)
            masks[:, free] = by_name[:, free]
        return masks

    @property
    def time(self) -> Array:
        """(T,) [s]"""
        return self._cached("time")

    @property
    def wrench(self) -> Array:
        """Contact wrenches (T, n, m) [N, N m]."""
        return self._cached("contact/wrench")

    @property
    def c(self) -> Array:
        """Stacked contact wrenches c (T, nm) [N, N m], without the padding of PCWF contacts."""
        T, n, m = self.wrench.shape
        w = self.wrench.reshape(T, n * m)
        idx = [i * m + j for i, mi in enumerate(self.contacts.m) for j in range(int(mi))]
        return w[:, idx]

    @property
    def drift(self) -> Array:
        """Contact drift on the object since step 0 (T, n, 2): position [m], normal [rad]; NaN in files
        written before gfocli stored it."""
        if "contact/drift" not in self._file:
            return np.full((self.steps_done, len(self.contact_names), 2), np.nan)
        return self._cached("contact/drift")

    @property
    def torque(self) -> Array:
        """Joint torques (T, N) [N m]."""
        return self._cached("joint/torque")

    @property
    def residual(self) -> Array:
        """Residual torques (T, 2N) [N m]."""
        return self._cached("joint/residual")

    @property
    def tau_lower(self) -> Array:
        """Lower torque limits (T, N) [N m] (a stored (N,) vector is broadcast)."""
        return self._limits("joint/tau_lower")

    @property
    def tau_upper(self) -> Array:
        """Upper torque limits (T, N) [N m]."""
        return self._limits("joint/tau_upper")

    def _limits(self, name: str) -> Array:
        a = self._file[self._path(name)]
        if a.ndim == 1:
            return np.broadcast_to(a[()], (self.steps_done, a.shape[0]))
        return self._cached(name)

    @property
    def active(self) -> NDArray[np.bool_]:
        """Active torque constraints (T, 2N)."""
        return self._cached("problem/active")

    @property
    def status(self) -> NDArray[np.int32]:
        """Status codes (T,); see :class:`gfocli.model.solve_result.Status`."""
        return self._cached("solver/status")

    @property
    def status_codes(self) -> dict[str, int]:
        """``{label: code}`` as stored with ``solver/status``."""
        ds = self._file["solver/status"]
        names = [str(_py(x)) for x in ds.attrs["names"]]
        return dict(zip(names, (int(c) for c in ds.attrs["codes"]), strict=True))

    @property
    def objective(self) -> Array:
        return self._cached("solver/objective")

    @property
    def iterations(self) -> NDArray[np.int64]:
        return self._cached("solver/iterations")

    @property
    def iterations_initial(self) -> NDArray[np.int64]:
        return self._cached("solver/iterations_initial")

    @property
    def solve_time(self) -> Array:
        """Wall time of each step's solve (T,) [s]."""
        return self._cached("solver/solve_time")

    @property
    def kkt_residual(self) -> Array:
        return self._cached("solver/kkt_residual")

    @property
    def active_constraints(self) -> NDArray[np.int64]:
        return self._cached("solver/active_constraints")

    @property
    def lambda_min(self) -> Array:
        return self._cached("solver/lambda_min")

    @property
    def load_sharing(self) -> Array:
        """Load-sharing coefficients (T, M) of the hands [-], columns as :attr:`hands`."""
        return self._cached("load_sharing")

    @cached_property
    def weights(self) -> Weights:
        """The cost weights (of the first step; see ``problem.attrs['weights_constant']``)."""
        a = self._file["problem"].attrs
        vals: dict[str, Any] = {}
        for k in WEIGHT_NAMES:
            v = np.asarray(a[k], dtype=np.float64) if k in a else np.array(np.nan)
            if np.any(np.isnan(v)):
                raise ResultsFileError(f"{self.path}: no weights stored (no step was written)")
            # stored at full size; a uniform weight reads back as the scalar it usually was
            vals[k] = float(v.flat[0]) if v.size and np.all(v == v.flat[0]) else v
        return Weights(**vals)

    # -- labelled data -------------------------------------------------------------------------------
    def to_xarray(self, *, include_problem: bool = True) -> Any:
        """Every dataset as one ``xarray.Dataset`` with named dims, coordinates and units (needs the extra
        ``gfocli[data]``); see :func:`gfocli.tables.to_xarray`."""
        from .tables import to_xarray

        return to_xarray(self, include_problem=include_problem)

    def to_dataframe(self, *, include_problem: bool = False, quantities: Any = None) -> Any:
        """The per-step data as a long ``pandas.DataFrame`` (``step, time, quantity, contact, joint, ...,
        value, units``; needs ``gfocli[data]``); see :func:`gfocli.tables.to_dataframe`."""
        from .tables import to_dataframe

        return to_dataframe(self, include_problem=include_problem, quantities_=quantities)

    def problem(self, k: int) -> GraspProblem:
        """The grasp problem of step ``k``, rebuilt from the stored data, ready to be re-solved."""
        if not self.has_problem:
            raise ResultsFileError(
                f"{self.path}: the problem data were not stored (run written with store_problem=False)"
            )
        if not 0 <= k < self.steps_done:
            raise ResultsFileError(
                f"{self.path}: no step {k} (the file holds steps 0..{self.steps_done - 1})"
            )
        f = self._file
        lower, upper = f["joint/tau_lower"], f["joint/tau_upper"]
        try:
            return GraspProblem(
                contacts=self.contacts,
                G=f["problem/grasp_matrix"][k],
                J=f["problem/jacobian"][k],
                h_e=f["problem/wrench"][k],
                tau_e=f["problem/tau_external"][k],
                tau_L=lower[k] if lower.ndim == 2 else lower[()],
                tau_H=upper[k] if upper.ndim == 2 else upper[()],
                weights=self.weights,
                active=f["problem/active"][k],
                joint_names=self.joint_names,
            )
        except GfoError as err:
            raise ResultsFileError(f"{self.path}: step {k}: stored problem is invalid: {err}") from err


#: the contract's type of each dataset (``s`` string, ``f`` float, ``i`` integer, ``b`` boolean) and its
#: shape after the time axis, in the sizes n (contacts), N (joints); ``m``: 3 or 4; ``*``: any
_LAYOUT: dict[str, tuple[str, tuple[str, ...], bool]] = {  # name: (kind, row shape, has a time axis)
    "contact/name": ("s", ("n",), False), "contact/hand": ("s", ("n",), False),
    "contact/model": ("s", ("n",), False), "contact/mu": ("f", ("n",), False),
    "contact/mu_t": ("f", ("n",), False), "joint/name": ("s", ("N",), False),
    "joint/hand": ("s", ("N",), False), HAND_DATASET: ("s", ("*",), False),
    "time": ("f", (), True), "contact/wrench": ("f", ("n", "m"), True),
    "joint/torque": ("f", ("N",), True), "joint/residual": ("f", ("2N",), True),
    "problem/active": ("b", ("2N",), True), "solver/status": ("i", (), True),
    "solver/objective": ("f", (), True), "solver/iterations": ("i", (), True),
    "solver/iterations_initial": ("i", (), True), "solver/time": ("f", (), True),
    "solver/solve_time": ("f", (), True),
    "solver/kkt_residual": ("f", (), True), "solver/active_constraints": ("i", (), True),
    "solver/lambda_min": ("f", (), True), "load_sharing": ("f", ("*",), True),
}


def _check_layout(f: Any, where: str) -> None:
    """Every dataset of the contract has its type and shape (a corrupt file is refused at open, by name)."""
    import h5py

    def kind(ds: Any) -> str:
        if h5py.check_string_dtype(ds.dtype) is not None or ds.dtype.kind in "SUO":
            return "s"
        return {"f": "f", "i": "i", "u": "i", "b": "b"}.get(ds.dtype.kind, "?")

    n = f["contact/name"].shape[0] if f["contact/name"].ndim == 1 else -1
    N = f["joint/name"].shape[0] if f["joint/name"].ndim == 1 else -1
    sizes = {"n": n, "N": N, "2N": 2 * N}
    for name, (want, row, timed) in _LAYOUT.items():
        if name not in f:
            continue
        ds = f[name]
        got = ds.shape[1:] if timed else ds.shape
        ok_row = len(got) == len(row) and all(
            sym == "*" or (sym == "m" and g in (3, 4)) or sizes.get(sym) == g for sym, g in zip(row, got, strict=False)
        )
        if kind(ds) != want or not ok_row or (timed and ds.ndim == 0):
            shape = ", ".join(["T", *row] if timed else row)
            what = {"s": "strings", "f": "numbers", "i": "integers", "b": "booleans"}[want]
            raise ResultsFileError(
                f"{where}: corrupt: {name} has shape {list(ds.shape)} and type {ds.dtype}; expected {what} of "
                f"shape ({shape}) with n = {n} contacts, N = {N} joints"
            )
    for name in ("joint/tau_lower", "joint/tau_upper"):
        ds = f[name]
        if kind(ds) != "f" or ds.shape[-1:] != (N,) or ds.ndim not in (1, 2):
            raise ResultsFileError(f"{where}: corrupt: {name} has shape {list(ds.shape)} and type {ds.dtype}; "
                                   f"expected numbers of shape (T, {N}) or ({N},)")


def _count_attr(f: Any, name: str, where: str) -> int:
    """A root attribute that must be a non-negative integer (``steps_done``, ``steps_total``)."""
    v = _py(f.attrs[name])
    if isinstance(v, np.ndarray) and v.size == 1:
        v = v.item()
    if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 0:
        raise ResultsFileError(f"{where}: corrupt: {name} = {v!r}, expected an integer >= 0")
    return int(v)


def _h5_dataset() -> type:
    import h5py

    return h5py.Dataset


def _constant_limits(f: Any, name: str) -> bool:
    """Torque limits stored once, (N,), rather than per step."""
    return name in ("joint/tau_lower", "joint/tau_upper") and f[name].ndim == 1


def _is_string(ds: Any) -> bool:
    import h5py

    return h5py.check_string_dtype(ds.dtype) is not None


def _py(v: Any) -> Any:
    if isinstance(v, bytes):
        return v.decode()
    if isinstance(v, np.generic):
        return v.item()
    return v


def open_results(path: str | Path) -> ResultsFile:
    """Open a results file for reading (a context manager). Raises ResultsFileError with a one-line
    message when the file is missing, not HDF5, not a gfocli file or lacks required datasets."""
    return ResultsFile(path)


__all__ = [
    "GEOMETRY_DATASETS", "HANDS", "HAND_DATASET", "PROBLEM_DATASETS", "REQUIRED_DATASETS", "ROOT_ATTRIBUTES",
    "STATIC_DATASETS", "STEP_DATASETS", "TIMING_ATTRIBUTES",
    "ResultsFile", "ResultsWriter", "joint_hands", "load_sharing", "open_results",
]
