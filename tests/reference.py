"""Independent formulations in cvxpy (solved by Clarabel): the cost of eq. (18) and the strict
feasibility of a step, written from the paper's definitions without gfocli's solver code."""

from __future__ import annotations

import cvxpy as cp
import numpy as np

from gfocli.model.problem import GraspProblem


def _blocks(problem: GraspProblem, c: cp.Variable):
    """Yield (z, u) per contact as cvxpy expressions, straight from eqs. (7)-(8)."""
    cs = problem.contacts
    for i in range(cs.n):
        o = int(cs.offsets[i])
        mu, mu_t = cs.mu[i], cs.mu_t[i]
        u = [c[o] / mu, c[o + 1] / mu]
        if cs.m[i] == 4:
            u.append(c[o + 3] / mu_t)
        yield c[o + 2], u


def reference_optimum(problem: GraspProblem, stats: dict | None = None) -> tuple[float, np.ndarray]:
    """min Phi(c) s.t. G c = h_e with tr_inv / inv_pos barriers (eq. 18-20), Clarabel.

    ``stats``, when given, receives Clarabel's own ``solve_time`` [s] (without cvxpy's compilation).
    """
    cs, w = problem.contacts, problem.weights
    c = cp.Variable(problem.nm)
    w_pf = np.broadcast_to(w.w_pf, (cs.n,))
    w_bF = np.broadcast_to(w.w_bF, (cs.n,))
    terms = []
    for i, (z, u) in enumerate(_blocks(problem, c)):
        if len(u) == 2:
            F = cp.bmat([[z + u[0], u[1]], [u[1], z - u[0]]])
            inv_trace = cp.tr_inv(F)
        else:  # Hermitian block as its real 4x4 embedding, whose tr_inv is twice tr(F^-1)
            Re = cp.bmat([[z + u[0], u[1]], [u[1], z - u[0]]])
            Im = cp.bmat([[0, -u[2]], [u[2], 0]])
            inv_trace = 0.5 * cp.tr_inv(cp.bmat([[Re, -Im], [Im, Re]]))
        terms.append(2 * w_pf[i] * z + w_bF[i] * cs.mu[i] * inv_trace)
    N = problem.N
    tau = problem.J.T @ c + problem.tau_e
    resid = cp.hstack([tau - problem.tau_L, problem.tau_H - tau]) if N else None
    w_pt = np.broadcast_to(w.w_pt, (2 * N,))
    w_bT = np.broadcast_to(w.w_bT, (N,))
    r = np.concatenate([problem.tau_range, problem.tau_range])
    wb = np.concatenate([w_bT, w_bT]) * np.where(np.isfinite(r), r, 0)
    for k in np.flatnonzero(problem.active):
        terms.append(w_pt[k] * resid[k] + wb[k] * cp.inv_pos(resid[k]))
    prob = cp.Problem(cp.Minimize(cp.sum(cp.hstack(terms))), [problem.G @ c == problem.h_e])
    prob.solve(solver=cp.CLARABEL, tol_gap_abs=1e-12, tol_gap_rel=1e-12, tol_feas=1e-12, max_iter=400)
    if stats is not None:
        stats["solve_time"] = prob.solver_stats.solve_time
    return float(prob.value), np.asarray(c.value)


def reference_margin(problem: GraspProblem, cap: float = 1e3) -> float:
    """max t s.t. G c = h_e, ||u_i|| <= z_i - t, active residuals >= t (an SOCP; cvxpy + Clarabel)."""
    c = cp.Variable(problem.nm)
    t = cp.Variable()
    cons = [problem.G @ c == problem.h_e, t <= cap]
    for z, u in _blocks(problem, c):
        cons.append(cp.norm(cp.hstack(u)) <= z - t)
    tau = problem.J.T @ c + problem.tau_e
    resid = cp.hstack([tau - problem.tau_L, problem.tau_H - tau])
    act = np.flatnonzero(problem.active)
    if act.size:
        cons.append(resid[act] >= t)
    prob = cp.Problem(cp.Maximize(t), cons)
    prob.solve(solver=cp.CLARABEL)
    return float(t.value) if prob.status in ("optimal", "optimal_inaccurate") else -np.inf
