"""Synthetic grasps for the solver benchmark (``gfo bench solvers``): a bottle held by two hands, any size.

n contacts on a cylinder (radius 35 mm), per hand a thumb opposite its fingers, PCWF, mu = 0.6; N = 3n
hand joints by default with a block-sparse J (each contact moved by its own finger's joints, as on the
case studies); every torque limit finite and active. A sequence turns the load slowly, as a bottle does
when poured: the geometry, J and the limits stay, the object's weight turns about the x axis.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from ..analysis.feasibility import feasibility_margin
from ..model.contacts import ContactSet
from ..model.grasp import grasp_matrix
from ..model.problem import GraspProblem, Weights

Array = NDArray[np.float64]

#: gravity [m/s^2]
GRAVITY = 9.81
#: mass of the bottle [kg]
MASS = 0.6
#: default turn of the load per step [rad]: 1 rad/s at 1 kHz
TURN_PER_STEP = 1e-3


def _frame(normal: Array, hint: Array) -> Array:
    """Rotation whose z axis is ``normal`` and whose x axis is ``hint`` on the tangent plane."""
    z = normal / np.linalg.norm(normal)
    x = hint - (hint @ z) * z
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def _load(angle: float) -> Array:
    """The wrench the contacts exert on the bottle, gravity turned by ``angle`` about x [N, N m]."""
    g = np.array([0.0, math.sin(angle), -math.cos(angle)]) * GRAVITY
    return np.concatenate([-MASS * g, np.zeros(3)])


def bottle_grasp(
    rng: np.random.Generator, n: int, N: int | None = None, angles: tuple[float, ...] = (0.0,)
) -> GraspProblem:
    """A bottle held by n contacts (n even, >= 4), two hands, N joints (default 3n), load at ``angles[0]``.

    The torque limits are ``-/+ max(2 |tau|, 0.075)`` N m with ``tau`` the largest torque magnitude of the
    feasibility margin's maximiser (margin capped at 2 N) over the load ``angles``, so that every load in
    that range is feasible with limits that matter.
    """
    if n < 4 or n % 2:
        raise ValueError(f"n must be even and >= 4, got {n}")
    N = 3 * n if N is None else int(N)
    per_hand = n // 2
    radius = 0.035
    pos, normals = [], []
    for side in (1.0, -1.0):  # right hand, then left
        heights = np.linspace(-0.05, 0.05, per_hand - 1) + rng.normal(scale=0.004, size=per_hand - 1)
        ang_f = np.deg2rad(90 * side + rng.normal(scale=8, size=per_hand - 1))
        ang_t = np.deg2rad(-90 * side + rng.normal(scale=8))
        for a, h in [(ang_t, side * 0.03), *zip(ang_f, heights, strict=True)]:
            pos.append([radius * math.cos(a), radius * math.sin(a), h])
            normals.append([-math.cos(a), -math.sin(a), 0.0])
    R = np.stack([_frame(np.asarray(nv), np.array([0.0, 0.0, 1.0])) for nv in normals])
    hands = ("right",) * per_hand + ("left",) * per_hand
    cs = ContactSet(("pcwf",) * n, np.full(n, 0.6), np.zeros(n), hands=hands)
    G = grasp_matrix(cs, np.asarray(pos), R)
    J = np.zeros((cs.nm, N))
    for i, joints in enumerate(np.array_split(np.arange(N), n)):
        J[3 * i : 3 * i + 3, joints] = rng.normal(scale=0.03, size=(3, joints.size))
    tau_e = rng.normal(scale=0.005, size=N)
    w = Weights(w_pf=1.0, w_pt=1.0, w_bF=1.0, w_bT=0.01)
    free = GraspProblem(cs, G, J, _load(angles[0]), tau_e, np.full(N, -np.inf), np.full(N, np.inf), weights=w)
    tau = np.zeros(N)
    for a in angles:
        c = feasibility_margin(replace(free, h_e=_load(a)), cap=2.0).c
        if c is None:
            raise ValueError(f"no balancing wrench for the bottle grasp with n = {n} at load angle {a:g} rad")
        tau = np.maximum(tau, np.abs(free.torque(c)))
    lim = np.maximum(2.0 * tau, 0.075)
    return GraspProblem(cs, G, J, _load(angles[0]), tau_e, -lim, lim, weights=w)


def bottle_sequence(
    n: int, steps: int, seed: int = 0, N: int | None = None, turn: float = TURN_PER_STEP
) -> list[GraspProblem]:
    """``steps`` steps of one bottle grasp whose load turns by ``turn`` [rad] per step."""
    angles = turn * np.arange(steps)
    grasp = bottle_grasp(
        np.random.default_rng(seed), n, N, angles=(0.0, float(angles[len(angles) // 2]), float(angles[-1]))
    )
    return [replace(grasp, h_e=_load(float(a))) for a in angles]


def overloaded(problem: GraspProblem, factor: float = 2.0, max_factor: float = 1e4) -> GraspProblem:
    """The step with its load (h_e) scaled up by powers of ``factor`` until no strictly feasible wrench
    exists (the feasibility margin is <= 0): an infeasible step for the benchmark."""
    scale = factor
    while scale <= max_factor:
        p = replace(problem, h_e=scale * problem.h_e)
        if not feasibility_margin(p).margin > 0:
            return p
        scale *= factor
    raise ValueError(f"the step stays feasible with its load scaled by {max_factor:g}")
