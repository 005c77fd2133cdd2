"""Solver settings: what a scenario's ``solver:`` block and ``gfo run`` options set."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from ..exceptions import SolverError

#: solver methods by name: the paper's projected gradient flow, the exact Newton barrier solver, and
#: Clarabel on the exact SOCP form of eq. (18) (a reference; :mod:`gfocli.solvers.clarabel_socp`)
METHODS = ("gradient-flow", "newton", "clarabel")
#: step rules of the gradient flow: Euler (24) and Dikin-type (25)
STEP_RULES = ("euler", "dikin")
#: how a step with no strictly feasible warm start finds one: the phase-I barrier Newton on the margin
#: problem (exact, with an infeasibility verdict), or the paper's minimum-eigenvalue flow (27)
INITIAL_POINTS = ("phase-one", "flow")
#: what ends a gradient-flow step that stopped short of the optimum: Newton from its last point, or nothing
FINISHES = ("newton", "none")
#: default KKT tolerance per method: Newton converges quadratically, the flows linearly and reach the
#: rounding floor of Phi (about 1e-8 in the relative projected gradient) first; for clarabel it is
#: Clarabel's gap and feasibility tolerance
DEFAULT_TOL = {"gradient-flow": 1e-6, "newton": 1e-10, "clarabel": 1e-10}
#: a solve whose line search can no longer decrease Phi (rounding) counts as optimal below this
ROUNDING_TOL = 1e-7


@dataclass(frozen=True)
class Field:
    """Type and range of one setting: ``kind`` is ``"choice"``, ``"bool"``, ``"int"`` or ``"float"``;
    numbers lie in ``[low, high]`` (``low_open``/``high_open``: strict), finite; ``optional``: ``None``
    (YAML ``null``) is allowed and means "unset"."""

    kind: str
    choices: tuple[str, ...] = ()
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    optional: bool = False

    def describe(self) -> str:
        """The expected value, as the error messages and docs say it."""
        if self.kind == "choice":
            text = "one of " + ", ".join(self.choices)
        elif self.kind == "bool":
            text = "true or false"
        else:
            what = "an integer" if self.kind == "int" else "a finite number"
            bounds = []
            if self.low is not None:
                bounds.append(f"{'>' if self.low_open else '>='} {_num(self.low)}")
            if self.high is not None:
                bounds.append(f"{'<' if self.high_open else '<='} {_num(self.high)}")
            text = what + (" " + " and ".join(bounds) if bounds else "")
        return text + (", or null" if self.optional else "")

    def check(self, name: str, value: Any) -> Any:
        """The value, converted (an integral float for an integer); SolverError naming ``name``."""
        if value is None and self.optional:
            return None
        bad = SolverError(f"{name}: expected {self.describe()}, got {_shown(value)}")
        if self.kind == "choice":
            if not isinstance(value, str) or value not in self.choices:
                raise bad
            return value
        if self.kind == "bool":
            if not isinstance(value, bool | np.bool_):
                raise bad
            return bool(value)
        if isinstance(value, bool | np.bool_) or not isinstance(value, int | float | np.integer | np.floating):
            raise bad
        if not math.isfinite(float(value)):
            raise bad
        if self.kind == "int":
            if float(value) != math.floor(float(value)):
                raise bad
            value = int(value)
        else:
            value = float(value)
        if self.low is not None and (value < self.low or (self.low_open and value == self.low)):
            raise bad
        if self.high is not None and (value > self.high or (self.high_open and value == self.high)):
            raise bad
        return value


def _shown(value: Any) -> str:
    if value is None:
        return "nothing (null)"
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, bool | int | float):
        return str(value)
    if isinstance(value, list | tuple):
        return f"a list ({list(value)!r:.40})"
    if isinstance(value, dict):
        return "a mapping"
    return f"a {type(value).__name__} ({value!r:.40})"


def _num(x: float) -> str:
    return str(int(x)) if float(x).is_integer() and abs(x) < 1e16 else f"{x:g}"


#: type and range of every setting (docs/scenario.md lists them); a field not here is not checked
FIELDS: dict[str, Field] = {
    "method": Field("choice", METHODS),
    "step_rule": Field("choice", STEP_RULES),
    # above 1e-2 the KKT residual says nothing of optimality: a step would be labelled optimal unsolved
    "tol": Field("float", low=0.0, low_open=True, high=1e-2, optional=True),
    "max_iter": Field("int", low=1, high=10_000_000),
    "max_iter_initial": Field("int", low=1, high=10_000_000),
    "initial_point": Field("choice", INITIAL_POINTS),
    "sigma_tau": Field("float", low=0.0, high=1.0, optional=True),
    "hysteresis": Field("float", low=0.0, high=1.0, high_open=True),
    "warm_start": Field("bool"),
    "predictor": Field("bool"),
    "self_evaluation": Field("bool"),
    "resolve_violations": Field("bool"),
    "split": Field("choice", ("weighted", "plain"), optional=True),
    "workers": Field("int", low=1, high=1024),
    "affine_decomposition": Field("bool"),
    "dikin_normaliser": Field("choice", ("step", "paper")),
    "finish": Field("choice", FINISHES),
}


@dataclass(frozen=True)
class SolverSettings:
    """Settings of the per-step solve.

    Args:
        method: ``"newton"`` (exact, on the problem's structure; the default), ``"gradient-flow"`` (the
            paper, Sections IV-V) or ``"clarabel"`` (Clarabel on the SOCP form of eq. 18; a reference, no
            warm start).
        step_rule: ``"euler"`` (eq. 24) or ``"dikin"`` (eq. 25), gradient flow only.
        tol: stopping tolerance on the KKT residual (see docs/maths.md) [-]; default per method
            (:data:`DEFAULT_TOL`).
        max_iter: iteration cap of the optimisation.
        max_iter_initial: iteration cap of the initial-point flow (27).
        initial_point: ``"phase-one"`` (phase-I Newton on the margin problem, the default) or ``"flow"``
            (the paper's flow (27), with the exact conic margin as its fallback).
        sigma_tau: threshold of the dynamic torque-constraint selection in [0, 1] (Section VI-B);
            ``None`` keeps every torque constraint active.
        hysteresis: width of the hysteresis band of the selection [-].
        warm_start: start each step from the previous one's solution (Section VI-C).
        predictor: with warm_start, try the linear prediction ``2 c_{j-1} - c_{j-2}`` first.
        self_evaluation: gradient flow with warm_start: when the previous solution is not strictly
            feasible, walk to the new step by the self-evaluation of eqs. (29)-(33) before falling back to
            the initial point. (Newton goes straight to phase I, which is exact and faster.)
        resolve_violations: after a solve with deactivated limits, activate any violated one and solve
            again.
        split: solve each hand separately (Section VI-D); ``"weighted"`` (eqs. 34-35) or ``"plain"``
            pseudo-inverse load sharing, or ``None`` for the optimal multi-hand problem.
        workers: worker processes for the split, >= 1 (1: the hands one after the other in this process;
            K: the hands at the same time in up to K processes).
        affine_decomposition: iterate on c with the decomposed projector (eq. 28) instead of Q (eq. 23).
        dikin_normaliser: ``"step"`` (the P-norm of the projected step, a true Dikin step) or
            ``"paper"`` (``||X||_P`` as printed in eq. 25; slow near the optimum).
        finish: gradient flow: when the flow stops short of the optimum (its iteration cap, or no descent
            above rounding, as near the boundary of a barely feasible step), ``"newton"`` (the default)
            finishes the step by Newton from the flow's last point, which is strictly feasible; ``"none"``
            reports the flow's own outcome (``max-iterations``), as the paper's method alone gives it.
    """

    method: str = "newton"
    step_rule: str = "dikin"
    tol: float | None = None
    max_iter: int = 5000
    max_iter_initial: int = 200
    initial_point: str = "phase-one"
    sigma_tau: float | None = None
    hysteresis: float = 0.05
    warm_start: bool = True
    predictor: bool = True
    self_evaluation: bool = True
    resolve_violations: bool = True
    split: str | None = None
    workers: int = 1
    affine_decomposition: bool = False
    dikin_normaliser: str = "step"
    finish: str = "newton"

    def __post_init__(self) -> None:
        # every field typed and range-checked (FIELDS), whoever builds the settings: scenario, CLI, code
        for f in fields(self):
            spec = FIELDS.get(f.name)
            if spec is not None:
                object.__setattr__(self, f.name, spec.check(f.name, getattr(self, f.name)))

    @property
    def tolerance(self) -> float:
        """The KKT tolerance in force: ``tol``, or the method's default when unset."""
        return DEFAULT_TOL[self.method] if self.tol is None else float(self.tol)

    @classmethod
    def keys(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> SolverSettings:
        """Settings from a mapping with the field names (``-`` and ``_`` both accepted)."""
        known = set(cls.keys())
        kwargs = {}
        for key, value in data.items():
            name = str(key).replace("-", "_")
            if name not in known:
                raise SolverError(f"unknown solver setting {key!r}; valid settings: {', '.join(cls.keys())}")
            kwargs[name] = value
        return cls(**kwargs)

    def updated(self, **changes: Any) -> SolverSettings:
        """A copy with the non-None changes applied (CLI overrides)."""
        return replace(self, **{k: v for k, v in changes.items() if v is not None})
