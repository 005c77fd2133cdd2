"""``gfo sweep``: variants of the n = 6 case study on dask.distributed (a LocalCluster, and a scheduler and
worker started as separate processes), resumability, invalid variants, the summary and its report."""

from __future__ import annotations

import csv
import os
import shutil
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from gfocli.cli import cli
from gfocli.model.solve_result import Status
from gfocli.results import open_results
from gfocli.sweep import load_sweep
from gfocli.sweep.spec import key_labels, variant_names

pytest.importorskip("dask.distributed", reason="gfo sweep needs the gfocli[sweep] extra (in dev)")

REPO = Path(__file__).resolve().parents[1]
N6 = REPO / "scenarios" / "bottle-pouring-n6.yaml"
MUS, MASSES = (0.8, 1.0), (0.3, 0.35, 0.4)


def sweep_file(tmp_path: Path, steps: int = 300, mus=MUS, masses=MASSES, extra: str = "") -> Path:
    path = tmp_path / "mu-mass.yaml"
    path.write_text(textwrap.dedent(f"""\
        scenario: {N6}
        set: {{steps: {steps}, solver.method: newton}}
        grid:
          contacts[*].mu: {list(mus)}
          object.mass: {list(masses)}
        """) + extra)
    return path


def invoke(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


def read_summary(path: Path) -> list[dict]:
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


def check_variant_file(path: Path, mu: float, mass: float, steps: int) -> None:
    """A complete results file of this variant whose optimal steps pass the physics checks."""
    with open_results(path) as r:
        assert r.complete and r.steps_done == steps
        data = yaml.safe_load(r.scenario_yaml)  # the effective scenario
        assert [c["mu"] for c in data["contacts"]] == [mu] * 6 and data["object"]["mass"] == mass
        np.testing.assert_array_equal(r.mu, mu)
        assert np.all(r.status == Status.OPTIMAL)
        # every step, from the stored problem data (G, h_e, J, tau_e, limits), not from the solver's output
        G, h_e = r.read("problem/grasp_matrix"), r.read("problem/wrench")
        J, tau_e = r.read("problem/jacobian"), r.read("problem/tau_external")
        c = r.c
        scale = np.maximum(1.0, np.abs(h_e).max(axis=1))
        assert np.all(np.abs(np.einsum("tij,tj->ti", G, c) - h_e).max(axis=1) < 1e-6 * scale)  # eq. (1)
        f = c.reshape(steps, 6, 3)
        assert np.all(np.hypot(f[..., 0], f[..., 1]) < mu * f[..., 2])  # strictly inside the friction cones
        tau = np.einsum("tij,ti->tj", J, c) + tau_e
        assert np.all(tau > r.tau_lower) and np.all(tau < r.tau_upper)  # strictly inside the torque limits
        # the load is the variant's: the weight of `mass` dominates h_e's force (accelerations are small)
        assert np.all(np.abs(np.linalg.norm(h_e[:, :3], axis=1) - mass * 9.81) < 0.2 * mass * 9.81)


def test_variant_names_are_readable_and_stable(tmp_path):
    spec = load_sweep(sweep_file(tmp_path))
    assert [v.name for v in spec.variants] == [
        "mu=0.8,mass=0.3", "mu=0.8,mass=0.35", "mu=0.8,mass=0.4", "mu=1.0,mass=0.3", "mu=1.0,mass=0.35",
        "mu=1.0,mass=0.4",
    ]
    assert spec.default_output == tmp_path / "mu-mass"
    assert key_labels(["contacts[*].mu", "weights.mu", "object.mass"]) == {
        "contacts[*].mu": "contacts.mu", "weights.mu": "weights.mu", "object.mass": "mass"}
    assert key_labels(['torque_limits.joints[".*_thumb_j[1-3]"]', "contacts[*].mu"]) == {
        'torque_limits.joints[".*_thumb_j[1-3]"]': "thumb_j_1_3", "contacts[*].mu": "mu"}  # a regex by its words
    # names that would collide fall back to an index
    assert variant_names([{"a": "x/y"}, {"a": "x?y"}], ["a"]) == ["v000", "v001"]


def test_sweep_file_errors_name_file_key_and_line(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(f"scenario: {N6}\ngrid:\n  contacts[*].mu: 0.5\n")
    res = invoke("sweep", bad)
    assert res.exit_code == 2
    assert f"{bad}:3: grid['contacts[*].mu']: expected a non-empty list of values" in res.stderr
    bad.write_text(f"scenario: {N6}\nzip:\n  contacts[*].mu: [0.5, 0.6]\n  object.mass: [0.3]\n")
    res = invoke("sweep", bad)
    assert res.exit_code == 2 and "equal lengths" in res.stderr


def test_local_cluster_sweep_resume_and_invalid_variant(tmp_path):
    """2 x 3 variants of the n = 6 case study (300 steps each) on a LocalCluster with 2 workers."""
    path = sweep_file(tmp_path)
    res = invoke("sweep", path, "--workers", "2")
    assert res.exit_code == 0, res.output + res.stderr
    out = tmp_path / "mu-mass"
    rows = read_summary(out / "summary.csv")
    assert len(rows) == 6 and {r["state"] for r in rows} == {"ran"}
    for r in rows:
        mu, mass = float(r["contacts[*].mu"]), float(r["object.mass"])
        check_variant_file(out / r["results"], mu, mass, 300)
        assert r["results"] == f"mu={mu},mass={mass}.h5"
        assert int(r["status_optimal"]) == 300 and float(r["feasible_fraction"]) == 1.0
        assert float(r["cone_distance_min"]) > 0 and float(r["residual_torque_min"]) > 0
        assert 0 < float(r["friction_use_peak"]) < 1 and 0 < float(r["torque_use_peak"]) < 1
        assert float(r["solve_time_p99_ms"]) >= float(r["solve_time_median_ms"]) > 0
        assert float(r["wall_time_s"]) > 0
        # the margins and uses, recomputed here from the stored wrenches and torques
        with open_results(out / r["results"]) as f:
            w = f.wrench  # (T, 6, 3): PCWF contacts
            tangential, normal = np.hypot(w[..., 0], w[..., 1]), w[..., 2]
            np.testing.assert_allclose(float(r["cone_distance_min"]), np.min(normal - tangential / mu), rtol=1e-9)
            np.testing.assert_allclose(float(r["friction_use_peak"]), np.max(tangential / (mu * normal)), rtol=1e-9)
            lo, hi, tau = f.tau_lower, f.tau_upper, f.torque
            np.testing.assert_allclose(float(r["residual_torque_min"]), np.min(np.minimum(tau - lo, hi - tau)),
                                       rtol=1e-9)
            np.testing.assert_allclose(float(r["torque_use_peak"]), np.max(np.abs(tau) / hi), rtol=1e-9)
    # more friction, more room: the peak friction use drops at every mass
    use = {(float(r["contacts[*].mu"]), float(r["object.mass"])): float(r["friction_use_peak"]) for r in rows}
    for mass in MASSES:
        assert use[(1.0, mass)] < use[(0.8, mass)]
    assert (out / "summary.parquet").is_file()
    import pyarrow.parquet as pq

    table = pq.read_table(out / "summary.parquet")
    assert table.num_rows == 6 and table.column("feasible_fraction").to_pylist() == [1.0] * 6

    # a rerun computes nothing: every variant is skipped, no results file is touched
    mtimes = {p.name: p.stat().st_mtime_ns for p in out.glob("*.h5")}
    res = invoke("sweep", path, "--workers", "2")
    assert res.exit_code == 0, res.output
    assert "6 variants: 6 skipped" in res.stdout
    assert {p.name: p.stat().st_mtime_ns for p in out.glob("*.h5")} == mtimes
    assert [r["wall_time_s"] for r in read_summary(out / "summary.csv")] == [r["wall_time_s"] for r in rows]

    # an invalid variant is a row with its error; the others are kept; exit 1
    sweep_file(tmp_path, extra="variants:\n  - contacts[*].mu: -1\n")
    res = invoke("sweep", path)
    assert res.exit_code == 1, res.output
    rows = read_summary(out / "summary.csv")
    assert len(rows) == 7 and [r["state"] for r in rows] == ["skipped"] * 6 + ["invalid"]
    assert rows[6]["variant"] == "mu=-1" and rows[6]["results"] == ""
    from gfocli.scenario import Scenario

    line = Scenario.load(N6).line("contacts[0].mu")
    assert f"{N6}:{line}: contacts[0].mu: must be > 0, got -1" in rows[6]["error"]
    assert "mu-mass.yaml: variant mu=-1: contacts[*].mu=-1" in rows[6]["error"]
    assert {p.name: p.stat().st_mtime_ns for p in out.glob("*.h5")} == mtimes


def test_never_overwrites_another_variant_and_reruns_a_partial_one(tmp_path):
    path = sweep_file(tmp_path, steps=20, mus=(1.0,), masses=(0.3, 0.4))
    out = tmp_path / "mu-mass"
    out.mkdir()
    # the file of mass=0.3 holds another run; the file of mass=0.4 is a partial run of this variant
    assert invoke("-q", "run", N6, "--set", "steps=5", "-o", out / "mu=1.0,mass=0.3.h5").exit_code == 0
    # the partial file: this variant's own run, killed outright (os._exit) after step 3, as a sweep
    # interrupted on a cluster leaves it (still flagged as open by its SWMR writer)
    partial = out / "mu=1.0,mass=0.4.h5"
    code = textwrap.dedent(f"""\
        import os
        from gfocli import inputs, run
        from gfocli.sweep import load_sweep
        v = load_sweep({str(path)!r}).variants[1]
        sc = inputs.load_scenario({str(N6)!r}, v.overrides)
        def die(k, t, result):
            if k == 3:
                os._exit(9)
        run.run(sc, inputs.solver_settings(sc),
                run.RunOptions(output={str(partial)!r}, flush_every_steps=2), on_step=die)
        """)
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    assert subprocess.run([sys.executable, "-c", code], env=env, timeout=120).returncode == 9
    with h5py.File(partial, "r", swmr=True) as f:
        # 4 steps done; on disk at least all but the last flush period (2 steps): the writer's contract
        assert 2 <= int(f.attrs["steps_done"]) <= 4 and not f.attrs["complete"]
    with pytest.raises(OSError):  # the writer's flag: a plain reader is refused
        h5py.File(partial, "r")
    before = (out / "mu=1.0,mass=0.3.h5").read_bytes()
    res = invoke("sweep", path, "--workers", "1")
    assert res.exit_code == 1, res.output
    rows = read_summary(out / "summary.csv")
    assert [r["state"] for r in rows] == ["failed", "ran"]
    assert "holds results of a different scenario; not overwritten" in rows[0]["error"]
    assert (out / "mu=1.0,mass=0.3.h5").read_bytes() == before
    check_variant_file(partial, 1.0, 0.4, 20)


def test_sweep_report_heatmap_and_links(tmp_path):
    """The report of a sweep folder: a heatmap over the two keys, a page linking each variant's report."""
    from gfocli.report.sweep import make_sweep_report

    out = tmp_path / "sweep"
    out.mkdir()
    header = ["variant", "state", "contacts[*].mu", "object.mass", "steps", "feasible_fraction",
              "cone_distance_min", "residual_torque_min", "results", "error"]
    lines = [",".join(header)]
    for mu in (0.6, 1.0):
        for mass in (0.3, 0.4, 0.5):
            ff = 1.0 if mu == 1.0 or mass < 0.5 else 0.5
            lines.append(f'"mu={mu},mass={mass}",ran,{mu},{mass},300,{ff},{mu / mass / 10},0.01,'
                         f'"mu={mu},mass={mass}.h5",')
    (out / "summary.csv").write_text("\n".join(lines) + "\n")
    # one variant has its results file: its report is made and linked
    assert invoke("-q", "run", N6, "--set", "steps=3", "--set", "solver.method=newton",
                  "-o", out / "mu=1.0,mass=0.3.h5").exit_code == 0
    res = invoke("report", out)
    assert res.exit_code == 0, res.output + res.stderr
    made = out / "report"
    assert (made / "sweep-heatmap.png").stat().st_size > 10_000
    page = (made / "report.html").read_text()
    assert page.count("<tr>") == 6 + 1 and 'href="variants/mu%3D1.0%2Cmass%3D0.3/report.html"' in page
    assert (made / "variants" / "mu=1.0,mass=0.3" / "report.html").is_file()
    # one swept key: lines
    (out / "summary.csv").write_text("\n".join(lines[:1] + lines[4:]) + "\n")  # mu = 1 only: mass varies
    made = make_sweep_report(out, tmp_path / "one", variant_reports=False)
    assert [f.name for f in made.figures] == ["sweep-lines.png"] and not made.variant_reports
    assert invoke("report", tmp_path).exit_code == 2  # not a sweep folder


def test_no_summary_column_is_called_a_margin(tmp_path):
    """``check feasibility``'s force margin [N] and torque margin [-] are other quantities than the sweep's
    cone distance and residual torque of the solution; a summary of an older gfocli reads under the new
    names."""
    from gfocli.sweep.table import UNITS, columns, read_csv

    cols = columns(["contacts[*].mu"], [{"min_residual_right": 0.1}])
    assert not [c for c in cols if "margin" in c]
    assert "cone_distance_min" in cols and "residual_torque_min" in cols
    assert UNITS["cone_distance_min"] == "N" and UNITS["residual_torque_min"] == "N m"
    old = tmp_path / "summary.csv"
    old.write_text("variant,state,steps,force_margin_min,torque_margin_min\na,ran,3,0.4,0.02\n")
    assert read_csv(old) == [{"variant": "a", "state": "ran", "steps": 3, "cone_distance_min": 0.4,
                              "residual_torque_min": 0.02}]


# -- a scheduler and a worker started as separate processes ------------------------------------------------
def _dask_cli() -> str | None:
    here = Path(sys.executable).parent / "dask"
    return str(here) if here.exists() else shutil.which("dask")


@pytest.fixture
def dask_cluster(tmp_path):
    """``dask scheduler`` and one ``dask worker`` on 127.0.0.1, as separate processes; yields the address."""
    dask = _dask_cli()
    if dask is None:
        pytest.skip("no dask command line")
    info = tmp_path / "scheduler.json"
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    procs = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                               "--scheduler-file", str(info)], env=env, stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)]
    try:
        deadline = time.monotonic() + 60
        while not info.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        worker = [dask, "worker", "--scheduler-file", str(info), "--nworkers", "1", "--nthreads", "1",
                  "--no-nanny", "--no-dashboard", "--host", "127.0.0.1"]
        procs.append(subprocess.Popen(worker, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        import json

        from dask.distributed import Client

        address = json.loads(info.read_text())["address"]
        with Client(address, timeout="30s") as client:
            client.wait_for_workers(1, timeout=60)
        yield address
    finally:
        for p in reversed(procs):  # the test's own two processes (the worker has no nanny child)
            p.kill()
        for p in procs:
            p.wait(timeout=20)


def _scheduler_sweep(tmp_path: Path, address: str, steps: int, mus, masses) -> None:
    path = sweep_file(tmp_path, steps=steps, mus=mus, masses=masses)
    res = invoke("sweep", path, "--scheduler", address)
    assert res.exit_code == 0, res.output + res.stderr
    rows = read_summary(tmp_path / "mu-mass" / "summary.csv")
    assert len(rows) == len(mus) * len(masses) and {r["state"] for r in rows} == {"ran"}
    for r in rows:
        check_variant_file(tmp_path / "mu-mass" / r["results"], float(r["contacts[*].mu"]),
                           float(r["object.mass"]), steps)
    res = invoke("sweep", path, "--scheduler", address)
    assert res.exit_code == 0 and f"{len(rows)} skipped" in res.stdout


def test_existing_scheduler_reduced(tmp_path, dask_cluster):
    """The reduced form: 2 variants of 50 steps on a separate scheduler and worker."""
    _scheduler_sweep(tmp_path, dask_cluster, 50, (1.0,), (0.3, 0.4))


@pytest.mark.slow
def test_existing_scheduler_full(tmp_path, dask_cluster):
    """The 2 x 3 sweep of 300 steps on a separate scheduler and worker."""
    _scheduler_sweep(tmp_path, dask_cluster, 300, MUS, MASSES)


def test_unreachable_scheduler_is_exit_2(tmp_path, monkeypatch):
    from gfocli.sweep import runner

    monkeypatch.setattr(runner, "CONNECT_TIMEOUT", "1s")
    res = invoke("sweep", sweep_file(tmp_path, steps=5, mus=(1.0,), masses=(0.3,)), "--scheduler",
                 "tcp://127.0.0.1:9", "--workers", "2")
    assert res.exit_code == 2  # --workers with --scheduler: a usage error
    res = invoke("sweep", sweep_file(tmp_path, steps=5, mus=(1.0,), masses=(0.3,)), "--scheduler",
                 "tcp://127.0.0.1:9")
    assert res.exit_code == 2 and "cannot reach the Dask scheduler at tcp://127.0.0.1:9" in res.stderr


def test_skipped_variants_keep_the_wall_time_they_ran_in(tmp_path):
    """A skipped variant's wall_time_s is the one measured when it ran (docs/sweeps.md), from its results
    file: also when the earlier summary.csv is gone or has no such row."""
    path = sweep_file(tmp_path, steps=5, mus=(0.8, 1.0), masses=(0.3,))
    assert invoke("sweep", path, "--workers", "1").exit_code == 0
    out = tmp_path / "mu-mass"
    ran = {r["variant"]: float(r["wall_time_s"]) for r in read_summary(out / "summary.csv")}
    assert len(ran) == 2 and all(w > 0 for w in ran.values())
    res = invoke("sweep", path, "--workers", "1")  # with the summary: its values, as they were
    assert res.exit_code == 0 and "2 variants: 2 skipped" in res.stdout, res.output
    assert {r["variant"]: float(r["wall_time_s"]) for r in read_summary(out / "summary.csv")} == ran

    recorded = {}
    for r in ran:  # what each run recorded in its file, just before closing it
        with open_results(out / f"{r}.h5") as f:
            recorded[r] = float(f.attrs["time_wall"])
        assert 0 < recorded[r] <= ran[r] and recorded[r] == pytest.approx(ran[r], abs=0.5)
    (out / "summary.csv").unlink()
    res = invoke("sweep", path, "--workers", "1")
    assert res.exit_code == 0 and "2 variants: 2 skipped" in res.stdout, res.output
    rows = read_summary(out / "summary.csv")
    assert {r["state"] for r in rows} == {"skipped"}
    assert {r["variant"]: float(r["wall_time_s"]) for r in rows} == recorded


def test_sweep_help_has_examples():
    res = invoke("sweep", "--help")
    assert res.exit_code == 0 and "gfo sweep sweeps/mu-mass.yaml --scheduler tcp://" in res.output
    assert "--workers" in res.output and "summary.csv" in res.output


def test_missing_extra_names_it(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "dask.distributed", None)  # as if dask.distributed were not installed
    res = invoke("sweep", sweep_file(tmp_path, steps=5, mus=(1.0,), masses=(0.3,)))
    assert res.exit_code == 2
    assert "gfo sweep needs dask.distributed: pip install 'gfocli[sweep]'" in res.stderr
    assert "(from a clone: pip install -e '.[sweep]')" in res.stderr  # what a clone of the repository needs
    assert not (tmp_path / "mu-mass").exists()


def test_interrupted_sweep_keeps_finished_variants_and_resumes(tmp_path):
    """SIGINT while the second variant runs: exit 130, the first variant's row and file are kept, the
    second is pending (resuming is tested above: a rerun skips complete files, runs partial ones)."""
    import signal

    path = tmp_path / "stop.yaml"
    path.write_text(textwrap.dedent(f"""\
        scenario: {N6}
        set: {{solver.method: newton, "contacts[*].mu": 1.0}}
        zip:
          steps: [20, 10001]
        """))
    out = tmp_path / "stop"
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen([sys.executable, "-m", "gfocli.cli", "sweep", str(path), "--workers", "1"], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.2)
        if (out / "summary.csv").is_file() and any(r["state"] == "ran" for r in read_summary(out / "summary.csv")):
            proc.send_signal(signal.SIGINT)
            break
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stdout + stderr
    assert "interrupted: the finished variants are kept" in stderr
    rows = read_summary(out / "summary.csv")
    assert [r["state"] for r in rows] == ["ran", "pending"]
    first = out / "steps=20.h5"
    with open_results(first) as r:
        assert r.complete and r.steps_done == 20
    # the second, cut short: no file yet, or a partial one of this variant, which a rerun runs again; or,
    # when its worker finished it while the cluster shut down (a 10 s run takes about 2 s), a complete
    # one, which a rerun skips
    from gfocli import inputs
    from gfocli.sweep.runner import existing

    text = inputs.load_scenario(N6, load_sweep(path).variants[1].overrides).text
    assert existing(out / "steps=10001.h5", text) in ("missing", "partial", "complete")


def test_a_failed_variant_keeps_its_completed_steps(tmp_path, monkeypatch):
    """A run that fails mid-way (here the solver raising at step 7) is a failed row that counts the steps it
    completed, and its partial file keeps them (issue 18)."""
    from gfocli.solvers.sequence import SequenceSolver
    from gfocli.sweep import runner

    path = sweep_file(tmp_path, steps=20, mus=(1.0,), masses=(0.3,))
    variant = load_sweep(path).variants[0]
    solve = SequenceSolver.solve
    calls = {"n": 0}

    def failing(self, problem):
        calls["n"] += 1
        if calls["n"] > 7:
            raise RuntimeError("a solver that broke")
        return solve(self, problem)

    monkeypatch.setattr(SequenceSolver, "solve", failing)
    monkeypatch.setattr(SequenceSolver, "solve_block", lambda self, template, steps, start, out, stats: start)
    output = tmp_path / "v.h5"
    row = runner.run_variant(str(N6), variant.overrides, str(output), variant.name)
    assert row["state"] == "failed"
    assert row["error"] == "internal error: RuntimeError: a solver that broke"
    assert row["steps"] >= 5 and row["steps_total"] == 20  # the flushed part of the 7 completed steps
    assert row["wall_time_s"] > 0
    with open_results(output) as r:
        assert r.steps_done == row["steps"] and not r.complete
        assert np.all(np.asarray(r.status)[: r.steps_done] == int(Status.OPTIMAL))
