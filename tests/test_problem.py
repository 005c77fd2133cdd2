"""Grasp map, P(c), A xi = b (eqs. 1-16), the cost (18)-(20), X(P) and the projections (23), (28)."""

from __future__ import annotations

import numpy as np
import pytest
from problems import pinch_problem, random_grasp

from gfocli.exceptions import ProblemError
from gfocli.model.contacts import ContactSet
from gfocli.model.cost import Cost
from gfocli.model.grasp import grasp_matrix, skew, weighted_pinv
from gfocli.model.problem import GraspProblem
from gfocli.solvers import SolverSettings, solve
from gfocli.solvers.projection import FlowProjector, decomposed_Qbar, paper_Q

rng = np.random.default_rng(11)
NEWTON = SolverSettings(method="newton")


def test_grasp_matrix_maps_contact_wrenches_to_the_object_wrench():
    cs = ContactSet(("pcwf", "sfc"), [0.5, 0.5], [0.01, 0.01])
    pos = rng.normal(size=(2, 3))
    R = np.stack([np.linalg.qr(rng.normal(size=(3, 3)))[0] for _ in range(2)])
    R[:, :, 2] *= np.sign(np.linalg.det(R))[:, None]
    G = grasp_matrix(cs, pos, R)
    c = rng.normal(size=cs.nm)
    f = [R[0] @ c[:3], R[1] @ c[3:6]]
    force = f[0] + f[1]
    moment = np.cross(pos[0], f[0]) + np.cross(pos[1], f[1]) + R[1][:, 2] * c[6]
    np.testing.assert_allclose(G @ c, np.concatenate([force, moment]), atol=1e-12)


def test_weighted_pinv():
    A = rng.normal(size=(6, 20))
    w = rng.uniform(0.1, 2, 20)
    Ap = weighted_pinv(A, w)
    np.testing.assert_allclose(A @ Ap, np.eye(6), atol=1e-10)
    # A# b is the minimiser of x^T diag(w)^-1 x subject to A x = b
    b = rng.normal(size=6)
    x = Ap @ b
    z = np.linalg.svd(A)[2][6:].T  # null space
    grad = x / w
    np.testing.assert_allclose(z.T @ grad, 0, atol=1e-10)
    np.testing.assert_allclose(skew(np.array([1.0, 2, 3])) @ np.array([4.0, 5, 6]), np.cross([1, 2, 3], [4, 5, 6]))


def test_A_xi_equals_b_on_any_wrench_that_balances():
    p = random_grasp(rng, 5, "mixed", N=8)
    c = np.linalg.pinv(p.G) @ p.h_e
    np.testing.assert_allclose(p.A() @ p.xi(c), p.b(), atol=1e-10)
    # and P(c) is block-diagonal with the cone blocks and the residuals
    P = p.P(c)
    np.testing.assert_allclose(np.diag(P)[2 * p.n :].real, p.residuals(c)[p.active])


def dense_weights(p: GraspProblem) -> tuple[np.ndarray, np.ndarray]:
    """Diagonals of W_p and W_b (eq. 20) for the dense P, from the scalar weights of random_grasp."""
    w, cs = p.weights, p.contacts
    Wb = np.concatenate([np.repeat(w.w_bF * cs.mu, 2), w.w_bT * np.concatenate([p.tau_range] * 2)[p.active]])
    Wp = np.concatenate([np.full(2 * cs.n, w.w_pf), np.full(p.n_active, w.w_pt)])
    return Wp, Wb


def test_cost_is_eq18_on_the_dense_P():
    p = random_grasp(rng, 4, "mixed", N=6)
    c = solve(p, NEWTON).c
    P = p.P(c)
    Wp, Wb = dense_weights(p)
    phi = np.trace(np.diag(Wp) @ P + np.diag(Wb) @ np.linalg.inv(P)).real
    assert Cost(p).value(c) == pytest.approx(phi, rel=1e-12)


def test_xi_of_X_is_M_times_minus_the_partial_gradient():
    """xi(X) with X = P^-1 W_b P^-1 - W_p equals M (-grad) in xi-space (eq. 23's M = H H^T)."""
    p = random_grasp(rng, 4, "mixed", N=6)
    c = solve(p, NEWTON).c
    P = p.P(c)
    Wp, Wb = dense_weights(p)
    Pinv = np.linalg.inv(P)
    X = Pinv @ np.diag(Wb) @ Pinv - np.diag(Wp)
    n = p.contacts.n
    F = np.stack([X[2 * i : 2 * i + 2, 2 * i : 2 * i + 2] for i in range(n)])
    xi_dense = np.concatenate([p.contacts.extract(F), np.diag(X)[2 * n :].real])
    np.testing.assert_allclose(Cost(p).xi_X(c), xi_dense, rtol=1e-10, atol=1e-12)


def test_reduced_projection_equals_the_papers_Q():
    """The c-part of Q xi(X) (eq. 23, built literally) is Pi (-grad_c Phi)."""
    for model in ("pcwf", "sfc", "mixed"):
        p = random_grasp(rng, 5, model, N=10)
        c = solve(p, NEWTON).c * 1.05  # any interior point, not the optimum
        c = c + np.linalg.pinv(p.G) @ (p.h_e - p.G @ c)
        cost = Cost(p)
        Q = paper_Q(p)
        step = Q @ cost.xi_X(c)
        d = FlowProjector(p, cost)(-cost.gradient(c))
        np.testing.assert_allclose(step[: p.nm], d, rtol=1e-8, atol=1e-10 * np.abs(d).max())
        np.testing.assert_allclose(p.A() @ step, 0, atol=1e-9 * np.abs(step).max())
        # the torque part of the step is the one implied by c: the matrix stays consistent
        np.testing.assert_allclose(step[p.nm :], cost.K.T @ d, rtol=1e-8, atol=1e-10 * np.abs(d).max())


def test_decomposed_projector_keeps_balance_and_descends():
    """Qbar of eq. (28) keeps G dc = 0; the paper's Qbar is a descent direction (not Q's twin)."""
    p = random_grasp(rng, 6, "pcwf", N=12)
    c = solve(p, NEWTON).c * 1.1
    c = c + np.linalg.pinv(p.G) @ (p.h_e - p.G @ c)
    cost = Cost(p)
    d = decomposed_Qbar(p) @ cost.xi_X(c)
    np.testing.assert_allclose(p.G @ d, 0, atol=1e-10 * np.abs(d).max())
    assert cost.gradient(c) @ d < 0


@pytest.mark.parametrize(
    "change, match",
    [
        ({"G": np.zeros((5, 6))}, "G must be"),
        ({"tau_L": np.array([0.1, 0.0]), "tau_H": np.array([0.0, 1.0])}, "lower torque limit"),
        ({"h_e": np.array([np.nan, 0, 0, 0, 0, 0])}, "non-finite"),
    ],
)
def test_bad_problem_data_are_errors(change, match):
    base = pinch_problem(limit=1.0)
    kwargs = {k: getattr(base, k) for k in ("contacts", "G", "J", "h_e", "tau_e", "tau_L", "tau_H")}
    kwargs.update(change)
    with pytest.raises(ProblemError, match=match):
        GraspProblem(**kwargs)


def test_every_problem_array_is_c_contiguous_float64_and_read_only():
    """The warm step calls its compiled code without numba's type check (``kernels.compiled_for``): a
    problem's arrays must always have the same types, whatever the caller passed (Fortran order, strided
    views, integers), by the constructor and by ``from_trusted``."""
    base = pinch_problem(limit=2.0)
    J_f = np.asfortranarray(np.repeat(base.J, 2, axis=1))[:, ::2]  # strided, Fortran order: base.J's values
    G_f = np.asfortranarray(base.G)
    import copy
    import pickle

    made = [
        GraspProblem(base.contacts, G_f, J_f, list(base.h_e), base.tau_e.astype(np.float32), base.tau_L,
                     base.tau_H, base.weights),
        GraspProblem.from_trusted(base, G=G_f, J=J_f, h_e=base.h_e[::1], tau_e=np.array([1, 2])),
        pickle.loads(pickle.dumps(base)),  # unpickling does not run __post_init__
        copy.deepcopy(base),
    ]
    for p in made:
        for name in ("G", "J", "h_e", "tau_e", "tau_L", "tau_H", "active"):
            v = getattr(p, name)
            assert v.flags.c_contiguous and v.flags.aligned and not v.flags.writeable, name
            assert v.dtype == (bool if name == "active" else np.float64), name
        np.testing.assert_array_equal(p.J, base.J)
        np.testing.assert_array_equal(p.G, base.G)
    with pytest.raises(ProblemError, match="J of shape"):  # from_trusted trusts values, not shapes
        GraspProblem.from_trusted(base, G=base.G, J=base.J[:, :1], h_e=base.h_e, tau_e=base.tau_e)


def test_from_trusted_keeps_the_run_data_and_checks_only_the_step_arrays():
    base = pinch_problem(limit=2.0).with_active(np.array([True, False, True, True]))
    G, J = base.G * 1.5, base.J * 2.0
    h_e, tau_e = base.h_e + 0.1, np.array([0.01, -0.02])
    p = GraspProblem.from_trusted(base, G=G, J=J, h_e=h_e, tau_e=tau_e)
    assert G.flags.writeable  # the caller's array is not frozen, only the problem's view of it
    full = GraspProblem(base.contacts, G.copy(), J.copy(), h_e.copy(), tau_e.copy(), base.tau_L, base.tau_H,
                        base.weights, base.active, base.joint_names)
    for name in ("G", "J", "h_e", "tau_e", "tau_L", "tau_H", "active"):
        np.testing.assert_array_equal(getattr(p, name), getattr(full, name))
        assert not getattr(p, name).flags.writeable
    assert p.contacts is base.contacts and p.weights is base.weights and p.N == 2
    np.testing.assert_allclose(p.b(), full.b())
    c = np.ones(p.nm)
    np.testing.assert_allclose(p.rebalance(c), full.rebalance(c), atol=1e-12)
    for name in ("G", "J", "h_e", "tau_e"):
        bad = {"G": G, "J": J, "h_e": h_e, "tau_e": tau_e}
        bad[name] = bad[name].copy()
        bad[name].flat[0] = np.nan
        with pytest.raises(ProblemError, match=f"{name} has non-finite"):
            GraspProblem.from_trusted(base, **bad)
        GraspProblem.from_trusted(base, **bad, checked=True)  # the caller vouches for them
