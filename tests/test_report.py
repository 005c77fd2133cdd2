"""Report: summary numbers of a synthetic run, terminal text, figures and the self-contained HTML."""

from __future__ import annotations

import base64
import re
from dataclasses import replace
from pathlib import Path

import h5py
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
from gfocli.model.solve_result import Status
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
    ls = s.torque_margin_share
    assert ls["right"].min + ls["left"].max == pytest.approx(1.0)
    assert 0 < ls["left"].min < ls["right"].min < 1
    assert s.load_share["right"].median + s.load_share["left"].median == pytest.approx(1.0)
    assert s.hand_force["right"].max > 0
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
        "load share, right hand",
        "torque-margin share (35), right hand",
        "solve time per step [ms]",
        "p90",
        "iterations",
    ):
        assert key in text, key


#: the synthetic runs have a constant number of active constraints: that figure is a line of the report
CONSTANT = ("active_constraints",)


def check_report(out: ReportOutput, out_dir: Path, left_out: tuple[str, ...] = CONSTANT) -> str:
    names = [name for name in FIGURES if name not in left_out]
    assert [p.name for p in out.figures] == [f"{name}.png" for name in names]
    for png in out.figures:
        assert png.parent == out_dir and png.read_bytes()[:8] == PNG_MAGIC
    html = out.html.read_text()
    uris = re.findall(r'src="data:image/png;base64,([^"]+)"', html)
    assert len(uris) == len(names)
    for uri, png in zip(uris, out.figures, strict=True):
        assert base64.b64decode(uri) == png.read_bytes()
    assert '<img src="file' not in html and "href=" not in html  # self-contained
    for name in names:  # a caption and a sentence per figure
        assert FIGURES[name].about.split(";")[0][:40].replace("'", "&#x27;") in html, name
    for note in out.notes:
        assert note.split("(")[0] in html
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


# -- figures ---------------------------------------------------------------------------------------------
def _runs(*paths: Path) -> list:
    return [(p.stem, open_results(p)) for p in paths]


def test_friction_and_torque_use_values(tmp_path: Path) -> None:
    """||c_t|| / (mu c_z) and |tau - mid| / half range, against the synthetic steps' own numbers."""
    from gfocli.report.figures import friction_use, torque_use

    with open_results(write_synthetic(tmp_path / "run.h5")) as r:
        use_c = friction_use(r, 0)
        use_tau, joints = torque_use(r)
    assert joints == [0, 1, 2, 3, 4]
    for k in range(10):
        problem, result = synthetic_step(k)
        if k == INFEASIBLE_STEP:
            assert np.isnan(use_c[k]) and np.isnan(use_tau[k]).all()
            continue
        c = result.c
        assert use_c[k] == pytest.approx(np.hypot(c[0], c[1]) / (0.5 * c[2]), rel=1e-12)
        tau = problem.torque(c)
        mid, half = 0.5 * (problem.tau_H + problem.tau_L), 0.5 * (problem.tau_H - problem.tau_L)
        np.testing.assert_allclose(use_tau[k], np.abs(tau - mid) / half, rtol=1e-12, atol=1e-15)


def test_every_time_plot_marks_the_steps_not_optimal(tmp_path: Path) -> None:
    """Steps 0, 3, 6, 9 stop at the iteration cap, step 4 is infeasible: ticks at those times."""
    from gfocli.report.figures import plot_friction_use, plot_min_residual, plot_norms, plot_torque_use

    runs = _runs(write_synthetic(tmp_path / "run.h5"))
    for draw in (plot_norms, plot_min_residual, plot_friction_use, plot_torque_use):
        fig = draw(runs)
        marks = {}
        for ax in fig.axes:
            for line in ax.get_lines():
                if line.get_label().startswith("step "):
                    marks.setdefault(line.get_label(), set()).update(np.round(line.get_xdata(), 9).tolist())
        assert marks == {"step max-iterations": {0.0, 0.03, 0.06, 0.09}, "step infeasible": {0.04}}, draw.__name__
        assert all(ax.get_legend() is None for ax in fig.axes) and fig.legends  # legends below the axes


def test_no_offset_tick_labels(tmp_path: Path) -> None:
    from gfocli.report.figures import _figure, _no_offsets

    def offset_text(fix: bool) -> str:
        fig, axes = _figure()
        ax = axes[0, 0]
        ax.plot([0, 1, 2], [5.725, 5.725 + 1e-5, 5.725 + 2e-5])
        if fix:
            _no_offsets(fig)
        fig.canvas.draw()
        return ax.yaxis.get_offset_text().get_text()

    assert offset_text(False) != ""  # matplotlib would write "+5.725" over the axis
    assert offset_text(True) == ""


def test_solve_time_ecdf_draws_the_budget(tmp_path: Path) -> None:
    from gfocli.report.figures import plot_solve_time

    fig = plot_solve_time(_runs(write_synthetic(tmp_path / "run.h5")))
    ax = fig.axes[0]
    budget = [ln for ln in ax.get_lines() if ln.get_label().startswith("real-time budget")]
    assert len(budget) == 1 and budget[0].get_xdata()[0] == pytest.approx(10.0)  # dt = 0.01 s
    ecdf = [ln for ln in ax.get_lines() if "within dt" in ln.get_label()][0]
    # solve times 1..10 ms, step 4: 2 ms -> every step within 10 ms
    assert "100.0 % within dt" in ecdf.get_label()
    assert ecdf.get_ydata()[-1] == pytest.approx(1.0)


def _edit(path: Path, name: str, values) -> None:
    with h5py.File(path, "r+") as f:
        f[name][...] = values


def _only(monkeypatch: pytest.MonkeyPatch, *names: str) -> None:
    """Draw only these figures (the others are tested elsewhere; each costs a second or more)."""
    from gfocli.report import figures

    monkeypatch.setattr(figures, "FIGURES", {n: FIGURES[n] for n in names})


def test_one_hand_has_no_load_share_figure(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from test_results import JOINTS, SCENARIO

    from gfocli.model.contacts import ContactSet
    from gfocli.results import ResultsWriter

    one = ContactSet(models=("pcwf", "pcwf"), mu=np.array([0.5, 0.7]), mu_t=np.ones(2), names=("thumb", "index"),
                     hands=("right", "right"))
    path = tmp_path / "one.h5"
    with ResultsWriter(path, scenario_text=SCENARIO, solver_name="test", contacts=one, joint_names=JOINTS,
                       steps_total=5) as w:
        for k in range(5):
            w.write_step(k, 0.01 * k, *synthetic_step(k))
    _only(monkeypatch, "min_residual", "load_share")
    out = make_report([path], tmp_path / "rep")
    assert [p.name for p in out.figures] == ["min_residual.png"]
    assert out.notes == ["One hand: no load to share."] and "One hand: no load to share" in out.html.read_text()
    assert out.summaries[0].load_share == {} and out.summaries[0].torque_margin_share == {}
    text = format_summary(out.summaries[0])
    assert "load share" not in text and "torque-margin" not in text


def test_active_constraints_figure_only_when_the_count_changes(tmp_path: Path) -> None:
    from gfocli.report.figures import plot_active_constraints, skipped_note

    path = write_synthetic(tmp_path / "run.h5")
    with open_results(path) as r:
        assert plot_active_constraints([("run", r)]) is None
        assert skipped_note("active_constraints", [("run", r)]).startswith(
            "Active torque constraints constant over every step (run: 10)")
        assert re.search(r"active torque constraints +10 at every step", format_summary(summarise(r)))
    _edit(path, "solver/active_constraints", np.arange(10))
    with open_results(path) as r:
        fig = plot_active_constraints([("run", r)])
        assert fig is not None
        np.testing.assert_array_equal(fig.axes[0].get_lines()[0].get_ydata(), np.arange(10))
        assert "min 0  median 4  max 9" in format_summary(summarise(r))


@pytest.mark.parametrize("fmt, magic", [("svg", b"<?xml"), ("pdf", b"%PDF")])
def test_figure_formats(tmp_path: Path, fmt: str, magic: bytes, monkeypatch: pytest.MonkeyPatch) -> None:
    _only(monkeypatch, "min_residual", "solve_time")
    out = make_report([write_synthetic(tmp_path / "run.h5")], tmp_path / "rep", fmt=fmt)
    assert len(out.figures) == 2
    assert all(p.suffix == f".{fmt}" and p.read_bytes()[: len(magic)] == magic for p in out.figures)
    html = out.html.read_text()
    mime = "image/svg+xml" if fmt == "svg" else "image/png"  # a PDF is embedded as its PNG rendering
    uris = re.findall(rf'src="data:{re.escape(mime)};base64,([^"]+)"', html)
    assert len(uris) == len(out.figures)
    if fmt == "svg":
        assert base64.b64decode(uris[0]) == out.figures[0].read_bytes()
    else:
        assert base64.b64decode(uris[0])[:8] == PNG_MAGIC


def test_report_folder_that_cannot_be_written(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(GfoError, match="cannot write the report there"):
        make_report([write_synthetic(tmp_path / "run.h5")], blocker / "rep")


def test_joints_grouped_by_hand_and_finger(tmp_path: Path) -> None:
    from gfocli.report.fingers import finger_by_name, joint_order

    assert finger_by_name("right_index_j2", "right") == "index" and finger_by_name("h1_joint_3.0", "h1") == "joint"
    with open_results(write_synthetic(tmp_path / "run.h5")) as r:
        order, groups = joint_order(r, [4, 3, 2, 1, 0])
    assert order == [0, 1, 2, 3, 4]  # right hand first (r_j0, r_j1), then left (l_j0, l_j1, left_wrist)
    assert [g[0] for g in groups] == ["right", "right", "left", "left", "left"]
    # fingers from J: r_j* move right_thumb, l_j* left_thumb, left_wrist no contact
    assert groups[:2] == [("right", "right_thumb")] * 2 and groups[2] == groups[3] == ("left", "left_thumb")
    assert groups[4] == ("left", "")
    # without the problem data, by name
    with open_results(write_synthetic(tmp_path / "lean.h5", store_problem=False)) as r:
        order, groups = joint_order(r, [4, 3, 2, 1, 0])
    assert order == [0, 1, 2, 3, 4]
    assert groups[2] == groups[3] == ("left", "l") and groups[4] == ("left", "wrist")


# TIAGo-style names: the name rule makes every hand joint its own finger and lumps the arms together
FINGER_JOINTS = ("torso_lift_joint", "arm_1_joint", "hand_index_virtual_1_joint", "hand_thumb_virtual_1_joint",
                 "hand_index_virtual_2_joint", "hand_thumb_virtual_2_joint", "hand_index_virtual_3_joint",
                 "arm_1_joint_b", "arm_2_joint_b")
#: the contacts each joint moves (right_thumb 0, right_index 1, left_tip 2)
FINGER_MOVES = ((0, 1, 2), (0, 1), (1,), (0,), (1,), (0,), (1,), (2,), (2,))


def _finger_file(path: Path, store_problem: bool = True) -> Path:
    from test_results import SCENARIO

    from gfocli.model.contacts import ContactSet
    from gfocli.model.grasp import grasp_matrix
    from gfocli.model.problem import GraspProblem, Weights
    from gfocli.model.solve_result import SolveResult
    from gfocli.results import ResultsWriter

    cs = ContactSet(models=("pcwf",) * 3, mu=np.full(3, 0.8), mu_t=np.ones(3),
                    names=("right_thumb", "right_index", "left_tip"), hands=("right", "right", "left"))
    positions = np.array([[0.03, 0.0, 0.0], [0.0, 0.03, 0.0], [-0.03, 0.0, 0.0]])
    rotations = np.array([[[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]],
                          [[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]],
                          [[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]]])
    N = len(FINGER_JOINTS)
    rng = np.random.default_rng(7)
    with ResultsWriter(path, scenario_text=SCENARIO, solver_name="test", contacts=cs, joint_names=FINGER_JOINTS,
                       steps_total=4, store_problem=store_problem) as w:
        for k in range(4):
            J = np.zeros((9, N))
            for j, moved in enumerate(FINGER_MOVES):
                for i in moved:
                    J[3 * i:3 * i + 3, j] = 0.01 + 0.02 * rng.random(3)
            c = np.array([0.1, 0.0, 2.0, 0.0, 0.1, 2.0, -0.1, 0.0, 2.0]) * (1 + 0.1 * k)
            G = grasp_matrix(cs, positions, rotations)
            problem = GraspProblem(contacts=cs, G=G, J=J, h_e=G @ c, tau_e=np.zeros(N), tau_L=np.full(N, -1.0),
                                   tau_H=np.full(N, 1.0), weights=Weights(w_pf=1.0, w_pt=1.0, w_bF=1.0, w_bT=0.01),
                                   joint_names=FINGER_JOINTS)
            result = SolveResult(status=Status.OPTIMAL, c=c, tau=problem.torque(c), tau_R=problem.residuals(c),
                                 objective=1.0, kkt_residual=1e-9, lambda_min=0.5, iterations_initial=0,
                                 iterations=3, solve_time=1e-3, n_active=2 * N, solver="test")
            w.write_step(k, 0.01 * k, problem, result)
    return path


def test_torque_use_rows_grouped_by_finger_from_the_jacobian(tmp_path: Path) -> None:
    """Joints moving the same contacts are one finger, whatever their names: the right arm joint, then the
    thumb's joints, the index's, the left arm's, and the torso (both hands) last; one separator per change."""
    from gfocli.report.figures import plot_torque_use
    from gfocli.report.fingers import joint_order, moved_contacts

    path = _finger_file(tmp_path / "fingers.h5")
    with open_results(path) as r:
        moves = moved_contacts(r)
        assert moves is not None and [tuple(np.flatnonzero(m)) for m in moves] == list(FINGER_MOVES)
        order, groups = joint_order(r, list(range(len(FINGER_JOINTS))))
        fig = plot_torque_use([("fingers", r)])
    assert [FINGER_JOINTS[j] for j in order] == [
        "arm_1_joint", "hand_thumb_virtual_1_joint", "hand_thumb_virtual_2_joint", "hand_index_virtual_1_joint",
        "hand_index_virtual_2_joint", "hand_index_virtual_3_joint", "arm_1_joint_b", "arm_2_joint_b",
        "torso_lift_joint"]
    assert groups[1] == groups[2] == ("right", "right_thumb")
    assert groups[3] == groups[4] == groups[5] == ("right", "right_index")
    assert groups[0] == ("right", "right_thumb+right_index") and groups[6] == groups[7] == ("left", "left_tip")
    separators = [ln for ln in fig.axes[0].get_lines() if len(set(ln.get_ydata())) == 1 and ln.get_xdata()[0] == 0]
    assert len(separators) == 4  # arm | thumb | index || left arm || torso
    # without the problem data: the name rule, fooled by these names (a separator between every hand joint)
    with open_results(_finger_file(tmp_path / "lean.h5", store_problem=False)) as r:
        assert moved_contacts(r) is None
        _, by_name = joint_order(r, list(range(len(FINGER_JOINTS))))
    assert len(set(by_name)) > len(set(groups))


TRI = Path(__file__).resolve().parents[1] / "scenarios" / "tri-allegro-ball.yaml"


def _tri_run(tmp_path: Path, limit: float, steps: int) -> Path:
    from click.testing import CliRunner

    from gfocli.cli import cli

    out = tmp_path / f"tri-{limit}.h5"
    res = CliRunner().invoke(cli, ["-q", "run", str(TRI), "--set", "contacts[*].mu=0.2", "--set",
                                   f"torque_limits.default={limit}", "--set", f"steps={steps}", "-o", str(out)])
    assert res.exit_code == 1, res.output  # some step infeasible
    return out


def test_infeasible_steps_keep_their_margin_and_binding_set_and_the_summary_groups_them(tmp_path: Path) -> None:
    """Issue 19: each infeasible step stores phase I's margin (Clarabel's, to 1e-6 max(1, |margin|)) and its
    binding set; the summary groups consecutive infeasible steps into intervals with their worst margin and
    what binds."""
    from gfocli.analysis.feasibility import feasibility_margin

    path = _tri_run(tmp_path, 0.1, 60)
    with open_results(path) as r:
        bad = np.flatnonzero(r.status == Status.INFEASIBLE)
        assert bad.size and bad[0] == 0 and np.all(np.diff(bad) == 1)  # one run of steps, from the start
        for k in bad[[0, bad.size // 2, -1]]:
            assert r.lambda_min[k] < 0 and r.binding(k) != "nothing"
            m = feasibility_margin(r.problem(int(k)))
            tol = 1e-6 * max(1.0, abs(m.margin))  # phase I's rtol
            assert r.lambda_min[k] == pytest.approx(m.margin, rel=0, abs=tol)
            assert r.binding(k) == m.limiting.describe(r.contact_names, r.joint_names, len(r.joint_names))
        assert not r.binding_contacts[r.status == Status.OPTIMAL].any()
        s = summarise(r)
        assert len(s.unsolved) == 1
        (interval,) = s.unsolved
        assert (interval.first, interval.last, interval.status) == (0, int(bad[-1]), "infeasible")
        assert interval.margin == pytest.approx(float(np.min(r.lambda_min[bad])))
        assert interval.binding == r.binding(interval.worst)
    text = format_summary(s)
    assert re.search(rf"infeasible steps +{bad.size} steps in 1 interval: t = 0-", text)
    assert "verdict" not in text and "contact wrench norm" in text


def test_an_all_infeasible_run_says_so_in_one_sentence(tmp_path: Path) -> None:
    path = _tri_run(tmp_path, 0.005, 12)
    out = make_report([path], tmp_path / "rep")
    text = format_summary(out.summaries[0])
    assert "every step of 12 is infeasible: no contact forces balance the load" in text
    assert "nan" not in text and "contact wrench norm" not in text and "load share" not in text
    assert [p.name for p in out.figures] == ["solve_time.png"]
    assert any(n.startswith("No step has forces") for n in out.notes)
    assert "every step of 12 is infeasible" in out.html.read_text()


def test_run_margins_equal_check_feasibility_and_the_report_draws_them(tmp_path: Path) -> None:
    """``gfo run --margins`` stores the margins ``gfo check feasibility --json`` prints (to 1e-9) with the same
    binding sets; the report's margins figure draws them and names what binds at the worst step."""
    import json

    from click.testing import CliRunner

    from gfocli.cli import cli

    sets = ["--set", "contacts[*].mu=0.2", "--set", "torque_limits.default=0.1", "--set", "steps=50"]
    out = tmp_path / "m.h5"
    res = CliRunner().invoke(cli, ["-q", "run", str(TRI), *sets, "--margins", "-o", str(out)])
    assert res.exit_code == 1, res.output
    res = CliRunner().invoke(cli, ["check", "feasibility", str(TRI), *sets, "--json"])
    per_step = json.loads(res.stdout)["per_step"]

    def column(which: str) -> np.ndarray:
        return np.array([np.nan if s[which]["margin"] is None else s[which]["margin"] for s in per_step])

    with open_results(out) as r:
        assert r.has_margins and r.steps_done == len(per_step) == 50
        for which, stored in (("force", r.force_margin), ("torque", r.torque_margin)):
            np.testing.assert_allclose(stored, column(which), rtol=0, atol=1e-9)
            assert list(r.margin_status(which)) == [s[which]["status"] for s in per_step]
            for k in (0, 25, 49):
                assert set(r.margin_binding(k, which).split(", ")) == set(per_step[k][which]["binding"])
        # the sign of the margins is the verdict of the run
        assert np.array_equal(r.force_margin > 0, r.status == Status.OPTIMAL)
    report = make_report([out], tmp_path / "rep")
    assert "margins.png" in [p.name for p in report.figures]
    worst = [n for n in report.notes if "worst force margin" in n]
    assert len(worst) == 1 and "binding: " in worst[0]


def test_margins_figure_without_stored_margins_draws_the_reserve(tmp_path: Path) -> None:
    from gfocli.report.margins import hand_reserves, plot_margins

    path = write_synthetic(tmp_path / "run.h5")
    with open_results(path) as r:
        assert not r.has_margins
        with pytest.raises(ResultsFileError, match="no margins stored"):
            _ = r.force_margin
        friction, torque = hand_reserves(r)
        assert set(friction) == set(r.hands)
        ok = np.isfinite(r.c).all(axis=1)
        assert np.all(friction["right"][ok] <= 1.0) and np.all(friction["right"][ok] >= 0.0)
        assert plot_margins([("run", r)]) is not None


@pytest.mark.skipif(not hasattr(__import__("os"), "fork"), reason="the killed writer is a forked child")
def test_a_killed_runs_file_gets_the_swmr_hint(tmp_path: Path) -> None:
    """A file whose writer was killed keeps HDF5's "open for write" flag: plain h5py refuses it, gfocli
    opens it as a SWMR reader, and the report's warning says how to open it elsewhere (``swmr=True``,
    ``h5clear -s``; docs/results.md)."""
    import os

    path = tmp_path / "killed.h5"
    pid = os.fork()
    if pid == 0:  # the writer: 6 of 10 steps flushed, then gone without closing (as kill -9 leaves it)
        try:
            w = synthetic_writer(path, 10, flush_every_steps=3)
            for k in range(6):
                w.write_step(k, 0.01 * k, *synthetic_step(k))
            w.flush()
        finally:
            os._exit(0)
    os.waitpid(pid, 0)
    with pytest.raises(OSError, match="already open for write"):
        h5py.File(path, "r")
    with h5py.File(path, "r", swmr=True) as f:
        assert int(f.attrs["steps_done"]) == 6
    with open_results(path) as r:
        assert r.opened_swmr and r.partial
        summary = summarise(r)
    text = format_summary(summary)
    assert "WARNING: partial results, 6 of 10 steps" in text
    assert "swmr=True" in text and "h5clear -s" in text and summary.open_for_write
