"""The object's shape as coal geometry, and the signed distance of points to it.

The primitive shapes (sphere, box, cylinder, capsule) are measured analytically
(:func:`gfocli.model.shapes.signed_distance`, vectorised); a mesh (``{type: mesh, file, scale}``, any
format assimp reads: STL, OBJ, DAE, PLY...) with coal, one point at a time: the distance to the nearest
triangle, negative where the point is behind that triangle. A mesh must be closed (its signed volume,
the sum of a.(b x c)/6 over its triangles, not ~0: refused otherwise); one whose triangles are wound
inwards (negative volume) is turned when read, so that they face outwards. :func:`coal_geometry` gives the shape
to coal's distance queries (contact placement, :mod:`gfocli.build.placement`).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..model.shapes import PRIMITIVES, signed_distance

Array = NDArray[np.float64]


def load_mesh(path: str | Path, scale: Sequence[float] | Array = (1.0, 1.0, 1.0)) -> Any:
    """A triangle mesh file as a coal BVH model; ValueError with the reason (missing, not a mesh, no
    triangles)."""
    import coal

    p = Path(path)
    if not p.is_file():
        raise ValueError(f"no such mesh file: {p}")
    try:
        mesh = coal.MeshLoader().load(str(p), np.asarray(scale, dtype=float))
    except (ValueError, RuntimeError) as err:
        lines = [ln.strip() for ln in str(err).splitlines() if ln.strip()]
        after = [i + 1 for i, ln in enumerate(lines) if ln.startswith("message:")]
        why = lines[after[0]] if after and after[0] < len(lines) and not lines[after[0]].startswith("Hint") \
            else "unreadable"
        why = why if len(why) <= 120 else why[:117] + "..."
        raise ValueError(f"{p}: not a mesh file assimp can read ({why})") from None
    if mesh.num_tris < 1:
        raise ValueError(f"{p}: the mesh has no triangles")
    mesh_orientation(mesh, p)
    return mesh


def _mesh_triangles(mesh: Any) -> Array:
    vertices = np.asarray(mesh.vertices(), dtype=float)
    tris = np.array([[t[0], t[1], t[2]] for t in (mesh.tri_indices(i) for i in range(mesh.num_tris))],
                    dtype=np.int64)
    return vertices[tris]  # (n_tri, 3, 3)


def signed_volume(triangles: Array) -> float:
    """The signed volume [m^3] enclosed by triangles (n_tri, 3, 3): sum a.(b x c)/6; > 0 when a closed
    mesh's triangles face outwards, < 0 when they are wound inwards, ~0 for an open or flat mesh."""
    a, b, c = triangles[:, 0], triangles[:, 1], triangles[:, 2]
    return float(np.einsum("ij,ij->", a, np.cross(b, c))) / 6.0


def mesh_orientation(mesh: Any, path: str | Path) -> bool:
    """Whether the mesh's triangles are wound inwards (True: turn them); ValueError when the mesh
    encloses no volume (open or degenerate: no inside/outside)."""
    tris = _mesh_triangles(mesh)
    volume = signed_volume(tris)
    extent = float(np.ptp(tris.reshape(-1, 3), axis=0).max())
    if not abs(volume) > 1e-9 * extent ** 3:
        raise ValueError(f"{Path(path)}: the mesh encloses no volume (open or degenerate); a closed mesh is "
                         "needed to tell inside from outside")
    return volume < 0.0


class ObjectGeometry:
    """The object's shape (an :class:`~gfocli.scenario.spec.ObjectShape`) for distance queries, in the
    object frame."""

    def __init__(self, shape: Any):
        self.shape = shape
        self.kind: str = shape.type
        self._mesh: Any = None
        self._triangles: Array | None = None
        self.turned = False  # a mesh wound inwards, its triangles turned to face outwards
        if self.kind == "mesh":
            self._mesh = load_mesh(shape.file, shape.parameters.get("scale", (1.0, 1.0, 1.0)))
            tris = _mesh_triangles(self._mesh)
            self.turned = signed_volume(tris) < 0.0
            self._triangles = tris[:, [0, 2, 1]] if self.turned else tris

    @property
    def triangles(self) -> Array:
        """A mesh's triangles (n_tri, 3, 3) [m, object frame] (empty for a primitive shape)."""
        return self._triangles if self._triangles is not None else np.zeros((0, 3, 3))

    def describe(self) -> str:
        """``sphere (radius 0.03 m)``, ``mesh ball.stl``, ``mesh ball.stl (wound inwards: turned)``."""
        if self.kind == "mesh":
            return f"mesh {Path(self.shape.file).name}" + (" (wound inwards: turned)" if self.turned else "")
        params = ", ".join(f"{k} {list(v) if isinstance(v, tuple) else v}" for k, v in self.shape.parameters.items())
        return f"{self.kind} ({params} m)"

    def coal_geometry(self) -> Any:
        """The shape as a coal collision geometry, in the object frame."""
        import coal

        p = self.shape.parameters
        if self.kind == "sphere":
            return coal.Sphere(float(p["radius"]))
        if self.kind == "box":
            return coal.Box(*(float(x) for x in p["size"]))
        if self.kind == "cylinder":
            return coal.Cylinder(float(p["radius"]), float(p["length"]))
        if self.kind == "capsule":
            return coal.Capsule(float(p["radius"]), float(p["length"]))
        return self._mesh

    def signed_distance(self, points: Array) -> tuple[Array, Array]:
        """(gap (...) [m], < 0 inside; the surface's inward normal (..., 3)) of points (..., 3) [m] in the
        object frame, at the surface point nearest to each."""
        points = np.asarray(points, dtype=float)
        if self.kind in PRIMITIVES:
            return signed_distance(self.kind, self.shape.parameters, points)
        flat = points.reshape(-1, 3)
        gap, inward = np.empty(flat.shape[0]), np.empty_like(flat)
        for i, p in enumerate(flat):
            gap[i], inward[i] = self._mesh_point(p)
        return gap.reshape(points.shape[:-1]), inward.reshape(points.shape)

    def _mesh_point(self, p: Array) -> tuple[float, Array]:
        import coal

        assert self._triangles is not None
        res = coal.DistanceResult()
        d = coal.distance(self._mesh, coal.Transform3s(), coal.Sphere(1e-12),
                          coal.Transform3s(np.eye(3), p), coal.DistanceRequest(), res)
        w = np.asarray(res.getNearestPoint1(), dtype=float)
        a, b, c = self._triangles[int(res.b1)]
        n = np.cross(b - a, c - a)
        n /= max(float(np.linalg.norm(n)), 1e-300)  # outward for a mesh whose triangles face outwards
        v = p - w
        dist = float(np.linalg.norm(v)) if d > 0 else 0.0
        outside = float(v @ n) >= 0.0
        if dist > 1e-12:
            direction = v / dist if outside else -v / dist  # outward, along the segment to the surface
        else:
            direction = n
        return (dist if outside else -dist), -direction


__all__ = ["ObjectGeometry", "load_mesh", "mesh_orientation", "signed_volume"]
