"""The compiled kernels against the dense formulation (:mod:`gfocli.model.cost`, :mod:`gfocli.solvers.projection`),
which is their oracle, and the structured solvers against cvxpy and the conic margin."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from problems import pinch_problem, random_grasp
from reference import reference_margin, reference_optimum

from gfocli.analysis.feasibility import feasibility_margin
from gfocli.model.cost import Cost
from gfocli.model.problem import GraspProblem
from gfocli.model.solve_result import Status
from gfocli.solvers import SequenceSolver, SolverSettings, solve
from gfocli.solvers.base import kkt_residual
from gfocli.solvers.gradient_flow import x_norm
from gfocli.solvers.kernels import barrier, flow, line
from gfocli.solvers.projection import FlowProjector
from gfocli.solvers.structure import Structure
from gfocli.solvers.workspace import Workspace

CASES = [
    ("pcwf", True, "random"), ("sfc", True, "random"), ("mixed", True, "none"),
    ("pcwf", False, "random"), ("mixed", False, "random"), ("sfc", False, "none"),
]


def _case(k: int) -> tuple[GraspProblem, np.ndarray]:
    model, sparse, limits = CASES[k]
    rng = np.random.default_rng(100 + k)
    problem = random_grasp(rng, int(rng.integers(3, 8)), model=model, N=12, sparse_J=sparse, limits=limits)
    c = feasibility_margin(problem, cap=0.5).c
    return problem, c


class Packed:
    """The per-step arrays of one problem at one point, as the kernels see them."""

    def __init__(self, problem: GraspProblem, c: np.ndarray):
        self.st = st = Structure.build(problem)
        n, n_act = problem.n, st.act_joint.size
        self.kblk = np.empty(max(int(st.kb_ptr[-1]), 1))
        self.r0 = np.empty(n_act)
        barrier.fill_blocks(problem.J, problem.tau_e, problem.tau_L, problem.tau_H, st.layout.limits,
                            st.layout.clusters, self.kblk, self.r0)
        self.p = np.empty((n, 4))
        self.t = np.empty(n_act)
        self.set_point(c)

    def set_point(self, c: np.ndarray) -> None:
        st = self.st
        barrier.coords(c, st.layout.cones, self.p)
        barrier.residuals(c, self.r0, self.kblk, st.layout.clusters, self.t)

    def direction(self, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        st = self.st
        dp = np.empty_like(self.p)
        dt = np.zeros_like(self.t)
        barrier.coords(d, st.layout.cones, dp)
        barrier.residuals(d, dt, self.kblk, st.layout.clusters, dt)
        return dp, dt

    def blocks(self, mode: int) -> np.ndarray:
        """The cluster blocks (mode 0: Hessian of Phi, 1: P-metric), scattered into a dense matrix."""
        st = self.st
        hbuf = np.empty(max(int(st.hb_ptr[-1]), 1))
        lay = st.layout
        barrier.assemble(mode, self.p, self.t, 0.0, lay.cones, lay.limits, self.kblk, lay.clusters, hbuf)
        nm = st.inv_metric.size
        H = np.zeros((nm, nm))
        for C in range(st.n_clusters):
            rows = st.cl_rows[st.cl_ptr[C]:st.cl_ptr[C + 1]]
            H[np.ix_(rows, rows)] = hbuf[st.hb_ptr[C]:st.hb_ptr[C + 1]].reshape(rows.size, rows.size)
        return H


@pytest.mark.parametrize("k", range(len(CASES)))
def test_evaluation_matches_the_dense_cost(k: int) -> None:
    problem, c = _case(k)
    cost, pk, st = Cost(problem), Packed(problem, c), None
    st = pk.st
    p_dense, t_dense = cost.split(c)
    np.testing.assert_allclose(pk.p, p_dense, rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(pk.t, t_dense, rtol=1e-12, atol=1e-14)
    phi = barrier.value(pk.p, pk.t, st.layout.cones, st.layout.limits)
    assert phi == pytest.approx(cost.value(c), rel=1e-13)
    g = np.empty(problem.nm)
    barrier.gradient(pk.p, pk.t, st.layout.cones, st.layout.limits, pk.kblk, st.layout.clusters,
                     np.empty(pk.t.size), g)
    g_dense = cost.gradient(c)
    np.testing.assert_allclose(g, g_dense, rtol=1e-11, atol=1e-12 * np.abs(g_dense).max())
    # the Hessian is exactly block diagonal by cluster: the dense one has nothing outside the blocks
    for mode, dense in ((0, cost.hessian(c)), (1, cost.p_metric(c))):
        H = pk.blocks(mode)
        np.testing.assert_allclose(H, dense, rtol=1e-11, atol=1e-11 * np.abs(dense).max())
    assert barrier.lambda_min(pk.p, pk.t) == pytest.approx(cost.lambda_min(c), rel=1e-12)
    assert flow.x_norm(pk.p, pk.t, st.layout.cones, st.layout.limits) == pytest.approx(x_norm(cost, c), rel=1e-12)


@pytest.mark.parametrize("k", range(len(CASES)))
def test_line_function_matches_the_dense_one(k: int) -> None:
    problem, c = _case(k)
    cost, pk = Cost(problem), Packed(problem, c)
    st = pk.st
    d = np.random.default_rng(k).normal(size=problem.nm)
    d -= problem.G_pinv @ (problem.G @ d)
    dp, dt = pk.direction(d)
    dense = cost.line(c, d)
    a_max = line.alpha_max(pk.p, dp, pk.t, dt, 0.0, 0.0)
    assert a_max == pytest.approx(dense.alpha_max(), rel=1e-10)
    for a in (0.0, 0.3 * min(a_max, 1.0), 0.9 * min(a_max, 1.0)):
        value = line.line_value(a, pk.p, dp, pk.t, dt, st.layout.cones, st.layout.limits)
        assert value == pytest.approx(dense.value(a), rel=1e-12)
        s1, s2 = line.line_slope(a, pk.p, dp, pk.t, dt, st.layout.cones, st.layout.limits, True)
        assert s1 == pytest.approx(dense.slope(a), rel=1e-9, abs=1e-9 * abs(dense.slope(0.0)))
        assert s2 == pytest.approx(dense.curvature(a), rel=1e-9)
    assert flow.p_metric_norm(pk.p, dp, pk.t, dt) == pytest.approx(cost.p_metric_norm(c, d), rel=1e-12)


@pytest.mark.parametrize("k", range(len(CASES)))
def test_flow_projection_and_kkt_match_the_dense_ones(k: int) -> None:
    problem, c = _case(k)
    cost, pk = Cost(problem), Packed(problem, c)
    st = pk.st
    nm = problem.nm
    hbuf0 = np.empty(max(int(st.hb_ptr[-1]), 1))
    X0 = np.empty((nm, 6))
    S0 = flow.flow_metric(problem.G, st.layout.inv_metric, pk.kblk, st.layout.clusters, hbuf0, X0)
    r = -cost.gradient(c)
    d = np.empty(nm)
    flow.flow_project(r, problem.G, S0, st.layout.clusters, hbuf0, X0, d)
    dense = FlowProjector(problem, cost)(r)
    np.testing.assert_allclose(d, dense, rtol=1e-8, atol=1e-10 * np.abs(dense).max())
    assert np.abs(problem.G @ d).max() <= 1e-10 * np.abs(d).max()
    kkt = flow.pmetric_kkt(pk.p, pk.t, -r, cost.value(c), problem.G, st.layout.cones, st.layout.limits, pk.kblk,
                           st.layout.clusters,
                           np.empty(max(int(st.hb_ptr[-1]), 1)), np.empty((nm, 7)))
    assert kkt == pytest.approx(kkt_residual(cost, c), rel=1e-8)


def test_clusters_follow_the_sparsity_of_J() -> None:
    rng = np.random.default_rng(3)
    sparse = random_grasp(rng, 6, N=12, sparse_J=True, limits="random")
    dense = random_grasp(rng, 6, N=12, sparse_J=False, limits="random")
    assert Structure.build(sparse).n_clusters == 6 and Structure.build(sparse).largest_cluster == 3
    assert Structure.build(dense).n_clusters == 1 and Structure.build(dense).largest_cluster == dense.nm
    # a joint moved by no contact is a constant residual: in no cluster, and still a constraint
    J = sparse.J.copy()
    J[:, 0] = 0.0
    st = Structure.build(replace(sparse, J=J))
    assert st.con_ptr[-1] == st.act_joint.size - 2  # its lower and upper limits


def test_workspace_rebuilds_when_J_leaves_the_pattern() -> None:
    rng = np.random.default_rng(4)
    base = random_grasp(rng, 5, N=10, sparse_J=True, limits="random")
    seq = SequenceSolver(SolverSettings(method="newton"))
    first = seq.solve(base)
    assert first.ok and seq.workspace.rebuilds == 1
    J = base.J.copy()
    J[0, -1] = 1e-3  # contact 0 now also feels the last joint: two clusters join
    moved = replace(base, J=J)
    second = seq.solve(moved)
    assert seq.workspace.rebuilds == 2 and second.ok
    ref, _ = reference_optimum(moved)
    assert second.objective == pytest.approx(ref, rel=1e-9)


@pytest.mark.parametrize("k", range(len(CASES)))
def test_newton_reaches_the_cvxpy_optimum_cold_and_warm(k: int) -> None:
    problem, _ = _case(k)
    ref, _ = reference_optimum(problem)
    cold = solve(problem, SolverSettings(method="newton"))
    assert cold.ok and cold.info["initial_point"] == "phase-one"
    assert cold.objective == pytest.approx(ref, rel=1e-9)
    assert cold.objective <= ref * (1 + 1e-10)  # never above the reference by more than its accuracy
    assert np.abs(problem.G @ cold.c - problem.h_e).max() <= 1e-10 * max(1.0, np.abs(problem.h_e).max())
    assert cold.lambda_min > 0 and cold.kkt_residual <= 1e-10
    seq = SequenceSolver(SolverSettings(method="newton"))
    seq.solve(problem)
    warm = seq.solve(problem)
    assert warm.info["initial_point"] == "warm" and warm.iterations <= 1
    assert warm.objective == pytest.approx(cold.objective, rel=1e-12)


@pytest.mark.parametrize("rule", ["euler", "dikin"])
def test_flow_on_the_core_reaches_the_newton_optimum(rule: str) -> None:
    problem, _ = _case(0)
    newton = solve(problem, SolverSettings(method="newton"))
    flow = solve(problem, SolverSettings(method="gradient-flow", step_rule=rule, tol=1e-8, max_iter=50000))
    assert flow.ok, flow.message
    assert flow.objective == pytest.approx(newton.objective, rel=1e-10)
    assert flow.objective >= newton.objective * (1 - 1e-12)


def test_phase_one_decides_infeasibility_with_the_conic_margin() -> None:
    problem = pinch_problem(mass=0.5, limit=0.05)  # the normal force needed exceeds the limit / lever
    r = solve(problem, SolverSettings(method="newton"))
    assert r.status == Status.INFEASIBLE and np.all(np.isnan(r.c))
    assert r.info["initial_point"] == "phase-one"
    m = reference_margin(problem)
    assert m < 0
    assert r.lambda_min == pytest.approx(m, rel=1e-4, abs=1e-7)
    assert r.limiting.constraints  # the torque limits bind


@pytest.mark.parametrize("k", [0, 1, 3])
def test_phase_one_start_is_strictly_feasible_and_centred(k: int) -> None:
    problem, _ = _case(k)
    from gfocli.solvers.initial_point import phase_one

    margin = reference_margin(problem, cap=0.1)
    ip = phase_one(problem, problem.G_pinv @ problem.h_e, Workspace(), s_cap=0.1)
    assert ip.c is not None and ip.method == "phase-one"
    cost = Cost(problem)
    lam = cost.lambda_min(ip.c)
    assert lam > 0 and lam >= 0.45 * min(margin, 0.1)  # at least about half the best margin
    assert np.abs(problem.G @ ip.c - problem.h_e).max() <= 1e-9 * max(1.0, np.abs(problem.h_e).max())


@pytest.mark.parametrize("k", range(6))
def test_the_small_solves_and_their_rank_deficient_fallbacks(k: int) -> None:
    """The small dense solves of phase I (7 x 7) and of the balance's Schur complement (6 x 6, PSD), on
    full-rank and rank-deficient matrices: the minimum-norm least-squares solution, as ``np.linalg.pinv``
    gives it; NaN for a non-finite input (the finiteness checks are loops, :func:`linalg.all_finite`)."""
    from gfocli.solvers.kernels import linalg

    rng = np.random.default_rng(100 + k)
    n = 6 + k % 2
    rank = n if k == 0 else n - 1 - k % 3
    A = rng.normal(size=(n, rank)) @ rng.normal(size=(rank, n)) * 10.0 ** rng.uniform(-3, 3)
    b = A @ rng.normal(size=n) if rank < n else rng.normal(size=n)  # consistent: an exact solution exists
    x = linalg.small_solve(A, b)
    expected = np.linalg.pinv(A, rcond=1e-12) @ b
    assert np.linalg.norm(A @ x - b) <= 1e-8 * np.linalg.norm(A) * np.linalg.norm(expected)
    if rank < n:  # the least-squares fallback: the minimum-norm solution
        assert np.allclose(x, expected, rtol=1e-6, atol=1e-8 * np.linalg.norm(expected))
    S = A @ A.T  # symmetric PSD, singular when rank < n
    y = S @ rng.normal(size=n)  # in the range of S
    x6 = linalg.psd_solve6(S, y)
    assert np.allclose(S @ x6, y, rtol=1e-7, atol=1e-8 * np.linalg.norm(y))
    assert np.allclose(x6, np.linalg.pinv(S, rcond=1e-12, hermitian=True) @ y, rtol=1e-5,
                       atol=1e-7 * np.linalg.norm(x6))
    A[0, 0] = np.nan
    assert np.all(np.isnan(linalg.small_solve(A, b)))
    S[2, 1] = np.inf  # the lower triangle: the one Cholesky reads
    assert np.all(np.isnan(linalg.psd_solve6(S, y)))
    assert linalg.all_finite(b) and not linalg.all_finite(np.array([0.0, np.nan]))
