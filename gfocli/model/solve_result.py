"""What a solve returns: forces, torques, residuals, cost, convergence data and a status."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


class Status(IntEnum):
    """Outcome of one step's solve. The integer codes are stored in results files (a contract)."""

    OPTIMAL = 0
    MAX_ITERATIONS = 1
    INFEASIBLE = 2
    NUMERICAL_ERROR = 3

    @property
    def label(self) -> str:
        return self.name.lower().replace("_", "-")

    @classmethod
    def codes(cls) -> dict[str, int]:
        """``{"optimal": 0, ...}`` for the results file's attribute."""
        return {s.label: int(s) for s in cls}


@dataclass(frozen=True)
class Limiting:
    """What limits feasibility: the blocks of P whose smallest eigenvalue is (near) the worst one."""

    contacts: tuple[int, ...] = ()
    constraints: tuple[int, ...] = ()  # indices into the 2N torque constraints [lower; upper]

    def describe(self, contact_names: tuple[str, ...], joint_names: tuple[str, ...], N: int) -> str:
        parts = [f"contact {contact_names[i] if contact_names else i}" for i in self.contacts]
        for k in self.constraints:
            j, side = (k, "lower") if k < N else (k - N, "upper")
            parts.append(f"joint {joint_names[j] if joint_names else j} ({side} limit)")
        return ", ".join(parts) if parts else "nothing"


#: the ``limiting`` of a step that nothing limits (shared: it is immutable)
NOT_LIMITED = Limiting()


@dataclass(frozen=True)
class SolveResult:
    """One step's solution.

    ``c``, ``tau`` and ``tau_R`` are NaN when the step is infeasible: gfocli never returns made-up
    forces. ``lambda_min`` is then the best smallest eigenvalue of P the initial-point search reached
    (<= 0), and ``limiting`` says which contacts or joints held it down.
    """

    status: Status
    c: Array  # (nm,) contact wrenches [N, N m]
    tau: Array  # (N,) actuator torques [N m]
    tau_R: Array  # (2N,) residuals [tau - tau_L; tau_H - tau] of every limit, active or not [N m]
    objective: float  # Phi, eq. (18), with the active constraints
    kkt_residual: float  # stopping measure (see the solver); NaN when not optimised
    lambda_min: float  # smallest eigenvalue of P (active blocks)
    iterations_initial: int  # initial-point iterations (eq. 27), or warm-start iterations
    iterations: int  # optimisation iterations
    solve_time: float  # wall time [s]
    n_active: int  # active torque constraints
    solver: str = ""
    limiting: Limiting = field(default_factory=Limiting)
    message: str = ""
    info: dict = field(default_factory=dict)

    @classmethod
    def no_solution(
        cls,
        status: Status,
        nm: int,
        N: int,
        *,
        n_active: int,
        solver: str,
        message: str,
        solve_time: float,
        lambda_min: float = float("nan"),
        limiting: Limiting | None = None,
        iterations_initial: int = 0,
        iterations: int = 0,
        info: dict | None = None,
    ) -> SolveResult:
        """A step without forces (infeasible, numerical error): NaN wrenches, torques and residuals, never
        made-up ones; ``lambda_min`` and ``limiting`` say how far from feasible and what binds."""
        return cls(
            status=status, c=np.full(nm, np.nan), tau=np.full(N, np.nan), tau_R=np.full(2 * N, np.nan),
            objective=float("nan"), kkt_residual=float("nan"), lambda_min=lambda_min,
            iterations_initial=iterations_initial, iterations=iterations, solve_time=solve_time,
            n_active=n_active, solver=solver, limiting=limiting or Limiting(), message=message, info=info or {},
        )

    @classmethod
    def of_optimiser(
        cls, status: Status, c: Array, tau: Array, tau_R: Array, objective: float, kkt_residual: float,
        lambda_min: float, iterations: int, solve_time: float, n_active: int, solver: str, message: str,
        initial_point: str, iterations_initial: int = 0,
    ) -> SolveResult:
        """The result of a step the optimiser solved from a strictly feasible start, with a finite cost
        (so finite wrenches: :attr:`feasible` is known). The same object the constructor makes, built in
        one go: a warm step of the case studies takes about 20 us, and the frozen dataclass's fifteen
        ``object.__setattr__`` calls would be a tenth of it."""
        self = object.__new__(cls)
        self.__dict__.update(
            status=status, c=c, tau=tau, tau_R=tau_R, objective=objective, kkt_residual=kkt_residual,
            lambda_min=lambda_min, iterations_initial=iterations_initial, iterations=iterations,
            solve_time=solve_time, n_active=n_active, solver=solver, limiting=NOT_LIMITED, message=message,
            info={"initial_point": initial_point}, feasible=True,
        )
        return self

    @property
    def ok(self) -> bool:
        return self.status == Status.OPTIMAL

    @cached_property
    def feasible(self) -> bool:
        """Not infeasible, with finite wrenches (cached: the result is immutable)."""
        return self.status != Status.INFEASIBLE and bool(np.isfinite(self.c).all())
