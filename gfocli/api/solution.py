"""What :meth:`gfocli.GraspOptimizer.solve` returns: the forces, torques, status, cost and, on an infeasible
step, its feasibility margin and what binds it."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ..model.contacts import ContactSet
from ..model.solve_result import SolveResult, Status

Array = NDArray[np.float64]


class Solution:
    """One control step's grasping forces (a read-only view of the solver's result, made in one go: a call
    of the online API costs a few tens of microseconds). :attr:`forces`, :attr:`torques` and
    :attr:`residuals` are read-only views of the result's arrays (``.copy()`` one to change it).

    An infeasible step is a solution with ``status == "infeasible"``, NaN forces and torques (gfocli never
    returns made-up forces), its feasibility margin and what binds it; never an exception.
    """

    __slots__ = ("_contacts", "_joint_names", "result")

    def __init__(self, result: SolveResult, contacts: ContactSet, joint_names: tuple[str, ...]) -> None:
        #: the full solver result (iterations, KKT residual, lambda_min, ...), as ``gfo run`` records it
        self.result = result
        self._contacts = contacts
        self._joint_names = joint_names

    @property
    def status(self) -> str:
        """``"optimal"``, ``"max-iterations"``, ``"infeasible"`` or ``"numerical-error"``."""
        return Status(self.result.status).label

    @property
    def status_code(self) -> int:
        """The status as the integer a results file stores (0 optimal, 1 max-iterations, 2 infeasible,
        3 numerical-error)."""
        return int(self.result.status)

    @property
    def ok(self) -> bool:
        """The step is optimal."""
        return self.result.status == Status.OPTIMAL

    @property
    def forces(self) -> Array:
        """The contact wrenches ``c = [c_1; ...; c_n]`` (nm,) [N, N m], eq. (1): per contact its local
        ``[f_x, f_y, f_z]`` (PCWF) or ``[f_x, f_y, f_z, m_z]`` (SFC), contact frame, z the inward normal;
        NaN when the step has none. Read-only."""
        return _readonly(self.result.c)

    @property
    def torques(self) -> Array:
        """Actuator torques ``tau = J^T c + tau_e`` (N,) [N m], eq. (4) (NaN when the step has no forces).
        Read-only."""
        return _readonly(self.result.tau)

    @property
    def residuals(self) -> Array:
        """Residual torques ``[tau - tau_L; tau_H - tau]`` (2N,) [N m], eq. (10). Read-only."""
        return _readonly(self.result.tau_R)

    @property
    def objective(self) -> float:
        """The cost Phi of eq. (18) at the forces (NaN when the step has none)."""
        return self.result.objective

    @property
    def margin(self) -> float:
        """On an infeasible step, its feasibility margin: the best ``max lambda_min(P) <= 0`` phase I
        reached (cone blocks in N, torque blocks in N m; docs/maths.md); NaN on any other step."""
        return self.result.lambda_min if self.result.status == Status.INFEASIBLE else math.nan

    @property
    def binding(self) -> str:
        """On an infeasible step, the contacts and joint limits that hold its margin down
        (``contact right_thumb, joint r_j0 (lower limit)``); ``"nothing"`` otherwise."""
        r = self.result
        return r.limiting.describe(self._contacts.names, self._joint_names, r.tau.size)

    @property
    def iterations(self) -> int:
        """Iterations of this call (initial point and optimisation)."""
        return self.result.iterations_initial + self.result.iterations

    @property
    def solve_time(self) -> float:
        """Wall time of the solve [s]."""
        return self.result.solve_time

    @property
    def message(self) -> str:
        return self.result.message

    def by_contact(self) -> dict[str, Array]:
        """The wrench of each contact by name (copies)."""
        c = self.result.c
        return {name: c[s].copy() for name, s in zip(self._contacts.names, self._contacts.slices(), strict=True)}

    def __repr__(self) -> str:
        extra = f", margin={self.margin:.3g}" if self.result.status == Status.INFEASIBLE else ""
        return f"Solution({self.status}, objective={self.objective:.6g}{extra})"


def _readonly(a: Array) -> Array:
    """A read-only view of a (the result's own array stays as it is: the solver may reuse it)."""
    v = a.view()
    v.setflags(write=False)
    return v


__all__ = ["Solution"]
