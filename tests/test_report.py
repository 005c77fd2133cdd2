"""Report: summary numbers of a synthetic run, terminal text, figures and the self-contained HTML."""

from __future__ import annotations

import base64
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

# the synthetic two-contact run lives with the results-file tests (tests/ is on sys.path under pytest)
from test_results import (
    INFEASIBLE_STEP,
    synthetic_step,
    synthetic_writer,
    write_mixed,
    write_synthetic,
)

from gfocli.exceptions import GfoError, ResultsFileError
from gfocli.report import ReportOutput, format_summary, make_report, summarise
from gfocli.report.figures import FIGURES
from gfocli.results import open_results

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def expected(steps: range) -> dict[str, np.ndarray]:
    """The per-step quantities of the synthetic run, computed here from the problems, not the file."""
    wrench, torque, residual, times = [], [], [], []
    for k in steps:
        problem, result = synthetic_step(k)
        times.append(result.solve_time)
        if k == INFEASIBLE_STEP:
            continue
        wrench.append(np.linalg.norm(result.c))
        torque.append(np.linalg.norm(problem.torque(result.c)))
        residual.append(problem.residuals(result.c))
    return {
        "wrench": np.array(wrench),
        "torque": np.array(torque),
        "residual": np.array(residual),
        "time_ms": 1e3 * np.array(times),
    }


def test_summary_numbers(tmp_path: Path) -> None:
    path = write_synthetic(tmp_path / "run.h5")
    ref = expected(range(10))
    with open_results(path) as r:
        s = summarise(r)
    assert s.label == "run" and s.scenario == "synthetic squeeze" and s.solver == "test"
    assert (s.steps_done, s.steps_total, s.complete, s.partial) == (10, 10, True, False)
    # steps 0, 3, 6, 9 hit the iteration cap, step 4 is infeasible
    assert s.status_counts == {"optimal": 5, "max-iterations": 4, "infeasible": 1, "numerical-error": 0}
    assert s.wrench_norm.min == pytest.approx(ref["wrench"].min())
    assert s.wrench_norm.median == pytest.approx(np.median(ref["wrench"]))
    assert s.wrench_norm.max == pytest.approx(ref["wrench"].max())
    assert s.wrench_norm.count == 9
    assert s.torque_norm.max == pytest.approx(ref["torque"].max())
    assert s.min_residual == pytest.approx(ref["residual"].min())
    # right hand: joints 0-1; left: 2-3 and left_wrist (by name)
    res = ref["residual"]
    assert s.min_residual_per_hand["right"] == pytest.approx(res[:, [0, 1, 5, 6]].min())
    assert s.min_residual_per_hand["left"] == pytest.approx(res[:, [2, 3, 4, 7, 8, 9]].min())
    assert s.violation_steps == 0 and s.violation_joints == 0
    assert s.solve_time_ms.median == pytest.approx(np.median(ref["time_ms"]))
    assert s.solve_time_ms.p90 == pytest.approx(np.percentile(ref["time_ms"], 90))
    assert s.solve_time_ms.max == pytest.approx(10.0)
    assert s.iterations.max == 19 and s.iterations_initial.max == 50
    ls = s.load_sharing
    assert ls["right"].min + ls["left"].max == pytest.approx(1.0)
    assert 0 < ls["left"].min < ls["right"].min < 1
    assert s.to_dict()["partial"] is False


def write_violating(path: Path, steps: int = 8, violate_from: int = 5) -> Path:
    """Steps ``violate_from``... have the upper limit of r_j0 below its torque (a run without torque
    constraints would do that)."""
    with synthetic_writer(path, steps) as w:
        for k in range(steps):
            problem, result = synthetic_step(k + 5 if k >= INFEASIBLE_STEP else k)
            if k >= violate_from:
                tau_H = problem.tau_H.copy()
                tau_H[0] = problem.torque(result.c)[0] - 0.05 * k
                problem = replace(problem, tau_H=tau_H)
                result = replace(result, tau_R=problem.residuals(result.c))
            w.write_step(k, 0.01 * k, problem, result)
    return path


def test_summary_violations(tmp_path: Path) -> None:
    with open_results(write_violating(tmp_path / "viol.h5")) as r:
        s = summarise(r)
    assert s.violation_steps == 3 and s.violation_joints == 1 and s.violating_joints == ("r_j0",)
    assert s.min_residual == pytest.approx(-0.05 * 7)
    assert s.min_residual_per_hand["right"] == pytest.approx(-0.05 * 7)
    assert s.min_residual_per_hand["left"] > 0
    text = format_summary(s)
    assert "3 steps, 1 joints (r_j0)" in text


def test_format_summary(tmp_path: Path) -> None:
    path = write_synthetic(tmp_path / "part.h5", steps=10, done=3)
    with open_results(path) as r:
        text = format_summary(summarise(r))
    assert "3/10 steps, PARTIAL" in text and "WARNING: partial" in text
    for key in (
        "status",
        "optimal 2",
        "contact wrench norm [N]",
        "joint torque norm [N m]",
        "min residual torque [N m]",
        "load sharing, right hand",
        "solve time per step [ms]",
        "p90",
        "iterations",
    ):
        assert key in text, key


def check_report(out: ReportOutput, out_dir: Path) -> str:
    assert [p.name for p in out.figures] == [f"{name}.png" for name in FIGURES]
    for png in out.figures:
        assert png.parent == out_dir and png.read_bytes()[:8] == PNG_MAGIC
    html = out.html.read_text()
    uris = re.findall(r'src="data:image/png;base64,([^"]+)"', html)
    assert len(uris) == len(FIGURES)
    for uri, png in zip(uris, out.figures, strict=True):
        assert base64.b64decode(uri) == png.read_bytes()
    assert '<img src="file' not in html and "href=" not in html  # self-contained
    return html


def test_make_report_single(tmp_path: Path) -> None:
    path = write_synthetic(tmp_path / "run.h5")
    out = make_report([path], tmp_path / "rep")
    html = check_report(out, tmp_path / "rep")
    assert "data:image/png;base64" in html
    assert "synthetic squeeze" in html and "test" in html and "10/10 steps, complete" in html
    assert "Partial results" not in html
    assert len(out.summaries) == 1 and out.summaries[0].label == "run"


def test_make_report_overlay_and_partial(tmp_path: Path) -> None:
    a = write_synthetic(tmp_path / "with_limits.h5")
    b = write_synthetic(tmp_path / "b" / "without.h5", steps=10, done=4)
    out = make_report([a, b], tmp_path / "overlay")
    html = check_report(out, tmp_path / "overlay")
    assert [s.label for s in out.summaries] == ["with_limits", "without"]
    assert "with_limits" in html and "without" in html
    assert 'class="banner"' in html and "holds 4 of 10 steps" in html
    out = make_report([a, b], tmp_path / "labelled", labels=["limits", "no limits"])
    assert [s.label for s in out.summaries] == ["limits", "no limits"]
    with pytest.raises(GfoError, match="1 labels given for 2 results files"):
        make_report([a, b], tmp_path / "x", labels=["one"])


def test_make_report_bad_file(tmp_path: Path) -> None:
    with pytest.raises(ResultsFileError, match="no such file"):
        make_report([tmp_path / "missing.h5"], tmp_path / "rep")


def test_make_report_long_run(tmp_path: Path) -> None:
    """30,000 steps: drawn subsampled, summarised over every step."""
    T = 30_000
    base = [synthetic_step(k) for k in range(10)]
    path = tmp_path / "long.h5"
    with synthetic_writer(path, T, store_problem=False, flush_every_steps=5000) as w:
        for k in range(T):
            w.write_step(k, 1e-3 * k, *base[k % 10])
    out = make_report([path], tmp_path / "rep")
    check_report(out, tmp_path / "rep")
    s = out.summaries[0]
    assert s.steps_done == T and s.wrench_norm.count == T - T // 10
    assert s.status_counts["infeasible"] == T // 10


def test_make_report_mixed_grasp(tmp_path: Path) -> None:
    path, _, _ = write_mixed(tmp_path / "mixed.h5")
    out = make_report([path], tmp_path / "rep")
    check_report(out, tmp_path / "rep")
    assert out.summaries[0].units["wrench_norm"] == "N, N m"
