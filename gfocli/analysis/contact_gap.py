"""Contact geometry checked against the object's shape along the trajectory.

Where the object has a ``shape``, every step stores for each contact i, from the grasp map's contact
point ``p_i`` and inward normal ``z_i`` in the object frame (column block i of G, eq. (1), read back by
:func:`gfocli.analysis.drift.contact_geometry_block`):

- ``contact/gap``: the signed distance from ``p_i`` to the object's surface [m], < 0 inside;
- ``contact/normal_angle``: the angle between ``z_i`` and the surface's inward normal at the surface point
  nearest to ``p_i`` [rad].

Unlike the drift (measured against step 0), this catches a contact that is off the surface from the
first step on. A contact more than the tolerance (``contact_tolerance``, default 2 mm) off the surface,
outside or inside, makes the run warn once, naming the contacts and the time span. The primitive shapes
are measured analytically, a block of steps and every contact at once (:mod:`gfocli.model.shapes`);
meshes with coal (:mod:`gfocli.build.object_shape`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..model.shapes import normal_angle
from .drift import contact_geometry_block

Array = NDArray[np.float64]

@dataclass
class GapTracker:
    """Gaps and normal angles of every contact against the object's shape, a block of steps at a time;
    remembers, per contact, the first and last time and the worst gap beyond the tolerance.

    Args:
        names: the contacts' names.
        geometry: the object's shape (:class:`~gfocli.build.object_shape.ObjectGeometry`: ``signed_distance``
            of object-frame points).
        tolerance: the gap beyond which a contact warns [m] (the scenario's ``contact_tolerance``).
    """

    names: tuple[str, ...]
    geometry: Any
    tolerance: float
    _spans: dict[int, list[float]] = field(default_factory=dict, init=False, repr=False)

    def update_block(self, times: Array, G: Array, offsets: NDArray[np.int64],
                     geometry: tuple[Array, Array] | None = None) -> tuple[Array, Array]:
        """(gap (B, n) [m], normal angle (B, n) [rad]) of the steps at ``times`` (B,) with grasp maps G
        (B, 6, nm); ``geometry``: :func:`~gfocli.analysis.drift.contact_geometry_block` of G when the caller
        has it."""
        points, normals = contact_geometry_block(G, offsets) if geometry is None else geometry
        gap, inward = self.geometry.signed_distance(points)
        angle = normal_angle(normals, inward)
        over = np.abs(gap) > self.tolerance
        for i in np.flatnonzero(over.any(axis=0)):
            ks = np.flatnonzero(over[:, i])
            worst = float(gap[ks, i][np.argmax(np.abs(gap[ks, i]))])
            span = self._spans.get(int(i))
            if span is None:
                self._spans[int(i)] = [float(times[ks[0]]), float(times[ks[-1]]), worst]
            else:
                span[1] = float(times[ks[-1]])
                if abs(worst) > abs(span[2]):
                    span[2] = worst
        return gap, angle

    @property
    def off_surface(self) -> dict[str, tuple[float, float, float]]:
        """Contact -> (first time [s], last time [s], worst gap [m]) beyond the tolerance, in contact order."""
        return {self.names[i]: (s[0], s[1], s[2]) for i, s in sorted(self._spans.items())}

    def warning(self) -> str | None:
        """The one warning of a run, or None."""
        if not self._spans:
            return None
        parts = []
        for name, (t0, t1, worst) in self.off_surface.items():
            where = f"{worst * 1e3:.3g} mm outside" if worst > 0 else f"{-worst * 1e3:.3g} mm inside"
            when = f"t = {t0:.4g} s" if t0 == t1 else f"t = {t0:.4g}-{t1:.4g} s"
            parts.append(f"{name} ({when}, up to {where})")
        return (
            f"{'contact' if len(parts) == 1 else 'contacts'} off the object's surface by more than "
            f"{self.tolerance * 1e3:g} mm: {', '.join(parts)}; the forces are for contacts where the fingers "
            "are not: check the offsets and the trajectory, or place the contacts with at: surface "
            "(per step: contact/gap, contact/normal_angle)"
        )


__all__ = ["GapTracker"]
