"""The projection of the constrained gradient flow (eq. 23) and its exact reduced form.

Eq. (23) projects ``xi(X)`` with ``Q = I - A# A``, ``A# = M A^T (A M A^T)^-1``, ``M = diag(M_G, I)``:
the M^-1-orthogonal projection onto the null space of A in xi-space (dimension nm + 2N). Writing a
null-space element as ``(dc, K^T dc)`` with ``G dc = 0`` (``K`` the signed Jacobian columns of the active
torque constraints), the c-part of ``Q v`` for ``v = (v_c, v_t)`` is exactly

    dc = Pi (M_G^-1 v_c + K v_t),   Pi = H^-1 - H^-1 G^T (G H^-1 G^T)^-1 G H^-1,   H = M_G^-1 + K K^T,

and its torque part is ``K^T dc``. For ``v = xi(X)``, ``M_G^-1 v_c + K v_t = -grad_c Phi``: the paper's
flow is steepest descent on ``G c = h_e`` in the constant metric ``H``. ``Pi`` is an nm x nm matrix,
computed once per problem, against a (6 + 2N)-square inverse for ``Q``; :func:`paper_Q` builds the
paper's ``Q`` literally, for tests and flop comparisons.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..exceptions import ProblemError
from ..model.cost import Cost
from ..model.problem import GraspProblem

Array = NDArray[np.float64]


class FlowProjector:
    """``Pi`` of the module docstring for one problem: ``dc = Pi @ r``."""

    uses_xi = False

    def __init__(self, problem: GraspProblem, cost: Cost | None = None):
        import scipy.linalg as sla  # lazily: a run on the kernels never needs it
        cost = cost or Cost(problem)
        K = cost.K
        H = np.diag(1.0 / problem.contacts.metric()) + K @ K.T
        try:
            cho = sla.cho_factor(H, lower=True, check_finite=False)
        except (np.linalg.LinAlgError, sla.LinAlgError) as err:
            raise ProblemError("the flow metric M_G^-1 + K K^T is not positive definite") from err
        HinvGt = sla.cho_solve(cho, problem.G.T, check_finite=False)
        Hinv = sla.cho_solve(cho, np.eye(problem.nm), check_finite=False)
        self.matrix: Array = Hinv - HinvGt @ psd_solve(problem.G @ HinvGt, HinvGt.T)
        self.matrix = 0.5 * (self.matrix + self.matrix.T)
        self.K = K

        self.inv_metric = 1.0 / problem.contacts.metric()

    def __call__(self, r: Array) -> Array:
        """``dc = Pi r`` for a c-space gradient ``r``."""
        return self.matrix @ r

    def project_xi(self, v: Array) -> Array:
        """c-part of ``Q v`` for a vector ``v = [v_c; v_t]`` of xi-space (eq. 23)."""
        nm = self.matrix.shape[0]
        return self.matrix @ (self.inv_metric * v[:nm] + self.K @ v[nm:])


class DecomposedProjector:
    """The affine constraint decomposition of eq. (28): ``dc = Qbar v`` for ``v`` in xi-space.

    ``Qbar = (I - G# G) [I 0] (I - A_tau# A_tau)``. It keeps ``G dc = 0`` and is a descent direction, but
    it is *not* the c-part of eq. (23)'s ``Q v`` when torque constraints are active (the two projections
    use different metrics; they differ by about 1 % on the case study): the flow it drives converges to
    the same optimum along another path. ``I - G# G`` is cached across steps while G stays the same
    (the paper's constant-grasp case).
    """

    uses_xi = True

    def __init__(self, problem: GraspProblem, cost: Cost | None = None):
        self.cost = cost or Cost(problem)
        self.K = self.cost.K
        self.matrix = decomposed_Qbar(problem, cached_grasp_projector(problem.G, problem.contacts.metric()))

    def project_xi(self, v: Array) -> Array:
        return self.matrix @ v

    def __call__(self, r: Array) -> Array:
        raise TypeError("the decomposed projector acts on xi-space vectors: use project_xi")


def psd_solve(S: Array, B: Array, rcond: float = 1e-12) -> Array:
    """``S^+ B`` for a symmetric positive semi-definite ``S`` (a Gram matrix ``G W G^T``).

    A grasp whose G has rank < 6 (two point contacts, say) can still balance a load in its range; the
    pseudo-inverse keeps the projection onto ``G dc = 0`` exact in that case.
    """
    w, V = np.linalg.eigh(S)
    keep = w > rcond * max(float(w[-1]), 1e-300)
    return (V[:, keep] / w[keep]) @ (V[:, keep].T @ B)


def paper_Q(problem: GraspProblem) -> Array:
    """The paper's projector ``Q = I - A# A`` of eq. (23), (nm + n_act) square, built literally."""
    A = problem.A()
    M = np.concatenate([problem.contacts.metric(), np.ones(problem.n_active)])
    MAt = M[:, None] * A.T
    return np.eye(A.shape[1]) - MAt @ psd_solve(A @ MAt, A)


def decomposed_Qbar(problem: GraspProblem, projector_G: Array | None = None) -> Array:
    """``Qbar = (I - G# G) [I_nm 0] (I - A_tau# A_tau)`` of eq. (28), (nm, nm + n_act).

    ``G# = M_G G^T (G M_G G^T)^-1`` and ``A_tau# = M A_tau^T (A_tau M A_tau^T)^-1`` (eqs. 46-47).
    ``projector_G`` is ``I - G# G`` when it is known (constant G over a run).
    """
    nm = problem.nm
    M_G = problem.contacts.metric()
    if projector_G is None:
        projector_G = grasp_projector(problem.G, M_G)
    A_tau = problem.A()[6:]
    M = np.concatenate([M_G, np.ones(problem.n_active)])
    MAt = M[:, None] * A_tau.T
    if A_tau.shape[0]:
        Q_tau = np.eye(A_tau.shape[1]) - MAt @ psd_solve(A_tau @ MAt, A_tau)
    else:
        Q_tau = np.eye(nm)
    return projector_G @ Q_tau[:nm]


def grasp_projector(G: Array, M_G: Array) -> Array:
    """``I - G# G`` with ``G# = M_G G^T (G M_G G^T)^-1`` (eq. 46): projects onto ``G dc = 0``."""
    MGt = M_G[:, None] * G.T
    return np.eye(G.shape[1]) - MGt @ psd_solve(G @ MGt, G)


_GRASP_PROJECTORS: dict[tuple[bytes, bytes], Array] = {}


def cached_grasp_projector(G: Array, M_G: Array) -> Array:
    """:func:`grasp_projector`, computed once per distinct (G, M_G) (a few are kept)."""
    key = (G.tobytes(), M_G.tobytes())
    out = _GRASP_PROJECTORS.get(key)
    if out is None:
        if len(_GRASP_PROJECTORS) >= 8:
            _GRASP_PROJECTORS.pop(next(iter(_GRASP_PROJECTORS)))
        out = _GRASP_PROJECTORS[key] = grasp_projector(G, M_G)
    return out
