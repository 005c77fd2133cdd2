"""The results file's writer: one row per time step, written in blocks (layout: ``docs/results.md``).

The writer keeps completed steps in memory and writes them in blocks; between two flushes it makes no
HDF5 call at all, so a process killed at any moment outside a flush leaves the file exactly as it was at
the last flush: readable, with ``steps_done`` telling how many rows are valid.
"""

from __future__ import annotations

import datetime as _dt
import time as _time
from collections.abc import Iterable, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import __version__
from ..analysis.contact_gap import GapTracker
from ..analysis.drift import DriftTracker
from ..analysis.hands import (
    contact_hand_names,
    hand_rows,
    hands_by_name,
    joint_hand_labels,
)
from ..analysis.margins import MARGIN_STATUS
from ..exceptions import ResultsFileError
from ..model.contacts import ContactSet
from ..model.geometry import StepGeometry
from ..model.problem import GraspProblem, Weights
from ..model.solve_result import SolveResult, Status
from ..text import one_line
from ..units import checked_joint_types
from .chunks import CHUNK_BYTES, GZIP_LEVEL, Block, deflate, probe_space, reserve, trim
from .layout import (
    CONTENTS_ATTRIBUTE,
    DATASETS,
    HAND_DATASET,
    LAYOUT_VERSION,
    STATIC_UNITS,
    TIMING_ATTRIBUTES,
    WEIGHT_NAMES,
    Spec,
    coordinates,
    gap_specs,
    margin_specs,
    step_specs,
)
from .lock import OutputLock, check_output, create_hdf5
from .margins_file import fill_rows, margins_file_specs
from .scales import attach_dimension_scales, attr_strings, fixed_strings, small_dataset
from .step_rows import RowContext, StepRows, fill_run_rows
from .validate import seal

Array = NDArray[np.float64]

# The file is written in HDF5's single-writer/multiple-reader (SWMR) mode from the first step on: SWMR
# orders the metadata writes so that the file on disk is consistent at every moment (a concurrent reader,
# or the reader after a kill -9, sees the state of the last flush) and it never reuses the space of a chunk
# that the on-disk metadata may still point to. Without it, a kill during a flush was seen to leave chunk
# addresses past the end of the file. SWMR needs the 1.10 file format.
_LIBVER = "latest"


def _utc_now() -> str:
    return _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


#: a step as :meth:`ResultsWriter.write_step` keeps it until its block is filled: time, problem, result,
#: geometry, drift
_Step = tuple[float, GraspProblem, SolveResult | None, StepGeometry | None, Array | None, dict[str, Any] | None]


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
        gap_tracker: also store each step's ``contact/gap`` and ``contact/normal_angle`` (``GAP_DATASETS``),
            computed from G a block at a time (:meth:`GapTracker.update_block`), where the object has a shape.
        margins: also store each step's exact feasibility margins (``MARGIN_DATASETS``): :meth:`write_step`
            then needs its ``margins`` (:func:`gfocli.analysis.margins.margin_rows`).
        forces: False writes a margins file (:mod:`gfocli.results.margins_file`, ``gfo check feasibility
            -o``): per step only ``time`` and the margins (and, with ``store_problem``, the problem data),
            no forces; ``margins`` is implied, :meth:`write_step` takes ``result=None``, and the world
            geometry is not stored. Root attribute ``contents``: ``"margins"`` (else ``"forces"``).
        friction_reserve: each contact's reserve s (n,) when ``contacts`` are the design cones (``mu / s``):
            the file stores the true ``mu`` and ``mu_t`` (``true_friction``: (mu, mu_t), as given) and s,
            so that friction use is reported against the true cones. None: no reserve (s = 1).
        joint_types, robot_joint_types: the type (revolute, continuous, prismatic) of each actuated joint
            and of each of ``robot_joint_names``, stored as ``joint/type`` and ``robot/joint_type``; they
            give the datasets' units (:mod:`gfocli.units`: N and m for a prismatic joint). Not given: not
            stored, and every joint's units are N m and rad.

    Use it as a context manager: leaving the block normally closes the file as complete (when every step
    was written); leaving it by an exception (KeyboardInterrupt from SIGINT, the ``SystemExit`` or
    KeyboardInterrupt an application's SIGTERM handler raises) closes it as partial with every completed
    step. The writer installs no signal handler: turning SIGTERM into an exception is the application's
    choice (``gfo run`` does). A process killed outright (SIGKILL, or SIGTERM without a handler) leaves
    the steps of the last flush.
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
        gap_tracker: GapTracker | None = None,
        margins: bool = False,
        friction_reserve: Iterable[float] | None = None,
        true_friction: tuple[Iterable[float], Iterable[float]] | None = None,
        joint_types: Sequence[str] | None = None,
        robot_joint_types: Sequence[str] | None = None,
        forces: bool = True,
    ):
        import h5py

        if steps_total < 0:
            raise ValueError(f"steps_total must be >= 0, got {steps_total}")
        if flush_every_steps < 1:
            raise ValueError(f"flush_every_steps must be >= 1, got {flush_every_steps}")
        self.path = Path(path)
        self.contacts = contacts
        self.forces = bool(forces)
        self.margins = bool(margins) or not self.forces
        self._gap_tracker = gap_tracker if self.forces else None
        n = contacts.n
        self._reserve = np.ones(n) if friction_reserve is None else np.asarray(tuple(friction_reserve), float)
        if true_friction is None:
            true_friction = (contacts.mu * self._reserve, contacts.mu_t * self._reserve)
        self._mu, self._mu_t = (np.asarray(tuple(a), dtype=np.float64) for a in true_friction)
        if not (self._reserve.shape == self._mu.shape == self._mu_t.shape == (n,)):
            raise ValueError(f"friction_reserve and true_friction need one value per contact ({n})")
        self.joint_names = tuple(joint_names)
        self.steps_total = int(steps_total)
        self.store_problem = bool(store_problem)
        self.flush_every_steps = int(flush_every_steps)
        self.flush_every_seconds = float(flush_every_seconds)
        self.robot_joint_names = (
            tuple(robot_joint_names) if robot_joint_names is not None and self.store_problem and self.forces
            else None
        )
        self._scenario_path = None if scenario_path is None else str(Path(scenario_path).resolve())
        self.joint_types = checked_joint_types(joint_types, len(self.joint_names), "joint_types")
        self.robot_joint_types = (
            None if self.robot_joint_names is None
            else checked_joint_types(robot_joint_types, len(self.robot_joint_names), "robot_joint_types")
        )

        n, nm, N = contacts.n, contacts.nm, len(self.joint_names)
        self._m = int(contacts.m.max()) if n else 3
        self.hands = contact_hand_names(contacts)
        self._specs = self._make_specs(n, nm, N)
        # where each entry of c goes in a (n, m_max) row: PCWF contacts leave their 4th slot at 0
        self._wrench_index = np.concatenate(
            [i * self._m + np.arange(int(mi)) for i, mi in enumerate(contacts.m)]
        ).astype(np.int64) if n else np.zeros(0, dtype=np.int64)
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
        if self.forces:  # only the real entries of each contact are ever written: PCWF padding stays 0
            self._buf["contact/wrench"][:] = 0.0
        self._steps: list[_Step] = []
        self._pieces: list[StepRows] = []  # blocks of rows (write_block) before the steps of _steps
        self._row_context = RowContext(
            contacts=contacts, wrench_index=self._wrench_index, hand_rows=self._hand_rows, by_name=self._by_name,
            store_problem=self.store_problem, store_geometry=self.robot_joint_names is not None,
            store_margins=self.margins, drift_tracker=drift_tracker, gap_tracker=self._gap_tracker,
        )
        self._c_shape = (nm,)
        self._count = 0  # steps received
        self._submitted = 0  # steps handed to a flush block (the buffer holds steps _submitted.._count-1)
        self._flushed = 0  # steps on disk
        self._pending: Block | None = None  # a block being deflated, not yet on disk
        self._open_chunks: dict[str, tuple[int, NDArray[Any]]] = {}  # compressed chunks partly filled
        self._executor: Any = None
        self._closed = False
        self._last_flush = _time.monotonic()

        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise ResultsFileError(f"{self.path}: cannot create its folder: {err.strerror or err}") from err
        self._lock = OutputLock(self.path)  # held until close
        try:
            self.replaced = self._check_target(inputs)
            probe_space(self.path, (1 << 16) + 2048 * len(self._specs), existed=self.replaced)
            self._file = create_hdf5(h5py, self.path, libver=_LIBVER, rdcc_nbytes=64 << 20)
        except OSError as err:
            self._lock.release()
            raise ResultsFileError(f"{self.path}: cannot create results file: {one_line(err)}") from err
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
                raise ResultsFileError(f"{self.path}: cannot create results file: {one_line(err)}") from err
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
        f.attrs["layout_version"] = np.int64(LAYOUT_VERSION)
        f.attrs["scenario_yaml"] = scenario_text
        f.attrs["created_utc"] = _utc_now()
        f.attrs["solver"] = solver_name
        f.attrs["steps_total"] = np.int64(self.steps_total)
        f.attrs["steps_done"] = np.int64(0)
        f.attrs["complete"] = False
        f.attrs["store_problem"] = self.store_problem
        f.attrs["store_geometry"] = self.robot_joint_names is not None
        f.attrs[CONTENTS_ATTRIBUTE] = "forces" if self.forces else "margins"
        for name in TIMING_ATTRIBUTES:  # created now: SWMR lets a run only modify them later
            f.attrs[name] = np.float64(np.nan)
        if self._scenario_path is not None:
            f.attrs["scenario_path"] = self._scenario_path
        self._static("contact/name", fixed_strings(contacts.names))
        self._static("contact/hand", fixed_strings(contacts.hands))
        self._static("contact/model", fixed_strings(contacts.models))
        self._static("contact/mu", self._mu)  # the true coefficients: friction use is reported against them
        self._static("contact/mu_t", np.where(np.asarray(contacts.models) == "sfc", self._mu_t, 1.0))
        self._static("contact/friction_reserve", self._reserve)
        self._static("joint/name", fixed_strings(self.joint_names))
        if self.joint_types is not None:
            self._static("joint/type", fixed_strings(self.joint_types))
        if self.robot_joint_names is not None:
            self._static("robot/joint_name", fixed_strings(self.robot_joint_names))
            if self.robot_joint_types is not None:
                self._static("robot/joint_type", fixed_strings(self.robot_joint_types))
        self._static(HAND_DATASET, fixed_strings(self.hands))
        # fixed-length strings: rewritten during the run, in place; long enough for every hand at once
        self._hand_label_bytes = max(5, len("+".join(self.hands).encode()))
        self._hand_dtype = hand_dtype = h5py.string_dtype("utf-8", self._hand_label_bytes)
        self._static("joint/hand", np.array([b""] * N, dtype=hand_dtype))
        for name, s in self._specs.items():
            # one chunk per block of steps, so that a chunk is written once in a run flushed by steps
            chunk_rows = max(1, min(self._block_steps, CHUNK_BYTES // max(1, int(np.prod(s.row)) * 8)))
            ds = f.create_dataset(
                name, shape=(self.steps_total, *s.row), maxshape=(None, *s.row), dtype=s.dtype,
                chunks=(chunk_rows, *s.row), fillvalue=s.fill, fletcher32=True,
                **({"compression": "gzip", "compression_opts": GZIP_LEVEL, "shuffle": s.shuffle}
                   if s.compress else {}),
            )
            ds.attrs["units"] = s.units
            if s.description:
                ds.attrs["description"] = s.description
            if s.units_by is not None:
                ds.attrs[f"units_by_{s.units_by[0]}"] = attr_strings(list(s.units_by[1]))
            self._datasets[name] = ds
        if self.forces:
            st = f["solver/status"]
            codes = Status.codes()
            st.attrs["names"] = attr_strings(list(codes))
            st.attrs["codes"] = np.array(list(codes.values()), dtype=np.int32)
            for name in ("hand/torque_margin_share", "hand/load_share", "hand/wrench"):
                f[name].attrs["hands"] = attr_strings(list(self.hands))
        for name in ("margin/force_status", "margin/torque_status") if self.margins else ():
            f[name].attrs["names"] = attr_strings(list(MARGIN_STATUS))
            f[name].attrs["codes"] = np.arange(len(MARGIN_STATUS), dtype=np.int32)
        # weights: known at the first step; stored at their full sizes, so that they are written in place
        self._weight_shapes = {"w_pf": (n,), "w_pt": (2 * N,), "w_bF": (n,), "w_bT": (N,)} if "problem" in f else {}
        for name, shape in self._weight_shapes.items():
            f["problem"].attrs[name] = np.full(shape, np.nan)
        if "problem" in f:
            f["problem"].attrs["weights_constant"] = True
        self._dimension_scales()
        seal(f)  # the checksums of the text attributes and dimension names (gfocli.results.validate)
        # From here on only data and fixed-size attribute values are written (what SWMR allows).
        f.swmr_mode = True
        f.flush()

    # -- layout --------------------------------------------------------------------------------------
    def _make_specs(self, n: int, nm: int, N: int) -> dict[str, Spec]:
        """The per-step datasets (:func:`gfocli.results.layout.step_specs`); a subclass may add some."""
        if not self.forces:
            return margins_file_specs(self.contacts, self._m, N, len(self.hands), store_problem=self.store_problem,
                                      joint_types=self.joint_types)
        nq = len(self.robot_joint_names) if self.robot_joint_names is not None else None
        specs = step_specs(self.contacts, self._m, N, len(self.hands), store_problem=self.store_problem, nq=nq,
                           joint_types=self.joint_types, robot_joint_types=self.robot_joint_types)
        specs |= gap_specs(n) if self._gap_tracker is not None else {}
        return specs | margin_specs(n, N) if self.margins else specs

    def _static(self, name: str, data: NDArray[Any]) -> None:
        """A dataset without time axis, with its units and description of the layout; a 1-D one runs along
        the layout's dimension (``contact/mu`` along ``contact``), else along its group's."""
        ds = small_dataset(self._file, name, data)
        units, description = STATIC_UNITS[name]
        ds.attrs["units"] = units
        ds.attrs["description"] = description
        group = name.rpartition("/")[0]
        if ds.ndim == 1 and group:
            self._static_dims[name] = DATASETS[name].dims if name in DATASETS else (group,)

    def _coordinates(self) -> dict[str, tuple[NDArray[Any], str, str]]:
        """Values, units and description of each named dimension's coordinate."""
        labels = coordinates(self.contacts, self.joint_names, self.hands, self._m, self.robot_joint_names)
        return {dim: (fixed_strings(values), units, description)
                for dim, (values, units, description) in labels.items()}

    def _dimension_scales(self) -> None:
        """HDF5 dimension scales on every axis of every dataset (:func:`.scales.attach_dimension_scales`)."""
        self._time_copies = attach_dimension_scales(
            self._file, self._coordinates(), self._static_dims, self._specs, self.steps_total
        )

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
        self, k: int, time: float, problem: GraspProblem, result: SolveResult | None,
        geometry: StepGeometry | None = None, drift: Array | None = None, margins: dict[str, Any] | None = None,
    ) -> None:
        """Record step ``k`` (steps come in order 0, 1, ...) at ``time`` [s], with its world ``geometry``
        when the file stores it (``robot_joint_names`` given); ``drift``: the contacts' drift on the
        object (n, 2) [m, rad] (:mod:`gfocli.analysis.drift`); when not given, the ``drift_tracker``'s (computed
        from G), else NaN. A margins file (``forces=False``) takes ``result=None`` and the step's ``margins``.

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
        if self.margins and margins is None:
            raise ValueError(f"{self.path}: step {k}: this file stores the margins; pass margins=")
        if not self.forces:
            result = None
        elif result is None:
            raise ValueError(f"{self.path}: step {k}: this file stores the forces; pass the solve result")
        elif result.c.shape != self._c_shape:
            raise ValueError(f"{self.path}: step {k}: wrenches of shape {result.c.shape}, expected {self._c_shape}")
        self._steps.append((time, problem, result, geometry, drift, margins))
        self._note_weights(problem.weights)
        self._count += 1
        self._maybe_submit()

    def write_block(self, k: int, rows: StepRows, weights: Weights) -> None:
        """Record steps ``k, k + 1, ...`` (in order, after the steps written before) as stacked ``rows``
        (:class:`~gfocli.results.step_rows.StepRows`, with the geometry and the margins when the file stores
        them), all of ``weights``: what :meth:`write_step` of each step would record. The arrays are kept
        as they are until the block is handed over (they must not change afterwards). Not for a margins
        file (``forces=False``)."""
        if self._closed:
            raise ValueError(f"{self.path}: results file is closed")
        B = rows.steps
        if k != self._count:
            raise ValueError(f"steps must be written in order: expected step {self._count}, got {k}")
        if k + B > self.steps_total:
            raise ValueError(f"steps {k}..{k + B - 1} go beyond steps_total = {self.steps_total}")
        if not self.forces:
            raise ValueError(f"{self.path}: a margins file takes its steps by write_step")
        if self.robot_joint_names is not None and rows.geometry is None:
            raise ValueError(f"{self.path}: steps {k}..{k + B - 1}: this file stores the geometry; the rows have none")
        if self.margins and rows.margins is None:
            raise ValueError(f"{self.path}: steps {k}..{k + B - 1}: this file stores the margins; the rows have none")
        if rows.c.shape != (B, *self._c_shape):
            raise ValueError(f"{self.path}: steps {k}..{k + B - 1}: wrenches of shape {rows.c.shape}, expected "
                             f"{(B, *self._c_shape)}")
        self._note_weights(weights)
        done = 0
        while done < B:  # the buffer holds a flush block's steps: the rows go in as they fit
            if self._steps:  # steps written one by one before: rows in order
                self._pieces.append(StepRows.of_steps(self._steps))
                self._steps = []
            take = min(B - done, self._block_steps - (self._count - self._submitted))
            self._pieces.append(rows[done : done + take] if take < B else rows)
            self._count += take
            done += take
            self._maybe_submit()

    def _note_weights(self, weights: Weights) -> None:
        """The first step's weights are stored; later ones only tell whether they stayed the same."""
        if not self._weight_shapes:
            pass  # a margins file without the problem data: no weights
        elif self._weights is None:
            self._store_weights(weights)
        elif self._weights_constant and weights is not self._weights:
            self._weights_constant = _same_weights(weights, self._weights)

    def _maybe_submit(self) -> None:
        """Hand the buffered steps over when a block is full or due; write the block before when due."""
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
        pieces, self._pieces = self._pieces, []
        try:
            at = 0
            for rows in pieces:  # blocks of rows first: steps written one by one come after them
                self._fill_block(rows, at)
                at += rows.steps
            if steps:
                if at:
                    self._fill_block(StepRows.of_steps(steps), at)
                else:
                    self._fill_rows(steps)
        except BaseException:
            self._count = self._submitted
            raise

    def _fill_rows(self, steps: list[_Step]) -> None:
        b = self._buf
        if not self.forces:
            self._joint_hands |= fill_rows(b, steps, store_problem=self.store_problem, hand_rows=self._hand_rows,
                                           by_name=self._by_name)
            return
        self._fill_block(StepRows.of_steps(steps), 0)

    def _fill_block(self, rows: StepRows, at: int) -> None:
        """Put ``rows`` into the buffers at row ``at`` (:func:`.step_rows.fill_run_rows`)."""
        self._joint_hands |= fill_run_rows(self._buf, at, rows, self._row_context)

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
        block = Block(a, z, self._last_flush, self._joint_hands.copy(), self._weights_constant)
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
                deflate, [(c, self._specs[name].shuffle) for name, _, c in block.chunks], GZIP_LEVEL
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

    def _reserve_space(self, block: Block, deflated: list[bytes]) -> None:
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
        reserve(self.path, int(self._file.id.get_filesize()), need)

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
                trim(self.path)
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
                trim(self.path)
            finally:
                self._lock.release()

    # -- context manager -----------------------------------------------------------------------------
    def __enter__(self) -> ResultsWriter:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close(complete=exc_type is None)


def _same_weights(a: Weights, b: Weights) -> bool:
    for k in WEIGHT_NAMES:
        x, y = getattr(a, k), getattr(b, k)
        if x is y or (isinstance(x, float) and isinstance(y, float) and x == y):
            continue
        if not np.array_equal(np.asarray(x), np.asarray(y)):
            return False
    return True


