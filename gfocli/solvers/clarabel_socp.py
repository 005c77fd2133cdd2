"""Clarabel on the exact second-order-cone form of cost (18): a reference solver and the benchmark baseline.

In the Pauli coordinates ``p_i = (z_i, u_i)`` of each cone block (``z = c_z``, ``u = (c_x, c_y) / mu`` and
``c_t / mu_t`` for SFC) the friction barrier is ``tr F_i^-1 = 2 z / det F_i = 2 / h_i`` with
``h_i = z - |u|^2 / z``. Eq. (18) is then the SOCP

    minimise   sum_i (2 w_pf,i z_i + 2 w_bF,i mu_i r_i) + sum_k (w_pt,k t_k + w_bT,k tau_r,k q_k)
    subject to G c = h_e,
               (2 z_i - h_i, h_i, 2 u_i) in SOC     (|u_i|^2 <= z_i (z_i - h_i): h_i <= z_i - |u_i|^2 / z_i)
               (r_i + h_i, r_i - h_i, 2) in SOC     (r_i h_i >= 1, r_i, h_i > 0)
               (s q_k + t_k / s, s q_k - t_k / s, 2) in SOC   (q_k t_k >= 1, t_k > 0; s = tau_r,k / 4)

with ``t = K^T c + r0`` the active torque residuals (:class:`gfocli.model.cost.Cost`). At the optimum every
inequality is tight, so ``r_i = 1 / h_i = tr F_i^-1 / 2`` and ``q_k = 1 / t_k``: the optimum of the SOCP is
the optimum of (18). It is solved by Clarabel's own Python API (no modelling layer), from Clarabel's own
starting point; gfocli's warm starts do not apply.
"""

from __future__ import annotations

import math
import time

import numpy as np
import scipy.sparse as sp

from ..model.cost import Cost
from ..model.problem import GraspProblem
from ..model.solve_result import Limiting, SolveResult, Status
from .base import Array, kkt_residual

#: the solver's label in results (``SolveResult.solver``)
LABEL = "clarabel"
#: default iteration cap of Clarabel's interior-point method
DEFAULT_MAX_ITER = 200
#: relative balance residual ``|G c - h_e| / max(1, |h_e|)`` above which Clarabel's point is not accepted
BALANCE_TOL = 1e-7


def socp_data(
    problem: GraspProblem, cost: Cost | None = None
) -> tuple[sp.csc_matrix, Array, Array, list[tuple[str, int]]]:
    """The SOCP ``min q^T x s.t. b - A x in K`` of the module docstring, in Clarabel's form.

    The variable is ``x = [c (nm); h (n); r (n); q (n_act)]``; the rows are the balance (zero cone, 6),
    one SOC ``(2z - h, h, 2u)`` per contact, one SOC ``(r + h, r - h, 2)`` per contact, one SOC
    ``(s q + t / s, s q - t / s, 2)`` per active torque constraint, ``s = tau_r / 4`` (a scaling that keeps
    both factors of ``q t >= 1`` of one size). Returns ``A`` (csc), ``b``, the linear cost ``q``
    (without the constant ``w_pt . r0``) and the cones as ``("zero" | "soc", dimension)`` in row order.
    """
    cost = cost or Cost(problem)
    cs = problem.contacts
    n, nm = cs.n, cs.nm
    n_act = cost.K.shape[1]
    ih, ir, iq = nm, nm + n, nm + 2 * n  # first column of h, r, q
    nx = nm + 2 * n + n_act
    valid = cs.pauli_scale != 0  # (n, 4); column 0 (z) is always used
    valid_u = valid[:, 1:]
    dims = 1 + valid.sum(axis=1)  # (2z - h, h, u...): 2 + number of u coordinates
    row0 = 6  # after the balance rows
    start = row0 + np.concatenate([[0], np.cumsum(dims)[:-1]])  # first row of each contact's first cone
    contacts = np.arange(n)
    z_col = cs.pauli_index[:, 0]
    z_scale = cs.pauli_scale[:, 0]
    # first cone, s = b - A x: s0 = 2 z - h, s1 = h, s_{2..} = 2 u
    ui, uj = np.nonzero(valid_u)
    u_pos = (np.cumsum(valid_u, axis=1) - 1)[ui, uj]
    rows = [start, start, start + 1, start[ui] + 2 + u_pos]
    cols = [z_col, ih + contacts, ih + contacts, cs.pauli_index[ui, uj + 1]]
    vals = [-2.0 * z_scale, np.ones(n), -np.ones(n), -2.0 * cs.pauli_scale[ui, uj + 1]]
    # second cone: (r + h, r - h, 2)
    s2 = row0 + int(dims.sum()) + 3 * contacts
    rows += [s2, s2, s2 + 1, s2 + 1]
    cols += [ir + contacts, ih + contacts, ir + contacts, ih + contacts]
    vals += [-np.ones(n), -np.ones(n), -np.ones(n), np.ones(n)]
    b_cones = np.zeros(int(dims.sum()) + 3 * n)
    b_cones[int(dims.sum()) + 2 :: 3] = 2.0
    # torque cones: (a + b, a - b, 2) with a = sigma q, b = t / sigma, t = K^T c + r0, so a b = q t >= 1.
    # sigma = tau_r / 4 balances a and b where t is a fraction of the range: unscaled, a step whose residual
    # is far below 1 N m has q = 1/t >> t and Clarabel stalls at "AlmostSolved" (cost gaps up to 5e-7)
    sigma = problem.tau_range[cost.active_joint] / 4.0
    sigma = np.where(np.isfinite(sigma) & (sigma > 0), sigma, 1.0)
    s3 = row0 + int(dims.sum()) + 3 * n + 3 * np.arange(n_act)
    KT = sp.coo_matrix(cost.K.T)
    kt = KT.data / sigma[KT.row]
    rows += [s3, s3 + 1, s3[KT.row], s3[KT.row] + 1]
    cols += [iq + np.arange(n_act), iq + np.arange(n_act), KT.col, KT.col]
    vals += [-sigma, -sigma, -kt, kt]
    b_torque = np.zeros(3 * n_act)
    b_torque[0::3] = cost.r0 / sigma
    b_torque[1::3] = -cost.r0 / sigma
    b_torque[2::3] = 2.0
    # balance: G c = h_e
    Gc = sp.coo_matrix(problem.G)
    rows.append(Gc.row)
    cols.append(Gc.col)
    vals.append(Gc.data)
    m_rows = row0 + b_cones.size + b_torque.size
    A = sp.csc_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(m_rows, nx)
    )
    b = np.concatenate([problem.h_e, b_cones, b_torque])
    q = np.zeros(nx)
    np.add.at(q, z_col, 2.0 * cost.w_pf * z_scale)
    q[:nm] += cost.K @ cost.w_pt
    q[ir : ir + n] = 2.0 * cost.w_bF_mu
    q[iq:] = cost.w_bT_r
    cones = [("zero", 6)] + [("soc", int(d)) for d in dims] + [("soc", 3)] * (n + n_act)
    return A, b, q, cones


def solve_clarabel(
    problem: GraspProblem, tol: float = 1e-10, max_iter: int = DEFAULT_MAX_ITER
) -> SolveResult:
    """Optimal contact wrenches of one step by Clarabel on the exact SOCP form of eq. (18).

    Args:
        problem: the step.
        tol: Clarabel's gap (absolute and relative) and feasibility tolerances [-].
        max_iter: Clarabel's iteration cap.

    Statuses: ``Solved`` is optimal; ``AlmostSolved`` (the reduced tolerances) is optimal only if the
    point passes the physics check, else max-iterations; ``MaxIterations``/``MaxTime`` are max-iterations
    (with the forces only if they pass the check); ``PrimalInfeasible`` (and ``AlmostPrimalInfeasible``
    when the feasibility margin confirms it) is infeasible, with the margin and what binds from
    :func:`gfocli.analysis.feasibility.feasibility_margin`; anything else is a numerical error. The physics check:
    ``G c = h_e`` (relative :data:`BALANCE_TOL`, then moved exactly onto it), every cone block and every
    active torque residual strictly positive.
    """
    import clarabel

    t0 = time.perf_counter()
    cost = Cost(problem)
    A, b, q, cone_list = socp_data(problem, cost)
    cones = [clarabel.ZeroConeT(d) if kind == "zero" else clarabel.SecondOrderConeT(d) for kind, d in cone_list]
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.max_iter = int(max_iter)
    settings.tol_gap_abs = tol
    settings.tol_gap_rel = tol
    settings.tol_feas = tol
    settings.max_threads = 1  # a small problem; one thread keeps CPU and wall time comparable
    nx = q.size
    P = sp.csc_matrix((nx, nx))
    w0, p0 = time.perf_counter(), time.process_time()
    try:
        sol = clarabel.DefaultSolver(P, q, A, b, cones, settings).solve()
    except Exception as err:  # Clarabel raises plain exceptions (bad data, factorisation)
        return _failed(problem, Status.NUMERICAL_ERROR, f"clarabel: {err}", t0)
    status = str(sol.status)
    info = {
        "clarabel_status": status,
        "clarabel_solve_time": float(sol.solve_time),  # Clarabel's own measure of its solve [s]
        "clarabel_time": time.perf_counter() - w0,  # its setup (factorisation plan) and solve, wall [s]
        "clarabel_cpu_time": time.process_time() - p0,  # the same, process CPU time [s]
    }
    iters = int(sol.iterations)
    if status in ("PrimalInfeasible", "AlmostPrimalInfeasible"):
        from ..analysis.feasibility import feasibility_margin

        margin = feasibility_margin(problem)
        if status == "PrimalInfeasible" or not margin.margin > 0:
            return _failed(
                problem, Status.INFEASIBLE,
                f"no strictly feasible contact wrenches (clarabel: {status}); margin {margin.margin:.3g}",
                t0, lambda_min=margin.margin, limiting=margin.limiting, iterations=iters, info=info,
            )
        return _failed(
            problem, Status.NUMERICAL_ERROR, f"clarabel: {status} but the feasibility margin is {margin.margin:.3g}",
            t0, iterations=iters, info=info,
        )
    if status not in ("Solved", "AlmostSolved", "MaxIterations", "MaxTime"):
        return _failed(problem, Status.NUMERICAL_ERROR, f"clarabel: {status}", t0, iterations=iters, info=info)
    x = np.asarray(sol.x, dtype=float)
    c, why = _checked(problem, cost, x[: problem.nm])
    if c is None:
        if status == "Solved":
            return _failed(problem, Status.NUMERICAL_ERROR, f"clarabel: Solved but {why}", t0, iterations=iters,
                           info=info)
        return _failed(problem, Status.MAX_ITERATIONS, f"clarabel: {status}; {why}", t0, iterations=iters, info=info)
    ok = status in ("Solved", "AlmostSolved")
    return SolveResult(
        status=Status.OPTIMAL if ok else Status.MAX_ITERATIONS,
        c=c,
        tau=problem.torque(c),
        tau_R=problem.residuals(c),
        objective=cost.value(c),
        kkt_residual=kkt_residual(cost, c),
        lambda_min=cost.lambda_min(c),
        iterations_initial=0,
        iterations=iters,
        solve_time=time.perf_counter() - t0,
        n_active=problem.n_active,
        solver=LABEL,
        message="" if status == "Solved" else f"clarabel: {status}",
        info=info,
    )


def _checked(problem: GraspProblem, cost: Cost, c: Array) -> tuple[Array | None, str]:
    """``c`` moved onto ``G c = h_e`` if it is (nearly) there and strictly feasible; else None and why."""
    if not np.all(np.isfinite(c)):
        return None, "non-finite point"
    scale = max(1.0, float(np.linalg.norm(problem.h_e)))
    res = float(np.linalg.norm(problem.G @ c - problem.h_e))
    if res > BALANCE_TOL * scale:
        return None, f"balance residual |G c - h_e| = {res:.3g}"
    c = problem.rebalance(c)
    if not cost.is_interior(c):
        return None, f"not strictly feasible (lambda_min(P) = {cost.lambda_min(c):.3g})"
    if not math.isfinite(cost.value(c)):
        return None, "non-finite cost"
    return c, ""


def _failed(
    problem: GraspProblem,
    status: Status,
    message: str,
    t0: float,
    lambda_min: float = math.nan,
    limiting: Limiting | None = None,
    iterations: int = 0,
    info: dict | None = None,
) -> SolveResult:
    return SolveResult.no_solution(
        status, problem.nm, problem.N, n_active=problem.n_active, solver=LABEL, message=message,
        solve_time=time.perf_counter() - t0, lambda_min=lambda_min, limiting=limiting, iterations=iterations,
        info=info,
    )
