"""The results file's reader: :func:`open_results` and :class:`ResultsFile` (layout: ``docs/results.md``).

A file is checked when it is opened (:mod:`gfocli.results.validate`); per-step arrays are truncated to
``steps_done``.
"""

from __future__ import annotations

from collections.abc import Iterable
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..analysis.hands import hands_by_name, masks_from_labels
from ..exceptions import GfoError, ResultsFileError
from ..model.contacts import ContactSet
from ..model.problem import GraspProblem, Weights
from ..model.solve_result import Limiting
from ..text import one_line
from ..units import JOINT_TYPES, effort_unit, joint_types_or_default
from .layout import GEOMETRY_DATASETS, HAND_DATASET, PROBLEM_DATASETS, STEP_DATASETS, WEIGHT_NAMES
from .probe import hdf5_problem, open_read
from .tables import LabelledData
from .validate import check_file, constant_limits, dataset_paths, dims_of, file_contents, py_value, read_data

Array = NDArray[np.float64]


class ResultsFile(LabelledData):
    """A results file opened for reading; per-step arrays are truncated to ``steps_done``.

    Open it with :func:`open_results`. Arrays are read on first access and cached; the problem data
    (G, J, ...) are read one step at a time by :meth:`problem`. The labelled views ``to_xarray()`` and
    ``to_dataframe()`` come from :class:`gfocli.results.tables.LabelledData`.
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
        #: whether the file had to be opened as a SWMR reader: its writer is running, or was killed (the
        #: file keeps HDF5's "open for write" flag; docs/results.md, "Opening a killed run's file")
        self.opened_swmr = False
        try:
            self._file, self.opened_swmr = open_read(h5py, self.path)
        except (OSError, RuntimeError, ValueError) as err:
            raise ResultsFileError(f"{where}: not an HDF5 file or unreadable ({one_line(err)})") from err
        try:
            check_file(self._file, where)
        except (RuntimeError, OSError, ValueError, KeyError, TypeError) as err:  # HDF5 cannot follow the file
            self._file.close()
            raise ResultsFileError(f"{where}: corrupt: HDF5 cannot read it ({one_line(err)})") from err
        except BaseException:
            self._file.close()
            raise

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
        return {k: py_value(v) for k, v in self._file.attrs.items()}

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

    @cached_property
    def contents(self) -> str:
        """What the file holds: ``forces`` (a run's file) or ``margins`` (a margins file, ``gfo check
        feasibility -o``: each step's margins, no forces)."""
        return file_contents(self._file, str(self.path))

    @property
    def has_forces(self) -> bool:
        """Whether the file holds a run's forces, torques and solver data (not a margins file)."""
        return self.contents == "forces"

    def _need(self, name: str) -> None:
        """A dataset a reader needs: a one-line ResultsFileError when it is not there (a margins file's
        forces, any other)."""
        if name in self._file:
            return
        if not self.has_forces:
            raise ResultsFileError(f"{self.path}: holds margins only (gfo check feasibility -o): no {name}")
        raise ResultsFileError(f"{self.path}: no dataset {name!r}")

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
        """The scenario file the run read (absolute), or ``""`` (a file written without one)."""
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
    def read(self, name: str) -> NDArray[Any]:
        """Any dataset by its path; per-step datasets truncated to ``steps_done``."""
        self._need(name)
        ds = self._file[name]
        where = str(self.path)
        if ds.dtype.kind == "O" or _is_string(ds):
            return np.array(read_data(self._file, name, where, "str"), dtype=object)
        if self.is_per_step(name):
            return read_data(self._file, name, where, slice(0, self.steps_done))
        return read_data(self._file, name, where, ())

    def read_rows(self, name: str, start: int, stop: int) -> NDArray[Any]:
        """Rows ``start:stop`` of a per-step dataset (within ``steps_done``): a block of a long run read
        without the rest (``gfo export`` streams its table so)."""
        stop = min(stop, self.steps_done)
        if self._file[name].dtype.kind == "O" or _is_string(self._file[name]):
            return np.array(self.read(name)[start:stop], dtype=object)
        return read_data(self._file, name, str(self.path), slice(start, stop))

    def unreadable(self, skip: Iterable[str] = (), block_rows: int = 8192) -> list[str]:
        """Every dataset but ``skip`` read through once (per-step ones ``block_rows`` rows at a time, so
        memory stays bounded): one line per dataset that cannot be read (a chunk failing its checksum, a
        corrupt header), as :meth:`read` would raise it; ``[]`` for a sound file. Datasets this object
        has already read and kept are not read again. About 1 s for a 10,001-step n = 10 run with its
        problem stored (127 MB inflated)."""
        done = set(self.__dict__.get("_arrays", {})) | set(skip)
        problems: list[str] = []
        for name in self.dataset_names():
            if name in done:
                continue
            try:
                if self.is_per_step(name) and not _is_string(self._file[name]):
                    for start in range(0, max(self.steps_done, 1), block_rows):
                        self.read_rows(name, start, start + block_rows)
                else:
                    self.read(name)
            except ResultsFileError as err:
                problems.append(str(err))
            except (OSError, RuntimeError, KeyError, ValueError, TypeError) as err:  # the header itself
                problems.append(f"{self.path}: corrupt: cannot read {name} ({one_line(err)})")
        return problems

    def shape(self, name: str) -> tuple[int, ...]:
        """A dataset's shape as :meth:`read` returns it (per-step datasets: ``steps_done`` rows), not read."""
        shape = tuple(self._file[name].shape)
        return (self.steps_done, *shape[1:]) if self.is_per_step(name) else shape

    def units(self, name: str) -> str:
        return str(py_value(self._file[name].attrs.get("units", "")))

    def dataset_attrs(self, name: str) -> dict[str, Any]:
        """A dataset's attributes as stored (``units``, ``description``, the dimension-scale attributes...)."""
        return dict(self._file[name].attrs.items())

    def dataset_names(self) -> list[str]:
        """Every dataset of the file by path (``joint/torque``), coordinates included, in file order."""
        if "_names" not in self.__dict__:
            self.__dict__["_names"] = list(dataset_paths(self._file))
        return list(self.__dict__["_names"])

    def is_per_step(self, name: str) -> bool:
        """Whether dataset ``name`` has one row per time step (its first axis is a ``time`` dimension)."""
        if constant_limits(self._file, name):
            return False
        if name in STEP_DATASETS or name in PROBLEM_DATASETS or name in GEOMETRY_DATASETS:
            return True
        ds = self._file[name]
        return ds.ndim >= 1 and self.dims(name)[0] == "time"

    def dims(self, name: str) -> tuple[str, ...]:
        """Dimension names of a dataset, from its HDF5 dimension scales (a coordinate's is its own name).
        Every axis of a results file has one: a dataset without raises ResultsFileError."""
        cache = self.__dict__.setdefault("_dims", {})
        if name not in cache:
            cache[name] = tuple(d for d, _ in dims_of(self._file, name, str(self.path)))
        return cache[name]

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

    @property
    def friction_reserve(self) -> Array:
        """Each contact's friction reserve s (n,): the forces were optimised inside the cones of ``mu / s``;
        ``mu`` and the friction use are the true ones. Ones for a file that has none."""
        if "contact/friction_reserve" not in self._file:
            return np.ones(len(self.contact_names))
        return self._cached("contact/friction_reserve")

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

    @cached_property
    def joint_types(self) -> tuple[str, ...]:
        """Type of each joint (revolute, continuous, prismatic) from ``joint/type``; revolute for every joint
        in a file written without it (:mod:`gfocli.units`)."""
        N = len(self.joint_names)
        if "joint/type" not in self._file:
            return joint_types_or_default(None, N)
        types = tuple(str(t) for t in self.read("joint/type"))
        if len(types) != N or any(t not in JOINT_TYPES for t in types):
            raise ResultsFileError(
                f"{self.path}: joint/type: expected {N} of {', '.join(JOINT_TYPES)}, got {list(types)[:4]}"
            )
        return types

    @property
    def effort_units(self) -> tuple[str, ...]:
        """The unit of each joint's torque, limits and residuals: ``N m``, or ``N`` for a prismatic joint."""
        return tuple(effort_unit(t) for t in self.joint_types)

    @property
    def joint_hands(self) -> tuple[str, ...]:
        """Hand of each joint as stored: a hand name, several joined by ``+`` or ``""`` (see
        ``docs/results.md``)."""
        return tuple(self._cached("joint/hand"))

    @cached_property
    def hands(self) -> tuple[str, ...]:
        """The hands, in the column order of :attr:`load_share`, :attr:`hand_wrench`, :attr:`torque_margin_share`."""
        return tuple(str(h) for h in self.read(HAND_DATASET))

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
        """Contact drift on the object since step 0 (T, n, 2): position [m], normal [rad]; NaN where it was
        not computed."""
        return self._cached("contact/drift")

    @property
    def has_gap(self) -> bool:
        """The file stores the contacts' geometry against the object's shape (``contact/gap``,
        ``contact/normal_angle``: a run whose object has a ``shape``)."""
        return "contact/gap" in self._file

    def _gap(self, name: str) -> Array:
        if not self.has_gap:
            raise ResultsFileError(f"{self.path}: no {name} stored (the scenario's object has no shape)")
        return self._cached(name)

    @property
    def gap(self) -> Array:
        """Signed distance of each contact point to the object's surface (T, n) [m], < 0 inside."""
        return self._gap("contact/gap")

    @property
    def normal_angle(self) -> Array:
        """Angle between each contact's normal and the surface's inward normal there (T, n) [rad]."""
        return self._gap("contact/normal_angle")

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
        self._need(name)
        a = self._file[name]
        if a.ndim == 1:
            return np.broadcast_to(read_data(self._file, name, str(self.path)), (self.steps_done, a.shape[0]))
        return self._cached(name)

    @property
    def binding_contacts(self) -> NDArray[np.bool_]:
        """(T, n): the contacts whose cone binds each step's feasibility margin (infeasible steps)."""
        return self._cached("contact/binding")

    @property
    def binding_constraints(self) -> NDArray[np.bool_]:
        """(T, 2N): the torque constraints [lower; upper] that bind each step's margin (infeasible steps)."""
        return self._cached("joint/binding")

    @property
    def has_margins(self) -> bool:
        """The file stores each step's exact margins (``gfo run --margins``, ``gfo check feasibility -o``)."""
        return "margin/force" in self._file

    def _margin(self, name: str) -> Array:
        if not self.has_margins:
            raise ResultsFileError(f"{self.path}: no margins stored (run with gfo run --margins, or write them "
                                   "with gfo check feasibility -o)")
        return self._cached(name)

    @property
    def force_margin(self) -> Array:
        """Each step's force margin [N] (T,), as ``gfo check feasibility``: inf unbounded, NaN none."""
        return self._margin("margin/force")

    @property
    def torque_margin(self) -> Array:
        """Each step's torque margin [-] (T,): the fraction of each torque limit that can be kept."""
        return self._margin("margin/torque")

    def margin_status(self, which: str) -> tuple[str, ...]:
        """Each step's status of the ``force`` or ``torque`` margin (``solved``, ``unbounded``, ...)."""
        from ..analysis.margins import MARGIN_STATUS

        codes = self._margin(f"margin/{which}_status")
        return tuple(MARGIN_STATUS[c] if 0 <= c < len(MARGIN_STATUS) else "unknown" for c in codes.tolist())

    def margin_binding(self, k: int, which: str) -> str:
        """What binds step k's ``force`` or ``torque`` margin, named as :meth:`binding`."""
        lim = Limiting(tuple(int(i) for i in np.flatnonzero(self._margin(f"margin/{which}_binding_contact")[k])),
                       tuple(int(j) for j in np.flatnonzero(self._margin(f"margin/{which}_binding_joint")[k])))
        return lim.describe(self.contact_names, self.joint_names, len(self.joint_names))

    def binding(self, k: int) -> str:
        """What binds step k, named (``contact h1_index, joint j0 (lower limit)``; ``nothing``)."""
        lim = Limiting(tuple(int(i) for i in np.flatnonzero(self.binding_contacts[k])),
                       tuple(int(j) for j in np.flatnonzero(self.binding_constraints[k])))
        return lim.describe(self.contact_names, self.joint_names, len(self.joint_names))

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
        self._need("solver/status")
        ds = self._file["solver/status"]
        names = [str(py_value(x)) for x in ds.attrs["names"]]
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
    def torque_margin_share(self) -> Array:
        """The paper's load-sharing coefficients (35), each hand's share of the torque margin (T, M) [-],
        columns as :attr:`hands`."""
        return self._cached("hand/torque_margin_share")

    @property
    def hand_wrench(self) -> Array:
        """The wrench each hand applies to the object, ``G_h c_h`` (T, M, 6) [N, N m], world frame."""
        return self._cached("hand/wrench")

    @property
    def load_share(self) -> Array:
        """The share of the load each hand carries (T, M) [-] (sums to 1 over the hands)."""
        return self._cached("hand/load_share")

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
        f, where = self._file, str(self.path)

        def row(name: str) -> Any:
            return read_data(f, name, where, () if constant_limits(f, name) else k)

        try:
            return GraspProblem(
                contacts=self.contacts,
                G=row("problem/grasp_matrix"),
                J=row("problem/jacobian"),
                h_e=row("problem/wrench"),
                tau_e=row("problem/tau_external"),
                tau_L=row("joint/tau_lower"),
                tau_H=row("joint/tau_upper"),
                weights=self.weights,
                active=row("problem/active"),
                joint_names=self.joint_names,
            )
        except GfoError as err:
            raise ResultsFileError(f"{self.path}: step {k}: stored problem is invalid: {err}") from err


def _is_string(ds: Any) -> bool:
    import h5py

    return h5py.check_string_dtype(ds.dtype) is not None


def open_results(path: str | Path) -> ResultsFile:
    """Open a results file for reading (a context manager). Raises ResultsFileError with a one-line
    message when the file is missing, not HDF5, not a gfocli file of a layout this gfocli reads or lacks
    required datasets."""
    return ResultsFile(path)


__all__ = ["ResultsFile", "open_results"]
