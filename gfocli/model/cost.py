"""The cost Phi(P) = tr(W_p P + W_b P^-1) of eqs. (18)-(20) as a function of c, shared by every solver.

With ``P = P(c)`` affine in ``c`` (eqs. 7-10), Phi is smooth and strictly convex on the open feasible set
and infinite outside it. This module evaluates Phi, its gradient and Hessian in ``c``, the flow matrix
``X(P) = P^-1 W_b P^-1 - W_p`` through ``xi(X)``, and Phi along a line, all in closed form on the 2x2
Pauli blocks (:mod:`gfocli.model.contacts.pauli`) and the diagonal torque block.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .contacts import pauli
from .problem import GraspProblem

Array = NDArray[np.float64]


class Cost:
    """Phi(c) and its derivatives for one :class:`GraspProblem` (eqs. 18-20).

    The active torque residuals are ``t = K^T c + r0`` with ``K`` the signed columns of ``J`` of the
    active constraints (+J_j for a lower limit, -J_j for an upper one).
    """

    def __init__(self, problem: GraspProblem):
        self.problem = problem
        cs = problem.contacts
        w = problem.weights
        n, N = problem.n, problem.N
        self.contacts = cs
        self.w_pf = np.broadcast_to(np.asarray(w.w_pf, dtype=float), (n,)).copy()
        self.w_bF_mu = np.broadcast_to(np.asarray(w.w_bF, dtype=float), (n,)) * cs.mu
        act = problem.active
        joint = np.concatenate([np.arange(N), np.arange(N)])[act]
        sign = np.concatenate([np.ones(N), -np.ones(N)])[act]
        self.active_joint = joint
        self.active_sign = sign
        self.K = problem.J[:, joint] * sign  # (nm, n_act)
        r0 = np.concatenate([problem.tau_e - problem.tau_L, problem.tau_H - problem.tau_e])
        self.r0 = r0[act]
        self.w_pt = np.broadcast_to(np.asarray(w.w_pt, dtype=float), (2 * N,))[act].copy()
        w_bT = np.broadcast_to(np.asarray(w.w_bT, dtype=float), (N,))
        self.w_bT_r = w_bT[joint] * problem.tau_range[joint]
        # tr(W_p,t T) is constant on the constraint set when w_pt is uniform per joint; kept anyway so
        # that Phi is exactly eq. (18).

    def active_constraint_index(self) -> NDArray[np.int64]:
        """Index in the 2N constraints ``[lower; upper]`` of each active one."""
        return np.flatnonzero(self.problem.active)

    # -- pieces ----------------------------------------------------------------------------------------
    def split(self, c: Array) -> tuple[Array, Array]:
        """Pauli coordinates of the cone blocks (n, 4) and the active torque residuals (n_act,)."""
        return self.contacts.to_pauli(c), self.K.T @ c + self.r0

    def is_interior(self, c: Array) -> bool:
        """Whether P(c) > 0: every cone strictly and every active torque limit strictly."""
        p, t = self.split(c)
        return bool(np.all(pauli.eig_min(p) > 0) and np.all(t > 0))

    def lambda_min(self, c: Array) -> float:
        """Smallest eigenvalue of P(c) (mixed units: N for cones, N m for torques)."""
        p, t = self.split(c)
        lam = pauli.eig_min(p).min()
        return float(min(lam, t.min())) if t.size else float(lam)

    # -- value and derivatives -------------------------------------------------------------------------
    def value(self, c: Array) -> float:
        """``Phi(c)``, eq. (18); ``inf`` outside the feasible set."""
        p, t = self.split(c)
        return self._value(p, t)

    def _value(self, p: Array, t: Array) -> float:
        if np.any(t <= 0):
            return float("inf")
        cones = pauli.inverse_barrier(p, self.w_bF_mu)
        return float(
            np.sum(2.0 * self.w_pf * p[:, 0]) + np.sum(cones) + self.w_pt @ t + np.sum(self.w_bT_r / t)
        )

    def gradient(self, c: Array) -> Array:
        """``grad_c Phi`` (nm,)."""
        p, t = self.split(c)
        gp = pauli.inverse_barrier_gradient(p, self.w_bF_mu)
        gp[:, 0] += 2.0 * self.w_pf
        return self.contacts.pauli_direction_to_c(gp) + self.K @ (self.w_pt - self.w_bT_r / t**2)

    def hessian(self, c: Array) -> Array:
        """``hess_c Phi`` (nm, nm): block diagonal per contact plus ``K diag(2 w r / t^3) K^T``."""
        p, t = self.split(c)
        H = self._assemble(pauli.inverse_barrier_hessian(p, self.w_bF_mu))
        return H + (self.K * (2.0 * self.w_bT_r / t**3)) @ self.K.T

    def p_metric(self, c: Array) -> Array:
        """Gram matrix (nm, nm) of the P-metric ``<D1, D2>_P = tr(P^-1 D1 P^-1 D2)`` pulled back to c.

        It is the Hessian of ``-log det P(c)``: per block, in Pauli coordinates with ``d = det F``,
        ``4 v v^T / d^2 - diag(2, -2, -2, -2) / d``, ``v = (z, -u)``; the torque block adds
        ``K diag(1 / t^2) K^T``.
        """
        p, t = self.split(c)
        d = pauli.det(p)
        v = p.copy()
        v[:, 1:] *= -1.0
        Hp = 4.0 * v[:, :, None] * v[:, None, :] / (d * d)[:, None, None]
        Hp -= (np.array([2.0, -2.0, -2.0, -2.0])[None, :, None] * np.eye(4)[None]) / d[:, None, None]
        return self._assemble(Hp) + (self.K / t**2) @ self.K.T

    def _assemble(self, Hp: Array) -> Array:
        """``S^T Hp S``: per-contact (4, 4) Pauli-coordinate blocks mapped to a dense (nm, nm) matrix."""
        cs = self.contacts
        s = cs.pauli_scale
        Hs = s[:, :, None] * Hp * s[:, None, :]
        nm = cs.nm
        H = np.zeros((nm + 1, nm + 1))
        ii = np.broadcast_to(cs.pauli_index[:, :, None], Hs.shape)
        jj = np.broadcast_to(cs.pauli_index[:, None, :], Hs.shape)
        np.add.at(H, (ii.ravel(), jj.ravel()), Hs.ravel())
        return H[:nm, :nm]

    def xi_X(self, c: Array) -> Array:
        """``xi(X(P))`` with ``X = P^-1 W_b P^-1 - W_p``: the unprojected flow of eq. (23), (nm + n_act,).

        Computed block-wise: ``X_i = w_bF mu_i F_i^-2 - w_pf I`` and ``X_T = W_b,T T^-2 - W_p,t``.
        """
        p, t = self.split(c)
        z, u = p[:, 0], p[:, 1:]
        s = np.einsum("ij,ij->i", u, u)
        d2 = (z * z - s) ** 2
        x = np.empty_like(p)
        x[:, 0] = self.w_bF_mu * (z * z + s) / d2 - self.w_pf
        x[:, 1:] = (-2.0 * self.w_bF_mu * z / d2)[:, None] * u
        return np.concatenate([self.contacts.from_pauli(x), self.w_bT_r / t**2 - self.w_pt])

    def p_metric_norm(self, c: Array, d: Array) -> float:
        """``||D||_P = sqrt(tr(P^-1 D P^-1 D))`` of the direction matrix ``D = P(c + d) - P(c)``.

        Per 2x2 block with ``A = F^-1 = (a0, a)`` and ``B = dF = (b0, b)`` in Pauli coordinates:
        ``tr(ABAB) = 2 [(a0 b0 + a.b)^2 + |a0 b + b0 a|^2 - |a x b|^2]``; the torque block adds
        ``sum (dt / t)^2``.
        """
        p, t = self.split(c)
        a = pauli.inverse(p)
        b = self.contacts.to_pauli(d)
        dt = self.K.T @ d
        a0, av, b0, bv = a[:, 0], a[:, 1:], b[:, 0], b[:, 1:]
        scal = a0 * b0 + np.einsum("ij,ij->i", av, bv)
        vec = a0[:, None] * bv + b0[:, None] * av
        cross = np.cross(av, bv)
        tr = 2.0 * (scal**2 + np.einsum("ij,ij->i", vec, vec) - np.einsum("ij,ij->i", cross, cross))
        return float(np.sqrt(np.sum(tr) + np.sum((dt / t) ** 2)))

    def line(self, c: Array, d: Array) -> LineFunction:
        """Phi restricted to the line ``c + a d``."""
        p, t = self.split(c)
        dp = self.contacts.to_pauli(d)
        dt = self.K.T @ d
        return LineFunction(self, p, dp, t, dt)


class LineFunction:
    """``phi(a) = Phi(c + a d)``, convex in a, in closed form.

    Along the line each cone block has ``z(a) = z + a dz`` and ``det F(a) = d0 + 2 b a + e a^2``, so its
    barrier ``2 w z(a) / det(a)`` is a rational function of a; the torque residuals are affine. The
    coefficients are computed once per line, so each evaluation of phi, phi' or phi'' costs a few
    vector operations over the contacts.
    """

    def __init__(self, cost: Cost, p: Array, dp: Array, t: Array, dt: Array):
        self.cost = cost
        self.p, self.dp, self.t, self.dt = p, dp, t, dt
        u, du = p[:, 1:], dp[:, 1:]
        self.z, self.dz = p[:, 0], dp[:, 0]
        self.d0 = self.z**2 - np.einsum("ij,ij->i", u, u)
        self.b = self.z * self.dz - np.einsum("ij,ij->i", u, du)
        self.e = self.dz**2 - np.einsum("ij,ij->i", du, du)
        self.lin = 2.0 * float(cost.w_pf @ self.dz) + float(cost.w_pt @ dt)
        self.w2 = 2.0 * cost.w_bF_mu
        self.wdt = cost.w_bT_r * dt
        self.wdt2 = 2.0 * cost.w_bT_r * dt * dt

    def alpha_max(self) -> float:
        """Largest a with ``P(c + a' d) > 0`` for all ``a' < a`` (inf when the ray stays feasible)."""
        a = float(np.min(pauli.step_to_boundary(self.p, self.dp), initial=np.inf))
        neg = self.dt < 0
        if np.any(neg):
            a = min(a, float(np.min(-self.t[neg] / self.dt[neg])))
        return a

    def value(self, a: float) -> float:
        return self.cost._value(self.p + a * self.dp, self.t + a * self.dt)

    def slope(self, a: float) -> float:
        """``phi'(a)``: ``w2 (dz D - Z D') / D^2`` per block plus the torque terms."""
        Z = self.z + a * self.dz
        D = self.d0 + a * (2.0 * self.b + a * self.e)
        D1 = 2.0 * (self.b + a * self.e)
        t = self.t + a * self.dt
        cones = self.w2 @ ((self.dz * D - Z * D1) / (D * D))
        return float(self.lin + cones - self.wdt @ (1.0 / (t * t)))

    def curvature(self, a: float) -> float:
        """``phi''(a)``: with ``N = dz D - Z D'`` and ``N' = -Z D''``, ``(N' D - 2 N D') / D^3``."""
        Z = self.z + a * self.dz
        D = self.d0 + a * (2.0 * self.b + a * self.e)
        D1 = 2.0 * (self.b + a * self.e)
        Nn = self.dz * D - Z * D1
        N1 = -2.0 * self.e * Z
        t = self.t + a * self.dt
        cones = self.w2 @ ((N1 * D - 2.0 * Nn * D1) / (D * D * D))
        return float(cones + self.wdt2 @ (1.0 / (t * t * t)))
