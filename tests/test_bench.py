"""``gfo bench table1``: the rows, the JSON file, the paper's numbers, and the flop counts; ``gfo bench
solvers``: its rows, the cost gaps, the ratios and the slope."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from click.testing import CliRunner

from gfocli.bench import case_studies, flops, solvers, table1
from gfocli.bench import run as bench_run
from gfocli.cli import cli
from gfocli.solvers import SolverSettings

KEYS = {"scenario", "case", "mean_ms", "median_ms", "steps", "violations"}


def test_table1_cli_writes_every_case(tmp_path: Path) -> None:
    out = tmp_path / "out.json"
    res = CliRunner().invoke(
        cli, ["bench", "table1", "--steps", "20", "-o", str(out), "--scenario", "n6", "--solver", "newton"]
    )
    assert res.exit_code == 0, res.output
    rows = json.loads(out.read_text())
    assert [r["case"] for r in rows] == list(table1.CASES)
    for r in rows:
        assert KEYS <= set(r)
        assert r["scenario"] == "n6"
        assert r["steps"] == 20
        assert r["mean_ms"] > 0 and r["median_ms"] > 0
        assert r["not_optimal"] == 0, r
    by_case = {r["case"]: r for r in rows}
    for case in ("sigma0", "sigma0.5", "sigma0.8"):  # re-solve on: no limit is left violated
        assert by_case[case]["violations"] == 0
        assert by_case[case]["resolves"] is not None
    assert by_case["all"]["violations"] == 0
    assert by_case["all"]["ratio"] == pytest.approx(1.0)
    assert by_case["all"]["paper_ms"] == 6.64
    assert by_case["sigma0.5"]["paper_ratio"] == pytest.approx(1.53 / 6.64)
    assert by_case["split"]["paper_ratio"] == 0.5 and by_case["split"]["paper_approx"]
    assert by_case["split-2workers"]["solver"] == "split-weighted/newton"
    assert "Table I, n = 6" in res.output
    assert "Mflop" in res.output and "3.54" in res.output


def test_case_settings() -> None:
    base = SolverSettings(method="gradient-flow", step_rule="dikin", sigma_tau=0.3, warm_start=False)
    s = {case: table1.case_settings(base, case) for case in table1.CASES}
    assert s["all"].sigma_tau is None and s["all"].warm_start and s["all"].split is None
    assert s["sigma0"].sigma_tau == 0.0 and s["sigma0.8"].sigma_tau == 0.8
    assert s["sigma0.5"].resolve_violations
    assert not s["all-cold"].warm_start
    assert (s["split"].split, s["split"].workers) == ("weighted", 1)
    assert (s["split-2workers"].split, s["split-2workers"].workers) == ("weighted", 2)
    assert all(v.method == "gradient-flow" and v.step_rule == "dikin" for v in s.values())
    with pytest.raises(ValueError, match="unknown case"):
        table1.case_settings(base, "sigma")


def test_flop_counts() -> None:
    f = flops.flop_counts(n=10, N=30, m=3)
    p, q = 66, 90  # A is (6 + 2N) x (nm + 2N)
    expected_Q = p * q + 2 * p * p * q + p**3 / 3 + 2 * p * p * q + 2 * q * q * p + q * q
    assert f["Q"]["total"] == pytest.approx(expected_Q)
    assert f["Qbar-constant-G"]["total"] < f["Qbar"]["total"] < f["Q"]["total"]
    assert f["FlowProjector"]["total"] < 0.1 * f["Q"]["total"]
    text = flops.format_flops()
    assert "3.02" in text and "3.01" in text


def test_ratios_follow_the_all_row() -> None:
    rows = [
        table1.CaseRow("n10", case, mean, mean, 5, 0, 0, 0, None, 1.0, 1.0, float("nan"),
                       table1.PAPER_MS["n10"].get(case), None, case in table1.PAPER_APPROX_RATIO, "x")
        for case, mean in (("all", 2.0), ("sigma0", 1.0), ("split", 3.0))
    ]
    out = {r.case: r for r in table1.with_ratios(rows)}
    assert out["sigma0"].ratio == pytest.approx(0.5)
    assert out["sigma0"].paper_ratio == pytest.approx(18.1 / 23.7)
    assert out["split"].ratio == pytest.approx(1.5)
    assert out["split"].paper_ratio == 0.5
    assert "0.500~" in table1.format_table(list(out.values()))


def test_bench_run_times_the_whole_run_and_the_kinematics(tmp_path: Path) -> None:
    """``gfo bench run``: a child ``gfo run`` with the problem stored, the kinematics pass, their ratio."""
    out = tmp_path / "run.json"
    res = CliRunner().invoke(
        cli, ["bench", "run", "--steps", "20", "-o", str(out), "--scenario", "n6", "--solver", "newton",
              "--repeat", "1"],
    )
    assert res.exit_code == 0, res.output
    (row,) = json.loads(out.read_text())
    assert row["scenario"] == "n6" and row["steps"] == 20 and row["solver"] == "newton"
    assert row["status_optimal"] == 20  # the child solved and stored every step
    assert row["run_s"] > 0 and row["kinematics_s"] > 0
    assert row["ratio"] == pytest.approx(row["run_s"] / row["kinematics_s"])
    split = [row[k] for k in ("startup_s", "build_s", "solve_s", "write_s", "other_s")]
    assert all(v is not None and v >= 0 for v in split) and row["solve_s"] > 0 and row["build_s"] > 0
    # the child's own accounting (from its process start) fits in the wall time the parent measured
    assert sum(split) <= row["run_s"] + 0.05
    assert row["real_time_factor"] > 0
    # the start-up floor: a child that imports what a run imports and loads the warm kernel
    assert row["startup_floor_s"] > 0
    assert row["floor_ratio"] == pytest.approx((row["startup_floor_s"] + row["kinematics_s"]) / row["kinematics_s"])
    # the marginal CPU time of a step: the whole run's less a 10-step run's, over the kinematics pass's
    assert row["kinematics_cpu_us"] > 0 and row["marginal_us"] == row["marginal_us"]  # not NaN: 20 > 10 steps
    assert row["marginal_ratio"] == pytest.approx(row["marginal_us"] / row["kinematics_cpu_us"])
    assert "run/kin" in res.output and "floor/kin" in res.output and "marg/kin" in res.output and "n6" in res.output
    assert not list(tmp_path.glob("*.h5"))  # the run's file was temporary


def test_kinematics_pass_counts_steps() -> None:
    path = case_studies.default_scenario_dir() / "bottle-pouring-n6.yaml"
    seconds, steps = bench_run.kinematics_pass(path, steps=5, repeat=2)
    assert steps == 5 and seconds > 0


def test_the_programs_bench_run_starts_are_there() -> None:
    """``python -m gfocli.cli`` and ``python -m gfocli.bench.startup_floor``, by module path."""
    import importlib.util

    assert bench_run.GFO == "gfocli.cli" and bench_run.STARTUP_FLOOR == "gfocli.bench.startup_floor"
    assert importlib.util.find_spec(bench_run.GFO + ".__main__") is not None
    assert importlib.util.find_spec(bench_run.STARTUP_FLOOR) is not None
    assert bench_run.startup_floor() > 0
    assert bench_run.STARTUP_FLOOR in bench_run.format_run_table([])


# -- gfo bench solvers -------------------------------------------------------------------------------------
SOLVER_ROW_KEYS = {
    "scenario", "n", "N", "solver", "start", "median_us", "p90_us", "max_us", "steps", "optimal",
    "max_rel_cost_gap", "wall_median_us", "infeasible",
}


def test_bench_solvers_cli_rows(tmp_path: Path) -> None:
    out = tmp_path / "solvers.json"
    res = CliRunner().invoke(cli, [
        "bench", "solvers", "--scenario", "n6", "--steps", "3", "--random", "6", "--random-steps", "3",
        "--cold-steps", "1", "--infeasible-repeats", "1", "-o", str(out),
    ])
    assert res.exit_code == 0, res.output
    rows = json.loads(out.read_text())
    assert {(r["scenario"], r["solver"], r["start"]) for r in rows} == {
        *((sc, m, s) for sc in ("n6", "random") for m in solvers.SOLVER_SETTINGS for s in ("cold", "warm")),
        *((f"{sc}-infeasible", m, "cold") for sc in ("n6", "random") for m in solvers.SOLVER_SETTINGS),
        *((sc, "newton", "block") for sc in ("n6", "random")),  # the warm steps in compiled blocks, as gfo run
    }
    for r in rows:
        assert SOLVER_ROW_KEYS <= set(r), r
        assert (r["n"], r["N"]) == ((6, 30) if r["scenario"].startswith("n6") else (6, 18))
        assert r["n_active"] == 2 * r["N"]
        assert 0 < r["median_us"] <= r["p90_us"] <= r["max_us"]
        if r["scenario"] in ("n6", "random"):
            assert r["steps"] == (1 if r["start"] == "cold" else 2)  # warm, block: 3 steps less the first one
            assert r["optimal"] == r["steps"]
            assert r["max_rel_cost_gap"] is not None and 0.0 <= r["max_rel_cost_gap"] < 1e-8, r
        else:
            assert r["steps"] == 1 and r["infeasible"] == 1 and r["optimal"] == 0
            assert r["max_rel_cost_gap"] is None
    clarabel = [r for r in rows if r["solver"] == "clarabel"]
    assert all(r["core_median_us"] is not None and r["core_median_us"] <= r["median_us"] for r in clarabel)
    assert "median CPU time / clarabel's median" in res.output and "block" in res.output
    assert "random-infeasible" in res.output and "n6-infeasible" in res.output


def test_bench_json_prints_the_rows_and_o_writes_them(tmp_path: Path) -> None:
    """``--json`` is a flag, as on every command (the rows on stdout); ``-o FILE`` writes them."""
    out = tmp_path / "rows.json"
    args = ["bench", "solvers", "--scenario", "none", "--random", "6", "--random-steps", "2", "--cold-steps", "1",
            "--infeasible-repeats", "0"]
    res = CliRunner().invoke(cli, [*args, "--json", "-o", str(out)])
    assert res.exit_code == 0, res.output
    rows = json.loads(res.stdout)  # the whole stdout is one JSON document
    assert rows == json.loads(out.read_text())
    methods = solvers.SOLVER_SETTINGS
    assert {(r["solver"], r["start"]) for r in rows} == {(m, s) for m in methods for s in ("cold", "warm")}
    res = CliRunner().invoke(cli, [*args, "--json", str(tmp_path / "old.json")])  # not a file option any more
    assert res.exit_code == 2 and "unexpected extra argument" in res.output
    assert not (tmp_path / "old.json").exists()


def test_bench_solvers_rejects_bad_sizes() -> None:
    res = CliRunner().invoke(cli, ["bench", "solvers", "--scenario", "none", "--random", "5"])
    assert res.exit_code == 2 and "even and >= 4" in res.output
    res = CliRunner().invoke(cli, ["bench", "solvers", "--scenario", "none", "--random", "none"])
    assert res.exit_code == 2 and "nothing to measure" in res.output


def test_time_solvers_interleaves_and_gaps_are_to_the_best() -> None:
    from gfocli.bench.problems import bottle_sequence

    problems = bottle_sequence(6, 4, seed=1)
    methods = {"newton": solvers.SOLVER_SETTINGS["newton"], "clarabel": solvers.SOLVER_SETTINGS["clarabel"]}
    timed = solvers.time_solvers(problems, methods, cold=[0, 3])
    assert sorted(timed[("newton", "cold")].results) == [0, 3]
    assert sorted(timed[("clarabel", "warm")].results) == [1, 2, 3]  # the first warm step is cold: left out
    rows = solvers._rows("random", problems[0], timed, {})
    for r in rows:
        assert r.optimal == r.steps and r.max_rel_cost_gap is not None and r.max_rel_cost_gap < 1e-8
    # some row reaches the best cost at every step, so the smallest gap is 0
    assert min(r.max_rel_cost_gap for r in rows if r.max_rel_cost_gap is not None) >= 0.0


def test_time_slope_and_ratios() -> None:
    def row(n: int, solver: str, median: float, start: str = "warm") -> solvers.SolverRow:
        return solvers.SolverRow("random", n, 3 * n, 6 * n, solver, start, median, median, median, median, median,
                               median, 5, 5, 0, 0.0, 1.0, core_median_us=median / 2 if solver == "clarabel" else None)

    rows = [row(n, "newton", 3.0 * n**1.5) for n in (10, 20, 40)] + [row(n, "clarabel", 30.0 * n) for n in (10, 20, 40)]
    assert solvers.time_slope(rows) == pytest.approx(1.5)
    assert solvers.time_slope(rows, solver="clarabel") == pytest.approx(1.0)
    assert math.isnan(solvers.time_slope(rows[:1]))
    ratios = {(n, s): (a, b) for _, n, s, _, a, b in solvers.solver_ratios(rows)}
    assert ratios[(10, "newton")] == pytest.approx((3.0 * 10**1.5 / 300, 3.0 * 10**1.5 / 150))
    assert "log-log slope" in solvers.format_solver_table(rows)


def test_cold_indices() -> None:
    assert solvers.cold_indices(5, 10) == [0, 1, 2, 3, 4]
    assert solvers.cold_indices(200, 10)[0] == 0 and solvers.cold_indices(200, 10)[-1] == 199
    assert len(solvers.cold_indices(200, 10)) == 10


def test_bench_contacts_rows(tmp_path: Path) -> None:
    """``gfo bench contacts``: one row per case study, the costs measured (no timing asserted), and the
    bottle scenarios' contacts on their cylinder."""
    out = tmp_path / "contacts.json"
    res = CliRunner().invoke(cli, ["bench", "contacts", "--steps", "40", "--repeat", "1", "-o", str(out)])
    assert res.exit_code == 0, res.output
    rows = json.loads(out.read_text())
    assert [r["scenario"] for r in rows] == ["n10", "n6"]
    for r in rows:
        assert r["steps"] == 40 and r["contacts"] == {"n10": 10, "n6": 6}[r["scenario"]]
        assert r["gap_us"] > 0 and r["build_us"] > 0 and math.isfinite(r["gap_ratio"])
        assert r["max_gap_mm"] < 1e-6 and r["max_angle_deg"] < 1e-3
        assert r["shape"].startswith("cylinder")
