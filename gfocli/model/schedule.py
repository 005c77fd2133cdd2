"""Piecewise-linear schedules of a quantity over time (object mass, centre of mass, inertia...)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Schedule:
    """A value of fixed shape that varies piecewise-linearly in time, constant outside its range.

    Args:
        t: knot times (K,) [s], finite and strictly increasing; one knot is a constant.
        values: the value at each knot, shape (K, *shape).
    """

    t: Array
    values: Array

    def __post_init__(self) -> None:
        t = np.atleast_1d(np.asarray(self.t, dtype=float))
        values = np.asarray(self.values, dtype=float)
        if t.ndim != 1 or t.size == 0:
            raise ValueError("a schedule needs a non-empty 1-D list of times")
        if values.shape[:1] != t.shape:
            raise ValueError(f"{t.size} times but {values.shape[0] if values.ndim else 1} values")
        if not np.all(np.isfinite(t)):
            raise ValueError("schedule times must be finite")
        if np.any(np.diff(t) <= 0):
            raise ValueError("schedule times must be strictly increasing")
        if not np.all(np.isfinite(values)):
            raise ValueError("schedule values must be finite")
        t.setflags(write=False)
        values.setflags(write=False)
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "values", values)

    @classmethod
    def constant(cls, value: ArrayLike) -> Schedule:
        """A schedule that is ``value`` at all times."""
        v = np.asarray(value, dtype=float)
        return cls(np.zeros(1), v[None, ...])

    @classmethod
    def from_knots(cls, t: Sequence[float] | ArrayLike, values: Sequence | ArrayLike) -> Schedule:
        return cls(np.asarray(t, dtype=float), np.asarray(values, dtype=float))

    @property
    def shape(self) -> tuple[int, ...]:
        """Shape of one value."""
        return tuple(self.values.shape[1:])

    @property
    def is_constant(self) -> bool:
        return self.t.size == 1 or bool(np.all(self.values == self.values[:1]))

    def __call__(self, times: ArrayLike) -> Array:
        """The value at ``times``: shape ``(*times.shape, *self.shape)``; vectorised, no Python loop."""
        times = np.asarray(times, dtype=float)
        flat = times.reshape(-1)
        K = self.t.size
        if K == 1:
            out = np.broadcast_to(self.values[0], (flat.size, *self.shape)).copy()
            return out.reshape(times.shape + self.shape)
        # segment k covers [t_k, t_k+1]; clip so that times outside the range take the end values
        tc = np.clip(flat, self.t[0], self.t[-1])
        k = np.clip(np.searchsorted(self.t, tc, side="right") - 1, 0, K - 2)
        w = (tc - self.t[k]) / (self.t[k + 1] - self.t[k])
        w = w.reshape((-1,) + (1,) * len(self.shape))
        out = (1.0 - w) * self.values[k] + w * self.values[k + 1]
        return out.reshape(times.shape + self.shape)

    def rate(self, times: ArrayLike) -> Array:
        """Time derivative (right derivative at knots; zero outside the range), same shape as the value."""
        times = np.asarray(times, dtype=float)
        flat = times.reshape(-1)
        K = self.t.size
        out = np.zeros((flat.size, *self.shape))
        if K > 1:
            slopes = np.diff(self.values, axis=0) / np.diff(self.t).reshape((-1,) + (1,) * len(self.shape))
            k = np.searchsorted(self.t, flat, side="right") - 1
            inside = (k >= 0) & (k < K - 1)
            out[inside] = slopes[k[inside]]
        return out.reshape(times.shape + self.shape)
