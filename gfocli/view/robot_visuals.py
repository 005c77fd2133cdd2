"""The robot's visual geometry for ``gfo view``: the URDF's ``<visual>`` shapes as triangle meshes, and
their world placements along a joint trajectory.

The URDF is read with yourdfpy (visuals only; no scene graph), an MJCF file's visual geometry through
pinocchio (:meth:`gfocli.build.robot.RobotModel.geometry`); ``package://`` mesh files resolve through
:meth:`gfocli.build.robot.RobotModel.resolve_uri` (example-robot-data, the scenario's ``package_dirs``). Boxes,
cylinders and spheres become small meshes; mesh files are loaded with trimesh and decimated to at most
``max_faces`` triangles each, so that the HTML file stays small. The placements come from pinocchio's
forward kinematics of the same model the run used.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..build.robot import RobotModel
from ..exceptions import RobotModelError
from .mesh import decimate

Array = NDArray[np.float64]

#: triangles per mesh file after decimation (an Allegro link has ~2000-20000)
MAX_FACES = 1200


@dataclass(frozen=True)
class VisualMesh:
    """One visual shape: a triangle mesh in its link frame.

    Args:
        link: the URDF link.
        joint: the independent joint that moves the link (index into ``RobotModel.joint_names``), -1
            for links fixed to the world.
        vertices: (V, 3) [m], in the link frame (the URDF's visual origin applied).
        faces: (F, 3) vertex indices.
    """

    link: str
    joint: int
    vertices: NDArray[np.float32]
    faces: NDArray[np.uint32]


def load_visuals(robot: RobotModel, max_faces: int = MAX_FACES) -> list[VisualMesh]:
    """The visual meshes of every link of ``robot`` (a link without ``<visual>`` draws nothing); a
    composed robot's are its sources', with their prefixes."""
    out: list[VisualMesh] = []
    for prefix, part, _ in robot.parts or (("", robot, None),):
        if part.kind == "mjcf":
            out += _mjcf_visuals(robot, prefix, part, max_faces)
        else:
            out += _urdf_visuals(robot, prefix, part, max_faces)
    return out


def _urdf_visuals(robot: RobotModel, prefix: str, part: RobotModel, max_faces: int) -> list[VisualMesh]:
    """The ``<visual>`` shapes of ``part``'s URDF, on the links of ``robot`` named ``prefix + link``."""
    import yourdfpy

    try:
        urdf = yourdfpy.URDF.load(str(part.path), build_scene_graph=False, load_meshes=False)
    except Exception as err:  # yourdfpy raises many kinds on a URDF it cannot read
        raise RobotModelError(f"{part.path}: cannot read the URDF's visuals: {err}") from err
    out: list[VisualMesh] = []
    for link in urdf.robot.links:
        name = prefix + link.name
        if not robot.has_frame(name):
            continue
        joint = _moving_joint(robot, name)
        for visual in link.visuals:
            mesh = _shape(part, visual.geometry, max_faces)
            if mesh is None:
                continue
            vertices, faces = mesh
            origin = np.eye(4) if visual.origin is None else np.asarray(visual.origin, dtype=float)
            vertices = vertices @ origin[:3, :3].T + origin[:3, 3]
            out.append(VisualMesh(name, joint, vertices.astype(np.float32), faces.astype(np.uint32)))
    return out


def _mjcf_visuals(robot: RobotModel, prefix: str, part: RobotModel, max_faces: int) -> list[VisualMesh]:
    """The visual geometry pinocchio reads from ``part``'s MJCF file (boxes, spheres, cylinders, capsules,
    mesh files), each in the frame of its body, on the frames of ``robot`` named ``prefix + body``."""
    import trimesh as tm

    out: list[VisualMesh] = []
    for obj in part.geometry("visual").geometryObjects:
        frame = part.model.frames[obj.parentFrame]
        name = prefix + frame.name
        if not robot.has_frame(name):
            continue
        g, kind = obj.geometry, type(obj.geometry).__name__
        if kind == "Box":
            shape = _triangles(tm.creation.box(extents=2.0 * np.asarray(g.halfSide, dtype=float)))
        elif kind == "Sphere":
            shape = _triangles(tm.creation.icosphere(subdivisions=2, radius=float(g.radius)))
        elif kind == "Cylinder":
            shape = _triangles(
                tm.creation.cylinder(radius=float(g.radius), height=2.0 * float(g.halfLength), sections=24)
            )
        elif kind == "Capsule":
            shape = _triangles(
                tm.creation.capsule(radius=float(g.radius), height=2.0 * float(g.halfLength), count=[12, 12])
            )
        elif obj.meshPath and Path(obj.meshPath).is_file():
            shape = _mesh_file(part, obj.meshPath, np.asarray(obj.meshScale, dtype=float), max_faces)
        else:
            continue
        vertices, faces = decimate(*shape, max_faces)  # a shape already small is kept as it is
        placement = frame.placement.inverse() * obj.placement  # the shape in its body's frame
        vertices = vertices @ placement.rotation.T + placement.translation
        out.append(VisualMesh(name, _moving_joint(robot, name), vertices.astype(np.float32), faces.astype(np.uint32)))
    return out


def _shape(robot: RobotModel, g: Any, max_faces: int) -> tuple[Array, NDArray[np.int64]] | None:
    """A URDF visual geometry as (vertices, faces); None for a kind it does not know."""
    import trimesh as tm

    m: Any
    if getattr(g, "box", None) is not None:
        m = tm.creation.box(extents=np.asarray(g.box.size, dtype=float))
    elif getattr(g, "cylinder", None) is not None:
        c = g.cylinder
        m = tm.creation.cylinder(radius=float(c.radius), height=float(c.length), sections=24)
    elif getattr(g, "sphere", None) is not None:
        m = tm.creation.icosphere(subdivisions=2, radius=float(g.sphere.radius))
    elif getattr(g, "mesh", None) is not None:
        spec = g.mesh
        scale = None if spec.scale is None else np.broadcast_to(np.asarray(spec.scale, dtype=float), (3,))
        return _mesh_file(robot, robot.resolve_uri(spec.filename), scale, max_faces)
    else:
        return None
    return _triangles(m)


def _triangles(m: Any) -> tuple[Array, NDArray[np.int64]]:
    """A trimesh mesh's (vertices, faces) as float64 and int64 arrays."""
    return np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int64)


def _mesh_file(
    owner: RobotModel, path: str | Path, scale: Array | None, max_faces: int
) -> tuple[Array, NDArray[np.int64]]:
    """A mesh file's triangles, scaled and decimated to ``max_faces``: loaded once per file, scale and
    size (two copies of a robot, or the same link mesh on both hands, load and decimate it once).
    The arrays are shared: read-only."""
    p = Path(path)
    try:
        stamp = p.stat().st_mtime_ns
    except OSError:
        stamp = -1  # trimesh says what is wrong
    key = (str(p), stamp, None if scale is None else tuple(float(x) for x in scale), int(max_faces))
    try:
        return _decimated_mesh(*key)
    except Exception as err:  # trimesh raises many kinds on a file it cannot read
        raise RobotModelError(f"{owner.path}: cannot load the visual mesh {p}: {err}") from err


@functools.lru_cache(maxsize=128)
def _decimated_mesh(
    path: str, stamp: int, scale: tuple[float, ...] | None, max_faces: int
) -> tuple[Array, NDArray[np.int64]]:
    import trimesh as tm

    m = tm.load(path, force="mesh")
    if scale is not None:
        m.apply_scale(np.asarray(scale, dtype=float))
    vertices, faces = decimate(*_triangles(m), max_faces)
    vertices.setflags(write=False)
    faces.setflags(write=False)
    return vertices, faces


def _moving_joint(robot: RobotModel, link: str) -> int:
    """The independent joint whose motion moves ``link`` last (a coupled joint counts as the joint it
    follows); -1 for a link fixed to the world."""
    model = robot.model
    frame = model.frames[robot.frame_id(link)]
    jid = int(frame.parentJoint if hasattr(frame, "parentJoint") else frame.parent)
    if jid == 0:
        return -1
    name = model.names[jid]
    i = robot.all_joint_names.index(name)
    cols = np.flatnonzero(robot.S[i])
    return int(cols[0]) if cols.size else -1


def link_placements(robot: RobotModel, links: list[str], q: Array) -> NDArray[np.float32]:
    """World placements of ``links`` at each configuration: (F, L, 12) float32, each ``[R (row-major 9),
    p (3)]`` [-, m]; ``q`` is (F, nq) over ``RobotModel.joint_names``."""
    import pinocchio as pin

    model = robot.model
    data = model.createData()
    fids = [robot.frame_id(name) for name in links]
    out = np.empty((q.shape[0], len(links), 12), dtype=np.float32)
    for f, qf in enumerate(np.asarray(q, dtype=float)):
        pin.forwardKinematics(model, data, robot._pin_q(robot.full_configuration(qf)))
        for j, fid in enumerate(fids):
            M = pin.updateFramePlacement(model, data, fid)
            out[f, j, :9] = M.rotation.reshape(-1)
            out[f, j, 9:] = M.translation
    return out
