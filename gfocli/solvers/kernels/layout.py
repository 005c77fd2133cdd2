"""The packed structure of a step, written down once: what Python packs and what the kernels unpack.

A numba call costs about 0.2 us per argument to dispatch, so at the Python boundary the structure of a
problem travels as two arrays, ``ints`` (int64) and ``floats`` (float64). ``ints`` begins with a table
of offsets, so that :func:`pack` (Python) and :func:`unpack` (compiled) share one description, the
field lists below, and nothing recomputes where a field starts:

    ints = [n | start of each int field, end | start of each float field, end | the int fields ...]
    floats = [the float fields ...]

Inside the kernels the structure is one :class:`Layout` named tuple of named tuples by concept:
``lay.cones`` (:class:`Cones`), ``lay.limits`` (:class:`Limits`, the active torque constraints),
``lay.clusters`` (:class:`Clusters`), ``lay.pattern`` (:class:`Pattern`) and ``lay.inv_metric``.

Fields (``n`` contacts, ``n_act`` active torque constraints, ``nc`` clusters, ``nm`` entries of c, ``N``
joints):

- contacts: ``pidx (n, 4)``: index in c of each Pauli coordinate ``(z, u1, u2, u3)`` (-1: unused, the
  fourth of a PCWF contact), ``pscale (n, 4)``: ``p = pscale * c[pidx]`` (eqs. 7-8); ``w_pf (n,)``,
  ``w_b = w_bF mu (n,)``.
- active torque constraints (eqs. 9-10): ``act_joint``, ``act_sign`` (+1 lower, -1 upper limit), so
  that the residual is ``t_k = sign_k (J^T c + tau_e)_j - sign_k tau_lim = (K^T c + r0)_k``; ``w_pt``,
  ``wr = w_bT tau_r``.
- clusters: contacts that share an active torque-limited joint (a finger, or a hand when joints are
  shared). The Hessian of Phi in c is block diagonal by cluster. Cluster C owns the rows
  ``cl_rows[cl_ptr[C]:cl_ptr[C+1]]`` of c and the active constraints ``cl_cons[con_ptr[C]:con_ptr[C+1]]``;
  its block ``K_C`` is stored row-major at ``kblk[kb_ptr[C]:]``, its Hessian block at ``hbuf[hb_ptr[C]:]``.
  ``ct_cluster[i]`` and ``ct_local[i, slot]`` place contact i's Pauli slots in its cluster's rows.
  Active constraints that no contact moves (their J column is zero) belong to no cluster.
- the flow's metric: ``inv_metric (nm,)`` (``M_G^-1``).
- what the structure was built for, checked at every step: J's column pattern (``jcol_ptr (N + 1,)``,
  ``jcol_rows``), the active mask ``active (2N,)`` (0/1), the limits ``tau_L``, ``tau_H (N,)``, and the
  runs ``[a0, b0, a1, b1, ...]`` of ``J.ravel()`` that must be zero for this cluster layout (``outside``).

A warm step's settings and cached pseudo-inverse travel in one float array too (:func:`warm_config`,
:func:`split_warm_config`), and a sequence's history in one state array (:data:`STATE_HEAD`).
"""

from __future__ import annotations

from collections import namedtuple
from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray

from .jit import inline, kernel

INT_FIELDS = ("pidx", "act_joint", "cl_ptr", "cl_rows", "con_ptr", "cl_cons", "kb_ptr", "hb_ptr", "ct_cluster",
              "ct_local", "jcol_ptr", "jcol_rows", "active", "outside")
FLOAT_FIELDS = ("pscale", "w_pf", "w_b", "act_sign", "w_pt", "wr", "inv_metric", "tau_L", "tau_H")
#: where the offset tables start in ``ints`` (``ints[0]`` is n)
INT_OFFSETS = 1
FLOAT_OFFSETS = INT_OFFSETS + len(INT_FIELDS) + 1
HEAD = FLOAT_OFFSETS + len(FLOAT_FIELDS) + 1

#: the structure inside the kernels, by concept (small tuples: numba passes a tuple as its members, so a
#: helper gets only what it uses)
Cones = namedtuple("Cones", ("pidx", "pscale", "w_pf", "w_b"))
Limits = namedtuple("Limits", ("act_joint", "act_sign", "w_pt", "wr"))
Clusters = namedtuple("Clusters", ("cl_ptr", "cl_rows", "con_ptr", "cl_cons", "kb_ptr", "hb_ptr", "ct_cluster",
                                   "ct_local"))
Pattern = namedtuple("Pattern", ("jcol_ptr", "jcol_rows", "active", "tau_L", "tau_H", "outside"))
Layout = namedtuple("Layout", ("cones", "limits", "clusters", "pattern", "inv_metric"))


def pack(fields: Mapping[str, NDArray[np.generic]]) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """``(ints, floats)`` of the fields named in :data:`INT_FIELDS` and :data:`FLOAT_FIELDS` (any shapes:
    they are stored flat; :func:`unpack` restores the ``(n, 4)`` ones)."""
    n = int(np.shape(fields["pidx"])[0])
    int_parts = [np.ravel(fields[k]).astype(np.int64) for k in INT_FIELDS]
    float_parts = [np.ravel(fields[k]).astype(np.float64) for k in FLOAT_FIELDS]
    int_starts = HEAD + np.concatenate([[0], np.cumsum([p.size for p in int_parts])])
    float_starts = np.concatenate([[0], np.cumsum([p.size for p in float_parts])])
    ints = np.concatenate([[n], int_starts, float_starts, *int_parts]).astype(np.int64)
    floats = np.concatenate(float_parts).astype(np.float64)
    return ints, floats


@inline
def _ints(ints, k):
    return ints[ints[INT_OFFSETS + k]:ints[INT_OFFSETS + k + 1]]


@inline
def _floats(ints, floats, k):
    return floats[ints[FLOAT_OFFSETS + k]:ints[FLOAT_OFFSETS + k + 1]]


@kernel
def unpack(ints, floats):
    """The :class:`Layout` of packed ``ints`` / ``floats`` (views, no copy)."""
    n = ints[0]
    return Layout(
        Cones(_ints(ints, 0).reshape((n, 4)), _floats(ints, floats, 0).reshape((n, 4)), _floats(ints, floats, 1),
              _floats(ints, floats, 2)),
        Limits(_ints(ints, 1), _floats(ints, floats, 3), _floats(ints, floats, 4), _floats(ints, floats, 5)),
        Clusters(_ints(ints, 2), _ints(ints, 3), _ints(ints, 4), _ints(ints, 5), _ints(ints, 6), _ints(ints, 7),
                 _ints(ints, 8), _ints(ints, 9).reshape((n, 4))),
        Pattern(_ints(ints, 10), _ints(ints, 11), _ints(ints, 12), _floats(ints, floats, 7), _floats(ints, floats, 8),
                _ints(ints, 13)),
        _floats(ints, floats, 6),
    )


@kernel
def float_count(ints):
    """The length of the ``floats`` that go with ``ints``."""
    return ints[FLOAT_OFFSETS + len(FLOAT_FIELDS)]


# ---------------------------------------------------------------------------------------- the options
#: entries of a kernel's options array (:func:`options`)
OPT_METHOD = 0  # 0 Newton, 1 the paper's flow
OPT_TOL = 1
OPT_ROUNDING_TOL = 2
OPT_MAX_ITER = 3
OPT_DIKIN = 4  # the flow's step: 1 Dikin (eq. 25), 0 Euler (eq. 24)
OPT_PAPER_NORMALISER = 5  # Dikin's normaliser: 1 the paper's ||X||_P, 0 the step's own P-norm
OPT_CHECK_EVERY = 6  # the flow's iterations between KKT checks
OPT_FINISH = 7  # the flow: 1 Newton finishes a step the flow stopped short of the optimum, 0 not
N_OPTS = 8


def options(flow: bool, tol: float, rounding_tol: float, max_iter: int, dikin: bool, paper_normaliser: bool,
            check_every: int, finish: bool = True) -> NDArray[np.float64]:
    """The options array the kernels read (read-only)."""
    opts = np.zeros(N_OPTS)
    opts[OPT_METHOD] = float(flow)
    opts[OPT_TOL] = tol
    opts[OPT_ROUNDING_TOL] = rounding_tol
    opts[OPT_MAX_ITER] = max_iter
    opts[OPT_DIKIN] = float(dikin)
    opts[OPT_PAPER_NORMALISER] = float(paper_normaliser)
    opts[OPT_CHECK_EVERY] = check_every
    opts[OPT_FINISH] = float(finish)
    opts.setflags(write=False)
    return opts


# ------------------------------------------------------------------------------------ a warm step's config
#: where the predictor flag sits in a warm step's config, and where the structure's floats start
CFG_PREDICTOR = N_OPTS
CFG_HEAD = N_OPTS + 1


def warm_config(opts: NDArray[np.float64], predictor: bool, floats: NDArray[np.float64],
                G0: NDArray[np.float64], G0_pinv: NDArray[np.float64]) -> NDArray[np.float64]:
    """A warm step's settings, structure floats and cached pseudo-inverse in one array:
    ``[opts (N_OPTS) | predictor | floats | G0 (6 nm) | G0^+ (nm 6)]`` (:func:`split_warm_config`)."""
    return np.concatenate([opts, [float(predictor)], floats, G0.ravel(), G0_pinv.ravel()])


@kernel
def split_warm_config(config, ints, nm):
    """``(opts, predictor, floats, G0, G0^+)`` of a :func:`warm_config` array (views)."""
    nf = float_count(ints)
    o = CFG_HEAD + nf
    return (config[:N_OPTS], config[CFG_PREDICTOR] != 0.0, config[CFG_HEAD:o], config[o:o + 6 * nm].reshape((6, nm)),
            config[o + 6 * nm:o + 12 * nm].reshape((nm, 6)))


# ----------------------------------------------------------------------------------- a sequence's state
#: a sequence's state: ``[nu (6) | h | c_{j-1} (nm) | c_{j-2} (nm)]``, ``h`` (0, 1, 2) past optima
STATE_HISTORY = 6
STATE_HEAD = 7
