"""How big ``gfo view`` draws things, and where its camera starts: computed here, in Python, so that a test
can check them without a browser.

**Per hand** (a hand's contacts share one scale; the legend gives each hand's):

- the hand's *grasp size* ``s_h``: the largest distance between two of its contacts, or twice the
  distance of its closest contact from the object's origin when that is larger (a hand touching a big
  ball with two neighbouring fingertips, or with a single contact), the latter at most the span of all
  contacts; clipped to [10 mm, 1 m];
- the longest force arrow of the hand over the frames shown is ``ARROW_FRACTION * s_h`` (36 mm for a
  60 mm pinch): each hand's arrows are readable whatever the other hands carry (``ViewScene.force_scale``,
  ``gfo view --force-scale``, sets one scale for every hand instead);
- the friction cones' height is ``CONE_FRACTION * s_h``, at most ``CONE_SPACING`` times the typical
  distance from one of the hand's contacts to its nearest neighbour (neighbouring cones stay apart) and at
  least ``CONE_MIN_FRACTION * s_h`` (cones of crowded fingertips stay visible);
- the arrow's shaft radius, head length and the contact point's radius are fractions of ``s_h``.

**Camera**: it frames everything drawn over the frames shown (the
robot's visual meshes, placed at every frame, the object with its shape, the contact points), from the side
away from the robot, turned by ``AZIMUTH`` and raised by ``ELEVATION``, at the smallest distance at which
all of it is inside the field of view (vertical ``FOV``, a page at least ``ASPECT`` times wider than high,
``CAMERA_MARGIN`` to spare), the target moved across the view to centre it. The page's "grasp" button
(key ``g``) switches to :func:`grasp_camera`, the same view closer, framing the contacts and the object.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .scene import ViewScene

Array = NDArray[np.float64]

#: fractions of a hand's grasp size: longest force arrow, cone height, smallest cone height
ARROW_FRACTION = 0.6
CONE_FRACTION = 0.3
CONE_MIN_FRACTION = 0.15
#: the cone height is at most this times the typical distance between a contact and its nearest neighbour
CONE_SPACING = 0.4
#: grasp sizes are clipped to [MIN_SIZE, MAX_SIZE] [m]
MIN_SIZE, MAX_SIZE = 0.01, 1.0

#: camera direction from the scene's centre: away from the robot, turned by AZIMUTH and raised by ELEVATION [deg]
AZIMUTH, ELEVATION = 20.0, 35.0
#: vertical field of view [deg]; the narrowest width / height of the page the framing allows for
FOV = 40.0
ASPECT = 1.3
#: the half field of view used when framing is this fraction of the real one
CAMERA_MARGIN = 0.9


@dataclass(frozen=True)
class Sizes:
    """Drawing sizes, per hand and per contact (n contacts) [m, m/N]."""

    hands: tuple[str, ...]
    hand_size: Array  # (H,) grasp size s_h [m]
    force_scale: Array  # (H,) [m/N], 0 where the hand has no force
    force_max: Array  # (H,) [N]
    cone_height: Array  # (H,) [m]
    contact_hand: NDArray[np.int64]  # (n,) index into hands

    def per_contact(self, a: Array) -> list[float]:
        return [float(a[h]) for h in self.contact_hand]


def _finite_rows(p: Array) -> Array:
    p = np.asarray(p, dtype=float).reshape(-1, 3)
    return p[np.all(np.isfinite(p), axis=1)]


def _max_distance(p: Array) -> float:
    p = _finite_rows(p)
    if len(p) < 2:
        return 0.0
    return float(np.linalg.norm(p[:, None, :] - p[None, :, :], axis=2).max())


def _hands_of(scene: ViewScene) -> tuple[tuple[str, ...], NDArray[np.int64]]:
    n = len(scene.contact_names)
    labels = tuple(scene.contact_hands) if len(scene.contact_hands) == n else ("",) * n
    hands = tuple(dict.fromkeys(labels))
    return hands, np.array([hands.index(h) for h in labels], dtype=np.int64)


def _first_frame(scene: ViewScene) -> int:
    """The first frame whose contact points are all finite (0 if none is)."""
    ok = np.all(np.isfinite(scene.contact_position.reshape(len(scene.contact_position), -1)), axis=1)
    return int(np.argmax(ok)) if ok.any() else 0


def sizes(scene: ViewScene) -> Sizes:
    """The drawing sizes of ``scene`` (see the module's docstring)."""
    hands, of = _hands_of(scene)
    k = _first_frame(scene)
    points = np.asarray(scene.contact_position[k], dtype=float)  # (n, 3)
    span = _max_distance(points)
    centre = np.asarray(scene.object_position[k], dtype=float)
    d = np.linalg.norm(points[:, None, :] - points[None, :, :], axis=2)
    np.fill_diagonal(d, np.inf)
    nearest = d.min(axis=1) if len(points) > 1 else np.full(len(points), np.inf)
    norms = np.linalg.norm(scene.force, axis=2) if scene.force is not None else None  # (F, n)
    H = len(hands)
    size, scale, fmax, cone = (np.zeros(H) for _ in range(4))
    for h in range(H):
        mine = of == h
        spread = _max_distance(points[mine])
        r = np.linalg.norm(points[mine] - centre, axis=1)
        r = r[np.isfinite(r)]
        reach = 2.0 * float(r.min()) if r.size else 0.0
        if span > 0:
            reach = min(reach, span)
        size[h] = float(np.clip(max(spread, reach), MIN_SIZE, MAX_SIZE))
        gap = nearest[mine]
        gap = gap[np.isfinite(gap)]
        top = CONE_FRACTION * size[h]
        if gap.size:
            top = min(top, CONE_SPACING * float(np.median(gap)))
        cone[h] = max(top, CONE_MIN_FRACTION * size[h])
        if norms is not None:
            f = norms[:, mine]
            f = f[np.isfinite(f)]
            fmax[h] = float(f.max()) if f.size else 0.0
            scale[h] = ARROW_FRACTION * size[h] / fmax[h] if fmax[h] > 0 else 0.0
    if scene.force_scale is not None:  # the user's, one for every hand
        scale[:] = float(scene.force_scale)
    return Sizes(hands, size, scale, fmax, cone, of)


# -- camera -------------------------------------------------------------------------------------------------
def _object_radius(shape: dict[str, Any] | None) -> float:
    if not shape:
        return 0.0
    kind = shape.get("type")
    if kind == "sphere":
        return float(shape.get("radius", 0.0))
    if kind == "capsule":
        return float(shape.get("radius", 0.0)) + 0.5 * float(shape.get("length", 0.0))
    if kind == "mesh" and shape.get("vertices"):
        return float(np.max(np.linalg.norm(np.asarray(shape["vertices"], dtype=float).reshape(-1, 3), axis=1)))
    if kind == "cylinder":
        return math.hypot(float(shape.get("radius", 0.0)), 0.5 * float(shape.get("length", 0.0)))
    if kind == "box":
        return 0.5 * float(np.linalg.norm(np.asarray(shape.get("size", [0, 0, 0]), dtype=float)))
    return 0.0


#: directions whose extreme vertices stand for a mesh when framing (the 26 of a 3 x 3 x 3 grid)
_DIRECTIONS = np.array([[x, y, z] for x in (-1, 0, 1) for y in (-1, 0, 1) for z in (-1, 0, 1)
                        if (x, y, z) != (0, 0, 0)], dtype=float)


def _support(v: Array) -> Array:
    """The mesh's extreme vertices along :data:`_DIRECTIONS` (at most 26): nearly its convex hull."""
    return v[np.unique(np.argmax(v @ _DIRECTIONS.T, axis=0))]


def scene_points(scene: ViewScene) -> Array:
    """Points whose convex hull holds (nearly) everything drawn over the frames shown (P, 3) [m]: every
    visual mesh's extreme vertices placed at every frame, the corners of a box round the object's shape at
    every frame, and every contact point."""
    out = [_finite_rows(scene.contact_position)]
    P = np.asarray(scene.placements, dtype=float)  # (F, L, 12)
    if scene.meshes and P.size:
        link = {name: i for i, name in enumerate(scene.links)}
        for m in scene.meshes:
            v = np.asarray(m.vertices, dtype=float)
            if not len(v):
                continue
            pl = P[:, link[m.link]]
            R, p = pl[:, :9].reshape(-1, 3, 3), pl[:, 9:]
            out.append(_finite_rows(np.einsum("fij,cj->fci", R, _support(v)) + p[:, None, :]))
    r = _object_radius(scene.object_shape)
    box = r * np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
    out.append(_finite_rows(np.asarray(scene.object_position, dtype=float)[:, None, :] + box[None]))
    pts = np.concatenate([p for p in out if len(p)]) if any(len(p) for p in out) else np.zeros((0, 3))
    return pts


def view_direction(scene: ViewScene, target: Array) -> Array:
    """Unit vector from the target to the camera: horizontally away from the robot's links (their mean
    position at the first frame), turned by AZIMUTH, raised by ELEVATION."""
    robot_centre = scene.placements[0, :, 9:].astype(float).mean(axis=0) if scene.placements.size else None
    grasp = _finite_rows(scene.contact_position[_first_frame(scene)])
    focus = grasp.mean(axis=0) if len(grasp) else target
    away = focus - (robot_centre if robot_centre is not None else focus)
    away[2] = 0.0
    if not np.all(np.isfinite(away)) or np.linalg.norm(away) < 1e-6:
        away = np.array([1.0, 0.0, 0.0])
    away = away / np.linalg.norm(away)
    az = math.radians(AZIMUTH)
    c, s = math.cos(az), math.sin(az)
    horizontal = np.array([c * away[0] - s * away[1], s * away[0] + c * away[1], 0.0])
    el = math.radians(ELEVATION)
    return math.cos(el) * horizontal + np.array([0.0, 0.0, math.sin(el)])


def camera_basis(direction: Array) -> tuple[Array, Array]:
    """The image's right and up vectors for a camera at ``direction`` from its target, world z up."""
    forward = -direction
    right = np.cross(forward, [0.0, 0.0, 1.0])
    if np.linalg.norm(right) < 1e-9:
        right = np.array([1.0, 0.0, 0.0])
    right /= np.linalg.norm(right)
    return right, np.cross(right, forward)


def frame_points(pts: Array, direction: Array, fov: float = FOV, aspect: float = ASPECT) -> dict[str, Any]:
    """The camera at ``direction`` (unit, from the target to the camera) nearest to the points that still
    sees every one of them inside ``CAMERA_MARGIN`` of its field of view (vertical ``fov`` [deg], horizontal
    from ``aspect``), the target shifted across the view so that the points are centred in the image."""
    if not len(pts):
        pts = np.zeros((1, 3))
    centre = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    right, up = camera_basis(direction)
    q = pts - centre
    along, x, y = q @ direction, q @ right, q @ up  # towards the camera, right, up
    ty = math.tan(math.radians(CAMERA_MARGIN * fov / 2))
    tx = aspect * ty
    # |x - cx| <= (d - along) tx for every point: d >= max(along + x / tx) - cx / tx and max(along - x / tx)
    # + cx / tx, least at cx = tx (A - B) / 2 with d = (A + B) / 2; the same up the image
    ax, bx = float(np.max(along + x / tx)), float(np.max(along - x / tx))
    ay, by = float(np.max(along + y / ty)), float(np.max(along - y / ty))
    distance = max(0.5 * (ax + bx), 0.5 * (ay + by), float(np.max(along)) + 0.05)
    target = centre + 0.5 * tx * (ax - bx) * right + 0.5 * ty * (ay - by) * up
    return {"position": (target + distance * direction).tolist(), "target": target.tolist(), "fov": fov}


def camera(scene: ViewScene, fov: float = FOV) -> dict[str, Any]:
    """The initial camera: position, target [m] and vertical field of view [deg], framing
    :func:`scene_points` (see the module's docstring)."""
    pts = scene_points(scene)
    centre = 0.5 * (pts.min(axis=0) + pts.max(axis=0)) if len(pts) else np.zeros(3)
    return frame_points(pts, view_direction(scene, centre), fov)


def grasp_camera(scene: ViewScene, fov: float = FOV) -> dict[str, Any]:
    """The camera of the page's "grasp" view: the same direction as :func:`camera`, framing the contacts
    (with a ball of their hand's grasp size round each) and the object's shape over the frames shown."""
    sz = sizes(scene)
    pad = np.asarray(sz.per_contact(0.5 * sz.hand_size), dtype=float)  # (n,)
    box = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
    around = scene.contact_position[:, :, None, :] + pad[None, :, None, None] * box[None, None]
    r = _object_radius(scene.object_shape)
    obj = np.asarray(scene.object_position, dtype=float)[:, None, :] + r * box[None]
    pts = np.concatenate([_finite_rows(around), _finite_rows(obj)])
    centre = 0.5 * (pts.min(axis=0) + pts.max(axis=0)) if len(pts) else np.zeros(3)
    everything = scene_points(scene)
    whole = 0.5 * (everything.min(axis=0) + everything.max(axis=0)) if len(everything) else centre
    return frame_points(pts, view_direction(scene, whole), fov)


__all__ = ["ARROW_FRACTION", "ASPECT", "CONE_FRACTION", "FOV", "Sizes", "camera", "camera_basis", "frame_points",
           "grasp_camera", "scene_points", "sizes", "view_direction"]
