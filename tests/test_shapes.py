"""Signed distances to the object's shapes (``gfocli.model.shapes``, ``gfocli.build.object_shape``):
against coal's distance queries, and the surface point they give lies on the surface."""

from __future__ import annotations

import sys
from pathlib import Path

import coal
import numpy as np
import pytest

from gfocli.build.object_shape import ObjectGeometry, load_mesh
from gfocli.model.shapes import normal_angle, signed_distance
from gfocli.scenario.spec import ObjectShape

sys.path.insert(0, str(Path(__file__).parent))
from problems import box_stl  # noqa: E402

SHAPES = {
    "sphere": {"radius": 0.03},
    "box": {"size": (0.06, 0.04, 0.05)},
    "cylinder": {"radius": 0.0375, "length": 0.2},
    "capsule": {"radius": 0.02, "length": 0.08},
}


def _coal_distance(kind: str, params: dict, p: np.ndarray) -> float:
    """Signed distance of a point to the shape by coal (a point: a sphere of radius 1e-9)."""
    geom = ObjectGeometry(ObjectShape(kind, params)).coal_geometry()
    res = coal.DistanceResult()
    r = 1e-9
    d = coal.distance(geom, coal.Transform3s(), coal.Sphere(r), coal.Transform3s(np.eye(3), p),
                      coal.DistanceRequest(), res)
    return float(d) + r


def _inside_depth(kind: str, params: dict, p: np.ndarray) -> np.ndarray:
    """Minus the distance from points inside the shape to its surface."""
    if kind == "sphere":
        return np.linalg.norm(p, axis=1) - params["radius"]
    if kind == "box":
        return (np.abs(p) - 0.5 * np.array(params["size"])).max(axis=1)
    rho = np.hypot(p[:, 0], p[:, 1])
    if kind == "cylinder":
        return -np.minimum(params["radius"] - rho, 0.5 * params["length"] - np.abs(p[:, 2]))
    z = np.clip(p[:, 2], -0.5 * params["length"], 0.5 * params["length"])
    return np.hypot(rho, p[:, 2] - z) - params["radius"]


@pytest.mark.parametrize("kind", sorted(SHAPES))
def test_signed_distance_agrees_with_coal(kind):
    rng = np.random.default_rng(1)
    params = SHAPES[kind]
    points = rng.uniform(-0.12, 0.12, (400, 3))
    gap, inward = signed_distance(kind, params, points)
    assert (gap < 0).any() and (gap > 0).any()  # inside and outside points both tested
    inside = gap < 0
    # outside: coal's GJK distance
    want = np.array([_coal_distance(kind, params, p) for p in points[~inside]])
    np.testing.assert_allclose(gap[~inside], want, atol=1e-9)
    # inside: minus the distance to the nearest face, written out (coal's EPA depth is not exact inside a
    # cylinder near its caps: it takes the radial direction)
    np.testing.assert_allclose(gap[inside], _inside_depth(kind, params, points[inside]), atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(inward, axis=1), 1.0, atol=1e-12)


@pytest.mark.parametrize("kind", sorted(SHAPES))
def test_surface_point_is_on_the_surface(kind):
    """p + gap * inward is on the surface, |gap| from p, and has the same inward normal."""
    rng = np.random.default_rng(2)
    params = SHAPES[kind]
    points = rng.uniform(-0.06, 0.06, (500, 3))
    gap, inward = signed_distance(kind, params, points)
    surface = points + gap[:, None] * inward
    g2, n2 = signed_distance(kind, params, surface)
    np.testing.assert_allclose(g2, 0.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(surface - points, axis=1), np.abs(gap), atol=1e-12)
    # the normal there is the same, except on a box's or cylinder's edges (where the normal at an outside
    # point, towards the edge, is not a face's)
    same = np.ones(len(gap), dtype=bool) if kind in ("sphere", "capsule") else gap < 0
    assert same.sum() > 20
    assert normal_angle(n2[same], inward[same]).max() < 1e-6


def test_sphere_normal_points_at_the_centre():
    p = np.array([[0.1, 0.0, 0.0], [0.0, -0.01, 0.0]])
    gap, inward = signed_distance("sphere", {"radius": 0.03}, p)
    np.testing.assert_allclose(gap, [0.07, -0.02], atol=1e-15)
    np.testing.assert_allclose(inward, [[-1, 0, 0], [0, 1, 0]], atol=1e-15)


def test_box_inside_normal_is_the_nearest_face():
    gap, inward = signed_distance("box", {"size": (0.06, 0.04, 0.05)}, np.array([[0.0, 0.015, 0.0]]))
    np.testing.assert_allclose(gap, [-0.005], atol=1e-15)
    np.testing.assert_allclose(inward, [[0, -1, 0]], atol=1e-15)


def test_mesh_distance_equals_the_box(tmp_path):
    """A box as an STL mesh measures as the analytic box, inside and out (the sign from the triangle)."""
    size = (0.06, 0.04, 0.05)
    mesh = ObjectGeometry(ObjectShape("mesh", {"scale": (1.0, 1.0, 1.0)}, box_stl(tmp_path / "box.stl", size)))
    points = np.random.default_rng(3).uniform(-0.05, 0.05, (300, 3))
    gm, nm = mesh.signed_distance(points)
    ga, na = signed_distance("box", {"size": size}, points)
    assert (ga < 0).sum() > 20
    np.testing.assert_allclose(gm, ga, atol=2e-9)  # the mesh's vertices are single precision
    assert normal_angle(nm, na).max() < 1e-5


def test_load_mesh_errors(tmp_path):
    with pytest.raises(ValueError, match="no such mesh file"):
        load_mesh(tmp_path / "missing.stl")
    bad = tmp_path / "bad.stl"
    bad.write_text("not a mesh\n")
    with pytest.raises(ValueError, match="not a mesh file"):
        load_mesh(bad)


def _inward_stl(path: Path, size) -> Path:
    """The box STL with every triangle's vertex order swapped (wound inwards)."""
    lines = box_stl(path, size).read_text().splitlines()
    out, verts = [], []
    for ln in lines:
        if ln.strip().startswith("vertex"):
            verts.append(ln)
            if len(verts) == 3:
                out += [verts[0], verts[2], verts[1]]
                verts = []
        else:
            out.append(ln)
    path.write_text("\n".join(out) + "\n")
    return path


def test_mesh_wound_inwards_measures_as_wound_outwards(tmp_path):
    """A mesh whose triangles face inwards is turned when read: the same gap and normal inside and out."""
    size = (0.06, 0.04, 0.05)
    out = ObjectGeometry(ObjectShape("mesh", {"scale": (1.0, 1.0, 1.0)}, box_stl(tmp_path / "out.stl", size)))
    inw = ObjectGeometry(ObjectShape("mesh", {"scale": (1.0, 1.0, 1.0)}, _inward_stl(tmp_path / "in.stl", size)))
    assert not out.turned and inw.turned and "turned" in inw.describe()
    points = np.random.default_rng(5).uniform(-0.05, 0.05, (200, 3))
    g1, n1 = out.signed_distance(points)
    g2, n2 = inw.signed_distance(points)
    assert (g1 < 0).sum() > 10 and (g1 > 0).sum() > 20
    np.testing.assert_allclose(g2, g1, atol=1e-12)
    np.testing.assert_allclose(n2, n1, atol=1e-12)


def test_open_mesh_is_refused(tmp_path):
    flat = tmp_path / "flat.stl"
    flat.write_text("solid f\nfacet normal 0 0 1\n outer loop\n  vertex 0 0 0\n  vertex 1 0 0\n  vertex 0 1 0\n"
                    " endloop\nendfacet\nendsolid f\n")
    with pytest.raises(ValueError, match=r"flat.stl: the mesh encloses no volume \(open or degenerate\)"):
        load_mesh(flat)
    with pytest.raises(ValueError, match="encloses no volume"):
        ObjectGeometry(ObjectShape("mesh", {"scale": (1.0, 1.0, 1.0)}, flat))
