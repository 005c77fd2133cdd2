"""``gfo check feasibility -o FILE.h5``: the margins file (the margin datasets of ``gfo run --margins`` without
forces), what reads it (report, export, view, xarray) and its output policy."""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from gfocli import inputs
from gfocli.analysis.check import check_feasibility
from gfocli.analysis.feasibility import load_margins
from gfocli.cli import cli
from gfocli.exceptions import ResultsFileError
from gfocli.results import open_results
from gfocli.results.layout import MARGIN_DATASETS

REPO = Path(__file__).resolve().parents[1]
TRI = REPO / "scenarios" / "tri-allegro-ball.yaml"
#: mu 0.21 (0.2 in the issue: every one of 40 steps infeasible): the first 33 steps infeasible, then feasible
SETS = ("--set", "contacts[*].mu=0.21", "--set", "torque_limits.default=0.1", "--set", "steps=40")


def invoke(*args: str | Path):
    return CliRunner().invoke(cli, [str(a) for a in args])


def one_line_error(result) -> str:
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("gfo: error: "), lines[0]
    return lines[0]


@pytest.fixture(scope="module")
def margins_file(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    """The margins file of the tri-allegro check and the check's ``--json`` (printed by the same command)."""
    out = tmp_path_factory.mktemp("check") / "margins.h5"
    res = invoke("check", "feasibility", TRI, *SETS, "--json", "-o", out)
    assert res.exit_code == 1, res.output + res.stderr  # infeasible steps
    doc = json.loads(res.stdout)
    assert doc["output"] == str(out)
    return out, doc


def _column(per_step: list[dict], which: str) -> np.ndarray:
    return np.array([np.nan if s[which]["margin"] is None else s[which]["margin"] for s in per_step])


def test_the_file_holds_the_margins_json_prints(margins_file):
    out, doc = margins_file
    per_step = doc["per_step"]
    assert 0 < doc["feasible_steps"] < len(per_step) == 40
    with open_results(out) as r:
        assert r.contents == "margins" and not r.has_forces and r.has_margins and r.complete
        assert r.steps_done == 40 and r.solver == "load-margins/clarabel"
        np.testing.assert_array_equal(r.time, [s["t"] for s in per_step])
        for which, stored in (("force", r.force_margin), ("torque", r.torque_margin)):
            np.testing.assert_array_equal(stored, _column(per_step, which))  # exactly
            assert list(r.margin_status(which)) == [s[which]["status"] for s in per_step]
            for k in range(40):
                named = r.margin_binding(k, which)
                assert set(named.split(", ")) - {"nothing"} == set(per_step[k][which]["binding"])
        feasible = (r.force_margin > 0) & (r.torque_margin > 0)
        assert list(feasible) == [s["feasible"] for s in per_step]
    with h5py.File(out, "r") as f:
        assert f.attrs["contents"] == "margins" and not f.attrs["store_problem"]
        per_step_sets = {name for name, ds in f.items() if isinstance(ds, h5py.Dataset)}
        assert "contact" not in f or "wrench" not in f["contact"]
        assert not any(name in f for name in ("solver", "problem", "hand/wrench", "joint/torque", "contact/drift"))
        for name in MARGIN_DATASETS:
            assert f[name].shape[0] == 40 and f[name].fletcher32
        assert "time" in per_step_sets
        for name in ("contact/name", "contact/mu", "contact/friction_reserve", "joint/name", "joint/hand", "hand/name"):
            assert name in f
        for name in ("/", *MARGIN_DATASETS):
            assert "gfocli_digest" in f[name].attrs


def test_the_text_output_names_the_file(margins_file, tmp_path):
    out = tmp_path / "again.h5"
    plain = invoke("check", "feasibility", TRI, *SETS)
    res = invoke("check", "feasibility", TRI, *SETS, "-o", out)
    assert res.exit_code == plain.exit_code == 1
    assert res.stdout.startswith(plain.stdout)
    assert res.stdout[len(plain.stdout):] == f"  margins of 40 steps -> {out}\n"
    again = invoke("check", "feasibility", TRI, *SETS, "-o", out)
    assert again.stdout.endswith(f"-> {out} (replaced the earlier results file)\n")
    assert "output" not in json.loads(invoke("check", "feasibility", TRI, *SETS, "--json").stdout)


def test_margins_equal_gfo_run_margins(margins_file, tmp_path):
    out, _ = margins_file
    run = tmp_path / "run.h5"
    res = invoke("-q", "run", TRI, *SETS, "--margins", "-o", run)
    assert res.exit_code == 1, res.output + res.stderr
    with open_results(out) as m, open_results(run) as r:
        assert r.contents == "forces" and r.has_forces
        for which in ("force", "torque"):
            np.testing.assert_allclose(getattr(m, f"{which}_margin"), getattr(r, f"{which}_margin"), rtol=0,
                                       atol=1e-9)
            assert m.margin_status(which) == r.margin_status(which)
            for name in (f"margin/{which}_binding_contact", f"margin/{which}_binding_joint"):
                np.testing.assert_array_equal(m.read(name), r.read(name))
        assert m.joint_hands == r.joint_hands and m.hands == r.hands
    with h5py.File(run, "r") as f:
        assert f.attrs["contents"] == "forces"


def test_report_of_a_margins_file(margins_file, tmp_path):
    out, doc = margins_file
    rep = tmp_path / "rep"
    res = invoke("report", out, "-o", rep)
    assert res.exit_code == 0, res.output + res.stderr
    text = res.stdout
    worst = doc["worst"]["force"]
    assert f"feasible steps (exact margins)    {doc['feasible_steps']} of 40" in text
    at = f"{worst['margin']:.4g} N at t = {worst['t']:.4g} s (step {worst['step']})"
    assert f"worst force margin [N]            {at}" in text
    assert "worst torque margin [-]" in text and "infeasible steps (exact margins)  33 steps in 1 interval" in text
    assert "margins only (gfo check feasibility -o)" in text
    assert "nan" not in text.split("figure:")[0]
    assert (rep / "margins.png").is_file() and (rep / "report.html").is_file()
    assert sorted(p.name for p in rep.iterdir()) == ["margins.png", "report.html"]
    assert "note: margins: margins only (gfo check feasibility -o), no forces" in text
    html = (rep / "report.html").read_text()
    assert "worst force margin" in html and "data:image/png" in html


def test_report_of_a_run_and_a_margins_file_together(margins_file, tmp_path):
    from gfocli.report import make_report

    out, _ = margins_file
    run = tmp_path / "run.h5"
    assert invoke("-q", "run", TRI, *SETS, "--margins", "-o", run).exit_code == 1
    made = make_report([run, out], tmp_path / "both", labels=["run", "check"])
    names = [p.name for p in made.figures]
    assert "margins.png" in names and "solve_time.png" in names
    assert any(n.startswith("check: margins only") for n in made.notes)
    run_summary, check_summary = made.summaries
    assert run_summary.margins is not None and check_summary.contents == "margins"
    assert run_summary.margins.force.step == check_summary.margins.force.step
    assert abs(run_summary.margins.force.margin - check_summary.margins.force.margin) <= 1e-9


def test_plot_margins_of_a_margins_file_has_the_exact_panels_only(margins_file):
    from gfocli.report.margins import plot_margins

    out, _ = margins_file
    with open_results(out) as r:
        fig = plot_margins([("check", r)])
        assert len(fig.axes) == 2
        assert [ax.get_ylabel() for ax in fig.axes] == ["force margin [N]", "torque margin [-]"]


def test_view_export_and_xarray_of_a_margins_file(margins_file, tmp_path):
    out, _ = margins_file
    res = invoke("view", out, "-o", tmp_path / "v.html")
    assert res.exit_code == 2
    assert one_line_error(res) == f"gfo: error: {out}: holds margins only (gfo check feasibility -o): no forces to draw"
    res = invoke("export", out, "-o", tmp_path / "m.csv")
    assert res.exit_code == 0, res.output + res.stderr
    header = (tmp_path / "m.csv").read_text().splitlines()[0].split(",")
    assert header[:3] == ["step", "time [s]", "margin_force [N]"] and "status" not in header
    with open_results(out) as r:
        with pytest.raises(ResultsFileError, match="holds margins only .*: no contact/wrench"):
            _ = r.wrench
        with pytest.raises(ResultsFileError, match="holds margins only .*: no solver/status"):
            _ = r.status_codes
        pytest.importorskip("xarray")
        ds = r.to_xarray()
        assert "margin_force" in ds.data_vars and "contact_wrench" not in ds.data_vars
        np.testing.assert_array_equal(ds["margin_force"].values, r.force_margin)


def test_store_problem_rebuilds_every_step(tmp_path):
    out = tmp_path / "p.h5"
    sets = (*SETS[:4], "--set", "steps=6")
    res = invoke("-q", "check", "feasibility", TRI, *sets, "-o", out, "--store-problem")
    assert res.exit_code == 1, res.output + res.stderr
    with open_results(out) as r:
        assert r.has_problem and r.steps_done == 6
        for k in (0, 5):
            m = load_margins(r.problem(k))
            assert m.force.margin == pytest.approx(float(r.force_margin[k]), abs=1e-9)
    res = invoke("check", "feasibility", TRI, "--store-problem")
    assert res.exit_code == 2 and "--store-problem needs -o" in res.stderr
    res = invoke("check", "feasibility", TRI, "--find", "mu", "-o", out)
    assert res.exit_code == 2 and "--find writes no file" in res.stderr


def test_a_corrupt_or_foreign_output_is_refused(tmp_path):
    notes = tmp_path / "notes.h5"
    notes.write_text("my notes")
    folder = tmp_path / "folder.h5"
    folder.mkdir()
    with h5py.File(tmp_path / "other.h5", "w") as f:
        f["x"] = 1
    other = tmp_path / "other.h5"
    for target, why in ((notes, "is not a gfocli results file"), (other, "not a gfocli results file"),
                        (TRI, "is an input of the scenario")):
        before = target.read_bytes() if target.is_file() else None
        res = invoke("check", "feasibility", TRI, *SETS, "-o", target)
        assert res.exit_code == 2, res.output + res.stderr
        line = one_line_error(res)
        assert why in line and "refusing to overwrite" in line, line
        if before is not None:
            assert target.read_bytes() == before
        assert not res.stdout
    # a folder: refused by the option, as gfo run's -o
    res, run = (invoke(*cmd, TRI, *SETS, "-o", folder) for cmd in (("check", "feasibility"), ("run",)))
    assert res.exit_code == run.exit_code == 2
    assert "is a directory" in res.stderr.splitlines()[-1] and "is a directory" in run.stderr.splitlines()[-1]
    assert list(folder.iterdir()) == []


def test_a_file_that_says_margins_but_lacks_them_is_corrupt(margins_file, tmp_path):
    import shutil

    out, _ = margins_file
    broken = tmp_path / "broken.h5"
    shutil.copy(out, broken)
    with h5py.File(broken, "a") as f:
        del f["margin/torque"]
    with pytest.raises(ResultsFileError, match="missing datasets of a margins file: margin/torque"):
        open_results(broken)
    shutil.copy(out, broken)
    with h5py.File(broken, "a") as f:
        f.attrs.modify("contents", "nothing")
    with pytest.raises(ResultsFileError, match="contents = 'nothing'"):
        open_results(broken)


def test_an_interrupted_check_keeps_a_partial_file(tmp_path):
    scenario = inputs.load_scenario(TRI, list(SETS[1::2]))
    out = tmp_path / "partial.h5"

    def stop_after_7(k, t, m):
        if k == 6:
            raise KeyboardInterrupt

    report = check_feasibility(scenario, output=out, on_step=stop_after_7, flush_every_steps=3)
    assert report.interrupted and len(report.steps) == report.steps_saved == 7 and report.steps_total == 40
    with open_results(out) as r:
        assert r.partial and r.steps_done == 7 and r.steps_total == 40 and r.contents == "margins"
        np.testing.assert_array_equal(r.force_margin, [s.force.margin for s in report.steps])
    summary = invoke("report", out, "-o", tmp_path / "rep")
    assert summary.exit_code == 0 and "PARTIAL (the check did not finish)" in summary.stdout
