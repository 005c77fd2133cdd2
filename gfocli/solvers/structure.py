"""The structure of a grasp problem for the compiled kernels (:mod:`.kernels`): what depends only on the
contacts, the active torque constraints and the sparsity pattern of J (Pauli index maps, the clusters of
contacts that share an active torque-limited joint, the offsets of their blocks), built once and packed
in the layout of :mod:`.kernels.layout`. :class:`~.workspace.Workspace` keeps it from step to step.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from ..model.problem import GraspProblem
from .kernels.layout import FLOAT_FIELDS, INT_FIELDS, Layout, pack, unpack

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]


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
    outside_flat: IntArray  # flat indices into J of entries that must be zero for this cluster layout
    outside: IntArray  # the same entries as runs [a, b) of J.ravel(): (a0, b0, a1, b1, ...)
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
        """The structure as one int64 and one float64 array (:func:`.kernels.layout.pack`)."""
        return pack({name: getattr(self, name) for name in (*INT_FIELDS, *FLOAT_FIELDS)})

    @cached_property
    def layout(self) -> Layout:
        """The structure as the kernels see it (views of :attr:`packed`)."""
        return unpack(*self.packed)

    def applies_to(self, problem: GraspProblem) -> bool:
        """Whether ``problem`` has this structure: same active set, limits, weights, and J zero where the
        cluster layout needs it (checked every step: one gather over J)."""
        if not (np.array_equal(problem.active, self.active) and np.array_equal(problem.tau_L, self.tau_L)
                and np.array_equal(problem.tau_H, self.tau_H)):
            return False
        if _weights_key(problem) != self.key_weights:
            return False
        return not (self.outside_flat.size and np.any(problem.J.ravel()[self.outside_flat]))

    @classmethod
    def build(cls, problem: GraspProblem) -> Structure:
        """The structure of ``problem``, in array operations (a cold solve builds one: no loop over
        contacts or constraints in Python)."""
        cs = problem.contacts
        n, nm, N = cs.n, cs.nm, problem.N
        J = problem.J
        pidx = np.where(cs.pauli_scale != 0, cs.pauli_index, -1).astype(np.int64)
        pscale = np.ascontiguousarray(cs.pauli_scale, dtype=float)
        w = problem.weights
        w_pf = np.ascontiguousarray(np.broadcast_to(np.asarray(w.w_pf, dtype=float), (n,)))
        w_b = np.ascontiguousarray(np.broadcast_to(np.asarray(w.w_bF, dtype=float), (n,)) * cs.mu)
        active = np.flatnonzero(problem.active)
        n_act = active.size
        act_joint = np.where(active < N, active, active - N).astype(np.int64)
        act_sign = np.where(active < N, 1.0, -1.0)
        w_pt = np.ascontiguousarray(np.broadcast_to(np.asarray(w.w_pt, dtype=float), (2 * N,))[active])
        w_bT = np.broadcast_to(np.asarray(w.w_bT, dtype=float), (N,))
        wr = np.ascontiguousarray(w_bT[act_joint] * problem.tau_range[act_joint])

        # which contacts each joint moves (n, N), and each active constraint (n, n_act)
        starts = cs.offsets[:-1]
        row_contact = np.repeat(np.arange(n), cs.m)
        contact_moved = np.logical_or.reduceat(J != 0, starts, axis=0)
        con_moved = contact_moved[:, act_joint]
        # clusters: contacts joined by an active constraint whose joint moves both, numbered by their
        # first contact (the connected components of the contact graph, by repeated squaring of its
        # reachability)
        reach = (con_moved.astype(np.float64) @ con_moved.T.astype(np.float64)) > 0.0
        reach |= np.eye(n, dtype=bool)
        for _ in range(max(int(n - 1).bit_length(), 0)):
            nxt = (reach.astype(np.float64) @ reach.astype(np.float64)) > 0.0
            if np.array_equal(nxt, reach):
                break
            reach = nxt
        first = np.argmax(reach, axis=1)  # the smallest contact of each contact's cluster
        _, ct_cluster = np.unique(first, return_inverse=True)
        ct_cluster = ct_cluster.astype(np.int64).reshape(n)
        nc = int(ct_cluster.max()) + 1 if n else 0
        # a constraint's cluster: that of the first contact it moves (-1: it moves none)
        has = con_moved.any(axis=0)
        con_cluster = np.where(has, ct_cluster[np.argmax(con_moved, axis=0)], -1).astype(np.int64)
        # the rows of c by cluster, each cluster's contacts in order; the constraints likewise
        row_cluster = ct_cluster[row_contact]
        cl_rows = np.argsort(row_cluster, kind="stable").astype(np.int64)
        m_C = np.bincount(row_cluster, minlength=nc).astype(np.int64)
        cl_ptr = np.concatenate([[0], np.cumsum(m_C)]).astype(np.int64)
        grouped = np.flatnonzero(con_cluster >= 0)
        cl_cons = grouped[np.argsort(con_cluster[grouped], kind="stable")].astype(np.int64)
        a_C = np.bincount(con_cluster[grouped], minlength=nc).astype(np.int64)
        con_ptr = np.concatenate([[0], np.cumsum(a_C)]).astype(np.int64)
        kb_ptr = np.concatenate([[0], np.cumsum(m_C * a_C)]).astype(np.int64)
        hb_ptr = np.concatenate([[0], np.cumsum(m_C * m_C)]).astype(np.int64)
        # each contact's Pauli slots in its cluster's rows
        position = np.empty(nm, dtype=np.int64)
        position[cl_rows] = np.arange(nm)
        local_start = position[starts] - cl_ptr[ct_cluster] - starts  # + the slot's index in c
        ct_local = np.where(pidx >= 0, local_start[:, None] + pidx, -1).astype(np.int64)
        # J entries outside the pattern must stay zero: for an active column, outside its constraint's
        # cluster rows; for every column, outside the contacts it moves now
        in_cluster = (row_cluster[:, None] == con_cluster[None, :]).astype(np.float64)  # (nm, n_act)
        to_joint = np.zeros((n_act, N))
        to_joint[np.arange(n_act), act_joint] = 1.0
        inside = (in_cluster @ to_joint) > 0.0
        inside |= contact_moved[row_contact]
        outside_flat = np.flatnonzero(~inside).astype(np.int64)
        # the same entries as runs [a, b) of the row-major J: a kernel checks them in order, reading J once
        # and a few dozen bounds (not an index per entry)
        flat = np.concatenate([[False], (~inside).ravel(), [False]])
        edges = np.flatnonzero(flat[1:] != flat[:-1])
        outside = edges.astype(np.int64)  # [a0, b0, a1, b1, ...]
        jcol = inside.T  # (N, nm)
        jcol_ptr = np.concatenate([[0], np.cumsum(jcol.sum(axis=1))]).astype(np.int64)
        jcol_rows = np.nonzero(jcol)[1].astype(np.int64)
        return cls(
            pidx=pidx, pscale=pscale, w_pf=w_pf, w_b=w_b, act_joint=act_joint, act_sign=act_sign,
            w_pt=w_pt, wr=wr, inv_metric=1.0 / cs.metric(), cl_ptr=cl_ptr, cl_rows=cl_rows,
            con_ptr=con_ptr, cl_cons=cl_cons, kb_ptr=kb_ptr, hb_ptr=hb_ptr, ct_cluster=ct_cluster,
            ct_local=ct_local, outside_flat=outside_flat, outside=outside, jcol_ptr=jcol_ptr, jcol_rows=jcol_rows,
            active=problem.active.copy(), tau_L=problem.tau_L.copy(),
            tau_H=problem.tau_H.copy(), key_weights=_weights_key(problem),
        )


def _weights_key(problem: GraspProblem) -> tuple[bytes, ...]:
    w = problem.weights
    return (
        *(np.asarray(getattr(w, k), dtype=float).tobytes() for k in ("w_pf", "w_pt", "w_bF", "w_bT")),
        problem.contacts.mu.tobytes(), problem.contacts.mu_t.tobytes(), problem.contacts.pauli_index.tobytes(),
    )
