"""Signed distance to the object's primitive shapes, and the surface's inward normal, vectorised.

A shape is centred at the object frame's origin (cylinder and capsule axes along its z). For points p
(..., 3) in the object frame, :func:`signed_distance` gives

- ``gap`` (...) [m]: the distance from p to the surface, < 0 inside;
- ``inward`` (..., 3): the surface's inward unit normal at the point of the surface nearest to p (the
  direction a finger touching there pushes in), so that ``p - gap * (-inward)`` is that surface point:
  ``surface = p + gap * inward``.

These are exact Euclidean distances (not bounds) for the sphere, box, cylinder and capsule. Meshes are
measured with coal (:mod:`gfocli.build.object_shape`).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

#: the primitive shapes measured here, with their parameters [m]
PRIMITIVES = {"sphere": ("radius",), "box": ("size",), "cylinder": ("radius", "length"),
              "capsule": ("radius", "length")}

_TINY = 1e-300


def _unit(v: Array, fallback: Array) -> Array:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.where(n > 1e-15, v / np.maximum(n, _TINY), fallback)


def _box_sdf(p: Array, half: Array) -> tuple[Array, Array]:
    """Signed distance and outward normal of an axis-aligned box of half-sizes ``half`` (d,), in d
    dimensions (the cylinder uses d = 2 on (rho, z))."""
    q = np.abs(p) - half
    outside = np.maximum(q, 0.0)
    out_norm = np.linalg.norm(outside, axis=-1)
    inside = np.max(q, axis=-1)
    gap = np.where(inside > 0.0, out_norm, inside)
    sign = np.where(p < 0.0, -1.0, 1.0)
    # outside: along the clamped excess; inside: the face of the largest q (the nearest face)
    axis = np.argmax(q, axis=-1)
    face = np.zeros_like(p)
    np.put_along_axis(face, axis[..., None], 1.0, axis=-1)
    out_dir = outside / np.maximum(out_norm, _TINY)[..., None]
    normal = np.where((inside > 0.0)[..., None], out_dir, face) * sign
    return gap, normal


def signed_distance(kind: str, parameters: Mapping[str, float | tuple[float, ...]], p: Array) -> tuple[Array, Array]:
    """(gap (...) [m], inward normal (..., 3)) of points p (..., 3) [m, object frame] to a primitive shape
    (:data:`PRIMITIVES`; ``size`` full edge lengths, ``length`` the full length along z)."""
    p = np.asarray(p, dtype=float)
    z_axis = np.broadcast_to(np.array([0.0, 0.0, 1.0]), p.shape)
    if kind == "sphere":
        r = float(parameters["radius"])  # type: ignore[arg-type]
        d = np.linalg.norm(p, axis=-1)
        return d - r, -_unit(p, z_axis)
    if kind == "box":
        half = 0.5 * np.asarray(parameters["size"], dtype=float)
        gap, outward = _box_sdf(p, half)
        return gap, -outward
    if kind == "cylinder":
        r, half_len = float(parameters["radius"]), 0.5 * float(parameters["length"])  # type: ignore[arg-type]
        rho = np.linalg.norm(p[..., :2], axis=-1)
        gap, n2 = _box_sdf(np.stack([rho, p[..., 2]], axis=-1), np.array([r, half_len]))
        radial = _unit(np.concatenate([p[..., :2], np.zeros_like(p[..., :1])], axis=-1),
                       np.broadcast_to(np.array([1.0, 0.0, 0.0]), p.shape))
        outward = n2[..., :1] * radial + n2[..., 1:] * z_axis
        return gap, -outward
    if kind == "capsule":
        r, half_len = float(parameters["radius"]), 0.5 * float(parameters["length"])  # type: ignore[arg-type]
        axis_point = np.zeros_like(p)
        axis_point[..., 2] = np.clip(p[..., 2], -half_len, half_len)
        v = p - axis_point
        radial = _unit(v, np.broadcast_to(np.array([1.0, 0.0, 0.0]), p.shape))
        return np.linalg.norm(v, axis=-1) - r, -radial
    raise ValueError(f"not a primitive shape: {kind!r} (one of {', '.join(PRIMITIVES)})")


def normal_angle(normals: Array, inward: Array) -> Array:
    """Angle [rad] between unit contact normals and the surface's inward normals (..., 3), as
    ``atan2(|a x b|, a . b)``: accurate near 0 too (``arccos`` resolves no angle below about 1.5e-8)."""
    return np.arctan2(np.linalg.norm(np.cross(normals, inward), axis=-1), np.einsum("...i,...i->...", normals, inward))


__all__ = ["PRIMITIVES", "normal_angle", "signed_distance"]
