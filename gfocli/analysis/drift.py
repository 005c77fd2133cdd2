"""Contact drift: how far each contact moves on the object during a run.

The problem treats every contact as fixed on the object (the paper's assumption): a trajectory that
moves a fingertip relative to the object frame (a wrong joint value, a slipping or rolling finger)
gives forces for a grasp that does not exist. The drift of contact i at step k is measured against
step 0, in the object frame, from the grasp map alone (column block i of G is ``[R_i; S(p_i) R_i]``):

- position drift ``||p_i(k) - p_i(0)||`` [m];
- normal drift, the angle between ``z_i(k)`` and ``z_i(0)`` [rad].

Above :data:`POSITION_TOLERANCE` or :data:`NORMAL_TOLERANCE` the run warns once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..model.problem import GraspProblem

Array = NDArray[np.float64]

#: position drift above which a run warns [m]
POSITION_TOLERANCE = 5e-3
#: normal drift above which a run warns [rad] (5 degrees)
NORMAL_TOLERANCE = float(np.deg2rad(5.0))


def contact_geometry(problem: GraspProblem) -> tuple[Array, Array]:
    """Contact points (n, 3) [m] and inward normals (n, 3) in the object frame, read back from G."""
    points, normals = contact_geometry_block(problem.G[None], problem.contacts.offsets)
    return points[0], normals[0]


def contact_geometry_block(G: Array, offsets: NDArray[np.int64]) -> tuple[Array, Array]:
    """:func:`contact_geometry` of a block of steps: G (B, 6, nm), the contacts' column ``offsets``
    (n + 1,); contact points (B, n, 3) [m] and inward normals (B, n, 3)."""
    cols = offsets[:-1, None] + np.arange(3)[None, :]  # (n, 3)
    R = G[:, :3][:, :, cols].transpose(0, 2, 1, 3)  # (B, n, 3, 3): R_i
    S = G[:, 3:][:, :, cols].transpose(0, 2, 1, 3) @ np.swapaxes(R, 2, 3)  # S(p_i)
    points = np.stack([S[..., 2, 1], S[..., 0, 2], S[..., 1, 0]], axis=-1)
    return points, R[..., 2].copy()


@dataclass
class DriftTracker:
    """Drift of every contact against the first step it sees; remembers the first step beyond the
    tolerances (:attr:`first`)."""

    names: tuple[str, ...]
    position_tolerance: float = POSITION_TOLERANCE
    normal_tolerance: float = NORMAL_TOLERANCE

    def __post_init__(self) -> None:
        self._points0: Array | None = None
        self._normals0: Array | None = None
        self.first: tuple[str, float, float, float] | None = None  # contact, [m], [rad], t [s]

    def update(self, t: float, problem: GraspProblem) -> Array:
        """(n, 2): position drift [m] and normal drift [rad] of each contact at this step."""
        return self.update_block(np.array([t]), problem.G[None], problem.contacts.offsets)[0]

    def update_block(self, times: Array, G: Array, offsets: NDArray[np.int64],
                     geometry: tuple[Array, Array] | None = None) -> Array:
        """:meth:`update` for a block of consecutive steps at ``times`` (B,) with grasp maps G (B, 6, nm):
        (B, n, 2). ``geometry``: :func:`contact_geometry_block` of G when the caller has it."""
        points, normals = contact_geometry_block(G, offsets) if geometry is None else geometry
        if self._points0 is None or self._normals0 is None:
            self._points0, self._normals0 = points[0], normals[0]
        d = np.linalg.norm(points - self._points0, axis=2)
        cos = np.clip((normals * self._normals0).sum(axis=2), -1.0, 1.0)
        a = np.arccos(cos)
        out = np.stack([d, a], axis=2)
        if self.first is None:
            over = (d > self.position_tolerance) | (a > self.normal_tolerance)
            steps = np.flatnonzero(over.any(axis=1))
            if steps.size:
                b = int(steps[0])
                score = np.where(over[b], d[b] / self.position_tolerance + a[b] / self.normal_tolerance, -1)
                i = int(np.argmax(score))
                name = self.names[i] if i < len(self.names) else str(i)
                self.first = (name, float(d[b, i]), float(a[b, i]), float(times[b]))
        return out

    def warning(self) -> str | None:
        """The one warning of a run, or None."""
        if self.first is None:
            return None
        name, d, a, t = self.first
        return (
            f"contact {name} drifts on the object: {d * 1e3:.3g} mm and {np.rad2deg(a):.3g} deg from its "
            f"position and normal at the first step, at t = {t:.4g} s (tolerances "
            f"{self.position_tolerance * 1e3:g} mm, {np.rad2deg(self.normal_tolerance):g} deg); the problem "
            "assumes contacts fixed on the object: check the trajectory (drift per step: contact/drift)"
        )
