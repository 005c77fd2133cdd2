"""The HDF5 results file: layout, round trip, partial and killed runs, error messages."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import h5py
import numpy as np
import pytest

import gfocli
from gfocli.analysis.hands import joint_hands, torque_margin_shares
from gfocli.exceptions import ResultsFileError
from gfocli.model.contacts import ContactSet
from gfocli.model.grasp import grasp_matrix
from gfocli.model.problem import GraspProblem, Weights
from gfocli.model.solve_result import Limiting, SolveResult, Status
from gfocli.results import (
    LAYOUT_VERSION,
    PROBLEM_DATASETS,
    REQUIRED_DATASETS,
    ResultsWriter,
    open_results,
)

REPO = Path(gfocli.__file__).resolve().parent.parent
SCENARIO = "name: synthetic squeeze\nrobot: none\n"
JOINTS = ("r_j0", "r_j1", "l_j0", "l_j1", "left_wrist")
# right contact at +x pushing along -x, left contact at -x pushing along +x; frame x axis = object z
ROTATIONS = np.array(
    [
        [[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]],
        [[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]],
    ]
)
POSITIONS = np.array([[0.05, 0.0, 0.0], [-0.05, 0.0, 0.0]])
INFEASIBLE_STEP = 4


def contacts() -> ContactSet:
    return ContactSet(
        models=("pcwf", "pcwf"),
        mu=np.array([0.5, 0.7]),
        mu_t=np.array([1.0, 1.0]),
        names=("right_thumb", "left_thumb"),
        hands=("right", "left"),
    )


def synthetic_writer(path: Path, steps: int, **kw) -> ResultsWriter:
    """A writer for the synthetic run's contacts and joints."""
    return ResultsWriter(
        path, scenario_text=SCENARIO, solver_name="test", contacts=contacts(), joint_names=JOINTS,
        steps_total=steps, **kw,
    )


def synthetic_step(k: int) -> tuple[GraspProblem, SolveResult]:
    """Step k of a two-contact squeeze: known wrenches, a J whose blocks separate the hands, and joint
    ``left_wrist`` that moves no contact (its hand comes from its name)."""
    cs = contacts()
    c = np.array([1.0, 0.1 * k, 5.0 + 0.1 * k, 1.0, -0.1 * k, 5.0 + 0.1 * k])
    G = grasp_matrix(cs, POSITIONS, ROTATIONS)
    J = np.zeros((6, 5))
    J[0:3, 0:2] = [[0.01, 0.02], [0.0, 0.01], [0.03, 0.01 + 0.001 * k]]
    J[3:6, 2:4] = [[0.02, 0.01], [0.01, 0.0], [0.02, 0.03]]
    tau_e = np.array([0.01, -0.02, 0.0, 0.01, 0.5]) + 0.001 * k
    tau_L = np.array([-1.0, -1.0, -0.4, -0.4, -10.0])
    tau_H = np.array([1.0, 1.0, 0.4, 0.4, 10.0])
    problem = GraspProblem(
        contacts=cs,
        G=G,
        J=J,
        h_e=G @ c,
        tau_e=tau_e,
        tau_L=tau_L,
        tau_H=tau_H,
        weights=Weights(w_pf=1.0, w_pt=1.0, w_bF=np.array([1.0, 2.0]), w_bT=0.01),
        joint_names=JOINTS,
    )
    if k == INFEASIBLE_STEP:
        nan = np.full(6, np.nan)
        result = SolveResult(
            status=Status.INFEASIBLE,
            c=nan,
            tau=np.full(5, np.nan),
            tau_R=np.full(10, np.nan),
            objective=np.nan,
            kkt_residual=np.nan,
            lambda_min=-0.3,
            iterations_initial=50,
            iterations=0,
            solve_time=2e-3,
            n_active=10,
            solver="test",
            limiting=Limiting(contacts=(1,), constraints=(2, 8)),  # left_thumb, joint 2 lower, joint 3 upper
        )
    else:
        result = SolveResult(
            status=Status.OPTIMAL if k % 3 else Status.MAX_ITERATIONS,
            c=c,
            tau=problem.torque(c),
            tau_R=problem.residuals(c),
            objective=10.0 + k,
            kkt_residual=1e-9,
            lambda_min=0.1 + k,
            iterations_initial=k,
            iterations=2 * k + 1,
            solve_time=1e-3 * (k + 1),
            n_active=10,
            solver="test",
        )
    return problem, result


def write_synthetic(path: Path, steps: int = 10, done: int | None = None, **kw) -> Path:
    done = steps if done is None else done
    writer = synthetic_writer(path, steps, **kw)
    for k in range(done):
        writer.write_step(k, 0.01 * k, *synthetic_step(k))
    writer.close(complete=done == steps)
    return path


@pytest.fixture
def run_file(tmp_path: Path) -> Path:
    return write_synthetic(tmp_path / "sub" / "run.h5")


SHAPES = {
    "time": (10,),
    "contact/name": (2,),
    "contact/hand": (2,),
    "contact/model": (2,),
    "contact/mu": (2,),
    "contact/mu_t": (2,),
    "contact/friction_reserve": (2,),
    "hand/name": (2,),
    "contact/wrench": (10, 2, 3),
    "joint/name": (5,),
    "joint/hand": (5,),
    "joint/tau_lower": (10, 5),
    "joint/tau_upper": (10, 5),
    "joint/torque": (10, 5),
    "joint/residual": (10, 10),
    "problem/grasp_matrix": (10, 6, 6),
    "problem/jacobian": (10, 6, 5),
    "problem/tau_external": (10, 5),
    "problem/wrench": (10, 6),
    "problem/active": (10, 10),
    "solver/status": (10,),
    "solver/objective": (10,),
    "solver/iterations": (10,),
    "solver/iterations_initial": (10,),
    "solver/solve_time": (10,),
    "solver/kkt_residual": (10,),
    "solver/active_constraints": (10,),
    "solver/lambda_min": (10,),
    "hand/torque_margin_share": (10, 2),
    "hand/wrench": (10, 2, 6),
    "hand/load_share": (10, 2),
    "contact/binding": (10, 2),
    "joint/binding": (10, 10),
}


def test_layout_shapes_dtypes_units(run_file: Path) -> None:
    assert set(SHAPES) == set(REQUIRED_DATASETS) | set(PROBLEM_DATASETS)
    with h5py.File(run_file, "r") as f:
        for name, shape in SHAPES.items():
            ds = f[name]
            assert ds.shape == shape, name
            assert "units" in ds.attrs, name
            if h5py.check_string_dtype(ds.dtype) is not None:
                continue
            if name in ("solver/status", "solver/iterations", "solver/iterations_initial", "solver/active_constraints"):
                assert ds.dtype.kind == "i", name
            elif name in ("problem/active", "contact/binding", "joint/binding"):
                assert ds.dtype == np.bool_
            else:
                assert ds.dtype == np.float64, name
        assert f["time"].attrs["units"] == "s"
        assert f["joint/torque"].attrs["units"] == "N m"
        assert f["problem/jacobian"].compression == "gzip"
        codes = dict(zip(f["solver/status"].attrs["names"].astype(str), f["solver/status"].attrs["codes"], strict=True))
        assert codes == Status.codes()
        attrs = dict(f.attrs)
        assert attrs["scenario_yaml"] == SCENARIO
        assert attrs["solver"] == "test"
        assert attrs["steps_total"] == 10 and attrs["steps_done"] == 10 and bool(attrs["complete"])
        assert attrs["gfocli_version"] == gfocli.__version__
        assert attrs["layout_version"] == LAYOUT_VERSION == 2
        assert attrs["created_utc"].endswith("Z")


def test_values_round_trip(run_file: Path) -> None:
    with open_results(run_file) as r:
        assert r.complete and not r.partial and r.steps_done == 10
        assert r.contact_names == ("right_thumb", "left_thumb")
        assert r.contact_hands == ("right", "left")
        assert r.joint_names == JOINTS
        # J-based hands; left_wrist moves no contact and falls back to its name
        assert r.joint_hands == ("right", "right", "left", "left", "left")
        assert r.scenario_name == "synthetic squeeze"
        np.testing.assert_array_equal(r.time, 0.01 * np.arange(10))
        for k in range(10):
            problem, result = synthetic_step(k)
            if k == INFEASIBLE_STEP:
                assert r.status[k] == Status.INFEASIBLE
                assert np.all(np.isnan(r.c[k])) and np.all(np.isnan(r.torque[k]))
                assert np.all(np.isnan(r.torque_margin_share[k]))
                assert np.all(np.isnan(r.hand_wrench[k])) and np.all(np.isnan(r.load_share[k]))
                expected = f"contact left_thumb, joint {JOINTS[2]} (lower limit), joint {JOINTS[3]} (upper limit)"
                assert r.binding(k) == expected
                assert r.binding_contacts[k].tolist() == [False, True]
                continue
            np.testing.assert_array_equal(r.c[k], result.c)
            np.testing.assert_array_equal(r.wrench[k].ravel(), result.c)
            assert r.binding(k) == "nothing" and not r.binding_constraints[k].any()
            np.testing.assert_allclose(r.torque[k], problem.J.T @ result.c + problem.tau_e, atol=1e-15)
            np.testing.assert_allclose(r.residual[k], problem.residuals(result.c), atol=1e-15)
            assert r.status[k] == result.status
            assert r.iterations[k] == 2 * k + 1 and r.iterations_initial[k] == k
            assert r.solve_time[k] == pytest.approx(1e-3 * (k + 1))
            assert r.objective[k] == 10.0 + k and r.lambda_min[k] == 0.1 + k
            assert r.active_constraints[k] == 10
            # load sharing from the minimum residual of each hand's limited joints
            tau = problem.torque(result.c)
            per_joint = np.minimum(tau - problem.tau_L, problem.tau_H - tau)
            d_r, d_l = per_joint[:2].min(), per_joint[2:].min()
            np.testing.assert_allclose(r.torque_margin_share[k], [d_r / (d_r + d_l), d_l / (d_r + d_l)])
            # the wrench each hand applies, G_h c_h, and the share of the load's force it carries
            right = np.array([True, False])
            cols = [problem.contacts.c_mask(m) for m in (right, ~right)]
            W = [problem.G[:, on] @ result.c[on] for on in cols]
            np.testing.assert_allclose(r.hand_wrench[k], W, rtol=0, atol=1e-12)
            f = W[0][:3] + W[1][:3]
            np.testing.assert_allclose(r.load_share[k], [W[0][:3] @ f / (f @ f), W[1][:3] @ f / (f @ f)], rtol=1e-12)
            # balance: the stored wrenches satisfy G c = h_e
            np.testing.assert_allclose(problem.G @ r.c[k], problem.h_e, atol=1e-12)


def test_problem_round_trip(run_file: Path) -> None:
    with open_results(run_file) as r:
        assert r.has_problem
        for k in (0, 7):
            ref, _ = synthetic_step(k)
            p = r.problem(k)
            for name in ("G", "J", "tau_e", "h_e", "tau_L", "tau_H", "active"):
                np.testing.assert_array_equal(getattr(p, name), getattr(ref, name), err_msg=name)
            assert p.joint_names == ref.joint_names
            assert p.contacts.names == ref.contacts.names and p.contacts.models == ref.contacts.models
            np.testing.assert_array_equal(p.contacts.mu, ref.contacts.mu)
            assert p.weights.w_pf == 1.0 and p.weights.w_bT == 0.01
            np.testing.assert_array_equal(p.weights.w_bF, [1.0, 2.0])
        with pytest.raises(ResultsFileError, match="no step 10"):
            r.problem(10)


@pytest.mark.parametrize("compressor", ["isal", "zlib"])
def test_deflated_chunks_read_back_with_any_flush_pattern(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, compressor: str
) -> None:
    """The compressed datasets are deflated off the main thread and their chunks written whole, also
    when a flush comes in the middle of a chunk (the chunk is completed by later flushes); every step is
    on disk within flush_every_steps steps of its write_step. ISA-L's deflate (installed with gfocli on
    the usual platforms) and the standard library's fallback both write chunks HDF5's own filter reads."""
    import zlib

    import h5py

    from gfocli.results import chunks

    if compressor == "zlib":
        monkeypatch.setattr(chunks, "_isal_compress", None)
    else:
        isal_zlib = pytest.importorskip("isal.isal_zlib", reason="ISA-L has no wheel for this platform")
        assert chunks._isal_compress is isal_zlib.compress
    data = np.arange(1000.0).tobytes()
    assert zlib.decompress(chunks.zlib_compress(data, 1)) == data
    assert zlib.decompress(chunks.zlib_compress(data, 6)) == data  # above ISA-L's levels: zlib
    path = tmp_path / "chunks.h5"
    steps = 23
    w = synthetic_writer(path, steps, flush_every_steps=6, flush_every_seconds=1e9)
    for k in range(steps):
        w.write_step(k, 0.01 * k, *synthetic_step(k))
        assert w.steps_written - w.steps_flushed <= 6
        if k in (4, 10, 11):  # flushes that end inside a chunk (3 rows per chunk here)
            w.flush()
            assert w.steps_flushed == k + 1
    w.close()
    with h5py.File(path, "r") as f:  # plain HDF5 reading: the filter pipeline decodes the chunks
        assert f["problem/jacobian"].chunks[0] == 3 and f["problem/jacobian"].compression == "gzip"
        for k in range(steps):
            ref, _ = synthetic_step(k)
            np.testing.assert_array_equal(f["problem/jacobian"][k], ref.J)
            np.testing.assert_array_equal(f["problem/grasp_matrix"][k], ref.G)
            np.testing.assert_array_equal(f["problem/tau_external"][k], ref.tau_e)
            np.testing.assert_array_equal(f["problem/wrench"][k], ref.h_e)
        assert int(f.attrs["steps_done"]) == steps and bool(f.attrs["complete"])


def test_without_problem(tmp_path: Path) -> None:
    path = write_synthetic(tmp_path / "lean.h5", store_problem=False)
    with open_results(path) as r:
        assert not r.has_problem
        assert r.active.shape == (10, 10)
        with pytest.raises(ResultsFileError, match="store_problem=False"):
            r.problem(0)
    with h5py.File(path, "r") as f:
        assert not any(d in f for d in PROBLEM_DATASETS)


def test_partial_close(tmp_path: Path) -> None:
    path = write_synthetic(tmp_path / "partial.h5", steps=10, done=3)
    with open_results(path) as r:
        assert r.partial and not r.complete
        assert r.steps_done == 3 and r.steps_total == 10
        assert r.time.shape == (3,) and r.wrench.shape == (3, 2, 3) and r.residual.shape == (3, 10)


@pytest.mark.parametrize("stop", [KeyboardInterrupt, SystemExit(130)], ids=["KeyboardInterrupt", "SystemExit"])
def test_context_manager_on_exception(tmp_path: Path, stop: BaseException) -> None:
    """What SIGINT raises, and what an application's SIGTERM handler raises (``gfo run``'s: SystemExit(130)
    or KeyboardInterrupt), leave a readable partial file with every completed step."""
    path = tmp_path / "interrupted.h5"
    with pytest.raises(type(stop) if isinstance(stop, BaseException) else stop):
        with synthetic_writer(path, 10, flush_every_steps=100) as w:
            for k in range(5):
                w.write_step(k, 0.01 * k, *synthetic_step(k))
            raise stop
    with open_results(path) as r:
        assert r.partial and r.steps_done == 5
        check_rows(path, 5)


def test_writer_installs_no_signal_handler(tmp_path: Path) -> None:
    """A library object leaves the signal policy to the application (gfocli.cli, gfocli.pipeline)."""
    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    with synthetic_writer(tmp_path / "quiet.h5", 1) as w:
        assert {s: signal.getsignal(s) for s in before} == before
        w.write_step(0, 0.0, *synthetic_step(0))
    assert {s: signal.getsignal(s) for s in before} == before


def test_flush_by_steps_and_order(tmp_path: Path) -> None:
    w = synthetic_writer(tmp_path / "f.h5", 10, flush_every_steps=4, flush_every_seconds=1e9)
    for k in range(6):
        w.write_step(k, 0.01 * k, *synthetic_step(k))
    assert w.steps_flushed == 4
    with pytest.raises(ValueError, match="in order"):
        w.write_step(7, 0.07, *synthetic_step(7))
    w.close(False)


def test_a_step_that_does_not_fit_is_never_claimed(tmp_path: Path) -> None:
    """Steps are kept as given and put into the buffers a block at a time: a step whose arrays do not fit
    must not leave a file whose ``steps_done`` counts rows that were never filled."""
    from dataclasses import replace

    path = tmp_path / "bad.h5"
    with synthetic_writer(path, 10, flush_every_steps=4, flush_every_seconds=1e9) as w:  # blocks of 2 steps
        for k in range(2):
            w.write_step(k, 0.01 * k, *synthetic_step(k))
        problem, result = synthetic_step(2)
        with pytest.raises(ValueError, match="wrenches of shape"):
            w.write_step(2, 0.02, problem, replace(result, c=result.c[:-1]))
        problem, result = synthetic_step(2)
        w.write_step(2, 0.02, problem, replace(result, tau_R=result.tau_R[:-1]))  # caught at the fill
        with pytest.raises(ValueError):
            w.write_step(3, 0.03, *synthetic_step(3))  # the block of steps 2-3 fails as a whole
        assert w.steps_written == 2 and w.steps_flushed == 2
    with open_results(path) as r:
        assert r.steps_done == 2
        np.testing.assert_array_equal(r.time, [0.0, 0.01])
        np.testing.assert_allclose(r.wrench.reshape(2, -1), [synthetic_step(k)[1].c for k in range(2)])


def test_drift_given_or_tracked_per_step(tmp_path: Path) -> None:
    """``contact/drift``: the steps written with ``drift=`` keep theirs, the others get the tracker's
    (measured from G against the first step the tracker sees), or NaN without a tracker."""
    from gfocli.analysis.drift import DriftTracker

    given = np.full((2, 2), 0.5)
    tracker = DriftTracker(("right_thumb", "left_thumb"))
    for name, kw in (("tracked.h5", {"drift_tracker": tracker}), ("untracked.h5", {})):
        with synthetic_writer(tmp_path / name, 4, flush_every_steps=4, **kw) as w:
            for k in range(4):
                w.write_step(k, 0.01 * k, *synthetic_step(k), drift=given if k % 2 else None)
        with h5py.File(tmp_path / name, "r") as f:
            drift = f["contact/drift"][()]
        np.testing.assert_array_equal(drift[1], given)
        np.testing.assert_array_equal(drift[3], given)
        if kw:  # G is the same at every step: no drift
            np.testing.assert_allclose(drift[[0, 2]], 0.0, atol=1e-12)
        else:
            assert np.isnan(drift[[0, 2]]).all()


def test_helpers() -> None:
    problem, result = synthetic_step(1)
    hands = joint_hands(problem.contacts, problem.J, JOINTS)
    assert hands.tolist() == [[True, True, False, False, False], [False, False, True, True, True]]
    # a hand without limited joints gives NaN coefficients
    only_right = np.array([[True] * 5, [False] * 5])
    assert np.all(np.isnan(torque_margin_shares(result.tau_R, only_right)))


def test_overwrite_existing(tmp_path: Path) -> None:
    path = tmp_path / "again.h5"
    write_synthetic(path, steps=5)
    writer = synthetic_writer(path, 2)
    assert writer.replaced  # an earlier results file is replaced, and says so
    for k in range(2):
        writer.write_step(k, 0.01 * k, *synthetic_step(k))
    writer.close()
    with open_results(path) as r:
        assert r.steps_done == 2 and r.steps_total == 2
    assert not synthetic_writer(tmp_path / "new.h5", 1).replaced


@pytest.mark.parametrize("kind", ["text", "hdf5", "folder"])
def test_never_overwrites_a_foreign_file(tmp_path: Path, kind: str) -> None:
    path = tmp_path / "precious.h5"
    if kind == "text":
        path.write_text("t,q\n0,1\n")
    elif kind == "hdf5":
        with h5py.File(path, "w") as f:
            f["q"] = np.arange(3.0)
    else:
        path.mkdir()
    before = path.read_bytes() if path.is_file() else None
    with pytest.raises(ResultsFileError, match=r"precious\.h5: .*(not a gfocli results|not a regular).*refusing"):
        synthetic_writer(path, 3)
    if before is not None:
        assert path.read_bytes() == before
    assert not (tmp_path / "precious.h5.lock").exists()


def test_never_overwrites_an_input(tmp_path: Path) -> None:
    traj = tmp_path / "traj.h5"
    write_synthetic(traj, steps=2)  # even a results file, when the run reads it
    before = traj.read_bytes()
    with pytest.raises(ResultsFileError, match=r"traj\.h5: is an input of the scenario"):
        synthetic_writer(traj, 3, inputs=[tmp_path / "x.yaml", tmp_path / "." / "traj.h5"])
    assert traj.read_bytes() == before


def test_second_writer_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "busy.h5"
    first = synthetic_writer(path, 4)
    assert (tmp_path / "busy.h5.lock").read_text().strip() == str(os.getpid())
    # the same process counts as another writer: flock locks belong to the open file
    with pytest.raises(ResultsFileError, match=rf"busy\.h5: another gfo run \(process {os.getpid()}\) is writing"):
        synthetic_writer(path, 4)
    for k in range(4):
        first.write_step(k, 0.01 * k, *synthetic_step(k))
    first.close()
    assert not (tmp_path / "busy.h5.lock").exists()
    with open_results(path) as r:  # the first writer's file is intact
        assert r.complete and r.steps_done == 4
    synthetic_writer(path, 1).close()  # free again once closed


def test_second_writer_in_another_process_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "busy.h5"
    first = synthetic_writer(path, 2)
    code = f"""
import sys
sys.path.insert(0, {str(Path(__file__).parent)!r})
from pathlib import Path
from gfocli.exceptions import ResultsFileError
from test_results import synthetic_writer
try:
    synthetic_writer(Path({str(path)!r}), 2)
except ResultsFileError as err:
    print(err)
    sys.exit(7)
"""
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    first.close(complete=False)
    assert proc.returncode == 7, proc.stderr
    assert f"another gfo run (process {os.getpid()}) is writing" in proc.stdout


def _reader_lock(path: Path) -> int:
    """A reader's HDF5 file lock on ``path``, as h5py takes it on open (a shared ``flock``)."""
    import fcntl

    fd = os.open(path, os.O_RDONLY)
    fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    return fd


def test_a_reader_polling_the_file_does_not_stop_the_writer(tmp_path: Path) -> None:
    """A reader that opens the path for a moment (a watcher polling for the new file) is waited for; one
    that keeps it open is named in one line. (CI saw a poller's open between the space probe and HDF5's
    create fail the run.)"""
    import threading

    path = write_synthetic(tmp_path / "watched.h5", 3)
    fd = _reader_lock(path)
    threading.Timer(0.3, os.close, args=(fd,)).start()  # the reader lets go after 0.3 s
    write_synthetic(path, 5)
    with open_results(path) as r:
        assert r.complete and r.steps_done == 5

    fd = _reader_lock(path)
    try:
        with pytest.raises(ResultsFileError) as err:
            write_synthetic(path, 5)
    finally:
        os.close(fd)
    assert str(err.value) == (
        f"{path}: a reader has this file open (HDF5's file lock, in this process or another); close it there or "
        "choose another -o"
    )
    assert not (tmp_path / "watched.h5.lock").exists()  # our own lock released
    with open_results(path) as r:  # the earlier file is as it was: HDF5's create never touched it
        assert r.complete and r.steps_done == 5
    write_synthetic(path, 2)  # free again


def test_a_file_being_written_reads_in_the_writers_own_process(tmp_path: Path) -> None:
    """The writer does without HDF5's file lock; a reader in its process (open_results, the sweep's and
    the output policy's probes) opens the file all the same, and another process as a SWMR reader."""
    path = tmp_path / "live.h5"
    writer = synthetic_writer(path, 10, flush_every_steps=4, flush_every_seconds=1e9)
    try:
        for k in range(6):
            writer.write_step(k, 0.01 * k, *synthetic_step(k))
        assert writer.steps_flushed == 4
        with open_results(path) as r:
            assert r.steps_done == 4 and not r.complete
        code = (
            "from gfocli.results import open_results\n"
            f"with open_results({str(path)!r}) as r: print(r.steps_done, r.opened_swmr)"
        )
        other = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
        assert other.stdout.split() == ["4", "True"], other.stderr
    finally:
        writer.close(complete=False)


def test_full_disk_keeps_the_flushed_steps(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A flush the disk has no room for fails before HDF5 writes anything: the file stays as it was at
    the last flush (the real file-size limit is exercised in test_cli)."""
    import errno

    path = tmp_path / "full.h5"
    writer = synthetic_writer(path, 20, flush_every_steps=5)
    for k in range(12):
        writer.write_step(k, 0.01 * k, *synthetic_step(k))
    assert writer.steps_flushed == 10

    def full(fd: int, offset: int, length: int) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "posix_fallocate", full)
    with pytest.raises(OSError, match="No space"):
        for k in range(12, 20):
            writer.write_step(k, 0.01 * k, *synthetic_step(k))
    assert writer.abandon() == 10
    monkeypatch.undo()
    with open_results(path) as r:
        assert r.steps_done == 10 and r.partial
        np.testing.assert_allclose(r.c[9], synthetic_step(9)[1].c)
    assert not (tmp_path / "full.h5.lock").exists()


def test_reserved_space_is_trimmed(tmp_path: Path) -> None:
    from gfocli.results import hdf5_end

    path = write_synthetic(tmp_path / "trim.h5", steps=30, flush_every_steps=7)
    assert path.stat().st_size == hdf5_end(path)


@pytest.mark.parametrize("cut", [4096, 0.5], ids=["4KiB", "half"])
def test_truncated_file_is_refused_quickly(run_file: Path, tmp_path: Path, cut: float) -> None:
    data = run_file.read_bytes()
    short = tmp_path / "short.h5"
    short.write_bytes(data[: int(cut if cut > 1 else cut * len(data))])
    with pytest.raises(ResultsFileError, match=r"short\.h5: not a complete HDF5 file \(truncated: \d+ of "):
        open_results(short)


def _set_attr(path: Path, name: str, value) -> None:
    with h5py.File(path, "a") as f:
        f.attrs[name] = value


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda p: _set_attr(p, "steps_done", np.int64(-5)), r"steps_done = -5, expected an integer >= 0"),
        (lambda p: _set_attr(p, "steps_done", "many"), r"steps_done = 'many', expected an integer"),
        (lambda p: _set_attr(p, "steps_done", np.int64(11)), r"steps_done = 11 is above steps_total = 10"),
        (lambda p: _set_attr(p, "steps_total", 2.5), r"steps_total = 2.5, expected an integer"),
    ],
    ids=["negative", "string", "above-total", "float-total"],
)
def test_corrupt_counts(run_file: Path, edit, message: str) -> None:
    edit(run_file)
    with pytest.raises(ResultsFileError, match=message):
        open_results(run_file)


def test_corrupt_status_and_forces(run_file: Path) -> None:
    with h5py.File(run_file, "a") as f:
        f["solver/status"][4] = 77
    with pytest.raises(ResultsFileError, match=r"unknown status code 77 at step 4"):
        open_results(run_file)
    with h5py.File(run_file, "a") as f:
        f["solver/status"][4] = 0
        f["contact/wrench"][4, 1, 2] = np.nan
    with pytest.raises(ResultsFileError, match=r"step 4 is marked optimal but its contact/wrench is not finite"):
        open_results(run_file)
    with h5py.File(run_file, "a") as f:
        f["solver/status"][4] = int(Status.NUMERICAL_ERROR)  # not optimal: NaN forces are allowed
    with open_results(run_file) as r:
        assert r.steps_done == 10


def test_corrupt_group_for_a_dataset(run_file: Path) -> None:
    with h5py.File(run_file, "a") as f:
        del f["time"]
        f.create_group("time")
    with pytest.raises(ResultsFileError, match=r"not a dataset: time"):
        open_results(run_file)


# -- errors ------------------------------------------------------------------------------------------------
def test_error_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ResultsFileError, match=r"nope\.h5: no such file"):
        open_results(tmp_path / "nope.h5")


def test_error_not_hdf5(tmp_path: Path) -> None:
    path = tmp_path / "text.h5"
    path.write_text("not hdf5")
    with pytest.raises(ResultsFileError, match=r"text\.h5: not an HDF5 file") as info:
        open_results(path)
    assert "\n" not in str(info.value)


def test_error_not_gfocli(tmp_path: Path) -> None:
    path = tmp_path / "other.h5"
    with h5py.File(path, "w") as f:
        f["x"] = np.zeros(3)
    with pytest.raises(ResultsFileError, match=r"other\.h5: not a gfocli results file"):
        open_results(path)


def test_error_missing_dataset(run_file: Path) -> None:
    with h5py.File(run_file, "a") as f:
        del f["joint/torque"]
        del f["solver/solve_time"]
    with pytest.raises(ResultsFileError, match=r"missing datasets: joint/torque, solver/solve_time"):
        open_results(run_file)


# -- interrupted processes -----------------------------------------------------------------------------------
CHILD = textwrap.dedent(
    """
    import signal, sys, time
    sys.path.insert(0, {tests!r})
    from pathlib import Path
    from test_results import synthetic_step, synthetic_writer

    if {sigterm_exits}:  # the application's policy (gfo run's): SIGTERM leaves by an exception
        signal.signal(signal.SIGTERM, lambda signum, frame: sys.exit(130))
    with synthetic_writer(Path({path!r}), {steps}, flush_every_steps=5, flush_every_seconds=1e9) as w:
        for k in range({steps}):
            w.write_step(k, 0.01 * k, *synthetic_step(k))
            print(k, w.steps_flushed, flush=True)
            time.sleep({pause})
    """
)


def run_child(
    tmp_path: Path, sig: int, kill_after: int, pause: float = 0.02, steps: int = 1000
) -> tuple[Path, int, int]:
    """Start a writer in a subprocess, send ``sig`` once it has written ``kill_after + 1`` steps; return the
    file, the steps written and the steps flushed at that moment."""
    path = tmp_path / f"child_{sig}.h5"
    code = CHILD.format(tests=str(Path(__file__).parent), path=str(path), pause=pause, steps=steps,
                        sigterm_exits=sig == signal.SIGTERM)
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True, env=env)
    assert proc.stdout is not None
    written = flushed = 0
    for line in proc.stdout:
        k, flushed = map(int, line.split())
        written = k + 1
        if k == kill_after:
            proc.send_signal(sig)
            break
    proc.stdout.close()
    proc.wait(timeout=30)
    return path, written, flushed


def check_rows(path: Path, steps: int) -> None:
    with open_results(path) as r:
        assert r.partial and r.steps_done == steps
        for k in range(steps):
            _, result = synthetic_step(k)
            if result.feasible:
                np.testing.assert_array_equal(r.c[k], result.c)
            assert r.time[k] == 0.01 * k


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signal_keeps_every_completed_step(tmp_path: Path, sig: int) -> None:
    """SIGINT (KeyboardInterrupt), and SIGTERM where the application turns it into SystemExit, as gfo
    does: the with block closes the file with every completed step."""
    path, written, _ = run_child(tmp_path, sig, kill_after=12)
    # the signal lands during the sleep after step 12, or at the latest during step 13's write
    with open_results(path) as r:
        assert r.steps_done in (written, written + 1)
        check_rows(path, r.steps_done)


def test_sigkill_keeps_steps_up_to_last_flush(tmp_path: Path) -> None:
    path, written, flushed = run_child(tmp_path, signal.SIGKILL, kill_after=12)
    assert written == 13 and flushed == 10
    check_rows(path, flushed)


def test_sigkill_in_tight_loop(tmp_path: Path) -> None:
    """Killed at an arbitrary moment of a busy writer: readable, rows consistent with steps_done."""
    path, _, flushed = run_child(tmp_path, signal.SIGKILL, kill_after=300, pause=0.0, steps=10**6)
    with open_results(path) as r:
        assert r.steps_done >= flushed
        check_rows(path, r.steps_done)


def write_mixed(path: Path) -> tuple[Path, np.ndarray, np.ndarray]:
    """One step of a grasp with an SFC and a PCWF contact; returns the file, c and G."""
    cs = ContactSet(models=("sfc", "pcwf"), mu=np.array([0.5, 0.5]), mu_t=np.array([0.01, 1.0]),
                    names=("right_pad", "left_tip"), hands=("right", "left"))
    G = grasp_matrix(cs, POSITIONS, ROTATIONS)
    J = np.zeros((7, 2))
    J[:4, 0] = [0.01, 0.02, 0.03, 1.0]
    J[4:, 1] = [0.01, 0.0, 0.02]
    c = np.array([0.2, 0.1, 5.0, 0.01, -0.2, 0.1, 5.0])
    problem = GraspProblem(contacts=cs, G=G, J=J, h_e=G @ c, tau_e=np.zeros(2), tau_L=-np.ones(2),
                           tau_H=np.ones(2), joint_names=("a", "b"))
    result = SolveResult(status=Status.OPTIMAL, c=c, tau=problem.torque(c), tau_R=problem.residuals(c),
                         objective=1.0, kkt_residual=0.0, lambda_min=1.0, iterations_initial=0, iterations=1,
                         solve_time=1e-4, n_active=4)
    with ResultsWriter(path, scenario_text="", solver_name="t", contacts=cs, joint_names=("a", "b"),
                       steps_total=1) as w:
        w.write_step(0, 0.0, problem, result)
    return path, c, G


def test_mixed_grasp_padding(tmp_path: Path) -> None:
    """An SFC and a PCWF contact: wrenches padded to m = 4, the PCWF contact's c_t slot is 0."""
    path, c, G = write_mixed(tmp_path / "mixed.h5")
    with open_results(path) as r:
        assert r.wrench.shape == (1, 2, 4)
        np.testing.assert_array_equal(r.wrench[0], [[0.2, 0.1, 5.0, 0.01], [-0.2, 0.1, 5.0, 0.0]])
        np.testing.assert_array_equal(r.c[0], c)
        assert r.joint_hands == ("right", "left")
        assert r.contact_models == ("sfc", "pcwf")
        np.testing.assert_array_equal(r.problem(0).G, G)


def test_contact_geometry_is_read_back_from_G() -> None:
    from gfocli.analysis.drift import contact_geometry

    problem, _ = synthetic_step(0)
    points, normals = contact_geometry(problem)
    np.testing.assert_allclose(points, POSITIONS, atol=1e-12)
    np.testing.assert_allclose(normals, ROTATIONS[:, :, 2], atol=1e-12)


def test_drift_not_given_is_nan(tmp_path: Path) -> None:
    path = write_synthetic(tmp_path / "nodrift.h5", steps=3)
    with open_results(path) as r:
        assert r.drift.shape == (3, 2, 2) and np.all(np.isnan(r.drift))


def test_three_hands_one_column_each(tmp_path: Path) -> None:
    """Three named hands (first appearance order), a joint moving contacts of two of them, and the
    coefficients delta_h / sum(delta) per hand."""
    cs = ContactSet(models=("pcwf",) * 3, mu=np.full(3, 0.5), mu_t=np.ones(3), names=("p", "q", "r"),
                    hands=("zeta", "alpha", "mid.hand"))
    angles = np.radians([0.0, 120.0, 240.0])
    pos = 0.05 * np.stack([np.cos(angles), np.sin(angles), np.zeros(3)], axis=1)
    rot = []
    for a in angles:  # z along the inward normal, x along world z
        z = -np.array([np.cos(a), np.sin(a), 0.0])
        x = np.array([0.0, 0.0, 1.0])
        rot.append(np.stack([x, np.cross(z, x), z], axis=1))
    G = grasp_matrix(cs, pos, np.array(rot))
    J = np.zeros((9, 4))
    J[0:3, 0] = [0.01, 0.02, 0.03]
    J[3:6, 1] = [0.02, 0.01, 0.01]
    J[6:9, 2] = [0.01, 0.01, 0.02]
    J[[2, 5], 3] = [0.01, 0.02]  # joint 3 moves contacts of zeta and alpha
    c = np.array([0.1, 0.0, 3.0, 0.0, 0.1, 3.0, -0.1, 0.0, 3.0])
    tau_H = np.array([1.0, 2.0, 0.5, 3.0])
    names = ("j0", "j1", "j2", "j3")
    problem = GraspProblem(contacts=cs, G=G, J=J, h_e=G @ c, tau_e=np.zeros(4), tau_L=-tau_H, tau_H=tau_H,
                           joint_names=names)
    result = SolveResult(status=Status.OPTIMAL, c=c, tau=problem.torque(c), tau_R=problem.residuals(c),
                         objective=1.0, kkt_residual=0.0, lambda_min=1.0, iterations_initial=0, iterations=1,
                         solve_time=1e-4, n_active=8)
    path = tmp_path / "three.h5"
    with ResultsWriter(path, scenario_text="", solver_name="t", contacts=cs, joint_names=names,
                       steps_total=1) as w:
        w.write_step(0, 0.0, problem, result)
    tau = J.T @ c
    per_joint = np.minimum(tau + tau_H, tau_H - tau)
    delta = np.array([min(per_joint[0], per_joint[3]), min(per_joint[1], per_joint[3]), per_joint[2]])
    with open_results(path) as r:
        assert r.hands == ("zeta", "alpha", "mid.hand")
        assert r.torque_margin_share.shape == (1, 3)
        np.testing.assert_allclose(r.torque_margin_share[0], delta / delta.sum(), rtol=1e-12)
        assert r.joint_hands == ("zeta", "alpha", "mid.hand", "zeta+alpha")
        assert r.joint_hand_masks.tolist() == [[1, 0, 0, 1], [0, 1, 0, 1], [0, 0, 1, 0]]
        assert list(r.read("hand/name")) == ["zeta", "alpha", "mid.hand"]


@pytest.mark.parametrize(
    ("value", "message"),
    [
        (None, r"old\.h5: no 'layout_version' attribute: written by a development version of gfocli before "
               r"layout 2"),
        (np.int64(1), r"old\.h5: layout_version = 1: written by a development version of gfocli before layout 2, "
                      r"the oldest this gfocli reads; run its scenario again"),
        (np.int64(LAYOUT_VERSION + 1), r"old\.h5: layout_version = 3 is newer than this gfocli reads \(2\); update"),
        ("one", r"old\.h5: corrupt: layout_version = 'one', expected an integer >= 1"),
        (np.int64(0), r"old\.h5: corrupt: layout_version = 0, expected an integer >= 1"),
    ],
    ids=["missing", "older", "newer", "string", "zero"],
)
def test_layout_version_is_checked(run_file: Path, value, message: str) -> None:
    """A file without ``layout_version`` (the development layouts before it: right/left hands, ``both``,
    ``solver/time``, no dimension scales) or of a newer layout is refused with one line."""
    old = run_file.with_name("old.h5")
    run_file.rename(old)
    with h5py.File(old, "a") as f:
        if value is None:
            del f.attrs["layout_version"]
        else:
            f.attrs["layout_version"] = value
    with pytest.raises(ResultsFileError, match=message) as info:
        open_results(old)
    assert "\n" not in str(info.value)


def test_a_file_without_hand_names_is_refused(run_file: Path) -> None:
    with h5py.File(run_file, "a") as f:
        del f["hand/name"]
    with pytest.raises(ResultsFileError, match=r"missing datasets: hand/name"):
        open_results(run_file)


@pytest.mark.parametrize(
    ("name", "data", "message"),
    [
        ("contact/mu", np.array(["x", "y"], dtype=h5py.string_dtype()), r"contact/mu has shape \[2\] and type object"),
        ("joint/torque", np.zeros((10, 3)),
         r"joint/torque .* expected numbers of shape \(T, N\) with n = 2 contacts, N = 5"),
        ("hand/load_share", np.zeros(10), r"hand/load_share has shape \[10\]"),
        ("solver/iterations", np.zeros(10), r"solver/iterations .* expected integers"),
        ("joint/tau_upper", np.zeros((10, 4)), r"joint/tau_upper .* expected numbers of shape \(T, 5\)"),
    ],
    ids=["strings", "shape", "1-D", "floats-for-integers", "limits"],
)
def test_corrupt_dataset_types_and_shapes(run_file: Path, name: str, data, message: str) -> None:
    with h5py.File(run_file, "a") as f:
        del f[name]
        f[name] = data
    with pytest.raises(ResultsFileError, match=message):
        open_results(run_file)


def test_corrupt_time_and_hands(run_file: Path) -> None:
    with h5py.File(run_file, "a") as f:
        f["time"][3] = np.nan
    with pytest.raises(ResultsFileError, match=r"corrupt: time of step 3 is nan"):
        open_results(run_file)
    with h5py.File(run_file, "a") as f:
        f["time"][3] = 0.03
        names = f["hand/name"].asstr()[()]
        del f["hand/name"]
        f["hand/name"] = np.array(["x"] * len(names), dtype=h5py.string_dtype())
        f["hand/name"].attrs["units"] = "-"
        f["hand/name"].dims[0].attach_scale(f["hands"])
    with pytest.raises(ResultsFileError, match=r"contact/hand names .* not in hand/name \(x\)"):
        open_results(run_file)


def test_a_deleted_dimension_scale_is_not_an_internal_error(run_file: Path) -> None:
    with h5py.File(run_file, "a") as f:
        del f["contact/contact"]
        f["contact/contact"] = np.zeros(1)
    try:
        with open_results(run_file) as r:
            assert r.dims("contact/mu")[0] == "contact"  # the layout's name
    except ResultsFileError as err:
        assert "corrupt" in str(err)


# -- checksums (issue 18) ------------------------------------------------------------------------------------
def test_fletcher32_is_hdf5s(tmp_path: Path) -> None:
    """The writer's own Fletcher-32 (appended to the chunks it deflates) is HDF5's: the same 4 bytes as
    HDF5's filter on data of odd and even lengths, all zeros, all 0xff, long runs (the folds)."""
    from gfocli.results.chunks import fletcher32

    rng = np.random.default_rng(18)
    arrays = [rng.integers(0, 256, size=k, dtype=np.uint8) for k in (1, 2, 3, 359, 720, 721, 7777, 100001)]
    arrays += [np.zeros(10, np.uint8), np.full(40001, 255, np.uint8), np.full(1, 255, np.uint8)]
    with h5py.File(tmp_path / "f.h5", "w") as f:
        for i, a in enumerate(arrays):
            f.create_dataset(str(i), data=a, chunks=a.shape, fletcher32=True)
    with h5py.File(tmp_path / "f.h5", "r") as f:
        for i, a in enumerate(arrays):
            _, raw = f[str(i)].id.read_direct_chunk((0,))
            assert raw[:-4] == a.tobytes()
            assert raw[-4:] == fletcher32(a.tobytes()), (i, a.size)


def test_every_dataset_is_checksummed_and_a_flipped_byte_is_a_read_error(run_file: Path, tmp_path: Path) -> None:
    """Every dataset of a written file carries Fletcher-32 (deflate first where compressed); plain h5py
    reads the values back, and a byte flipped in any chunk is a read error (h5py), a ResultsFileError
    naming the dataset (gfocli), never a value; ``unreadable()`` names that dataset alone."""
    import shutil

    with h5py.File(run_file, "r") as f:
        names: list[str] = []
        f.visititems(lambda n, o: names.append(n) if isinstance(o, h5py.Dataset) else None)
        where = {}
        for n in names:
            ds = f[n]
            plist = ds.id.get_create_plist()
            filters = [plist.get_filter(i)[0] for i in range(plist.get_nfilters())]
            assert filters[-1] == h5py.h5z.FILTER_FLETCHER32, n
            if ds.compression:
                assert filters.index(h5py.h5z.FILTER_DEFLATE) < filters.index(h5py.h5z.FILTER_FLETCHER32)
            info = ds.id.get_chunk_info(0)
            where[n] = (info.byte_offset, info.size)
            ds[()]  # reads: the checksums verify
    for n in names:
        offset, size = where[n]
        p = tmp_path / "flipped.h5"
        shutil.copyfile(run_file, p)
        with open(p, "r+b") as fh:
            fh.seek(offset + size // 2)
            b = fh.read(1)
            fh.seek(offset + size // 2)
            fh.write(bytes([b[0] ^ 0x24]))
        with h5py.File(p, "r") as f, pytest.raises(OSError):
            f[n][()]
        try:
            with open_results(p) as r:
                r.read(n)
        except ResultsFileError as err:
            assert n in str(err) and "\n" not in str(err)
        else:
            raise AssertionError(f"{n}: a flipped byte read without error")
        try:  # the read-through of gfo report / export finds it, whatever else is read first
            with open_results(p) as r:
                problems = r.unreadable(block_rows=3)
        except ResultsFileError as err:  # checked when the file is opened
            problems = [str(err)]
        assert len(problems) == 1 and n in problems[0] and str(p) in problems[0], (n, problems)
    with open_results(run_file) as r:
        assert r.unreadable(block_rows=3) == []


def test_text_attributes_and_dimensions_are_checksummed(run_file: Path) -> None:
    """The text of string attributes and the dimension scales' references live in HDF5's global heap,
    which HDF5 does not checksum: a changed unit, scenario text or dimension is refused at open naming
    its dataset (``gfocli_digest``), and ``seal`` accepts an edit made on purpose."""
    from gfocli.results.validate import seal

    with h5py.File(run_file, "a") as f:
        f["joint/torque"].attrs["units"] = "kN m"
    with pytest.raises(ResultsFileError, match=r"text attributes .* of joint/torque do not match its checksum"):
        open_results(run_file)
    with h5py.File(run_file, "a") as f:
        seal(f)
        f.attrs["solver"] = "other"
    with pytest.raises(ResultsFileError, match=r"root attributes' text .* does not match its checksum"):
        open_results(run_file)
    with h5py.File(run_file, "a") as f:
        seal(f)
        ds = f["joint/torque"]  # its joint axis attached to another coordinate of the same size
        ds.dims[1].detach_scale(f["joint/joint"])
        f.create_dataset("joint/other", data=np.arange(ds.shape[1]), chunks=True, fletcher32=True)
        f["joint/other"].attrs["units"] = "-"
        f["joint/other"].make_scale("other")
        ds.dims[1].attach_scale(f["joint/other"])
    with pytest.raises(ResultsFileError, match=r"joint/torque"):
        open_results(run_file)
