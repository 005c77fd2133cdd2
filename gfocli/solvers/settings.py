"""Solver settings: what a scenario's ``solver:`` block and ``gfo run`` options set."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from typing import Any

from ..exceptions import SolverError

#: solver methods by name: the paper's projected gradient flow, the exact Newton barrier solver, and
#: Clarabel on the exact SOCP form of eq. (18) (a reference; :mod:`gfocli.solvers.clarabel_socp`)
METHODS = ("gradient-flow", "newton", "clarabel")
#: step rules of the gradient flow: Euler (24) and Dikin-type (25)
STEP_RULES = ("euler", "dikin")
#: how a step with no strictly feasible warm start finds one: the phase-I barrier Newton on the margin
#: problem (exact, with an infeasibility verdict), or the paper's minimum-eigenvalue flow (27)
INITIAL_POINTS = ("phase-one", "flow")
#: default KKT tolerance per method: Newton converges quadratically, the flows linearly and reach the
#: rounding floor of Phi (about 1e-8 in the relative projected gradient) first; for clarabel it is
#: Clarabel's gap and feasibility tolerance
DEFAULT_TOL = {"gradient-flow": 1e-6, "newton": 1e-10, "clarabel": 1e-10}
#: a solve whose line search can no longer decrease Phi (rounding) counts as optimal below this
ROUNDING_TOL = 1e-7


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

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise SolverError(f"unknown solver method {self.method!r}; expected one of {', '.join(METHODS)}")
        if self.initial_point not in INITIAL_POINTS:
            raise SolverError(
                f"unknown initial point {self.initial_point!r}; expected one of {', '.join(INITIAL_POINTS)}"
            )
        if self.step_rule not in STEP_RULES:
            raise SolverError(f"unknown step rule {self.step_rule!r}; expected one of {', '.join(STEP_RULES)}")
        if self.tol is not None and not (self.tol > 0):
            raise SolverError(f"tol must be > 0, got {self.tol}")
        if self.max_iter < 1 or self.max_iter_initial < 1:
            raise SolverError("max_iter and max_iter_initial must be >= 1")
        if self.sigma_tau is not None and not (0.0 <= self.sigma_tau <= 1.0):
            raise SolverError(f"sigma_tau must be in [0, 1], got {self.sigma_tau}")
        if not (0.0 <= self.hysteresis < 1.0):
            raise SolverError(f"hysteresis must be in [0, 1), got {self.hysteresis}")
        if self.split not in (None, "weighted", "plain"):
            raise SolverError(f"split must be 'weighted', 'plain' or absent, got {self.split!r}")
        if self.dikin_normaliser not in ("step", "paper"):
            raise SolverError(f"dikin_normaliser must be 'step' or 'paper', got {self.dikin_normaliser!r}")
        if isinstance(self.workers, bool) or not isinstance(self.workers, int) or self.workers < 1:
            raise SolverError(f"workers must be an integer >= 1, got {self.workers!r}")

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
                raise SolverError(f"unknown solver setting {key!r}; expected one of {', '.join(sorted(known))}")
            kwargs[name] = value
        return cls(**kwargs)

    def updated(self, **changes: Any) -> SolverSettings:
        """A copy with the non-None changes applied (CLI overrides)."""
        return replace(self, **{k: v for k, v in changes.items() if v is not None})
