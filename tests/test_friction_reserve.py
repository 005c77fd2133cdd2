"""``friction_reserve: s`` (issue 19): the forces are optimised inside the cones of ``mu / s``, so they keep
``1 - 1/s`` of each contact's friction in reserve; the file, the report and ``--find mu`` keep the true mu."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from gfocli.cli import cli
from gfocli.report.figures import friction_use
from gfocli.results import open_results
from gfocli.scenario import Scenario

REPO = Path(__file__).resolve().parents[1]
N6 = REPO / "scenarios" / "bottle-pouring-n6.yaml"
TRI = REPO / "scenarios" / "tri-allegro-ball.yaml"


def invoke(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


def largest_use(path: Path) -> tuple[float, np.ndarray, np.ndarray]:
    with open_results(path) as r:
        assert np.all(np.asarray(r.status) == 0)
        use = np.array([friction_use(r, i) for i in range(len(r.contact_names))])
        return float(np.nanmax(use)), np.array(r.mu), np.array(r.friction_reserve)


@pytest.mark.parametrize("scenario, sets", [
    (N6, ()),
    (TRI, ("contacts[*].mu=0.5", "contacts[*].model=sfc", "contacts[*].mu_t=0.01")),
], ids=["n6", "tri-allegro-sfc"])
def test_reserve_bounds_friction_use_against_the_true_mu(tmp_path, scenario, sets):
    base = Scenario.load(scenario, list(sets))
    for s in (1.0, 1.5):
        out = tmp_path / f"s{s}.h5"
        args = [a for kv in ("steps=60", f"friction_reserve={s}", *sets) for a in ("--set", kv)]
        res = invoke("-q", "run", scenario, *args, "-o", out)
        assert res.exit_code == 0, res.output
        use, mu, reserve = largest_use(out)
        assert np.array_equal(mu, [c.mu for c in base.contacts])  # the true coefficients, as written
        assert np.all(reserve == s)
        assert use <= 1.0 / s + 1e-9
        if s == 1.0:
            assert use > 1.0 / 1.5  # the reserve changes the answer on these steps


def test_per_contact_reserve_and_the_scenario_default():
    sc = Scenario.load(N6, ["friction_reserve=2", "contacts[0].friction_reserve=1.25"])
    assert [c.friction_reserve for c in sc.contacts] == [1.25] + [2.0] * 5
    assert sc.contacts[0].design_mu == sc.contacts[0].mu / 1.25


def find_mu(*sets: str) -> dict:
    args = ["check", "feasibility", N6, "--steps", "130", "--find", "mu", "--json", "--tol", "1e-4"]
    for s in sets:
        args += ["--set", s]
    res = invoke(*args)
    assert res.exit_code == 0, res.output
    return json.loads(res.stdout)


def test_find_mu_holds_the_reserve():
    plain, held = find_mu(), find_mu("friction_reserve=1.5")
    assert held["friction_reserve"] == [1.5] and plain["friction_reserve"] == [1.0]
    a, b = plain["values"]["right_thumb"], held["values"]["right_thumb"]
    assert b / a == pytest.approx(1.5, rel=2e-4)


@pytest.mark.parametrize("override, key, part", [
    ("friction_reserve=0.9", "friction_reserve", "must be >= 1"),
    ("friction_reserve=abc", "friction_reserve", "expected a number"),
    ("contacts[1].friction_reserve=0.5", "contacts[1].friction_reserve", "must be >= 1"),
    ("contacts[nope].friction_reserve=2", "contacts", "no item named 'nope'"),
])
def test_bad_reserve_is_one_line_exit_2(override, key, part):
    res = invoke("check", "feasibility", N6, "--steps", "2", "--set", override)
    assert res.exit_code == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and f" {key}:" in lines[0] and part in lines[0], lines
