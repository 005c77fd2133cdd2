"""gfocli.build.interp.CubicSpline: scipy's not-a-knot cubic spline, without importing scipy.interpolate."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import CubicSpline as ScipySpline

from gfocli.build.interp import CubicSpline, differentiate


@pytest.mark.parametrize("n", [2, 3, 4, 5, 60])
def test_spline_is_scipys_not_a_knot_spline(n):
    rng = np.random.default_rng(n)
    x = np.cumsum(rng.uniform(0.5, 1.5, n)) * 1e-2  # non-uniform times
    y = rng.normal(size=(n, 4, 2))
    t = np.concatenate([x, rng.uniform(x[0] - 0.01, x[-1] + 0.01, 100)])  # knots, inside, extrapolated
    ref, ours = ScipySpline(x, y, axis=0), CubicSpline(x, y)
    for nu in (0, 1, 2):
        np.testing.assert_allclose(ours(t, nu), ref(t, nu), rtol=1e-14, atol=1e-14, err_msg=f"derivative {nu}")
    np.testing.assert_allclose(ours(x), y, rtol=1e-14, atol=1e-15)  # it interpolates


def test_spline_is_exact_for_a_cubic_and_differentiate_uses_it():
    t = np.linspace(0.0, 1.0, 41) ** 1.3
    q = 2.0 - t + 0.5 * t**2 - 3.0 * t**3
    values, qd, qdd = differentiate(t, q[:, None])
    np.testing.assert_array_equal(values[:, 0], q)
    np.testing.assert_allclose(qd[:, 0], -1.0 + t - 9.0 * t**2, atol=1e-10)
    np.testing.assert_allclose(qdd[:, 0], 1.0 - 18.0 * t, atol=1e-8)
    with pytest.raises(ValueError, match="derivative order"):
        CubicSpline(t, q)(t, 3)
