"""Shared test problems: hand-derived grasps and random force-closure grasps."""

from __future__ import annotations

import numpy as np

from gfocli.contacts import ContactSet
from gfocli.feasibility import feasibility_margin
from gfocli.grasp import grasp_matrix
from gfocli.problem import GraspProblem, Weights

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
