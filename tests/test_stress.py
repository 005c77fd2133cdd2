"""Stress test of the solver where design studies go (issue 18, part 1).

Every shipped scenario (``scenarios/*.yaml``) over a grid of friction (``contacts[*].mu``), torque limits
(the scenario's own limits scaled by a factor, through the keys it gives them with) and object mass (the
scenario's mass or mass schedule scaled), short runs of ``gfo run`` in this process (click's CliRunner:
the numba kernels are compiled, or loaded from numba's cache, once per session), with the scenario's own
method, ``--solver newton`` / ``--solver gradient-flow`` and ``--no-warm-start``. For each run:

1. the exit code is 0 or 1 and agrees with the statuses (0: every step optimal); never 3, an internal
   error (nor 2, which would be an override of this test that the scenario rejects);
2. every step reported ``optimal`` passes the physics check on the step's stored problem
   (``ResultsFile.problem(k)``): the balance ``G c = h_e``, every contact strictly inside its friction
   cone, every active torque limit strictly satisfied;
3. a sample of the steps not reported optimal (per status: the first, the last and evenly spaced ones
   between) has no strictly feasible point: the independent SOCP of ``tests/reference.py`` (cvxpy +
   Clarabel, no gfocli solver code) must find a margin <= ``MARGIN_TOL``.

A run's defects are all collected and its case fails once, listing each (scenario, overrides, method,
step, status, reference margin), so that one failing case reports every bad step it has. Case ids name
the scenario, the friction, the limits' and the mass's scale factors and the method, e.g.
``tri-allegro-ball/mu=0.4/lim=x0.3/mass=x1/own``.

The default selection is the reduced grid (CI, a few dozen short runs); the wide grid is marked ``slow``
(``python -m pytest -m slow tests/test_stress.py``). Both are meant to fail while the solver has the
defects they catch: they are not skipped or marked xfail.
"""

from __future__ import annotations

import itertools
import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from reference import reference_margin

from gfocli.cli import cli
from gfocli.model.problem import GraspProblem
from gfocli.model.solve_result import Status
from gfocli.results import open_results

REPO = Path(__file__).resolve().parents[1]
SCENARIOS = REPO / "scenarios"

#: exit codes of ``gfo run`` (docs/cli-run.md, "Exit status")
EXIT_OPTIMAL, EXIT_NOT_OPTIMAL, EXIT_BAD_INPUT, EXIT_INTERNAL = 0, 1, 2, 3

#: balance of an optimal step, relative to ``max(1, |h_e|)``: the solver's own physics check
#: (docs/maths.md, "Reference solver": ``|G c - h_e| <= 1e-7 max(1, |h_e|)``); Newton's steps are moved
#: exactly onto the balance (~1e-15), the flows stay on it by projection
BALANCE_RTOL = 1e-7

#: a step not reported optimal is a defect when the reference margin exceeds
#: ``MARGIN_TOL * max(1, |h_e|)``. The margin ``max t: ||u_i|| <= z_i - t, tau_R,k >= t`` mixes N (cones)
#: and N m (torque residuals). If the solver's verdict is right the true margin is <= 0; Clarabel (default
#: tolerances 1e-8, relative to the data, whose entries are O(|h_e|) and O(1)) then returns at most
#: ~1e-8 max(1, |h_e|). 1e-6 leaves a factor 100 above that, and sits at the resolution of the solver's own
#: infeasibility verdict (phase I refines until ``nu_b / t <= 1e-6 max(1, |s|)``, docs/maths.md), so a
#: step within rounding of the boundary is never called a defect; a defect's margin is a real interior:
#: the smallest limit of the grid is 0.005 N m, and 1e-6 N m of it is 2e-4 of that limit.
MARGIN_TOL = 1e-6

#: steps not reported optimal that are checked against the reference, per status (first, last, between)
SAMPLE_CI = 3
SAMPLE_SLOW = 6

#: torsional friction coefficient [m] of the soft-finger variants (a 5 mm patch, fingertip pads)
SFC_MU_T = 0.005


# -- the scenarios and how their parameters are given -----------------------------------------------------
def _num(x: float) -> str:
    """A number for ``--set`` and case ids, without the binary noise of a product (0.1 * 0.3)."""
    return f"{x:.6g}"


@dataclass(frozen=True)
class Spec:
    """A shipped scenario: its own method, its friction, how to scale its torque limits and its mass
    (``--set`` overrides through the keys the file uses), and the steps a short run solves."""

    file: str
    method: str
    mu: float
    limits: Callable[[float], list[str]]
    mass: Callable[[float], list[str]]
    window: tuple[str, ...]
    window_slow: tuple[str, ...] | None = None


def _joint_limits(
    rules: dict[str, float], default: float | None = None, whole: bool = False
) -> Callable[[float], list[str]]:
    """Overrides of ``torque_limits``: ``default`` and the ``joints`` rules (regex -> symmetric limit) of
    the file, each scaled by s (a rule that is overridden is set last, so disjoint rules keep their say).
    ``whole``: the file has no ``joints`` mapping, so it is set as one value (``torque_limits.joints[KEY]``
    selects a key of an existing mapping only: "no key 'joints' to select items of")."""

    def scaled(s: float) -> list[str]:
        out = [] if default is None else [f"torque_limits.default={_num(default * s)}"]
        if whole:
            items = ", ".join(f'"{rx}": {_num(v * s)}' for rx, v in rules.items())
            out.append(f"torque_limits.joints={{{items}}}")
        else:
            out += [f'torque_limits.joints["{rx}"]={_num(v * s)}' for rx, v in rules.items()]
        return out

    return scaled


def _mass(value: float | None = None, t: tuple[float, ...] = (), values: tuple[float, ...] = ()):
    """``object.mass`` scaled by s: a constant, or the file's schedule ``{t, value}`` with scaled values."""

    def scaled(s: float) -> list[str]:
        if value is not None:
            return [f"object.mass={_num(value * s)}"]
        ts = ", ".join(_num(x) for x in t)
        vs = ", ".join(_num(v * s) for v in values)
        return [f"object.mass={{t: [{ts}], value: [{vs}]}}"]

    return scaled


# The bottle cases: 10001 steps at 1 kHz from rest, and `gfo run` has no option to start later; their
# first tens of steps are nearly static (the tilt starts from rest). `dt: 0.25` resamples the trajectory
# (the same cubic spline of q and the object pose, docs/scenario.md) so that 40 steps cover the whole
# pour: the tilt by 135 deg (0-3.5 s, the limits binding), the hold while 0.15 kg pours out (3.5-6.5 s,
# the mass schedule) and the tilt back (6.5-9.75 s). Large changes between steps also stress the warm
# start. The hands' scenarios are short already: allegro-pinch 51 steps (the ball fills up between 0.2
# and 0.8 s), alex-psyonic-pinch 21 (held still), tri-allegro-ball 126 (the ball turns through 2.5 s):
# its reduced runs keep its first 60 steps, the wide grid all 126.
_BOTTLE_WINDOW = ("--set", "dt=0.25", "--steps", "40")
_BOTTLE_MASS = _mass(t=(3.5, 6.5), values=(0.40, 0.25))

SPECS: dict[str, Spec] = {
    "bottle-pouring-n10": Spec(
        "bottle-pouring-n10.yaml", "newton", 1.0,
        _joint_limits({".*_thumb_j[1-3]": 0.5, ".*_(index|middle|ring|little)_j[1-3]": 0.075}),
        _BOTTLE_MASS, _BOTTLE_WINDOW,
    ),
    "bottle-pouring-n6": Spec(
        "bottle-pouring-n6.yaml", "newton", 1.0,
        _joint_limits({".*_thumb_j[1-3]": 0.5, ".*_(index|middle|ring|little)_j[1-3]": 0.125}),
        _BOTTLE_MASS, _BOTTLE_WINDOW,
    ),
    "tri-allegro-ball": Spec(
        "tri-allegro-ball.yaml", "gradient-flow", 0.8,
        _joint_limits({}, default=0.1), _mass(0.15), ("--steps", "60"), (),
    ),
    "allegro-pinch": Spec(
        "allegro-pinch.yaml", "newton", 0.8,
        # the file's key is the YAML string "joint_1[2-5]\\.0", i.e. the regex joint_1[2-5]\.0
        _joint_limits({r"joint_1[2-5]\.0": 1.0}, default=0.7),
        _mass(t=(0.2, 0.8), values=(0.04, 0.08)), (),
    ),
    "alex-psyonic-pinch": Spec(
        # `default: urdf` there: 6 N m on the fingers and the thumb's q2, 1.2 N m on the thumb's q1
        "alex-psyonic-pinch.yaml", "newton", 0.8,
        _joint_limits({"Right_thumb_q1": 1.2}, default=6.0, whole=True), _mass(0.04), (),
    ),
}


@dataclass(frozen=True)
class Case:
    """One run: a scenario, its friction (None: the file's), its limits' and mass's scale factors, the
    method (``own``: the scenario's), the warm start, the contact model (``sfc``: every contact a soft
    finger with ``mu_t = SFC_MU_T``; the shipped scenarios are all PCWF) and ``wide``: the whole step
    window of the slow grid (tri-allegro-ball: 126 steps instead of 60)."""

    scenario: str
    mu: float | None = None
    lim: float = 1.0
    mass: float = 1.0
    method: str = "own"
    warm: bool = True
    model: str = "pcwf"
    wide: bool = False

    @property
    def spec(self) -> Spec:
        return SPECS[self.scenario]

    @property
    def id(self) -> str:
        mu = _num(self.mu) if self.mu is not None else f"{_num(self.spec.mu)}(file)"
        parts = [self.scenario, f"mu={mu}", f"lim=x{_num(self.lim)}", f"mass=x{_num(self.mass)}", self.method]
        if not self.warm:
            parts.append("cold")
        if self.model != "pcwf":
            parts.append(self.model)
        if self.wide and self.spec.window_slow is not None:
            parts.append("all-steps")
        return "/".join(parts)

    def overrides(self) -> list[str]:
        """The ``--set`` overrides (for the report as much as for the run)."""
        out = [] if self.mu is None else [f"contacts[*].mu={_num(self.mu)}"]
        if self.model != "pcwf":
            out += [f"contacts[*].model={self.model}", f"contacts[*].mu_t={_num(SFC_MU_T)}"]
        if self.lim != 1.0:
            out += self.spec.limits(self.lim)
        if self.mass != 1.0:
            out += self.spec.mass(self.mass)
        return out

    def options(self) -> list[str]:
        """The other options: step window, solver, warm start."""
        spec = self.spec
        window = spec.window_slow if self.wide and spec.window_slow is not None else spec.window
        out = list(window)
        if self.method != "own":
            out += ["--solver", self.method]
        if not self.warm:
            out.append("--no-warm-start")
        return out

    def command(self) -> str:
        """The case as a shell command (for the failure message)."""
        words = [f"gfo run scenarios/{self.spec.file}"] + [f"--set '{o}'" for o in self.overrides()] + self.options()
        return " ".join(words)


# -- the checks -----------------------------------------------------------------------------------------
def physics_defects(p: GraspProblem, c: np.ndarray, tau_stored: np.ndarray) -> list[str]:
    """What an optimal step's wrenches violate, from its stored problem (empty: none).

    The cones as docs/maths.md gives them, with the physical coefficients: PCWF ``||(c_x, c_y)|| < mu c_z``;
    SFC ``(c_x^2 + c_y^2)/mu^2 + c_t^2/mu_t^2 < c_z^2`` with ``c_z > 0``. Torques ``tau = J^T c + tau_e``
    (eq. 4) strictly inside every *active* limit (``problem/active``: lower limits first, then upper).
    """
    out: list[str] = []
    if not np.all(np.isfinite(c)):
        return [f"non-finite wrenches {c.tolist()}"]
    scale = max(1.0, float(np.abs(p.h_e).max()))
    balance = float(np.abs(p.G @ c - p.h_e).max())
    if not balance <= BALANCE_RTOL * scale:
        out.append(f"balance |G c - h_e| = {balance:.3g} > {BALANCE_RTOL:g} * {scale:.3g}")
    cs = p.contacts
    for i, sl in enumerate(cs.slices()):
        ci = c[sl]
        mu, name = float(cs.mu[i]), cs.names[i]
        if cs.models[i] == "pcwf":
            tangential = math.hypot(ci[0], ci[1])
            if not tangential < mu * ci[2]:
                out.append(f"contact {name} not strictly inside its cone: ||(c_x, c_y)|| = {tangential:.6g} "
                           f">= mu c_z = {mu * ci[2]:.6g}")
        else:
            mu_t = float(cs.mu_t[i])
            lhs = (ci[0] ** 2 + ci[1] ** 2) / mu**2 + ci[3] ** 2 / mu_t**2
            if not (ci[2] > 0 and lhs < ci[2] ** 2):
                out.append(f"contact {name} not strictly inside its cone: (c_x^2+c_y^2)/mu^2 + c_t^2/mu_t^2 = "
                           f"{lhs:.6g} >= c_z^2 = {ci[2] ** 2:.6g} (c_z = {ci[2]:.6g})")
    tau = p.J.T @ c + p.tau_e
    N = p.N
    for k in np.flatnonzero(p.active):
        j = int(k % N)
        label = p.joint_names[j] if p.joint_names else str(j)
        if k < N and not tau[j] > p.tau_L[j]:
            out.append(f"joint {label}: tau = {tau[j]:.6g} not > tau_L = {p.tau_L[j]:.6g}")
        if k >= N and not tau[j] < p.tau_H[j]:
            out.append(f"joint {label}: tau = {tau[j]:.6g} not < tau_H = {p.tau_H[j]:.6g}")
    # the stored torques are the ones of the stored wrenches
    tscale = max(1.0, float(np.abs(tau).max()))
    if not np.abs(tau_stored - tau).max() <= 1e-9 * tscale:
        out.append(f"stored joint/torque differs from J^T c + tau_e by {np.abs(tau_stored - tau).max():.3g}")
    return out


def sample(steps: np.ndarray, n: int) -> list[int]:
    """Up to n of the sorted ``steps``: the first, the last and evenly spaced ones between."""
    if len(steps) <= n:
        return [int(k) for k in steps]
    return sorted({int(steps[i]) for i in np.linspace(0, len(steps) - 1, n).round().astype(int)})


@dataclass
class Outcome:
    """A run's defects (empty: the case passes) and what it did (for the report)."""

    exit_code: int
    defects: list[str]
    counts: dict[str, int]
    margins: dict[int, tuple[str, float]]  # sampled step -> (status, reference margin)


def run_case(case: Case, out: Path, n_sample: int) -> Outcome:
    """Run the case through ``gfo run`` in this process and check it (1-3 of the module docstring)."""
    args = ["-q", "run", str(SCENARIOS / case.spec.file), "-o", str(out)]
    for o in case.overrides():
        args += ["--set", o]
    args += case.options()
    res = CliRunner().invoke(cli, args)
    code = res.exit_code
    if code == EXIT_INTERNAL:
        return Outcome(code, [f"exit {code} (internal error): {res.stderr.strip()}"], {}, {})
    if code not in (EXIT_OPTIMAL, EXIT_NOT_OPTIMAL):
        detail = res.stderr.strip() or repr(res.exception)
        return Outcome(code, [f"exit {code}: {detail}"], {}, {})

    defects: list[str] = []
    margins: dict[int, tuple[str, float]] = {}
    feasible_not_optimal = False
    with open_results(out) as r:
        status = r.status
        labels = {int(s): Status(int(s)).label for s in Status}
        counts = {labels[s]: int(np.sum(status == s)) for s in np.unique(status)}
        if r.steps_done != r.steps_total or not r.complete:
            defects.append(f"results file incomplete: {r.steps_done} of {r.steps_total} steps")
        if (code == EXIT_OPTIMAL) != bool(np.all(status == Status.OPTIMAL)):
            defects.append(f"exit {code} but statuses {counts}")
        c_all, tau_all = r.c, r.torque
        # 2. every optimal step passes the physics check
        for k in np.flatnonzero(status == Status.OPTIMAL):
            bad = physics_defects(r.problem(int(k)), c_all[k], tau_all[k])
            if bad:
                defects.append(f"step {k} (optimal) fails the physics check: " + "; ".join(bad))
        # 3. a sample of the other steps has no strictly feasible point
        for code_ in sorted(set(np.unique(status).tolist()) - {int(Status.OPTIMAL)}):
            steps = np.flatnonzero(status == code_)
            for k in sample(steps, n_sample):
                p = r.problem(k)
                margin = reference_margin(p)
                margins[k] = (labels[code_], margin)
                tol = MARGIN_TOL * max(1.0, float(np.abs(p.h_e).max()))
                if margin == -np.inf:
                    warnings.warn(f"{case.id}: step {k}: the reference SOCP did not solve", stacklevel=1)
                elif margin > tol:
                    feasible_not_optimal = True
                    defects.append(f"step {k} ({labels[code_]}) is strictly feasible: reference margin "
                                   f"{margin:.3g} > {tol:.3g}")
        if feasible_not_optimal:
            runs = {labels[s]: _ranges(np.flatnonzero(status == s)) for s in np.unique(status) if s != Status.OPTIMAL}
            defects.append(f"steps not optimal: {runs}")
    return Outcome(code, defects, counts, margins)


def _ranges(steps: np.ndarray) -> str:
    """``3-5, 9`` for [3, 4, 5, 9]."""
    out = []
    for _, group in itertools.groupby(enumerate(steps.tolist()), lambda t: t[1] - t[0]):
        g = [k for _, k in group]
        out.append(f"{g[0]}-{g[-1]}" if len(g) > 1 else f"{g[0]}")
    return ", ".join(out)


def check(case: Case, tmp_path: Path, n_sample: int) -> None:
    outcome = run_case(case, tmp_path / "stress.h5", n_sample)
    if outcome.defects:
        head = (f"{case.id}: {len(outcome.defects)} defect(s)\n  command: {case.command()}\n"
                f"  exit {outcome.exit_code}, statuses {outcome.counts}\n")
        pytest.fail(head + "\n".join("  - " + d for d in outcome.defects), pytrace=False)


# -- the grids ------------------------------------------------------------------------------------------
def _ci_cases() -> list[Case]:
    """The reduced grid (CI): per scenario its own setting, a low friction, tight limits, a heavier object
    and a corner where these meet, under the scenario's method and Newton; one without warm start; then
    the known failures of issue 18 and a few of the defects the wide grid found, on the whole window
    where they need it (tri-allegro-ball: mu 0.2 with limits 0.005 N m, exit 3 at step 77; mu 0.4 /
    0.03 N m and mu 0.2 / 0.1 N m under its gradient flow), and soft-finger variants."""
    cases: list[Case] = []
    for name in SPECS:
        base = [
            Case(name),
            Case(name, mu=0.3),
            Case(name, lim=0.5),
            Case(name, mass=2.0),
            Case(name, mu=0.5, lim=0.5, mass=1.5),
        ]
        cases += base
        if SPECS[name].method != "newton":
            cases += [Case(c.scenario, c.mu, c.lim, c.mass, "newton") for c in base]
        cases.append(Case(name, mu=0.5, lim=0.5, warm=False))
    tri = "tri-allegro-ball"
    cases += [
        Case(tri, mu=0.2, lim=0.05, wide=True),  # ZeroDivisionError in the compiled phase I
        Case(tri, mu=0.2, lim=0.05, method="newton", wide=True),
        Case(tri, mu=0.4, lim=0.3, wide=True),  # strictly feasible steps at max-iterations
        Case(tri, mu=0.4, lim=0.3, method="newton", wide=True),
        Case(tri, mu=0.2, lim=1.0),  # the same, steps 43-47
        Case(tri, mu=0.2, lim=1.0, method="newton"),
        Case(tri, lim=0.05, mass=2.0, wide=True),  # the ZeroDivisionError already at step 2
        Case(tri, mu=0.8, lim=0.3, mass=2.0, wide=True),
        Case("bottle-pouring-n10", mu=1.0, lim=0.5, method="gradient-flow"),
        Case("bottle-pouring-n6", mu=0.8, method="gradient-flow"),
        Case("allegro-pinch", mu=0.8, lim=0.05, method="gradient-flow"),
        Case("alex-psyonic-pinch", mu=0.3, lim=0.05, method="gradient-flow"),
        Case("allegro-pinch", model="sfc"),
        Case("allegro-pinch", mu=0.5, lim=0.3, model="sfc"),
        Case(tri, model="sfc"),
        Case(tri, mu=0.4, lim=0.3, model="sfc", wide=True),  # numerical-error on a feasible step
        Case(tri, mu=0.5, lim=0.5, model="sfc", method="newton"),
    ]
    return _unique(cases)


def _slow_cases() -> list[Case]:
    """The wide grid, on the whole step window: friction x limits x mass for every scenario under its
    own method; the other method (Newton, or the gradient flow) and no warm start on a coarser sub-grid;
    soft-finger contacts on friction x limits."""
    mus = (0.2, 0.4, 0.8, 1.5)
    lims = (0.05, 0.3, 0.6, 1.0, 2.0)
    masses = (0.5, 1.0, 2.0)
    cases: list[Case] = []
    for name, spec in SPECS.items():
        for mu, lim, mass in itertools.product(mus, lims, masses):
            cases.append(Case(name, mu, lim, mass, wide=True))
        other = "gradient-flow" if spec.method == "newton" else "newton"
        for mu, lim, mass in itertools.product((0.2, 0.4, 0.8), (0.05, 0.3, 1.0), (1.0, 2.0)):
            cases.append(Case(name, mu, lim, mass, other, wide=True))
            cases.append(Case(name, mu, lim, mass, warm=False, wide=True))
        for mu, lim in itertools.product((0.4, 0.8), (0.3, 1.0)):
            cases.append(Case(name, mu, lim, model="sfc", wide=True))
    return _unique(cases)


def _unique(cases: list[Case]) -> list[Case]:
    seen: dict[str, Case] = {}
    for c in cases:
        seen.setdefault(c.id, c)
    return list(seen.values())


CI_CASES = _ci_cases()
SLOW_CASES = _slow_cases()


@pytest.mark.parametrize("case", CI_CASES, ids=[c.id for c in CI_CASES])
def test_stress_reduced(case: Case, tmp_path: Path) -> None:
    check(case, tmp_path, SAMPLE_CI)


@pytest.mark.slow
@pytest.mark.parametrize("case", SLOW_CASES, ids=[c.id for c in SLOW_CASES])
def test_stress_full(case: Case, tmp_path: Path) -> None:
    check(case, tmp_path, SAMPLE_SLOW)


# -- the checks themselves: they flag what they are meant to ---------------------------------------------
@pytest.mark.parametrize("model", ["pcwf", "sfc"])
def test_physics_check_flags_each_violation(model: str) -> None:
    """On a two-finger pinch (tests/problems.py): the reference optimum passes; a lost balance, a wrench on
    its cone's boundary, a torque on its limit (strictly: equal is a violation) and a wrong stored torque
    are each reported; a pinch that cannot be held has a reference margin below ``MARGIN_TOL``."""
    from problems import pinch_problem

    p = pinch_problem(model=model, mass=0.5, mu=0.5, limit=1.0)
    # the least-norm balance plus a squeeze of 10 N (the normals are opposite: G squeeze = 0): tangential
    # 2.45 N per finger < mu c_z = 5 N, torques 0.05 m * 10 N = 0.5 N m < 1 N m
    squeeze = np.zeros(p.nm)
    squeeze[p.contacts.offsets[:-1] + 2] = 10.0
    c = np.linalg.pinv(p.G) @ p.h_e + squeeze
    tau = p.J.T @ c + p.tau_e
    assert physics_defects(p, c, tau) == []

    unbalanced = c.copy()
    unbalanced[2] += 1e-3
    assert any("balance" in d for d in physics_defects(p, unbalanced, p.J.T @ unbalanced + p.tau_e))

    on_cone = c.copy()  # contact 0 moved onto its cone's boundary, contact 1 taking up the balance
    o = int(p.contacts.offsets[0])
    tangential = math.hypot(c[o], c[o + 1])
    if model == "sfc":
        tangential = math.sqrt(tangential**2 + (c[o + 3] * p.contacts.mu[0] / p.contacts.mu_t[0]) ** 2)
    on_cone[o + 2] = tangential / p.contacts.mu[0]
    bad = physics_defects(p, on_cone, p.J.T @ on_cone + p.tau_e)
    assert any("left_tip not strictly inside its cone" in d for d in bad), bad

    at_limit = GraspProblem(p.contacts, p.G, p.J, p.h_e, p.tau_e, -np.abs(tau).max(), np.abs(tau).max(),
                            weights=p.weights, joint_names=("l", "r"))
    assert any("not < tau_H" in d or "not > tau_L" in d for d in physics_defects(at_limit, c, tau))
    assert any("stored joint/torque" in d for d in physics_defects(p, c, tau + 1e-3))

    hopeless = pinch_problem(model=model, mass=0.5, mu=0.5, limit=0.01)  # normal force <= 0.2 N
    assert reference_margin(hopeless) < -MARGIN_TOL
