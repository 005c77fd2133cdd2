"""Design margins of a whole trajectory: ``gfo check feasibility --find mu|torque|mass``.

For a uniform scale ``s`` of

- ``mu``: every contact's friction coefficient ``mu_i`` (the torsional ``mu_t`` of SFC contacts is kept;
  with a ``friction_reserve`` s the problems hold ``mu_i / s``, so the coefficients it reports are the
  true ones that keep the reserve),
- ``torque``: every torque limit (``s tau_L, s tau_H``),
- ``mass``: the object's mass schedule (h_e is affine in it, ``h_e(s) = h_e(1) + (s - 1) dh``: the
  gravity and linear-inertia terms scale, ``I_c``'s terms do not; the robot's own ``tau_e`` does not),

a step is feasible when its exact feasibility margin (:func:`gfocli.analysis.feasibility.feasibility_margin`,
Clarabel) is > 0. More friction or wider limits never hurt (the cones and the limit intervals grow with
``s``), so each step k has a threshold ``s_k`` and the answer is ``max_k s_k`` (for mass, the largest
scale ``min_k s_k``, lighter being easier). It is found by bisection to a relative tolerance: the steps
are visited once in a fixed shuffled order, each checked at the best scale so far, and only a step that
fails there is bisected (about ``T + log(T) log2(1/tol)`` margin solves for T steps). The problems are
built once; the scale enters the problem data directly (mu, the limits, h_e), not the builder.

The result is a bracket ``[infeasible, feasible]``: every step is feasible at ``scale`` (checked), and the
deciding step is not feasible at ``bound``, ``|scale - bound| <= tol scale``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from ..exceptions import GfoError
from ..units import effort_unit, joint_types_or_default

if TYPE_CHECKING:
    from ..inputs import Builder
    from ..model.problem import GraspProblem
    from ..scenario import Scenario

#: what ``--find`` scales
FIND_KINDS = ("mu", "torque", "mass")

#: the search range of the scale, relative to the scenario's own values
SCALE_MIN, SCALE_MAX = 1e-3, 1e3

DEFAULT_TOL = 1e-3


@dataclass(frozen=True)
class ScaleResult:
    """What :func:`find_scale` found.

    Args:
        kind: ``mu``, ``torque`` or ``mass``.
        status: ``found``; ``every-scale`` (every step is feasible at the end of the search range, so
            the answer lies beyond it); ``no-scale`` (the deciding step is infeasible at every scale of
            the range, e.g. friction cannot make up for the torque limits).
        scale: the scale at which every step is feasible (checked), NaN for ``no-scale``.
        bound: the other end of the final bracket: the deciding step is infeasible there.
        tol: the relative tolerance of the bracket.
        step, t: the deciding step and its time [s] (None when every step is feasible everywhere).
        binding: what binds at the deciding step at ``scale`` (at ``bound`` where nothing binds at
            ``scale``: without torque limits the margin of a feasible step is unbounded).
        values: the scaled quantity at ``scale``, per contact (mu) or joint (upper torque limit) or the
            mass at the first step [kg].
        steps: steps checked; solves: margin problems solved; time: wall time [s].
        reserves: the distinct friction reserves of the contacts, held during the search (``(1.0,)``: none).
        units: the unit of each entry of ``values`` (``N m``, ``N`` for a prismatic joint's limit, ``kg``;
            none for mu).
    """

    kind: str
    status: str
    scale: float
    bound: float
    tol: float
    step: int | None
    t: float | None
    binding: tuple[str, ...]
    values: dict[str, float]
    steps: int
    solves: int
    time: float
    reserves: tuple[float, ...] = (1.0,)
    units: dict[str, str] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        def f(x: float | None) -> float | None:
            return None if x is None or not math.isfinite(x) else float(x)

        return {
            "find": self.kind, "status": self.status, "scale": f(self.scale), "bound": f(self.bound),
            "tol": self.tol, "step": self.step, "t": f(self.t), "binding": list(self.binding),
            "values": {k: f(v) for k, v in self.values.items()}, "units": dict(self.units), "steps": self.steps,
            "solves": self.solves, "friction_reserve": list(self.reserves),
        }


class _Scaler:
    """The step problems with the scale applied (one ContactSet per scale, h_e affine in the mass)."""

    def __init__(self, kind: str, scenario: Scenario, builder: Builder):
        self.kind = kind
        self._cs: dict[float, Any] = {}
        self.dh: Any = None
        if kind == "mass":
            if scenario.wrench.table is not None:
                raise GfoError(f"{scenario.path}: --find mass: the object wrench is an explicit table "
                               "(wrench.table): the mass does not enter it")
            self.dh = _mass_derivative(scenario, builder)

    def __call__(self, problem: GraspProblem, k: int, s: float) -> GraspProblem:
        if self.kind == "mu":
            cs = self._cs.get(s)
            if cs is None:
                from ..model.contacts import ContactSet

                base = problem.contacts
                cs = ContactSet(models=base.models, mu=base.mu * s, mu_t=base.mu_t, names=base.names,
                                hands=base.hands)
                if len(self._cs) > 64:
                    self._cs.clear()
                self._cs[s] = cs
            return replace(problem, contacts=cs)
        if self.kind == "torque":
            return replace(problem, tau_L=problem.tau_L * s, tau_H=problem.tau_H * s)
        return replace(problem, h_e=problem.h_e + (s - 1.0) * self.dh[k])


def _mass_derivative(scenario: Scenario, builder: Builder) -> Any:
    """``dh_e/ds`` (T, 6): h_e with the mass schedule doubled, minus h_e (exact: h_e is affine in it)."""
    from ..build.builder import ProblemBuilder
    from ..model.schedule import Schedule

    mass = scenario.object.mass
    doubled = replace(scenario, object=replace(scenario.object, mass=Schedule(mass.t, 2.0 * np.asarray(mass.values))))
    robot = getattr(builder, "robot", None)
    other = ProblemBuilder(doubled, robot=robot)
    return np.asarray(other.h_e) - np.asarray(builder.h_e)  # type: ignore[attr-defined]


def find_scale(
    scenario: Scenario,
    kind: str,
    *,
    tol: float = DEFAULT_TOL,
    steps: int | None = None,
    torque_limits: bool = True,
    builder: Builder | None = None,
    on_start: Callable[[int], None] | None = None,
    on_step: Callable[[int, float], None] | None = None,
) -> ScaleResult:
    """The smallest uniform scale of mu (of the torque limits; the largest of the mass) at which every
    step is feasible, and the step that decides it (module docstring).

    Args:
        scenario: the validated scenario (with any ``--set`` applied).
        kind: one of :data:`FIND_KINDS`.
        tol: relative width of the final bracket (0 < tol < 1).
        steps: check the first ``steps`` steps only.
        torque_limits: False checks the friction cones alone (not with ``kind="torque"``).
        builder: the problem builder (default :func:`gfocli.inputs.make_builder`).
        on_start, on_step: progress (number of steps; each step visited, with its time [s]).
    """
    from ..inputs import make_builder, step_count
    from .check import binding_names
    from .feasibility import feasibility_margin

    if kind not in FIND_KINDS:
        raise GfoError(f"--find: expected one of {', '.join(FIND_KINDS)}, got {kind!r}")
    if not 0 < tol < 1:
        raise GfoError(f"--tol: expected a relative tolerance in (0, 1), got {tol:g}")
    if kind == "torque" and not torque_limits:
        raise GfoError("--find torque scales the torque limits: it cannot be used with --no-torque-limits")
    t_start = time.perf_counter()
    if builder is None:
        builder = make_builder(scenario)
    total = step_count(builder, steps)
    times = np.asarray(builder.times, dtype=float)
    problems: list[GraspProblem] = []
    for k in range(total):
        p = builder.problem(k)
        problems.append(p if torque_limits else p.without_torque_limits())
    if kind == "torque" and problems and problems[0].n_active == 0:
        raise GfoError(f"{scenario.path}: --find torque: the scenario has no finite torque limit")
    scaler = _Scaler(kind, scenario, builder)
    solves = 0
    # mass: lighter is easier, so search x = 1/s, in which feasibility grows like it does for mu
    to_s: Callable[[float], float] = (lambda x: 1.0 / x) if kind == "mass" else (lambda x: x)

    def feasible(k: int, x: float) -> bool:
        nonlocal solves
        solves += 1
        return bool(feasibility_margin(scaler(problems[k], k, to_s(x))).margin > 0)

    lo_x, hi_x = (1.0 / SCALE_MAX, 1.0 / SCALE_MIN) if kind == "mass" else (SCALE_MIN, SCALE_MAX)
    if on_start is not None:
        on_start(total)
    order = np.random.default_rng(0).permutation(total)
    best: float | None = None  # every visited step is feasible at x >= best
    below = math.nan  # the deciding step is infeasible here
    decider: int | None = None
    no_scale = False
    for k in (int(i) for i in order):
        if on_step is not None:
            on_step(k, float(times[k]))
        start = 1.0 if best is None else best
        if best is not None and feasible(k, best):
            continue
        if best is None and feasible(k, start):
            # bracket from above: halve until infeasible
            hi, lo = start, start / 2
            while lo > lo_x and feasible(k, lo):
                hi, lo = lo, lo / 2
            if lo <= lo_x and feasible(k, lo_x):
                best = lo_x  # feasible down to the end of the range: no step decides
                continue
            lo = max(lo, lo_x)
        else:
            lo, hi = start, start * 2
            while hi < hi_x and not feasible(k, hi):
                lo, hi = hi, hi * 2
            if hi >= hi_x and not feasible(k, hi_x):
                no_scale, decider, best, below = True, k, math.nan, hi_x
                break
            hi = min(hi, hi_x)
        while hi - lo > tol * hi:
            mid = 0.5 * (lo + hi)
            if feasible(k, mid):
                hi = mid
            else:
                lo = mid
        best, below, decider = hi, lo, k
    if kind == "mass" and not no_scale and best is not None:
        # lighter is not always easier (the robot's own torques can be balanced by the load): check
        bad = next((k for k in range(total) if not feasible(k, best)), None)
        if bad is not None:
            raise GfoError(
                f"{scenario.path}: --find mass: step {bad} (t = {times[bad]:.4g} s) is infeasible at the "
                f"found scale {to_s(best):.4g} although it is feasible at a larger mass; the feasible masses "
                "are not one interval from zero, so no single largest scale holds every step"
            )
    status = "no-scale" if no_scale else ("found" if decider is not None else "every-scale")
    if best is None:  # no steps
        best = 1.0
    scale = math.nan if no_scale else to_s(best)
    bound = to_s(below) if math.isfinite(below) else math.nan
    binding: tuple[str, ...] = ()
    if decider is not None and not no_scale:
        names = tuple(builder.contact_set.names)
        joints = tuple(builder.joint_names) or problems[decider].joint_names
        # at the scale the margin is just positive; without torque limits it is unbounded there (a harder
        # squeeze always helps) and nothing binds, so name what fails at the other end of the bracket
        for at in (scale, bound):
            m = feasibility_margin(scaler(problems[decider], decider, at))
            solves += 1
            binding = binding_names(m.limiting, names, joints, problems[decider].N)
            if binding or not math.isfinite(bound):
                break
    values: dict[str, float] = {}
    units: dict[str, str] = {}
    if problems and math.isfinite(scale):
        p0 = problems[0]
        if kind == "mu":
            # the true coefficients needed: the problems hold mu / friction_reserve, so the reserve is kept
            values = {c.name: float(c.mu * scale) for c in scenario.contacts}
        elif kind == "torque":
            names = p0.joint_names or tuple(builder.joint_names) or tuple(f"joint {j}" for j in range(p0.N))
            types = joint_types_or_default(getattr(builder, "joint_types", None), p0.N)
            for n, h, kind_of in zip(names, p0.tau_H, types, strict=True):
                if np.isfinite(h):
                    values[n], units[n] = float(h * scale), effort_unit(kind_of)
        else:
            values = {"mass at t0": float(np.asarray(scenario.object.mass(times[:1])).ravel()[0] * scale)}
            units = {"mass at t0": "kg"}
    return ScaleResult(
        kind=kind, status=status, scale=scale, bound=bound, tol=tol, step=decider,
        t=None if decider is None else float(times[decider]), binding=binding, values=values, steps=total,
        solves=solves, time=time.perf_counter() - t_start, units=units,
        reserves=tuple(sorted({float(c.friction_reserve) for c in scenario.contacts})),
    )


def format_scale(name: str, r: ScaleResult) -> str:
    """The text ``gfo check feasibility --find`` prints."""
    what = {"mu": "friction coefficients", "torque": "torque limits", "mass": "object mass"}[r.kind]
    lines = []
    if r.status == "no-scale":
        lines.append(f"{name}: no scale of the {what} up to {SCALE_MAX:g}x makes step {r.step} "
                     f"(t = {r.t:.4g} s) feasible")
        return "\n".join(lines)
    if r.status == "every-scale":
        edge = "down to" if r.kind != "mass" else "up to"
        lines.append(f"{name}: every step of {r.steps} is feasible at every scale of the {what} {edge} {r.scale:g}x")
        return "\n".join(lines)
    least = "largest" if r.kind == "mass" else "smallest"
    lines.append(f"{name}: {least} scale of the {what} with every step of {r.steps} feasible: {r.scale:.6g} "
                 f"(step {r.step} is infeasible at {r.bound:.6g}; relative tolerance {r.tol:g})")
    lines.append(f"  deciding step: t = {r.t:.4g} s (step {r.step}); binding there: {', '.join(r.binding) or '-'}")
    if r.kind == "mu":
        distinct = sorted(set(round(v, 12) for v in r.values.values()))
        text = (f"mu = {distinct[0]:.4g} at every contact" if len(distinct) == 1
                else ", ".join(f"{k} {v:.4g}" for k, v in r.values.items()))
        if r.reserves != (1.0,):
            held = (f"the friction reserve {r.reserves[0]:g}" if len(r.reserves) == 1
                    else "each contact's friction reserve")
            text += f", with {held} held (the forces keep inside mu / reserve)"
        lines.append(f"  that is {text}")
    elif r.kind == "torque":
        lines.append(f"  that is {upper_limits_text(r.values, r.units)}")
    else:
        lines.append(f"  that is {r.values.get('mass at t0', math.nan):.4g} kg at t0")
    lines.append(f"  {r.solves} margin problems solved in {r.time:.2f} s")
    return "\n".join(lines)


def upper_limits_text(values: dict[str, float], units: dict[str, str]) -> str:
    """``upper limits: joint_a 4.9 N m, finger_joint 28.58 N`` (every joint named, with its own unit);
    ``upper limit 0.4 N m at every joint (16)`` when they all share one value and unit."""
    cells = [(name, f"{v:.4g}", units.get(name, "N m")) for name, v in values.items()]
    if len({(v, u) for _, v, u in cells}) == 1 and len(cells) > 1:
        _, v, u = cells[0]
        return f"upper limit {v} {u} at every joint ({len(cells)})"
    return "upper limits: " + ", ".join(f"{name} {v} {u}" for name, v, u in cells)


__all__ = ["DEFAULT_TOL", "FIND_KINDS", "SCALE_MAX", "SCALE_MIN", "ScaleResult", "find_scale", "format_scale",
           "upper_limits_text"]
