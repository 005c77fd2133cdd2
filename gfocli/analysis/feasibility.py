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
from numpy.typing import NDArray

from ..model.cost import Cost
from ..model.problem import GraspProblem
from ..model.solve_result import Limiting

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
    import scipy.sparse as sp  # here, not at import: `gfo run` loads this module, rarely needs it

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
    from ..model.contacts import pauli

    p, tr = cost.split(c)
    eps = tol * max(1.0, abs(level))
    cones = np.flatnonzero(pauli.eig_min(p) <= level + eps)
    torques = cost.active_constraint_index()[tr <= level + eps]
    return Limiting(contacts=tuple(int(i) for i in cones), constraints=tuple(int(k) for k in torques))


# ---------------------------------------------------------------------------------------------------------
# the margins `gfo check feasibility` reports: a force margin [N] and a torque margin [fraction of each
# limit], separately, each with what actually binds it (by the optimum's dual multipliers)

#: cap of the force margin [N]: at it the margin is reported as unbounded
FORCE_CAP = 1e4
#: cap of the torque margin [-] (above 1 only when a joint has a one-sided limit)
TORQUE_CAP = 1e4
#: a constraint binds when its share of the margin's dual (its sensitivity) is at least this
BINDING_SHARE = 1e-3


@dataclass(frozen=True)
class Binding:
    """One constraint that limits a margin: a contact's friction cone (``contact=i``) or a torque limit
    (``constraint=k`` of the 2N ``[lower; upper]``); ``share``: its dual multiplier, scaled so that the
    shares of a margin sum to about 1 (how much of the margin's sensitivity it carries)."""

    share: float
    contact: int | None = None
    constraint: int | None = None

    def describe(self, contact_names: tuple[str, ...], joint_names: tuple[str, ...], N: int) -> str:
        if self.contact is not None:
            return Limiting(contacts=(self.contact,)).describe(contact_names, joint_names, N)
        return Limiting(constraints=(int(self.constraint or 0),)).describe(contact_names, joint_names, N)


@dataclass(frozen=True)
class LoadMargin:
    """One of the two margins of :func:`load_margins`.

    ``margin``: the force margin [N] or the torque margin [-]; ``inf`` when ``status`` is ``unbounded``,
    NaN when the step has none (``status``: ``torque-infeasible`` (no contact wrenches within the torque
    limits), ``cone-infeasible`` (none inside the friction cones), ``balance-infeasible``, ``no-limits``
    (no torque limit: no torque margin) or ``solver: ...``). ``binding``: most binding first.
    """

    margin: float
    status: str
    binding: tuple[Binding, ...] = ()


@dataclass(frozen=True)
class LoadMargins:
    """The force and torque margins of a step; feasible when both are > 0 (then, and only then, some
    contact wrenches lie strictly inside every friction cone and every torque limit)."""

    force: LoadMargin
    torque: LoadMargin

    @property
    def feasible(self) -> bool:
        def ok(m: LoadMargin) -> bool:
            return m.status in ("unbounded", "no-limits") or m.margin > 0

        return ok(self.force) and ok(self.torque)


def torque_scales(problem: GraspProblem) -> Array:
    """The scale [N m] of each of the 2N torque limits that the torque margin is a fraction of: the
    half-range ``(tau_H - tau_L) / 2`` of a two-sided joint, else the limit's magnitude (1 if 0)."""
    lo, hi = np.asarray(problem.tau_L, float), np.asarray(problem.tau_H, float)
    half = np.where(np.isfinite(lo) & np.isfinite(hi), 0.5 * (hi - lo), np.nan)
    one_sided = np.concatenate([np.abs(lo), np.abs(hi)])
    scale = np.where(np.isfinite(np.concatenate([half, half])), np.concatenate([half, half]), one_sided)
    scale = np.where(np.isfinite(scale) & (scale > 0), scale, 1.0)
    return np.asarray(scale, dtype=np.float64)


def load_margins(problem: GraspProblem, share: float = BINDING_SHARE) -> LoadMargins:
    """The two margins `gfo check feasibility` reports (docs/cli-check.md), two SOCPs:

    - force margin [N]: ``max t`` s.t. ``G c = h_e``, ``lambda_min(F_i(c)) >= t`` for every contact
      (how far inside its friction cone, in newtons of normal force), every active torque limit held;
    - torque margin [-]: ``max s`` s.t. ``G c = h_e``, every ``F_i(c)`` in its cone, every active torque
      residual ``>= s * scale_k`` (:func:`torque_scales`): the fraction of each limit left in reserve.

    The binding constraints are those whose dual multiplier carries at least ``share`` of the margin's
    sensitivity, most binding first; constraints that merely touch the margin do not bind.
    """
    cost = Cost(problem)
    force = _margin_socp(problem, cost, mode="force", share=share)
    if cost.K.shape[1] == 0:
        return LoadMargins(force, LoadMargin(math.inf, "no-limits"))
    return LoadMargins(force, _margin_socp(problem, cost, mode="torque", share=share))


def _margin_socp(problem: GraspProblem, cost: Cost, mode: str, share: float) -> LoadMargin:
    import clarabel
    import scipy.sparse as sp  # here, not at import: `gfo run` loads this module, rarely needs it

    cs = problem.contacts
    nm = cs.nm
    K = cost.K
    n_act = K.shape[1]
    act = cost.active_constraint_index()
    scales = torque_scales(problem)[act] if n_act else np.zeros(0)
    cap = FORCE_CAP if mode == "force" else TORQUE_CAP
    # rows (one small dense matrix, converted once): G c = h_e; torque rows K^T c + r0 - w t >= 0 (w = 0
    # for the force margin), i.e. s = r0 - (-K^T c + w t); t <= cap; the cones (z_i - t, u_i) in Pauli
    # coordinates (t only for the force margin)
    valid = cs.pauli_scale != 0
    n_rows = int(valid.sum())
    A = np.zeros((6 + n_act + 1 + n_rows, nm + 1))
    A[:6, :nm] = problem.G
    if n_act:
        A[6 : 6 + n_act, :nm] = -K.T
        if mode == "torque":
            A[6 : 6 + n_act, nm] = scales
    A[6 + n_act, nm] = 1.0
    r = 6 + n_act + 1
    A[r + np.arange(n_rows), cs.pauli_index[valid]] = -cs.pauli_scale[valid]
    z_rows = np.flatnonzero(np.argwhere(valid)[:, 1] == 0)
    if mode == "force":
        A[r + z_rows, nm] = 1.0
    b: list[Array] = [np.asarray(problem.h_e, dtype=float), np.asarray(cost.r0, dtype=float),
                      np.array([cap]), np.zeros(n_rows)]
    cones: list = [clarabel.ZeroConeT(6), clarabel.NonnegativeConeT(n_act + 1)]
    cones += [clarabel.SecondOrderConeT(int(k)) for k in valid.sum(axis=1)]
    q = np.zeros(nm + 1)
    q[nm] = -1.0
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = 1e-10
    sol = clarabel.DefaultSolver(
        sp.csc_matrix((nm + 1, nm + 1)), q, sp.csc_matrix(A), np.concatenate(b), cones, settings
    )
    out = sol.solve()
    status = str(out.status)
    if "Solved" not in status:
        if "PrimalInfeasible" in status:
            return LoadMargin(math.nan, _infeasible_reason(problem, mode))
        return LoadMargin(math.nan, f"solver: {status}")
    t = float(np.asarray(out.x)[nm])
    if t >= cap * (1 - 1e-6):
        return LoadMargin(math.inf, "unbounded")
    z = np.asarray(out.z)
    torque_dual = z[6 : 6 + n_act]
    cone_dual = z[6 + n_act + 1 :][z_rows]  # each cone's first (z) dual: its weight
    # shares: the margin's dual splits over the constraints t appears in (sum 1 with the cap's); a torque
    # limit of the force margin, where t does not appear, is weighed by its own scale [N m] x dual
    weights = np.concatenate([cone_dual, torque_dual * (scales if n_act else 1.0)])
    total = max(float(np.sum(np.abs(weights))), 1e-300)
    found = [
        Binding(float(w / total), contact=int(i)) if i < cs.n else
        Binding(float(w / total), constraint=int(act[i - cs.n]))
        for i, w in enumerate(weights) if w / total >= share
    ]
    found.sort(key=lambda x: -x.share)
    return LoadMargin(t, "solved", tuple(found))


def _infeasible_reason(problem: GraspProblem, mode: str) -> str:
    """Why a margin's SOCP has no solution: the balance alone, or the torque limits (force margin) or
    the cones (torque margin) on top of it."""
    import clarabel
    import scipy.sparse as sp  # here, not at import: `gfo run` loads this module, rarely needs it

    nm = problem.contacts.nm
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    A = sp.csc_matrix(problem.G)
    sol = clarabel.DefaultSolver(sp.csc_matrix((nm, nm)), np.zeros(nm), A, np.asarray(problem.h_e, float),
                                 [clarabel.ZeroConeT(6)], settings).solve()
    if "Infeasible" in str(sol.status):
        return "balance-infeasible"
    return "torque-infeasible" if mode == "force" else "cone-infeasible"
