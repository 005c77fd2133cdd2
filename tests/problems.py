"""Shared test problems: hand-derived grasps and random force-closure grasps."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gfocli.analysis.feasibility import feasibility_margin
from gfocli.model.contacts import ContactSet
from gfocli.model.grasp import grasp_matrix
from gfocli.model.problem import GraspProblem, Weights

GRAVITY = 9.81


def frame_from_normal(normal: np.ndarray, hint: np.ndarray | None = None) -> np.ndarray:
    """Rotation whose z axis is ``normal`` and whose x axis is ``hint`` projected on the tangent plane."""
    z = np.asarray(normal, float) / np.linalg.norm(normal)
    h = np.array([0.0, 0.0, 1.0]) if hint is None else np.asarray(hint, float)
    if abs(h @ z) > 0.95:
        h = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = h - (h @ z) * z
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def pinch_problem(
    model: str = "pcwf",
    mass: float = 0.5,
    mu: float = 0.5,
    mu_t: float = 0.01,
    half_width: float = 0.04,
    limit: float | None = None,
    weights: Weights | None = None,
) -> GraspProblem:
    """A box pinched between two fingertips at x = -w and x = +w, weight along -z (world = object).

    Each finger has one joint whose torque is ``lever * c_z`` (the normal force times a 0.05 m lever),
    so limits act on the normal force alone; ``limit`` = None leaves the joints unlimited.
    """
    cs = ContactSet((model, model), [mu, mu], [mu_t, mu_t], names=("left_tip", "right_tip"))
    positions = np.array([[-half_width, 0, 0], [half_width, 0, 0]])
    rotations = np.stack([frame_from_normal([1, 0, 0]), frame_from_normal([-1, 0, 0])])
    G = grasp_matrix(cs, positions, rotations)
    J = np.zeros((cs.nm, 2))
    J[cs.offsets[0] + 2, 0] = 0.05
    J[cs.offsets[1] + 2, 1] = 0.05
    h_e = np.array([0, 0, mass * GRAVITY, 0, 0, 0])
    lim = np.inf if limit is None else limit
    return GraspProblem(
        cs,
        G,
        J,
        h_e,
        tau_e=np.zeros(2),
        tau_L=-lim * np.ones(2),
        tau_H=lim * np.ones(2),
        weights=weights or Weights(),
    )


def pinch_optimum(mass: float, mu: float, w_pf: float = 1.0, w_bF: float = 1.0) -> float:
    """Normal force of the PCWF pinch optimum, by symmetry: each finger carries m g / 2 tangentially
    and ``N`` solves ``w_pf (N^2 - s)^2 = w_bF mu (N^2 + s)``, ``s = (m g / (2 mu))^2``."""
    from scipy.optimize import brentq

    s = (mass * GRAVITY / (2 * mu)) ** 2
    a = w_bF * mu

    def f(N: float) -> float:
        return w_pf * (N * N - s) ** 2 - a * (N * N + s)

    return brentq(f, np.sqrt(s) * (1 + 1e-12), 1e6)


def random_grasp(
    rng: np.random.Generator,
    n: int,
    model: str = "pcwf",
    N: int = 8,
    sparse_J: bool = True,
    limits: str = "random",
    load: float = 1.0,
) -> GraspProblem:
    """A random force-closure grasp of a random ellipsoid.

    Contacts on the surface with inward normals; J dense or block-sparse (each contact moved by its own
    finger's joints); limits ``"none"``, ``"random"`` (around a strictly feasible point, so the problem is
    feasible) or ``"tight"`` (around it with tiny slack). ``load`` scales the object's weight [kg].
    """
    for _ in range(100):
        axes = rng.uniform(0.03, 0.08, size=3)
        dirs = rng.normal(size=(n, 3))
        dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
        positions = dirs * axes
        normals = -(positions / axes**2)
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        rotations = np.stack([frame_from_normal(nv, rng.normal(size=3)) for nv in normals])
        mu = rng.uniform(0.4, 1.0, size=n)
        models = tuple(model if model != "mixed" else ("pcwf", "sfc")[i % 2] for i in range(n))
        cs = ContactSet(models, mu, rng.uniform(0.005, 0.02, size=n))
        G = grasp_matrix(cs, positions, rotations)
        if np.linalg.matrix_rank(G) < 6:
            continue
        # force closure: some internal wrench lies strictly inside every cone
        probe = GraspProblem(cs, G, np.zeros((cs.nm, 1)), np.zeros(6), np.zeros(1), [-np.inf], [np.inf])
        fc = feasibility_margin(probe, cap=1.0)
        if not fc.margin > 0.05:
            continue
        break
    else:  # pragma: no cover - vanishingly unlikely
        raise RuntimeError("no force-closure grasp found")
    if sparse_J:
        J = np.zeros((cs.nm, N))
        fingers = np.array_split(np.arange(N), n) if N >= n else [np.arange(N)] * n
        for i, joints in enumerate(fingers):
            rows = slice(int(cs.offsets[i]), int(cs.offsets[i + 1]))
            J[rows, joints] = rng.normal(scale=0.04, size=(cs.m[i], joints.size))
    else:
        J = rng.normal(scale=0.04, size=(cs.nm, N))
    tau_e = rng.normal(scale=0.01, size=N)
    g = rng.normal(size=3)
    g *= load * GRAVITY / np.linalg.norm(g)
    h_e = np.concatenate([g, rng.normal(scale=0.02, size=3) * load])
    weights = Weights(w_pf=1.0, w_pt=1.0, w_bF=rng.uniform(0.2, 2.0), w_bT=rng.uniform(0.005, 0.05))
    base = GraspProblem(cs, G, J, h_e, tau_e, -np.inf * np.ones(N), np.inf * np.ones(N), weights=weights)
    if limits == "none":
        return base
    m = feasibility_margin(base, cap=3.0 * load * GRAVITY)
    tau = base.torque(m.c)
    slack = rng.uniform(0.02, 0.2, size=(2, N)) if limits == "random" else np.full((2, N), 1e-3)
    return GraspProblem(cs, G, J, h_e, tau_e, tau - slack[0], tau + slack[1], weights=weights)


def two_hand_box(
    load_angle: float = 0.0,
    mass: float = 0.6,
    mu: float = 0.8,
    slack: float = 0.15,
    joints_per_finger: int = 2,
    seed: int = 7,
    model: str = "pcwf",
) -> GraspProblem:
    """A box (half sizes 0.12 x 0.05 x 0.04 m) held by two hands, each pinching one end between two
    fingertips on the front and back faces (y = -/+ 0.05 m, x = +0.1 m right hand, -0.1 m left hand).

    Contacts: right_front, right_back, left_front, left_back (hands set). Each fingertip is moved by its
    own finger's ``joints_per_finger`` joints (J block-sparse, so each joint belongs to one hand); joint
    names ``<contact>_j<k>`` (``right_front_j0``...). The weight (``mass`` [kg]) is carried by friction; ``load_angle``
    [rad] turns gravity about the box's x axis, and the centre of mass sits 1 cm towards the right hand,
    so the load is not symmetric. A hand alone has rank(G_h) = 5 (no moment about the line through its
    two contacts). Torque limits: ``tau* -/+ slack * (1 + |tau*|/0.1)`` around the torques of the
    strictly feasible point of the exact margin, so the problem is feasible with limits that matter.
    """
    rng = np.random.default_rng(seed)
    names = ("right_front", "right_back", "left_front", "left_back")
    hands = ("right", "right", "left", "left")
    positions = np.array([[0.1, -0.05, 0.0], [0.1, 0.05, 0.0], [-0.1, -0.05, 0.0], [-0.1, 0.05, 0.0]])
    normals = np.array([[0, 1.0, 0], [0, -1.0, 0], [0, 1.0, 0], [0, -1.0, 0]])
    rotations = np.stack([frame_from_normal(nv, [0, 0, 1]) for nv in normals])
    cs = ContactSet((model,) * 4, np.full(4, mu), np.full(4, 0.01), names=names, hands=hands)
    com = np.array([0.01, 0.0, 0.0])
    positions = positions - com  # G about the centre of mass
    G = grasp_matrix(cs, positions, rotations)
    N = 4 * joints_per_finger
    J = np.zeros((cs.nm, N))
    joint_names = []
    for i in range(4):
        cols = slice(i * joints_per_finger, (i + 1) * joints_per_finger)
        rows = slice(int(cs.offsets[i]), int(cs.offsets[i + 1]))
        J[rows, cols] = rng.normal(scale=0.04, size=(cs.m[i], joints_per_finger))
        joint_names += [f"{names[i]}_j{k}" for k in range(joints_per_finger)]
    g = np.array([0.0, np.sin(load_angle), -np.cos(load_angle)]) * GRAVITY
    h_e = np.concatenate([-mass * g, np.zeros(3)])
    tau_e = rng.normal(scale=0.005, size=N)
    weights = Weights(w_pf=1.0, w_pt=1.0, w_bF=1.0, w_bT=0.01)
    ref = GraspProblem(cs, G, J, np.array([0, 0, mass * GRAVITY, 0, 0, 0]), tau_e, np.full(N, -np.inf),
                       np.full(N, np.inf), weights=weights, joint_names=tuple(joint_names))
    tau = ref.torque(feasibility_margin(ref, cap=2.0).c)  # limits fixed by the upright load
    width = slack * (1.0 + np.abs(tau) / 0.1)
    return GraspProblem(cs, G, J, h_e, tau_e, tau - width, tau + width, weights=weights,
                        joint_names=tuple(joint_names))


def box_stl(path: Path, size: tuple[float, float, float]) -> Path:
    """An ASCII STL of an axis-aligned box of edge lengths ``size`` [m] centred at the origin, its
    triangles facing outwards (a closed mesh for the object-shape tests)."""
    h = 0.5 * np.asarray(size, dtype=float)
    V = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float) * h
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    out = ["solid box"]
    for a, b, c, d in quads:
        for tri in ((a, b, c), (a, c, d)):
            p = V[list(tri)]
            n = np.cross(p[1] - p[0], p[2] - p[0])
            if n @ p.sum(axis=0) < 0:  # wound inwards: turn it
                p, n = p[[0, 2, 1]], -n
            n = n / np.linalg.norm(n)
            out.append(f"facet normal {n[0]:.17g} {n[1]:.17g} {n[2]:.17g}\n outer loop")
            out += [f"  vertex {x:.17g} {y:.17g} {z:.17g}" for x, y, z in p]
            out.append(" endloop\nendfacet")
    out.append("endsolid box")
    path.write_text("\n".join(out) + "\n")
    return path
