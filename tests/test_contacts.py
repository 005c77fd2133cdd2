"""Contact models: blocks (eqs. 7, 8), exact extraction (12, 13), metric M_G, closed-form 2x2 maths."""

from __future__ import annotations

import numpy as np
import pytest

from gfocli.exceptions import ProblemError
from gfocli.model.contacts import CONTACT_MODELS, ContactSet, pauli

rng = np.random.default_rng(7)


@pytest.mark.parametrize("name", ["pcwf", "sfc"])
def test_block_and_extraction_are_exact_inverses(name):
    model = CONTACT_MODELS[name]
    k = 50
    c = rng.normal(size=(k, model.m))
    mu, mu_t = rng.uniform(0.2, 1.2, k), rng.uniform(0.005, 0.03, k)
    F = model.block(c, mu, mu_t)
    np.testing.assert_allclose(model.extract(F, mu, mu_t), c, rtol=0, atol=1e-12)
    assert np.allclose(F, np.conj(np.swapaxes(F, 1, 2)))  # symmetric / Hermitian


def test_pcwf_block_is_eq7():
    mu = np.array([0.5])
    c = np.array([[0.3, -0.2, 2.0]])
    F = CONTACT_MODELS["pcwf"].block(c, mu, mu)
    expected = [[2.0 + 0.3 / 0.5, -0.2 / 0.5], [-0.2 / 0.5, 2.0 - 0.3 / 0.5]]
    np.testing.assert_allclose(F[0], expected)


def test_sfc_block_is_eq8_with_physical_coefficients():
    mu, mu_t = np.array([0.8]), np.array([0.01])
    c = np.array([[0.3, -0.2, 2.0, 0.004]])
    F = CONTACT_MODELS["sfc"].block(c, mu, mu_t)
    a, b = 0.8, 0.01
    expected = [[2.0 + 0.3 / a, -0.2 / a - 1j * 0.004 / b], [-0.2 / a + 1j * 0.004 / b, 2.0 - 0.3 / a]]
    np.testing.assert_allclose(F[0], expected)


@pytest.mark.parametrize("name", ["pcwf", "sfc"])
def test_positive_definite_iff_inside_the_cone(name):
    model = CONTACT_MODELS[name]
    k = 2000
    c = rng.normal(size=(k, model.m))
    c[:, 2] = np.abs(c[:, 2]) * 2
    mu, mu_t = np.full(k, 0.7), np.full(k, 0.02)
    tang = (c[:, 0] ** 2 + c[:, 1] ** 2) / mu**2
    if model.m == 4:
        tang = tang + c[:, 3] ** 2 / mu_t**2
    inside = (c[:, 2] > 0) & (tang < c[:, 2] ** 2)  # eqs. (2), (3) with physical coefficients
    eig = np.linalg.eigvalsh(model.block(c, mu, mu_t))
    np.testing.assert_array_equal(eig.min(axis=1) > 0, inside)
    p = model.to_pauli(c, mu, mu_t)
    np.testing.assert_allclose(pauli.eig_min(p), eig.min(axis=1), atol=1e-12)
    np.testing.assert_allclose(pauli.eig_max(p), eig.max(axis=1), atol=1e-12)


def test_closed_form_inverse_and_barrier():
    p = rng.normal(size=(30, 4))
    p[:, 0] = np.linalg.norm(p[:, 1:], axis=1) + rng.uniform(0.1, 1.0, 30)
    F = pauli.to_matrix(p)
    np.testing.assert_allclose(pauli.to_matrix(pauli.inverse(p)), np.linalg.inv(F), atol=1e-12)
    w = rng.uniform(0.5, 2.0, 30)
    np.testing.assert_allclose(
        pauli.inverse_barrier(p, w), w * np.trace(np.linalg.inv(F), axis1=1, axis2=2).real, rtol=1e-12
    )
    # gradient and Hessian against central differences
    eps = 1e-6
    g = pauli.inverse_barrier_gradient(p, w)
    H = pauli.inverse_barrier_hessian(p, w)
    for j in range(4):
        e = np.zeros(4)
        e[j] = eps
        fd = (pauli.inverse_barrier(p + e, w) - pauli.inverse_barrier(p - e, w)) / (2 * eps)
        np.testing.assert_allclose(g[:, j], fd, rtol=1e-5, atol=1e-7)
        fdg = (pauli.inverse_barrier_gradient(p + e, w) - pauli.inverse_barrier_gradient(p - e, w)) / (2 * eps)
        np.testing.assert_allclose(H[:, :, j], fdg, rtol=1e-5, atol=1e-6)


def test_min_eigvec_projector_is_v_vH():
    p = rng.normal(size=(20, 4))
    F = pauli.to_matrix(p)
    w, V = np.linalg.eigh(F)
    v = V[:, :, 0]
    expected = np.einsum("ni,nj->nij", v, v.conj())
    np.testing.assert_allclose(pauli.to_matrix(pauli.min_eigvec_projector(p)), expected, atol=1e-12)


def test_step_to_boundary():
    p = np.array([[1.0, 0.0, 0.0, 0.0], [1.0, 0.5, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]])
    dp = np.array([[-1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]])
    t = pauli.step_to_boundary(p, dp)
    np.testing.assert_allclose(t[:2], [1.0, 0.5])
    assert np.isinf(t[2])
    # random: the boundary is where the smallest eigenvalue reaches 0
    q = rng.normal(size=(100, 4))
    q[:, 0] = np.linalg.norm(q[:, 1:], axis=1) + 0.5
    dq = rng.normal(size=(100, 4))
    a = pauli.step_to_boundary(q, dq)
    fin = np.isfinite(a)
    assert np.all(pauli.eig_min(q[fin] + 0.999 * a[fin, None] * dq[fin]) > 0)
    np.testing.assert_allclose(pauli.eig_min(q[fin] + a[fin, None] * dq[fin]), 0, atol=1e-9)


def test_metric_is_the_papers_M_G():
    cs = ContactSet(("pcwf", "sfc"), [0.5, 0.8], [0.0, 0.01])
    np.testing.assert_allclose(cs.metric(), [0.125, 0.125, 0.5, 0.32, 0.32, 0.5, 0.5 * 0.01**2])


def test_mixed_contact_set_round_trip_and_adjoint():
    cs = ContactSet(("pcwf", "sfc", "pcwf", "sfc"), rng.uniform(0.3, 1, 4), rng.uniform(0.005, 0.02, 4))
    c = rng.normal(size=cs.nm)
    np.testing.assert_allclose(cs.from_pauli(cs.to_pauli(c)), c)
    np.testing.assert_allclose(cs.extract(cs.to_matrices(c)), c, atol=1e-12)
    g = rng.normal(size=(4, 4))
    v = rng.normal(size=cs.nm)
    assert np.isclose(np.sum(cs.to_pauli(v) * g), v @ cs.pauli_direction_to_c(g))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"models": ("pcwf",), "mu": [0.0], "mu_t": [0.0]}, "mu must be finite and > 0"),
        ({"models": ("sfc",), "mu": [0.5], "mu_t": [0.0]}, "torsional friction"),
        ({"models": ("point",), "mu": [0.5], "mu_t": [0.0]}, "unknown contact model"),
    ],
)
def test_bad_contacts_are_errors(kwargs, match):
    with pytest.raises(ProblemError, match=match):
        ContactSet(**kwargs)
