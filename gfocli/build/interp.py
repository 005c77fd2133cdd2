"""Interpolation and differentiation of sampled signals in time: scipy's not-a-knot cubic spline without
scipy.interpolate, linear resampling, and the smooth derivatives of a trajectory (velocities,
accelerations) by spline or Savitzky-Golay filter."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..model.schedule import Schedule

Array = NDArray[np.float64]

#: how a trajectory's derivatives are computed (:func:`differentiate`)
DIFF_METHODS = ("spline", "savgol")


class CubicSpline:
    """The not-a-knot cubic spline through samples ``y`` (n, ...) at ``x`` (n,), strictly increasing, along
    axis 0: ``scipy.interpolate.CubicSpline(x, y, axis=0)`` (its equations, its tridiagonal solve and its
    evaluation order, so the same numbers), without importing scipy.interpolate, a large part of
    ``gfo run``'s start-up (scipy.spatial, scipy.optimize, scipy.special come with it). Outside
    ``[x[0], x[-1]]`` the end polynomials are extrapolated.
    """

    def __init__(self, x: Array, y: Array, axis: int = 0):
        if axis != 0:
            raise ValueError("only axis=0 is supported")
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        self.x, self._shape = x, y.shape[1:]
        n = x.size
        y2 = y.reshape(n, -1)
        dx = np.diff(x)
        dxr = dx[:, None]
        slope = np.diff(y2, axis=0) / dxr
        if n == 2:  # a straight line
            s = np.vstack([slope, slope])
        elif n == 3:  # both ends not-a-knot: the parabola through the three points
            A = np.array([[1.0, 1.0, 0.0], [dx[1], 2 * (dx[0] + dx[1]), dx[0]], [0.0, 1.0, 1.0]])
            b = np.vstack([2 * slope[0], 3 * (dxr[0] * slope[1] + dxr[1] * slope[0]), 2 * slope[1]])
            s = np.linalg.solve(A, b)
        else:
            from scipy.linalg import solve_banded  # loaded by the solvers anyway

            A = np.zeros((3, n))  # banded: upper, diagonal, lower
            b = np.empty((n, y2.shape[1]))
            A[1, 1:-1] = 2 * (dx[:-1] + dx[1:])
            A[0, 2:] = dx[:-1]
            A[-1, :-2] = dx[1:]
            b[1:-1] = 3 * (dxr[1:] * slope[:-1] + dxr[:-1] * slope[1:])
            A[1, 0] = dx[1]
            A[0, 1] = x[2] - x[0]
            d = x[2] - x[0]
            b[0] = ((dxr[0] + 2 * d) * dxr[1] * slope[0] + dxr[0] ** 2 * slope[1]) / d
            A[1, -1] = dx[-2]
            A[-1, -2] = x[-1] - x[-3]
            d = x[-1] - x[-3]
            b[-1] = (dxr[-1] ** 2 * slope[-2] + (2 * d + dxr[-1]) * dxr[-2] * slope[-1]) / d
            s = solve_banded((1, 1), A, b, overwrite_ab=True, overwrite_b=True, check_finite=False)
        # the Hermite cubic of each interval: c0 h^3 + c1 h^2 + c2 h + c3, h = t - x[i]
        t = (s[:-1] + s[1:] - 2 * slope) / dxr
        self._c = (t / dxr, (slope - s[:-1]) / dxr - t, s[:-1], y2[:-1])

    def __call__(self, times: Array, nu: int = 0) -> Array:
        """Values (nu = 0), first (1) or second (2) derivatives at ``times``, shape (len(times), ...)."""
        times = np.asarray(times, dtype=float)
        i = np.clip(np.searchsorted(self.x, times, side="right") - 1, 0, self.x.size - 2)
        h = (times - self.x[i])[:, None]
        c0, c1, c2, c3 = (c[i] for c in self._c)
        h2 = h * h  # the terms in scipy's PPoly order: (c_k h^p) times the derivative's factor
        if nu == 0:
            out = c3 + c2 * h + c1 * h2 + c0 * (h2 * h)
        elif nu == 1:
            out = c2 + (c1 * h) * 2 + (c0 * h2) * 3
        elif nu == 2:
            out = c1 * 2 + (c0 * h) * 6
        else:
            raise ValueError(f"derivative order {nu} not supported (0, 1 or 2)")
        return out.reshape((times.size, *self._shape))


def linear(t: Array, values: Array, times: Array) -> Array:
    """Piecewise-linear interpolation of samples ``values`` (T, ...) at ``t`` to ``times``."""
    return Schedule(t, values)(times)


def differentiate(
    times: Array, values: Array, method: str = "spline", window: int = 9, order: int = 3
) -> tuple[Array, Array, Array]:
    """Smoothed values, first and second time derivatives of samples ``values`` (T, ...) at ``times``.

    ``spline``: not-a-knot cubic spline, analytic derivatives (values returned unchanged).
    ``savgol``: Savitzky-Golay filter of ``order`` over ``window`` samples (uniform times only).
    A single sample has zero derivatives; two samples a constant velocity.
    """
    times = np.asarray(times, dtype=float)
    values = np.asarray(values, dtype=float)
    T = times.size
    if T == 1:
        return values.copy(), np.zeros_like(values), np.zeros_like(values)
    if method == "spline":
        spline = CubicSpline(times, values, axis=0)
        return values.copy(), spline(times, 1), spline(times, 2)
    if method == "savgol":
        from scipy.signal import savgol_filter

        steps = np.diff(times)
        dt = float(np.mean(steps))
        if np.max(np.abs(steps - dt)) > 1e-6 * dt:
            raise ValueError("the savgol method needs uniformly spaced times; use spline")
        w = min(window, T if T % 2 else T - 1)
        p = min(order, w - 1)
        if w < 3:
            return differentiate(times, values, "spline")
        out = [savgol_filter(values, w, p, deriv=k, delta=dt, axis=0, mode="interp") for k in range(3)]
        return out[0], out[1], out[2]
    raise ValueError(f"unknown differentiation method {method!r}; expected one of {', '.join(DIFF_METHODS)}")
