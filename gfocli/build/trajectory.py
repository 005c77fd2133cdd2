"""Joint trajectories by joint name, from CSV or HDF5, with velocities and accelerations.

A trajectory is sampled at strictly increasing times. Velocities and accelerations come from the file
(CSV columns ``qd:<joint>`` / ``qdd:<joint>``, HDF5 datasets ``qd`` / ``qdd``) or, where absent, from a
smooth differentiation of the positions (:func:`differentiate`):

- ``spline`` (default): a not-a-knot cubic spline through the samples, differentiated analytically.
  Exact for cubic motions, C2, works with non-uniform times; it interpolates, so it does not smooth noise.
- ``savgol``: Savitzky-Golay filter (local least-squares polynomial of ``order`` over ``window``
  samples) with its analytic derivatives; needs uniform times; smooths noisy data.

Errors are :class:`~gfocli.exceptions.ScenarioError` naming the trajectory file, the column or dataset
and the CSV line.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ..exceptions import ScenarioError
from ..model.rotations import continuous_quaternions
from ..text import did_you_mean
from .interp import DIFF_METHODS, CubicSpline, differentiate, linear  # noqa: F401 -- DIFF_METHODS: what scenarios may name

Array = NDArray[np.float64]

#: object pose columns a CSV trajectory may carry (world frame; quaternion xyzw)
POSITION_COLUMNS = ("object_x", "object_y", "object_z")
QUATERNION_COLUMNS = ("object_qx", "object_qy", "object_qz", "object_qw")
#: largest magnitude of any number read from a scenario or its files: beyond it products overflow (and
#: no SI quantity of a grasp is that large)
MAX_MAGNITUDE = 1e12
#: most time steps a trajectory may have (checked before anything is allocated): 2e6 steps is more than
#: half an hour at 1 kHz
MAX_STEPS = 2_000_000


@dataclass(frozen=True)
class Trajectory:
    """A sampled joint trajectory, columns in ``joint_names`` order.

    Args:
        path: the file it came from ("" when generated).
        times: (T,) [s], finite and strictly increasing.
        joint_names: names of the columns of q.
        q: positions (T, n) [rad or m]; qd, qdd: velocities and accelerations, or None (not in the file).
        object_position: object frame origin in the world (T, 3) [m], or None.
        object_quaternion: object frame orientation in the world (T, 4), xyzw, or None.
    """

    path: str
    times: Array
    joint_names: tuple[str, ...]
    q: Array
    qd: Array | None = None
    qdd: Array | None = None
    object_position: Array | None = None
    object_quaternion: Array | None = None

    @property
    def T(self) -> int:
        return int(self.times.size)

    @property
    def has_object_pose(self) -> bool:
        return self.object_position is not None and self.object_quaternion is not None

    def with_derivatives(self, method: str = "spline", window: int = 9, order: int = 3) -> Trajectory:
        """The trajectory with qd and qdd filled in where the file had none."""
        qd, qdd = self.qd, self.qdd
        if qd is None:
            _, qd, d2 = differentiate(self.times, self.q, method, window, order)
            if qdd is None:
                qdd = d2
        if qdd is None:
            _, qdd, _ = differentiate(self.times, qd, method, window, order)
        return replace(self, qd=qd, qdd=qdd)

    def resampled(self, times: Array) -> Trajectory:
        """The trajectory at other times inside its range: q and the object pose by a not-a-knot cubic
        spline; velocities and accelerations absent from the file by the same spline's derivatives, those
        given (or computed beforehand, e.g. by :meth:`with_derivatives` with ``savgol``) linearly
        interpolated."""
        times = np.asarray(times, dtype=float)
        if self.T == 1:
            rep = np.zeros(times.size, dtype=int)
            return _take(self, rep, times)
        spline = CubicSpline(self.times, self.q, axis=0)
        q = spline(times)
        if self.qd is not None:
            qd = linear(self.times, self.qd, times)
            qdd = (linear(self.times, self.qdd, times) if self.qdd is not None
                   else CubicSpline(self.times, self.qd, axis=0)(times, 1))
        else:
            qd = spline(times, 1)
            qdd = linear(self.times, self.qdd, times) if self.qdd is not None else spline(times, 2)
        pos = quat = None
        if self.object_position is not None and self.object_quaternion is not None:
            pos = CubicSpline(self.times, self.object_position, axis=0)(times)
            quat = CubicSpline(self.times, continuous_quaternions(self.object_quaternion), axis=0)(times)
            quat /= np.linalg.norm(quat, axis=1, keepdims=True)
        return replace(self, times=times, q=q, qd=qd, qdd=qdd, object_position=pos, object_quaternion=quat)

    def head(self, steps: int) -> Trajectory:
        """The first ``steps`` samples."""
        return _take(self, np.arange(min(steps, self.T)), None)


def _take(traj: Trajectory, idx: NDArray[np.int64], times: Array | None) -> Trajectory:
    def pick(a: Array | None) -> Array | None:
        return None if a is None else a[idx]

    return replace(
        traj,
        times=traj.times[idx] if times is None else times,
        q=traj.q[idx],
        qd=pick(traj.qd),
        qdd=pick(traj.qdd),
        object_position=pick(traj.object_position),
        object_quaternion=pick(traj.object_quaternion),
    )


def check_times(path: str, times: Array, key: str = "t", lines: Sequence[int] | None = None) -> None:
    """Times must be finite and strictly increasing (ScenarioError naming the first bad row)."""
    times = np.asarray(times, dtype=float)
    if times.ndim != 1 or times.size == 0:
        raise ScenarioError(path, key, "needs at least one time sample")
    bad = np.flatnonzero(~np.isfinite(times))
    if bad.size:
        i = int(bad[0])
        raise ScenarioError(path, key, f"time at row {i} is {times[i]}; times must be finite",
                            _line(lines, i))
    steps = np.diff(times)
    bad = np.flatnonzero(steps <= 0)
    if bad.size:
        i = int(bad[0]) + 1
        raise ScenarioError(
            path, key,
            f"times must be strictly increasing: row {i} has t={times[i]:g} after t={times[i - 1]:g}",
            _line(lines, i),
        )


def _line(lines: Sequence[int] | None, i: int) -> int | None:
    return None if lines is None else int(lines[i])


def read_csv(path: str | Path) -> tuple[list[str], Array, list[int]]:
    """A numeric CSV with a header row: (column names, data (R, C), 1-based file line of each row).

    Blank lines and lines starting with ``#`` are skipped.
    """
    p = str(path)
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            raw = [(k + 1, row) for k, row in enumerate(csv.reader(fh))]
    except OSError as err:
        raise ScenarioError(p, "", f"cannot read the file: {err.strerror or err}") from err
    except UnicodeDecodeError as err:
        raise ScenarioError(
            p, "", f"not a UTF-8 text CSV file (byte {err.start}: {err.reason}); binary or UTF-16 data?"
        ) from None
    except csv.Error as err:
        raise ScenarioError(p, "", f"not a text CSV file: {err}") from None
    rows = [(k, r) for k, r in raw if r and any(c.strip() for c in r) and not r[0].lstrip().startswith("#")]
    if not rows:
        raise ScenarioError(p, "", "the CSV file is empty: expected a header row")
    header = [c.strip() for c in rows[0][1]]
    dup = sorted({h for h in header if header.count(h) > 1})
    if dup:
        raise ScenarioError(p, dup[0], "duplicate column", rows[0][0])
    data = np.empty((len(rows) - 1, len(header)))
    lines = []
    for i, (k, r) in enumerate(rows[1:]):
        if len(r) != len(header):
            raise ScenarioError(p, "", f"row has {len(r)} cells, the header has {len(header)}", k)
        for j, cell in enumerate(r):
            try:
                data[i, j] = float(cell)
            except ValueError:
                raise ScenarioError(p, header[j], f"not a number: {cell.strip()[:40]!r}", k) from None
            if abs(data[i, j]) > MAX_MAGNITUDE and np.isfinite(data[i, j]):
                raise ScenarioError(p, header[j], f"{cell.strip()} is out of range: |value| must be <= "
                                    f"{MAX_MAGNITUDE:g}", k)
        lines.append(k)
    if data.shape[0] == 0:
        raise ScenarioError(p, "", "the CSV file has a header but no data rows", rows[0][0])
    return header, data, lines


#: the robot's coupled joints (URDF ``<mimic>``, ``robot.couplings``): dependent joint -> (the independent
#: joint it follows, multiplier [-], offset [rad or m]), ``q_dep = multiplier q_ind + offset``
Couplings = Mapping[str, tuple[str, float, float]]

#: how closely a trajectory's column of a coupled joint must follow its coupling to be ignored quietly
COUPLING_RTOL = COUPLING_ATOL = 1e-4


def _check_coupled(
    path: str, column: str, dep: str, values: Array, master: Array | None, coupling: tuple[str, float, float],
    derivative: bool, lines: Sequence[int] | None,
) -> None:
    """A trajectory's column (key ``column``) for the coupled joint ``dep``: ignored when it follows the
    coupling (``master``, the independent joint's values, None when not given: nothing to check), else
    one error saying so."""
    name, k, offset = coupling
    if master is None:
        return
    expected = k * master + (0.0 if derivative else offset)
    bad = np.flatnonzero(~np.isclose(values, expected, rtol=COUPLING_RTOL, atol=COUPLING_ATOL))
    if bad.size:
        i = int(bad[0])
        rule = f"{dep} = {k:g} {name}" + (f" + {offset:g}" if offset and not derivative else "")
        raise ScenarioError(
            path, column, f"joint {dep!r} is coupled to {name!r} (mimic: {rule}), which the trajectory gives; "
            f"this column disagrees with it ({values[i]:.6g}, the coupling gives {expected[i]:.6g}): drop the "
            "column (a coupled joint's column is ignored when it agrees)", _line(lines, i),
        )


def _missing(path: str, key: str, missing: Sequence[str], line: int | None = None) -> ScenarioError:
    shown = ", ".join(missing[:5]) + (f" and {len(missing) - 5} more" if len(missing) > 5 else "")
    return ScenarioError(path, key, f"no data for robot joint(s) {shown}", line)


def load_csv(path: str | Path, joint_names: Sequence[str], couplings: Couplings | None = None) -> Trajectory:
    """A CSV trajectory: column ``t`` [s], one column per joint of ``joint_names``, optional
    ``qd:<joint>``, ``qdd:<joint>`` and object pose columns (:data:`POSITION_COLUMNS`,
    :data:`QUATERNION_COLUMNS`). A column of a coupled joint (``couplings``) is checked against its
    coupling and ignored."""
    p = str(path)
    header, data, lines = read_csv(path)
    col = {h: j for j, h in enumerate(header)}
    header_line = lines[0] - 1 if lines else None
    if "t" not in col:
        raise ScenarioError(p, "t", "missing time column 't'" + did_you_mean("t", header, cutoff=0.6), header_line)
    known = set(joint_names)
    coupled = dict(couplings or {})
    pose_cols = set(POSITION_COLUMNS + QUATERNION_COLUMNS)
    dependent: list[str] = []  # columns of coupled joints: checked below, then ignored
    for h in header:
        if h == "t" or h in known or h in pose_cols:
            continue
        base = h.split(":", 1)[1] if h.startswith(("qd:", "qdd:")) else None
        if base is not None and base in known:
            continue
        if (base if base is not None else h) in coupled:
            dependent.append(h)
            continue
        target = base if base is not None else h
        hint = did_you_mean(target, list(known) + ([] if base is not None else sorted(pose_cols)), cutoff=0.6)
        raise ScenarioError(p, h, f"column is not a joint of the robot nor an object pose column{hint}",
                            header_line)
    missing = [j for j in joint_names if j not in col]
    if missing:
        raise _missing(p, "columns", missing, header_line)
    times = data[:, col["t"]]
    check_times(p, times, "t", lines)

    def block(names: Sequence[str], key: str) -> Array:
        arr = data[:, [col[n] for n in names]]
        bad = np.argwhere(~np.isfinite(arr))
        if bad.size:
            i, j = (int(x) for x in bad[0])
            raise ScenarioError(p, names[j], f"non-finite value {arr[i, j]} ({key})", lines[i])
        return arr

    q = block(list(joint_names), "position")
    derivs: dict[str, Array | None] = {}
    for prefix in ("qd", "qdd"):
        names = [f"{prefix}:{j}" for j in joint_names]
        present = [n for n in names if n in col]
        if present and len(present) != len(names):
            miss = [n.split(":", 1)[1] for n in names if n not in col]
            raise _missing(p, f"{prefix}: columns", miss, header_line)
        derivs[prefix] = block(names, prefix) if present else None
    index = {j: i for i, j in enumerate(joint_names)}
    for h in dependent:
        prefix, _, dep = h.rpartition(":")
        master_name = coupled[dep][0]
        source = q if not prefix else derivs[prefix]
        master = None if source is None or master_name not in index else source[:, index[master_name]]
        _check_coupled(p, h, dep, block([h], "coupled joint")[:, 0], master, coupled[dep], bool(prefix), lines)
    pos = quat = None
    have_pos = [c in col for c in POSITION_COLUMNS]
    have_quat = [c in col for c in QUATERNION_COLUMNS]
    if any(have_pos) or any(have_quat):
        if not (all(have_pos) and all(have_quat)):
            miss = [c for c in POSITION_COLUMNS + QUATERNION_COLUMNS if c not in col]
            raise ScenarioError(p, miss[0], "an object pose needs all of " + ", ".join(
                POSITION_COLUMNS + QUATERNION_COLUMNS), header_line)
        pos = block(list(POSITION_COLUMNS), "object position")
        quat = _unit_quaternions(p, block(list(QUATERNION_COLUMNS), "object quaternion"), "object_qw", lines)
    return Trajectory(p, times, tuple(joint_names), q, derivs["qd"], derivs["qdd"], pos, quat)


def _unit_quaternions(path: str, quat: Array, key: str, lines: Sequence[int] | None) -> Array:
    norms = np.linalg.norm(quat, axis=1)
    bad = np.flatnonzero(norms < 1e-9)
    if bad.size:
        i = int(bad[0])
        raise ScenarioError(path, key, f"zero object quaternion at row {i}", _line(lines, i))
    return quat / norms[:, None]


def load_hdf5(path: str | Path, joint_names: Sequence[str], couplings: Couplings | None = None) -> Trajectory:
    """An HDF5 trajectory: datasets ``time`` (T,), ``q`` (T, n), ``joint_names`` (n,), optional ``qd``,
    ``qdd`` (T, n), ``object_position`` (T, 3), ``object_quaternion`` (T, 4) xyzw. Other datasets are
    ignored. The columns are reordered to ``joint_names``; a column of a coupled joint (``couplings``) is
    checked against its coupling and ignored."""
    import h5py

    p = str(path)
    try:
        fh = h5py.File(path, "r")
    except OSError as err:
        raise ScenarioError(p, "", f"cannot read the HDF5 file: {err}") from err
    with fh:
        for name in ("time", "q", "joint_names"):
            if name not in fh:
                raise ScenarioError(p, name, "missing dataset" + did_you_mean(name, list(fh.keys()), cutoff=0.6))
        numeric = ("time", "q", "qd", "qdd", "object_position", "object_quaternion")
        for name in ("joint_names", *numeric):
            if name in fh and not isinstance(fh[name], h5py.Dataset):
                raise ScenarioError(p, name, f"expected a dataset, got a {type(fh[name]).__name__.lower()}")
            if name in fh and name != "joint_names" and fh[name].dtype.kind not in "iuf":
                raise ScenarioError(p, name, f"expected numbers, got data of type {fh[name].dtype}")
            if name in fh and fh[name].size > MAX_STEPS * 1000:
                raise ScenarioError(p, name, f"too large ({fh[name].size} values)")
        times = np.asarray(fh["time"][()], dtype=float).reshape(-1)
        raw_names = np.asarray(fh["joint_names"][()]).ravel()
        names = [n.decode(errors="replace") if isinstance(n, bytes) else str(n) for n in raw_names]
        raw = {k: np.asarray(fh[k][()], dtype=float) for k in numeric[1:] if k in fh}
    check_times(p, times, "time")
    T = times.size
    for k, a in raw.items():
        width = {"object_position": 3, "object_quaternion": 4}.get(k, len(names))
        if a.shape != (T, width):
            raise ScenarioError(p, k, f"shape {a.shape}, expected {(T, width)}")
        bad = np.argwhere(~np.isfinite(a))
        if bad.size:
            raise ScenarioError(p, k, f"non-finite value at row {int(bad[0][0])}")
        bad = np.argwhere(np.abs(a) > MAX_MAGNITUDE)
        if bad.size:
            raise ScenarioError(p, k, f"value out of range at row {int(bad[0][0])}: |value| must be <= "
                                f"{MAX_MAGNITUDE:g}")
    known = set(joint_names)
    coupled = dict(couplings or {})
    extra = [n for n in names if n not in known and n not in coupled]
    if extra:
        raise ScenarioError(p, "joint_names", f"{extra[0]!r} is not a joint of the robot"
                            + did_you_mean(extra[0], joint_names, cutoff=0.6))
    missing = [j for j in joint_names if j not in set(names)]
    if missing:
        raise _missing(p, "joint_names", missing)
    order = [names.index(j) for j in joint_names]
    for i, dep in enumerate(names):
        if dep in coupled and dep not in known and coupled[dep][0] in names:
            j = names.index(coupled[dep][0])
            for key in ("q", "qd", "qdd"):
                if key in raw:
                    _check_coupled(p, f"{key}[:, {i}]", dep, raw[key][:, i], raw[key][:, j], coupled[dep],
                                   key != "q", None)
    pos = raw.get("object_position")
    quat = raw.get("object_quaternion")
    if (pos is None) != (quat is None):
        raise ScenarioError(p, "object_quaternion" if quat is None else "object_position",
                            "an object pose needs both object_position and object_quaternion")
    if quat is not None:
        quat = _unit_quaternions(p, quat, "object_quaternion", None)
    return Trajectory(
        p, times, tuple(joint_names), raw["q"][:, order],
        raw["qd"][:, order] if "qd" in raw else None,
        raw["qdd"][:, order] if "qdd" in raw else None,
        pos, quat,
    )


def load(path: str | Path, joint_names: Sequence[str], couplings: Couplings | None = None) -> Trajectory:
    """CSV or HDF5 by file extension (``.h5``, ``.hdf5``, ``.hdf`` are HDF5); ``couplings`` as in
    :func:`load_csv`."""
    p = Path(path)
    if not p.is_file():
        raise ScenarioError(str(p), "", "trajectory file not found")
    if p.suffix.lower() in (".h5", ".hdf5", ".hdf"):
        return load_hdf5(p, joint_names, couplings)
    return load_csv(p, joint_names, couplings)


def step_count_of(span: float, dt: float) -> float:
    """Samples of ``t0, t0 + dt, ...`` over ``span`` [s], as a float (it may be huge: check it against
    :data:`MAX_STEPS` before allocating)."""
    return math.floor(span / dt + 1e-9) + 1.0 if span / dt < 1e300 else math.inf


def constant(joint_names: Sequence[str], q: Array, duration: float, dt: float) -> Trajectory:
    """A constant configuration held for ``duration`` [s], sampled every ``dt`` [s]."""
    if step_count_of(duration, dt) > MAX_STEPS:
        raise ValueError(f"{duration:g} s at dt = {dt:g} s is more than {MAX_STEPS} steps")
    T = int(np.floor(duration / dt + 1e-9)) + 1
    times = np.asarray(dt * np.arange(T), dtype=float)
    qq = np.broadcast_to(np.asarray(q, dtype=float), (T, len(joint_names))).copy()
    return Trajectory("", times, tuple(joint_names), qq, np.zeros_like(qq), np.zeros_like(qq))


def uniform_times(t0: float, t1: float, dt: float) -> Array:
    """``t0, t0 + dt, ...`` up to ``t1`` (included within rounding)."""
    if step_count_of(t1 - t0, dt) > MAX_STEPS:
        raise ValueError(f"{t1 - t0:g} s at dt = {dt:g} s is more than {MAX_STEPS} steps")
    T = int(np.floor((t1 - t0) / dt + 1e-9)) + 1
    return np.asarray(t0 + dt * np.arange(T), dtype=float)
