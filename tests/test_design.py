"""``gfo check feasibility --find mu|torque|mass`` on the n = 6 case study, against bisections and checks
done by hand with ``--set`` and ``gfo check feasibility``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from gfocli.cli import cli

REPO = Path(__file__).resolve().parents[1]
N6 = REPO / "scenarios" / "bottle-pouring-n6.yaml"
STEPS = "130"  # the first 0.13 s: the tilt starts, and step 128 decides mu with the torque limits
TOL = 1e-3


def check(*sets: str, extra: tuple[str, ...] = ()) -> bool:
    """`gfo check feasibility N6 --set ...`: True when every step is feasible (exit 0), False (exit 1)."""
    args = ["-q", "check", "feasibility", str(N6), "--steps", STEPS, *extra]
    for s in sets:
        args += ["--set", s]
    res = CliRunner().invoke(cli, args)
    assert res.exit_code in (0, 1), res.output + res.stderr
    return res.exit_code == 0


def find(kind: str, *extra: str) -> dict:
    res = CliRunner().invoke(cli, ["check", "feasibility", str(N6), "--steps", STEPS, "--find", kind, "--json",
                                   "--tol", str(TOL), *extra])
    assert res.exit_code == 0, res.output + res.stderr
    out = json.loads(res.stdout)
    assert out["status"] == "found" and out["tol"] == TOL
    assert abs(out["scale"] - out["bound"]) <= TOL * out["scale"]
    return out


def test_find_mu_agrees_with_a_bisection_by_hand():
    """The scenario's mu is 1 at every contact, so the scale is the mu the bottle needs."""
    got = find("mu")
    # by hand: bisection on mu with --set and the exit status of gfo check feasibility
    lo, hi = 0.5, 1.0
    assert not check(f"contacts[*].mu={lo}") and check(f"contacts[*].mu={hi}")
    while hi - lo > 0.03 * hi:
        mid = 0.5 * (lo + hi)
        if check(f"contacts[*].mu={mid}"):
            hi = mid
        else:
            lo = mid
    # the two brackets overlap: the same threshold to the stated tolerances
    assert got["bound"] <= hi and lo <= got["scale"], (got, lo, hi)
    # and find's own claim holds: feasible at its scale, not at the other end of its bracket
    assert check(f"contacts[*].mu={got['scale']}")
    assert not check(f"contacts[*].mu={got['bound']}")
    assert got["values"] == {name: pytest.approx(got["scale"]) for name in got["values"]}
    assert any(b.startswith("contact ") for b in got["binding"])


def test_find_mu_without_torque_limits_needs_less_friction():
    limited = 0.577  # the threshold above, to 1e-3 (step 128)
    got = find("mu", "--no-torque-limits")
    assert got["scale"] < limited - 0.01  # the torque limits cost friction: without them less mu holds
    assert check(f"contacts[*].mu={got['scale']}", extra=("--no-torque-limits",))
    assert not check(f"contacts[*].mu={got['bound']}", extra=("--no-torque-limits",))


def _limits(s: float) -> tuple[str, str]:
    return (f'torque_limits.joints[".*_thumb_j[1-3]"]={0.5 * s}',
            f'torque_limits.joints[".*_(index|middle|ring|little)_j[1-3]"]={0.125 * s}')


def _mass(s: float) -> tuple[str]:
    return (f"object.mass={{t: [3.5, 6.5], value: [{0.40 * s}, {0.25 * s}]}}",)


@pytest.mark.parametrize("kind, sets", [("torque", _limits), ("mass", _mass)])
def test_find_torque_and_mass_hold_by_hand(kind, sets):
    """The scale's claim checked with --set: every step feasible at it, the deciding step not beyond."""
    got = find(kind)
    assert check(*sets(got["scale"]))
    assert not check(*sets(got["bound"]))
    if kind == "mass":
        assert got["scale"] > 1  # the case study's bottle is within what the hands can carry
        assert got["bound"] > got["scale"]
    else:
        assert got["scale"] < 1 < 1 / got["scale"]  # the paper's limits have room
        assert got["bound"] < got["scale"]


def test_find_errors_exit_2():
    res = CliRunner().invoke(cli, ["check", "feasibility", str(N6), "--find", "torque", "--no-torque-limits"])
    assert res.exit_code == 2 and "--no-torque-limits" in res.stderr
    res = CliRunner().invoke(cli, ["check", "feasibility", str(N6), "--find", "mu", "--tol", "2"])
    assert res.exit_code == 2


class _Pinch:
    """A box of mass m_k pinched by two fingertips (tests/problems.py): each joint's torque is 0.05 m times
    its finger's normal force, so the limit +-L caps the normal force at N_max = L / 0.05, and the box
    holds iff m_k g < 2 mu N_max (each finger's friction carries its share of the weight)."""

    joint_names = ("finger_l", "finger_r")

    def __init__(self, masses, limit: float = 1.0, mu: float = 0.5):
        import sys

        sys.path.insert(0, str(Path(__file__).parent))
        from problems import pinch_problem

        self.masses, self.limit, self.mu = list(masses), limit, mu
        self.steps = len(self.masses)
        self.times = 0.01 * np.arange(self.steps)
        self._problems = [pinch_problem(mass=m, mu=mu, limit=limit) for m in self.masses]
        self.contact_set = self._problems[0].contacts

    def problem(self, k: int):
        return self._problems[k]


@pytest.mark.parametrize("kind", ["mu", "torque"])
def test_find_on_a_pinch_matches_the_analytic_threshold(kind):
    """The threshold of the pinch in closed form: mu* = m g / (2 N_max), L* = m g / (2 mu) * 0.05."""
    from gfocli.analysis.find import find_scale
    from gfocli.scenario import Scenario

    g = 9.81
    masses = [0.5, 0.62, 0.55, 0.41, 0.6]
    pinch = _Pinch(masses)
    n_max = pinch.limit / 0.05
    m = max(masses)
    if kind == "mu":
        expected = m * g / (2 * n_max) / pinch.mu
    else:
        expected = m * g / (2 * pinch.mu) * 0.05 / pinch.limit
    sc = Scenario.load(N6)  # only named in errors: the problems come from the pinch
    r = find_scale(sc, kind, tol=1e-4, builder=pinch)
    assert r.status == "found" and r.step == masses.index(m)
    assert r.bound < expected <= r.scale * (1 + 1e-6)  # the bracket holds the exact threshold
    assert r.scale - r.bound <= 1e-4 * r.scale
