"""The feasibility margin of a grasp: the largest t with every cone block and torque residual >= t.

This is the paper's initial-point problem (Section V: maximise lambda_min(P) subject to eq. 14) solved to
optimality, as a second-order cone program:

    maximise t  subject to  G c = h_e,  ||u_i(c)|| <= z_i(c) - t  (each contact),
                            tau_R,k(c) >= t  (each active torque constraint),  t <= t_cap,

with ``(z_i, u_i)`` the Pauli coordinates of ``F_i`` (so ``z_i - ||u_i|| = lambda_min(F_i)``). The margin
mixes units as ``lambda_min(P)`` does: newtons for the cones, newton metres for the torques. Solved by
Clarabel (an interior-point conic solver), which also certifies infeasibility. A margin <= 0 means no
contact forces balance the load strictly inside the cones and the limits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from .cost import Cost
from .problem import GraspProblem
from .result import Limiting

Array = NDArray[np.float64]

#: margin cap [N | N m]: above it the margin is reported as unbounded (squeezing harder always helps)
DEFAULT_CAP = 1e4


@dataclass(frozen=True)
class Margin:
    """Result of :func:`feasibility_margin`.

    ``status`` is ``"solved"``, ``"at-cap"`` (the margin is at least ``cap``: with the default cap, no
    active torque limit stops an ever harder squeeze), ``"balance-infeasible"`` (``margin = -inf``: even
    ``G c = h_e`` cannot hold) or ``"solver: ..."`` (``margin = nan``). ``c`` is the maximising wrench.
    """

    margin: float
    c: Array | None
    limiting: Limiting
    status: str

    @property
    def feasible(self) -> bool:
        return self.margin > 0


def feasibility_margin(
    problem: GraspProblem, cap: float = DEFAULT_CAP, binding_tol: float = 1e-6
) -> Margin:
    """Largest ``t`` such that some ``c`` with ``G c = h_e`` keeps every block of ``P(c)`` >= t.

    Args:
        problem: the step.
        cap: upper bound on t; reaching it is reported with status ``"at-cap"``.
        binding_tol: a block binds when its smallest eigenvalue is within
            ``binding_tol * max(1, |t|)`` of t.
    """
    import clarabel

    cost = Cost(problem)
    cs = problem.contacts
    nm = cs.nm
    nx = nm + 1  # x = [c; t]
    rows, cols, vals, b = [], [], [], []
    cones = []
    r = 0
    # G c = h_e
    Gc = sp.coo_matrix(problem.G)
    rows += list(Gc.row + r)
    cols += list(Gc.col)
    vals += list(Gc.data)
    b += list(problem.h_e)
    r += 6
    cones.append(clarabel.ZeroConeT(6))
    # tau_R - t >= 0 and t <= cap: s = b - A x >= 0
    K = cost.K
    n_act = K.shape[1]
    if n_act:
        Kt = sp.coo_matrix(-K.T)
        rows += list(Kt.row + r)
        cols += list(Kt.col)
        vals += list(Kt.data)
        rows += list(range(r, r + n_act))
        cols += [nm] * n_act
        vals += [1.0] * n_act
        b += list(cost.r0)
        r += n_act
    rows.append(r)
    cols.append(nm)
    vals.append(1.0)
    b.append(cap)
    r += 1
    cones.append(clarabel.NonnegativeConeT(n_act + 1))
    # second-order cones (z - t, u) per contact, in Pauli coordinates: one row per used coordinate
    valid = cs.pauli_scale != 0  # (n, 4); coordinate 0 (z) is always used
    n_rows = int(valid.sum())
    cone_rows = r + np.arange(n_rows)
    rows += list(cone_rows)
    cols += list(cs.pauli_index[valid])
    vals += list(-cs.pauli_scale[valid])
    z_rows = cone_rows[np.flatnonzero(np.argwhere(valid)[:, 1] == 0)]  # rows of z_i: + t
    rows += list(z_rows)
    cols += [nm] * z_rows.size
    vals += [1.0] * z_rows.size
    b += [0.0] * n_rows
    r += n_rows
    cones += [clarabel.SecondOrderConeT(int(k)) for k in valid.sum(axis=1)]
    A = sp.csc_matrix((vals, (rows, cols)), shape=(r, nx))
    P = sp.csc_matrix((nx, nx))
    q = np.zeros(nx)
    q[nm] = -1.0
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = 1e-10
    settings.tol_gap_rel = 1e-10
    settings.tol_feas = 1e-10
    solver = clarabel.DefaultSolver(P, q, A, np.asarray(b), cones, settings)
    sol = solver.solve()
    status = str(sol.status)
    if "Solved" not in status:
        if "PrimalInfeasible" in status:
            return Margin(-math.inf, None, Limiting(), "balance-infeasible")
        return Margin(math.nan, None, Limiting(), f"solver: {status}")
    x = np.asarray(sol.x)
    c, t = x[:nm], float(x[nm])
    if t >= cap * (1 - 1e-6):
        return Margin(t, c, Limiting(), "at-cap")  # the margin is at least cap
    return Margin(t, c, binding(cost, c, t, binding_tol), "solved")


def binding(cost: Cost, c: Array, level: float, tol: float = 1e-6) -> Limiting:
    """Contacts and torque constraints whose smallest eigenvalue at ``c`` is within tol of ``level``."""
    from .contacts import pauli

    p, tr = cost.split(c)
    eps = tol * max(1.0, abs(level))
    cones = np.flatnonzero(pauli.eig_min(p) <= level + eps)
    torques = cost.active_constraint_index()[tr <= level + eps]
    return Limiting(contacts=tuple(int(i) for i in cones), constraints=tuple(int(k) for k in torques))
