"""The grasp-force problem of one time step: data, P(c), xi(P), A xi = b (eqs. 1-16)."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from ..exceptions import ProblemError
from .contacts import ContactSet

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Weights:
    """Weights of the cost (18)-(20). Scalars, or per contact (w_pf, w_bF: (n,)), per joint (w_bT: (N,))
    or per torque constraint (w_pt: (2N,)).

    - ``w_pf`` [-]: ``tr(W_p,f F) = 2 sum_i w_pf,i c_z,i``, the pressure on the object;
    - ``w_pt`` [-]: weight of ``tr(T)``; a constant on the constraint set when uniform;
    - ``w_bF`` [N^2]: friction barrier ``w_bF,i mu_i tr(F_i^-1)``;
    - ``w_bT`` [N]: torque barrier ``w_bT,j tau_r,j / tau_R,j``.
    """

    w_pf: float | Array = 1.0
    w_pt: float | Array = 1.0
    w_bF: float | Array = 1.0
    w_bT: float | Array = 0.01

    def check(self) -> None:
        for name in ("w_pf", "w_pt", "w_bF", "w_bT"):
            v = np.asarray(getattr(self, name), dtype=float)
            if not np.all(np.isfinite(v)) or np.any(v <= 0):
                raise ProblemError(f"weight {name} must be finite and > 0, got {v.tolist()}")


@dataclass(frozen=True)
class GraspProblem:
    """One step of the grasp-force optimisation problem.

    Args:
        contacts: the n contacts (models, friction), right hand first.
        G: grasp map (6, nm), eq. (1).
        J: hand Jacobian (nm, N) of the independent actuated joints, contact frames, eq. (4).
        h_e: wrench the contacts must exert on the object (6,) [N, N m], in the grasp map's frame.
        tau_e: external joint torques M qdd + C qd + g (N,) [N m], eq. (4).
        tau_L, tau_H: lower and upper torque limits (N,) [N m], eq. (5); infinite where a joint is
            unlimited (its constraints can then not be active).
        weights: cost weights, eqs. (18)-(20).
        active: which of the 2N torque constraints ``[tau >= tau_L; tau <= tau_H]`` are in the problem
            (2N,) bool; default: every finite limit.
        joint_names: names of the N joints.
    """

    contacts: ContactSet
    G: Array
    J: Array
    h_e: Array
    tau_e: Array
    tau_L: Array
    tau_H: Array
    weights: Weights = field(default_factory=Weights)
    # None at construction means every finite limit; always an array after __post_init__
    active: NDArray[np.bool_] = None  # type: ignore[assignment]
    joint_names: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        nm = self.contacts.nm
        # C-contiguous float64, read-only: the compiled kernels are called without a type check
        # (:func:`gfocli.solvers.kernels.compiled_for`)
        G = np.ascontiguousarray(self.G, dtype=float)
        J = np.ascontiguousarray(np.asarray(self.J, dtype=float).reshape(nm, -1))
        N = J.shape[1]
        arrays = {
            "G": G, "J": J, "h_e": np.ascontiguousarray(self.h_e, dtype=float),
            "tau_e": np.ascontiguousarray(np.asarray(self.tau_e, dtype=float).reshape(N)),
            "tau_L": np.broadcast_to(np.asarray(self.tau_L, dtype=float), (N,)).copy(),
            "tau_H": np.broadcast_to(np.asarray(self.tau_H, dtype=float), (N,)).copy(),
        }
        if G.shape != (6, nm):
            raise ProblemError(f"G must be (6, {nm}) for these contacts, got {G.shape}")
        if arrays["h_e"].shape != (6,):
            raise ProblemError(f"h_e must have 6 entries, got shape {arrays['h_e'].shape}")
        for k, v in arrays.items():
            if k in ("tau_L", "tau_H"):
                if np.any(np.isnan(v)):
                    raise ProblemError(f"{k} has NaN entries")
            elif not np.all(np.isfinite(v)):
                raise ProblemError(f"{k} has non-finite entries")
        bad = np.flatnonzero(arrays["tau_L"] >= arrays["tau_H"])
        if bad.size:
            j = int(bad[0])
            raise ProblemError(
                f"joint {self._joint_label(j)}: lower torque limit {arrays['tau_L'][j]} is not below "
                f"the upper {arrays['tau_H'][j]}"
            )
        finite = np.concatenate([np.isfinite(arrays["tau_L"]), np.isfinite(arrays["tau_H"])])
        active = finite if self.active is None else np.asarray(self.active, dtype=bool).reshape(2 * N)
        if np.any(active & ~finite):
            raise ProblemError("an active torque constraint has an infinite limit")
        self.weights.check()
        if self.joint_names and len(self.joint_names) != N:
            raise ProblemError(f"{len(self.joint_names)} joint names for {N} joints")
        for k, v in arrays.items():
            v.setflags(write=False)
            object.__setattr__(self, k, v)
        active = active.copy()
        active.setflags(write=False)
        object.__setattr__(self, "active", active)

    #: the arrays a problem keeps C-contiguous and read-only
    ARRAYS = ("G", "J", "h_e", "tau_e", "tau_L", "tau_H", "active")

    def __setstate__(self, state: dict) -> None:
        """Unpickling and ``copy.deepcopy`` (which do not run ``__post_init__``): the arrays as the
        constructor keeps them, C-contiguous and read-only (the compiled warm step is called without a type
        check, :func:`gfocli.solvers.kernels.compiled_for`)."""
        for k, v in state.items():
            if k in self.ARRAYS and isinstance(v, np.ndarray):
                v = np.ascontiguousarray(v)
                v.setflags(write=False)
            object.__setattr__(self, k, v)

    def _joint_label(self, j: int) -> str:
        return self.joint_names[j] if self.joint_names else str(j)

    # -- sizes ---------------------------------------------------------------------------------------
    @property
    def n(self) -> int:
        return self.contacts.n

    @property
    def nm(self) -> int:
        return self.contacts.nm

    @property
    def N(self) -> int:
        return self.J.shape[1]

    @property
    def n_active(self) -> int:
        """Number of active torque constraints."""
        return int(np.count_nonzero(self.active))

    def with_active(self, active: NDArray[np.bool_] | None) -> GraspProblem:
        """The same problem with another set of active torque constraints (None: every finite limit)."""
        return replace(self, active=active)  # type: ignore[arg-type]  # None: every finite limit

    def without_torque_limits(self) -> GraspProblem:
        """The same problem with no torque constraint active (friction cones only)."""
        return replace(self, active=np.zeros(2 * self.N, dtype=bool))

    # -- the balance, eq. (1) -------------------------------------------------------------------------
    @cached_property
    def G_pinv(self) -> Array:
        """``G^+`` (nm, 6), computed once per problem."""
        return np.asarray(np.linalg.pinv(self.G), dtype=float)

    def rebalance(self, c: Array) -> Array:
        """``c + G^+ (h_e - G c)``: the nearest point on the balance ``G c = h_e`` (eq. 1)."""
        return c + self.G_pinv @ (self.h_e - self.G @ c)

    # -- torque residuals, eqs. (4), (9)-(10) ----------------------------------------------------------
    @property
    def tau_range(self) -> Array:
        """``tau_r = tau_H - tau_L`` (N,) [N m]."""
        return self.tau_H - self.tau_L

    def torque(self, c: Array) -> Array:
        """Actuator torques ``tau = J^T c + tau_e`` (N,) [N m], eq. (4)."""
        return self.J.T @ c + self.tau_e

    def residuals(self, c: Array) -> Array:
        """All residual torques ``tau_R = [tau - tau_L; tau_H - tau]`` (2N,) [N m], eq. (10)."""
        tau = self.torque(c)
        return np.concatenate([tau - self.tau_L, self.tau_H - tau])

    # -- the linear structure, eqs. (14)-(16) ----------------------------------------------------------
    def xi(self, c: Array) -> Array:
        """``xi(P) = [c; tau_R]`` with the residuals of the active constraints only."""
        return np.concatenate([c, self.residuals(c)[self.active]])

    def A(self) -> Array:
        """Constraint matrix of eq. (15) restricted to the active torque constraints."""
        N, nm = self.N, self.nm
        A_tau = np.zeros((2 * N, nm + 2 * N))
        A_tau[:N, :nm] = self.J.T
        A_tau[N:, :nm] = self.J.T
        A_tau[:N, nm : nm + N] = -np.eye(N)
        A_tau[N:, nm + N :] = np.eye(N)
        keep = np.concatenate([np.ones(nm, dtype=bool), self.active])
        top = np.hstack([self.G, np.zeros((6, 2 * N))])
        return np.vstack([top, A_tau[self.active]])[:, keep]

    def b(self) -> Array:
        """Right-hand side of eq. (15), active torque rows only."""
        return np.concatenate(
            [self.h_e, np.concatenate([self.tau_L - self.tau_e, self.tau_H - self.tau_e])[self.active]]
        )

    def P(self, c: Array) -> NDArray[np.complex128]:
        """The dense block-diagonal matrix ``P = diag(F_1, ..., F_n, T)`` of eq. (11) (tests, reports)."""
        F = self.contacts.to_matrices(c)
        t = self.residuals(c)[self.active]
        size = 2 * self.n + t.size
        P = np.zeros((size, size), dtype=np.complex128)
        idx = np.arange(self.n) * 2
        P[idx, idx] = F[:, 0, 0]
        P[idx, idx + 1] = F[:, 0, 1]
        P[idx + 1, idx] = F[:, 1, 0]
        P[idx + 1, idx + 1] = F[:, 1, 1]
        k = np.arange(2 * self.n, size)
        P[k, k] = t
        return P

    @classmethod
    def from_trusted(
        cls, like: GraspProblem, *, G: Array, J: Array, h_e: Array, tau_e: Array, checked: bool = False
    ) -> GraspProblem:
        """Another step of ``like``'s run: its contacts, torque limits, active set, weights and joint names
        (validated when ``like`` was built) with this step's G (6, nm), J (nm, N), h_e (6,) and tau_e (N,).

        For a builder that makes every step of a run from arrays of the right shapes and dtype (float64):
        of the per-step checks of the constructor only those of what changes from step to step are made
        (finite G, J, h_e, tau_e), and not even those when ``checked`` (the caller found them finite, e.g.
        for a whole block of steps at once). The arrays are kept (read-only views), not copied, unless they
        are not C-contiguous float64 (what every problem's arrays are).
        """
        self = object.__new__(cls)
        for name, v in (("G", G), ("J", J), ("h_e", h_e), ("tau_e", tau_e)):
            if v.shape != getattr(like, name).shape:  # the compiled warm step trusts the shapes
                raise ProblemError(f"{name} of shape {v.shape}, expected {getattr(like, name).shape}")
            if not checked and not np.isfinite(v).all():
                raise ProblemError(f"{name} has non-finite entries")
            v = np.ascontiguousarray(v, dtype=np.float64).view()  # a copy only if strided or not float64
            v.setflags(write=False)
            object.__setattr__(self, name, v)
        for name in ("contacts", "tau_L", "tau_H", "weights", "active", "joint_names"):
            object.__setattr__(self, name, getattr(like, name))
        return self
