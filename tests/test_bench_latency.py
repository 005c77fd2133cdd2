"""``gfo bench latency``: the rows of the online API's per-call CPU time, and its answers beside gfo run's."""

from __future__ import annotations

import json
from pathlib import Path

from click.testing import CliRunner

from gfocli.bench import latency
from gfocli.bench.problems import bottle_sequence
from gfocli.cli import cli

ROW_KEYS = {"scenario", "n", "calls", "p50_us", "p99_us", "max_us"}


def test_bench_latency_cli_writes_the_rows(tmp_path: Path) -> None:
    out = tmp_path / "latency.json"
    res = CliRunner().invoke(cli, ["bench", "latency", "--scenario", "n6", "--steps", "6", "--random", "6",
                                   "--random-steps", "5", "-o", str(out)])
    assert res.exit_code == 0, res.output
    rows = json.loads(out.read_text())
    assert [r["scenario"] for r in rows] == ["n6", "n6-state", "random"]
    for r in rows:
        case = r["scenario"].startswith("n6")
        assert ROW_KEYS <= set(r), r
        assert r["calls"] == (5 if case else 4)  # every step but the first (cold) one
        assert (r["n"], r["N"]) == ((6, 30) if case else (6, 18))
        assert 0 < r["p50_us"] <= r["p99_us"] <= r["max_us"]
        assert r["optimal"] == r["calls"] and r["same_status"] is True
        assert 0.0 <= r["max_rel_diff"] <= 1e-12
        assert r["ratio"] == r["p50_us"] / r["sequence_p50_us"]
        if r["scenario"] == "n6-state":  # the problem built from the state is part of each call
            assert 0 < r["problem_p50_us"] < r["max_us"]
        else:
            assert r["problem_p50_us"] is None
    assert "p99" in res.output and "rows:" in res.output and "n6-state" in res.output
    res = CliRunner().invoke(cli, ["bench", "latency", "--scenario", "n6", "--steps", "3", "--random", "none",
                                   "--no-states", "--json"])
    assert res.exit_code == 0, res.output
    assert [r["scenario"] for r in json.loads(res.stdout)] == ["n6"]


def test_bench_latency_json_and_nothing_to_measure() -> None:
    res = CliRunner().invoke(cli, ["bench", "latency", "--scenario", "none", "--random", "6", "--random-steps",
                                   "3", "--json"])
    assert res.exit_code == 0, res.output
    (row,) = json.loads(res.stdout)
    assert row["scenario"] == "random" and row["calls"] == 2
    res = CliRunner().invoke(cli, ["bench", "latency", "--scenario", "none", "--random", "none"])
    assert res.exit_code == 2 and "nothing to measure" in res.output
    res = CliRunner().invoke(cli, ["bench", "latency", "--random", "7"])
    assert res.exit_code == 2 and "even and >= 4" in res.output


def test_latency_on_an_infeasible_step_counts_it_and_still_agrees() -> None:
    from gfocli.bench.problems import overloaded

    problems = bottle_sequence(6, 4, seed=2)
    problems.insert(2, overloaded(problems[1]))
    row = latency.latency_on("random", problems)
    assert row.calls == 4 and row.optimal == 3  # the overloaded step is infeasible, not an error
    assert row.same_status and row.max_rel_diff <= 1e-12
    assert "random" in latency.format_latency_table([row])


def test_more_steps_than_the_scenario_has_are_capped_with_a_note(tmp_path: Path) -> None:
    root = Path(__file__).resolve().parents[1] / "scenarios"
    text = (root / "bottle-pouring-n6.yaml").read_text()
    text = text.replace("../robots/", f"{root.parent}/robots/").replace("file: data/", f"file: {root}/data/")
    (tmp_path / "bottle-pouring-n6.yaml").write_text(text + "\nsteps: 4\n")
    res = CliRunner().invoke(cli, ["bench", "latency", "--scenario", "n6", "--steps", "20000", "--random", "none",
                                   "--scenario-dir", str(tmp_path), "--json"])
    assert res.exit_code == 0, res.output
    rows = json.loads(res.stdout)
    assert [(r["scenario"], r["calls"]) for r in rows] == [("n6", 3), ("n6-state", 3)]
    notes = [line for line in res.stderr.splitlines() if "note" in line]
    assert notes == ["gfo: note: n6: the scenario has 4 steps, fewer than the 20000 asked: measured on all 4"]
