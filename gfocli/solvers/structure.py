"""The packed structure of a grasp problem for the compiled kernels (:mod:`.kernels`), and what is reused
from step to step.

A :class:`Structure` holds what depends only on the contacts, the active torque constraints and the
sparsity pattern of J: Pauli index maps, the clusters of contacts that share an active torque-limited
joint, the offsets of their blocks. A :class:`Workspace` keeps the last structure, the pseudo-inverse of
the last G and the last balance multiplier, and builds a new structure only when the problem's structure
changes (the case studies keep it for the whole run). Per step only J, tau_e, G and h_e are passed on.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple, TypeVar

import numpy as np
from numpy.typing import NDArray

from ..model.problem import GraspProblem
from .kernels import STATE_HEAD

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]
S = TypeVar("S")


@dataclass(frozen=True, eq=False)
class Structure:
    """Index maps and cluster layout of one problem structure (documented in :mod:`.kernels`)."""

    pidx: IntArray  # (n, 4), -1 where a Pauli slot is unused
    pscale: Array  # (n, 4)
    w_pf: Array  # (n,)
    w_b: Array  # (n,) w_bF mu
    act_joint: IntArray  # (n_act,)
    act_sign: Array  # (n_act,) +1 lower, -1 upper
    w_pt: Array  # (n_act,)
    wr: Array  # (n_act,) w_bT tau_r
    inv_metric: Array  # (nm,) M_G^-1 (the flow's metric)
    cl_ptr: IntArray
    cl_rows: IntArray
    con_ptr: IntArray
    cl_cons: IntArray
    kb_ptr: IntArray
    hb_ptr: IntArray
    ct_cluster: IntArray
    ct_local: IntArray  # (n, 4)
    outside: IntArray  # flat indices into J of entries that must be zero for this cluster layout
    outside_runs: IntArray  # the same entries as runs [a, b) of J.ravel(): (a0, b0, a1, b1, ...)
    jcol_ptr: IntArray  # (N + 1,) J's column pattern: rows jcol_rows[jcol_ptr[j]:jcol_ptr[j+1]] of column j
    jcol_rows: IntArray
    # what the structure was built from, to tell when it no longer applies
    active: NDArray[np.bool_]
    tau_L: Array
    tau_H: Array
    key_weights: tuple[bytes, ...]

    @property
    def n_clusters(self) -> int:
        return int(self.cl_ptr.size - 1)

    @property
    def largest_cluster(self) -> int:
        return int(np.max(np.diff(self.cl_ptr), initial=0))

    @cached_property
    def packed(self) -> tuple[IntArray, Array]:
        """The structure as one int64 and one float64 array, in the layout of :func:`kernels.unpack`."""
        n, n_act, nc, nm = self.pidx.shape[0], self.act_joint.size, self.n_clusters, self.inv_metric.size
        ints = np.concatenate([
            np.array([n, n_act, nc, nm], dtype=np.int64), self.pidx.ravel(), self.act_joint, self.cl_ptr,
            self.cl_rows, self.con_ptr, self.cl_cons, self.kb_ptr, self.hb_ptr, self.ct_cluster,
            self.ct_local.ravel(), [self.jcol_ptr.size - 1], self.jcol_ptr, self.jcol_rows,
            self.active.astype(np.int64),
        ]).astype(np.int64)
        floats = np.concatenate([
            self.pscale.ravel(), self.w_pf, self.w_b, self.act_sign, self.w_pt, self.wr, self.inv_metric,
            self.tau_L, self.tau_H,
        ]).astype(np.float64)
        return ints, floats

    def kernel_args(self) -> tuple:
        """The structure arguments of the kernels, in their order."""
        return (
            self.pidx, self.pscale, self.w_pf, self.w_b, self.act_joint, self.act_sign, self.w_pt, self.wr,
            self.cl_ptr, self.cl_rows, self.con_ptr, self.cl_cons, self.kb_ptr, self.hb_ptr,
            self.ct_cluster, self.ct_local,
        )

    def applies_to(self, problem: GraspProblem) -> bool:
        """Whether ``problem`` has this structure: same active set, limits, weights, and J zero where the
        cluster layout needs it (checked every step: one gather over J)."""
        if not (np.array_equal(problem.active, self.active) and np.array_equal(problem.tau_L, self.tau_L)
                and np.array_equal(problem.tau_H, self.tau_H)):
            return False
        if _weights_key(problem) != self.key_weights:
            return False
        return not (self.outside.size and np.any(problem.J.ravel()[self.outside]))

    @classmethod
    def build(cls, problem: GraspProblem) -> Structure:
        cs = problem.contacts
        n, nm, N = cs.n, cs.nm, problem.N
        pidx = np.where(cs.pauli_scale != 0, cs.pauli_index, -1).astype(np.int64)
        pscale = np.ascontiguousarray(cs.pauli_scale, dtype=float)
        w = problem.weights
        w_pf = np.ascontiguousarray(np.broadcast_to(np.asarray(w.w_pf, dtype=float), (n,)))
        w_b = np.ascontiguousarray(np.broadcast_to(np.asarray(w.w_bF, dtype=float), (n,)) * cs.mu)
        active = np.flatnonzero(problem.active)
        act_joint = np.where(active < N, active, active - N).astype(np.int64)
        act_sign = np.where(active < N, 1.0, -1.0)
        w_pt = np.ascontiguousarray(np.broadcast_to(np.asarray(w.w_pt, dtype=float), (2 * N,))[active])
        w_bT = np.broadcast_to(np.asarray(w.w_bT, dtype=float), (N,))
        wr = np.ascontiguousarray(w_bT[act_joint] * problem.tau_range[act_joint])

        # clusters: contacts joined by an active constraint whose joint moves both (union-find)
        row_contact = np.repeat(np.arange(n), cs.m)
        parent = np.arange(n)

        def find(i: int) -> int:
            while parent[i] != i:
                parent[i] = parent[parent[i]]
                i = int(parent[i])
            return i

        moved = problem.J[:, act_joint] != 0  # (nm, n_act)
        con_contacts = [np.unique(row_contact[moved[:, k]]) for k in range(active.size)]
        for members in con_contacts:
            for other in members[1:]:
                a, b = find(int(members[0])), find(int(other))
                if a != b:
                    parent[b] = a
        roots = np.array([find(i) for i in range(n)], dtype=np.int64)
        order = {r: k for k, r in enumerate(dict.fromkeys(roots.tolist()))}
        ct_cluster = np.array([order[r] for r in roots.tolist()], dtype=np.int64)
        nc = len(order)
        cluster_members = [np.flatnonzero(ct_cluster == C) for C in range(nc)]
        rows: list[IntArray] = []
        cons: list[IntArray] = []
        ct_local = np.full((n, 4), -1, dtype=np.int64)
        con_cluster = np.full(active.size, -1, dtype=np.int64)
        for k, cts in enumerate(con_contacts):
            if cts.size:
                con_cluster[k] = ct_cluster[cts[0]]
        for C in range(nc):
            local = 0
            r_C: list[int] = []
            for i in cluster_members[C]:
                o = int(cs.offsets[i])
                for s in range(4):
                    if pidx[i, s] >= 0:
                        ct_local[i, s] = local + int(pidx[i, s]) - o
                r_C.extend(range(o, o + int(cs.m[i])))
                local += int(cs.m[i])
            rows.append(np.array(r_C, dtype=np.int64))
            cons.append(np.flatnonzero(con_cluster == C).astype(np.int64))
        m_C = np.array([r.size for r in rows], dtype=np.int64)
        a_C = np.array([k.size for k in cons], dtype=np.int64)
        cl_ptr = np.concatenate([[0], np.cumsum(m_C)]).astype(np.int64)
        con_ptr = np.concatenate([[0], np.cumsum(a_C)]).astype(np.int64)
        kb_ptr = np.concatenate([[0], np.cumsum(m_C * a_C)]).astype(np.int64)
        hb_ptr = np.concatenate([[0], np.cumsum(m_C * m_C)]).astype(np.int64)
        cl_rows = np.concatenate(rows) if rows else np.zeros(0, dtype=np.int64)
        cl_cons = np.concatenate(cons) if cons else np.zeros(0, dtype=np.int64)
        # J entries outside the pattern must stay zero: for an active column, outside its constraint's
        # cluster rows; for every column, outside the contacts it moves now
        inside = np.zeros((nm, N), dtype=bool)
        for C in range(nc):
            inside[np.ix_(rows[C], act_joint[cons[C]])] = True
        contact_moved = np.zeros((n, N), dtype=bool)
        np.logical_or.at(contact_moved, row_contact, problem.J != 0)
        inside |= contact_moved[row_contact]
        r_out, j_out = np.nonzero(~inside)
        outside = (r_out * N + j_out).astype(np.int64)
        # the same entries as runs [a, b) of the row-major J: a kernel checks them in order, reading J once
        # and a few dozen bounds (not an index per entry)
        flat = np.concatenate([[False], (~inside).ravel(), [False]])
        edges = np.flatnonzero(flat[1:] != flat[:-1])
        outside_runs = edges.astype(np.int64)  # [a0, b0, a1, b1, ...]
        jcol = inside.T  # (N, nm)
        jcol_ptr = np.concatenate([[0], np.cumsum(jcol.sum(axis=1))]).astype(np.int64)
        jcol_rows = np.nonzero(jcol)[1].astype(np.int64)
        return cls(
            pidx=pidx, pscale=pscale, w_pf=w_pf, w_b=w_b, act_joint=act_joint, act_sign=act_sign,
            w_pt=w_pt, wr=wr, inv_metric=1.0 / cs.metric(), cl_ptr=cl_ptr, cl_rows=cl_rows,
            con_ptr=con_ptr, cl_cons=cl_cons, kb_ptr=kb_ptr, hb_ptr=hb_ptr, ct_cluster=ct_cluster,
            ct_local=ct_local, outside=outside, outside_runs=outside_runs, jcol_ptr=jcol_ptr, jcol_rows=jcol_rows,
            active=problem.active.copy(), tau_L=problem.tau_L.copy(),
            tau_H=problem.tau_H.copy(), key_weights=_weights_key(problem),
        )


def _weights_key(problem: GraspProblem) -> tuple[bytes, ...]:
    w = problem.weights
    return (
        *(np.asarray(getattr(w, k), dtype=float).tobytes() for k in ("w_pf", "w_pt", "w_bF", "w_bT")),
        problem.contacts.mu.tobytes(), problem.contacts.mu_t.tobytes(), problem.contacts.pauli_index.tobytes(),
    )


class WarmArrays(NamedTuple):
    """The per-structure arguments of :func:`kernels.warm_step`, and what a warm step's result reports."""

    cfg: Array
    ints_all: IntArray
    label: str
    n_active: int


class Workspace:
    """What one sequence of solves reuses: the structure, ``G^+`` of the last G, the last multiplier.

    Attributes:
        nu: the balance multiplier of the last optimum (``grad Phi = G^T nu`` there), the Newton
            solver's warm start; reset when the structure changes.
        rebuilds: how many structures were built (1 for a run whose structure never changes).
    """

    def __init__(self) -> None:
        self.structure: Structure | None = None
        #: the multiplier and the last optima in one array, as :func:`kernels.warm_step` reads and updates
        #: it: ``[nu (6) | h | the last h optima, newest first]``
        self.state = np.zeros(STATE_HEAD)
        self.rebuilds = 0
        self._warm: tuple[object, object, object, WarmArrays] | None = None
        self._pinv_pair: tuple[Array, Array] | None = None  # (G0, G0^+) of the cached pseudo-inverse
        self._checked: GraspProblem | None = None
        self._contacts: object = None
        self._weights: object = None

    @property
    def nu(self) -> Array:
        """The balance multiplier of the last optimum (6,) (a view: set it with ``ws.nu = value``)."""
        return self.state[:6]

    @nu.setter
    def nu(self, value: Array) -> None:
        self.state[:6] = value

    # -- the warm-start history ----------------------------------------------------------------------
    @property
    def has_history(self) -> bool:
        return bool(self.state[6] > 0)

    def history(self) -> list[Array]:
        """The last optima (at most 2), oldest first (copies)."""
        h = int(self.state[6])
        nm = (self.state.size - STATE_HEAD) // 2
        rows = [self.state[STATE_HEAD + i * nm : STATE_HEAD + (i + 1) * nm].copy() for i in range(h)]
        return rows[::-1]

    def push(self, c: Array) -> None:
        """Add an optimum to the history (the oldest of two is dropped)."""
        nm = c.size
        if self.state.size != STATE_HEAD + 2 * nm:  # first optimum, or other contacts: a new history
            state = np.zeros(STATE_HEAD + 2 * nm)
            state[:6] = self.state[:6]
            self.state = state
        s = self.state
        s[STATE_HEAD + nm :] = s[STATE_HEAD : STATE_HEAD + nm]
        s[STATE_HEAD : STATE_HEAD + nm] = c
        s[6] = min(int(s[6]) + 1, 2)

    def forget(self) -> None:
        """Drop the history and the multiplier (the next step starts from the initial point)."""
        self.state[:STATE_HEAD] = 0.0

    def ready(self, problem: GraspProblem, settings: S) -> WarmArrays | None:
        """The warm arrays of the common step, when they serve ``problem`` and ``settings`` as they are:
        the same contacts and weights objects as the structure's (:meth:`serves`), and the settings,
        structure and pseudo-inverse they were built for. Identity checks only (this is on the path of
        every step); None otherwise (:meth:`warm_arrays` then builds them)."""
        w = self._warm
        if (w is not None and w[0] is settings and w[1] is self.structure and w[2] is self._pinv_pair
                and problem.contacts is self._contacts and problem.weights is self._weights):
            return w[3]
        return None

    def warm_arrays(self, settings: S, options: Callable[[S], tuple[Array, bool, str]]) -> WarmArrays | None:
        """Build what :func:`kernels.warm_step` needs besides the step (``cfg``, ``ints_all``), and what the
        result says (the solver's label, the number of active constraints), for the last structure, these
        settings and the cached pseudo-inverse (``options(settings)``: the kernel options, the predictor
        flag, the label); kept for :meth:`ready`. None before the first structure or pseudo-inverse."""
        st, pair = self.structure, self._pinv_pair
        if st is None or pair is None:
            return None
        opts, predictor, label = options(settings)
        ints, floats = st.packed
        cfg = np.concatenate([opts, [float(predictor), float(floats.size)], floats, pair[0].ravel(),
                              pair[1].ravel()])
        ints_all = np.concatenate([[ints.size], ints, st.outside_runs]).astype(np.int64)
        arrays = WarmArrays(cfg, ints_all, label, int(st.act_joint.size))
        self._warm = (settings, st, pair, arrays)
        return arrays

    def structure_for(self, problem: GraspProblem) -> Structure:
        """The structure of ``problem``: the last one when it still applies, else a new one."""
        if problem is self._checked:
            assert self.structure is not None
            return self.structure
        st = self.structure
        if st is None or st.pidx.shape[0] != problem.n or not self._same(st, problem):
            st = self.structure = Structure.build(problem)
            self.nu = np.zeros(6)
            self.rebuilds += 1
        self._contacts, self._weights = problem.contacts, problem.weights
        self._checked = problem
        return st

    def _same(self, st: Structure, problem: GraspProblem) -> bool:
        """``st.applies_to(problem)``, with the weights and contacts compared by identity first (the
        builder passes the same objects at every step)."""
        if problem.contacts is self._contacts and problem.weights is self._weights:
            if not (np.array_equal(problem.active, st.active) and np.array_equal(problem.tau_L, st.tau_L)
                    and np.array_equal(problem.tau_H, st.tau_H)):
                return False
            return not (st.outside.size and np.any(problem.J.ravel()[st.outside]))
        return st.applies_to(problem)

    def serves(self, problem: GraspProblem) -> bool:
        """Whether the last structure may be tried on ``problem`` without building or comparing: the same
        contacts and weights objects (a run passes the same ones at every step). What else it depends on
        (the active set, the limits, J's pattern) the kernel checks."""
        return problem.contacts is self._contacts and problem.weights is self._weights

    @property
    def pinv_pair(self) -> tuple[Array, Array] | None:
        """``(G0, G0^+)`` of the cached pseudo-inverse, None before the first."""
        return self._pinv_pair

    def pinv_of(self, G: Array) -> tuple[Array, Array]:
        """``(G0, G0^+)``: the G whose pseudo-inverse is cached, and that pseudo-inverse (for G)."""
        self.G_pinv(G)
        assert self._pinv_pair is not None
        return self._pinv_pair

    def refresh_pinv(self, G: Array) -> None:
        """Recompute the cached pseudo-inverse for G."""
        self._pinv_pair = None
        self.G_pinv(G)

    def G_pinv(self, G: Array) -> Array:
        """``G^+`` (nm, 6), recomputed only when G changes (constant on the case studies).

        G is rebuilt from the kinematics at every step and differs from the last one by rounding; a
        pseudo-inverse of a G within ``1e-9`` (relative) is as good: it only moves points onto the
        balance, whose residual is always computed with the step's own G (the error left is of the
        order of that relative difference times the residual, and Newton removes it).
        """
        pair = self._pinv_pair
        if pair is None or pair[0].shape != G.shape or not _close(pair[0], G):
            G0 = np.array(G, dtype=float)
            pair = self._pinv_pair = (G0, np.ascontiguousarray(np.linalg.pinv(G0)))
        return pair[1]


def _close(A: Array, B: Array, rtol: float = 1e-9) -> bool:
    return bool(np.max(np.abs(A - B)) <= rtol * max(float(np.max(np.abs(A))), 1e-300))
