"""The entry points Python calls: a whole step from its warm-start candidates (:func:`solve_newton`,
:func:`solve_flow`), a sequence's warm step from its own history (:func:`warm_step_newton`,
:func:`warm_step_flow`), and Newton, the flow and phase I alone; each takes the structure packed
(:mod:`.layout`), since numba's dispatch costs per argument.

Newton and the flow have entry points of their own, not one with the method as a run-time option: numba
compiles every branch of a function, so one entry point would compile the flow for a Newton run (15 s of
a first run's compile, measured). :func:`solve_packed` and :func:`warm_step` choose between them in
Python, by the method in their options."""

from __future__ import annotations

import math

import numpy as np

from .barrier import coords, fill_blocks, interior, lambda_min, residuals
from .codes import (
    CONVERGED,
    FINISHED,
    MAX_ITER,
    NO_CANDIDATE,
    NO_DESCENT,
    NUMERICAL,
    STALE_PINV,
    STRUCTURE_CHANGED,
)
from .flow import flow
from .jit import inline, kernel
from .layout import (
    OPT_CHECK_EVERY,
    OPT_DIKIN,
    OPT_FINISH,
    OPT_MAX_ITER,
    OPT_METHOD,
    OPT_PAPER_NORMALISER,
    OPT_ROUNDING_TOL,
    OPT_TOL,
    STATE_HEAD,
    STATE_HISTORY,
    split_warm_config,
    unpack,
)
from .linalg import rebalance
from .newton import newton
from .phase_one import phase_one


@kernel
def newton_packed(c, nu, G, h_e, J, tau_e, tau_L, tau_H, ints, floats, tol, rounding_tol, max_iter):
    """:func:`.newton.newton` on the packed structure."""
    return newton(c, nu, G, h_e, J, tau_e, tau_L, tau_H, unpack(ints, floats), tol, rounding_tol, max_iter)


@kernel
def flow_packed(c, G, h_e, G_pinv, J, tau_e, tau_L, tau_H, ints, floats, dikin, paper_normaliser, tol,
                rounding_tol, max_iter, check_every):
    """:func:`.flow.flow` on the packed structure."""
    return flow(c, G, h_e, G_pinv, J, tau_e, tau_L, tau_H, unpack(ints, floats), dikin, paper_normaliser, tol,
                rounding_tol, max_iter, check_every)


@kernel
def phase_one_packed(c, G, h_e, G_pinv, J, tau_e, tau_L, tau_H, ints, floats, s_cap, rtol, max_newton):
    """:func:`.phase_one.phase_one` on the packed structure."""
    return phase_one(c, G, h_e, G_pinv, J, tau_e, tau_L, tau_H, unpack(ints, floats), s_cap, rtol, max_newton)


@inline
def _structure_applies(pat, J, tau_L, tau_H, active):
    """Whether the packed structure is this step's: the same limits and active set, and J zero in the
    ``outside`` runs of ``J.ravel()``."""
    st_tau_L, st_tau_H, st_active, outside = pat.tau_L, pat.tau_H, pat.active, pat.outside
    for j in range(st_tau_L.size):
        if tau_L[j] != st_tau_L[j] or tau_H[j] != st_tau_H[j]:
            return False
    for k in range(st_active.size):
        if active[k] != (st_active[k] != 0):
            return False
    J_flat = J.ravel()
    for q in range(0, outside.size, 2):
        for e in range(outside[q], outside[q + 1]):
            if J_flat[e] != 0.0:
                return False
    return True


@inline
def _pinv_serves(G, G0):
    """Whether the pseudo-inverse of ``G0`` serves ``G`` (within 1e-9 relative)."""
    g_max = 0.0
    g_diff = 0.0
    for r in range(6):
        for j in range(G.shape[1]):
            g_max = max(g_max, abs(G0[r, j]))
            g_diff = max(g_diff, abs(G0[r, j] - G[r, j]))
    return g_diff <= 1e-9 * g_max


@kernel
def _start(cands, G, h_e, G_pinv, G0, J, tau_e, tau_L, tau_H, active, lay, out, kblk, r0, t, p):
    """What a step from warm-start candidates does before its optimiser: check that the structure still
    applies (else :data:`STRUCTURE_CHANGED`) and that ``G_pinv``, the pseudo-inverse of ``G0``, serves
    this G (else :data:`STALE_PINV`); then the first candidate that, moved onto the balance, is strictly
    feasible goes to ``out[:nm]``. Returns its index, or such a code (< 0)."""
    if not _structure_applies(lay.pattern, J, tau_L, tau_H, active):
        return STRUCTURE_CHANGED
    if not _pinv_serves(G, G0):
        return STALE_PINV
    c_out = out[:cands.shape[1]]
    fill_blocks(J, tau_e, tau_L, tau_H, lay.limits, lay.clusters, kblk, r0)
    for k in range(cands.shape[0]):
        ok = True
        for j in range(cands.shape[1]):
            c_out[j] = cands[k, j]
            if not math.isfinite(c_out[j]):
                ok = False
        if not ok:
            continue
        rebalance(c_out, G, G_pinv, h_e)
        coords(c_out, lay.cones, p)
        residuals(c_out, r0, kblk, lay.clusters, t)
        if interior(p, t):
            return k
    return NO_CANDIDATE


@inline
def _buffers(lay):
    """The work arrays of :func:`_start` and :func:`_finish`: ``(kblk, r0, t, p)``, one allocation."""
    n, n_act = lay.cones.pidx.shape[0], lay.limits.act_joint.size
    nk = max(lay.clusters.kb_ptr[-1], 1)
    buf = np.empty(nk + 2 * n_act + 4 * n)
    return buf[:nk], buf[nk:nk + n_act], buf[nk + n_act:nk + 2 * n_act], buf[nk + 2 * n_act:].reshape((n, 4))


@kernel
def _finish(J, tau_e, tau_L, tau_H, lay, out, kblk, r0, t, p):
    """After the optimiser: the torques ``tau = J^T c + tau_e`` (eq. 4) and the 2N residuals (eq. 10)
    into ``out``; returns ``lambda_min(P)`` at ``c = out[:nm]``."""
    N = tau_e.size
    nm_ = out.size - 3 * N
    c_out = out[:nm_]
    torques(c_out, J, tau_e, tau_L, tau_H, lay.pattern, out[nm_:nm_ + N], out[nm_ + N:])
    coords(c_out, lay.cones, p)
    residuals(c_out, r0, kblk, lay.clusters, t)
    return lambda_min(p, t)


@kernel
def solve_newton(opts, cands, nu, G, h_e, G_pinv, G0, J, tau_e, tau_L, tau_H, active, ints, floats, out):
    """One step from its warm-start candidates, in one call: the first candidate that, moved onto the
    balance, is strictly feasible starts Newton; then the torques ``tau = J^T c + tau_e`` (eq. 4, over
    J's column pattern) and all 2N residuals (eq. 10).

    First it checks that the structure still applies (else :data:`STRUCTURE_CHANGED`) and that
    ``G_pinv``, the pseudo-inverse of ``G0``, serves this G (else :data:`STALE_PINV`).
    ``out = [c (nm), tau (N), tau_R (2N)]``, filled when a candidate was used. ``opts[OPT_METHOD]`` is
    not read: Newton and the flow are separate entry points (:func:`solve_flow`), so that a run compiles
    only the optimiser it uses.

    Returns (the index of the candidate used, or a code < 0: :data:`NO_CANDIDATE` when none is strictly
    feasible, status, iterations, Phi, kkt, lambda_min).
    """
    lay = unpack(ints, floats)
    kblk, r0, t, p = _buffers(lay)
    used = _start(cands, G, h_e, G_pinv, G0, J, tau_e, tau_L, tau_H, active, lay, out, kblk, r0, t, p)
    if used < 0:
        return used, NUMERICAL, 0, np.nan, np.inf, np.nan
    status, iters, phi, kkt = newton(out[:cands.shape[1]], nu, G, h_e, J, tau_e, tau_L, tau_H, lay, opts[OPT_TOL],
                                     opts[OPT_ROUNDING_TOL], int(opts[OPT_MAX_ITER]))
    return used, status, iters, phi, kkt, _finish(J, tau_e, tau_L, tau_H, lay, out, kblk, r0, t, p)


@kernel
def solve_flow(opts, cands, nu, G, h_e, G_pinv, G0, J, tau_e, tau_L, tau_H, active, ints, floats, out):
    """:func:`solve_newton` with the paper's flow as the optimiser (``opts``: its step rule, normaliser and
    KKT checks); a flow that stops short of the optimum is finished by Newton (``opts[OPT_FINISH]``),
    to Newton's own tolerance (the flow's is looser), from its strictly feasible point."""
    lay = unpack(ints, floats)
    kblk, r0, t, p = _buffers(lay)
    used = _start(cands, G, h_e, G_pinv, G0, J, tau_e, tau_L, tau_H, active, lay, out, kblk, r0, t, p)
    if used < 0:
        return used, NUMERICAL, 0, np.nan, np.inf, np.nan
    c_out = out[:cands.shape[1]]
    tol, rounding_tol, max_iter = opts[OPT_TOL], opts[OPT_ROUNDING_TOL], int(opts[OPT_MAX_ITER])
    status, iters, phi, kkt = flow(c_out, G, h_e, G_pinv, J, tau_e, tau_L, tau_H, lay, opts[OPT_DIKIN] != 0.0,
                                   opts[OPT_PAPER_NORMALISER] != 0.0, tol, rounding_tol, max_iter,
                                   int(opts[OPT_CHECK_EVERY]))
    if (status == MAX_ITER or status == NO_DESCENT) and opts[OPT_FINISH] != 0.0 and math.isfinite(phi):
        # the flow's point is strictly feasible (it never leaves P > 0)
        status, more, phi, kkt = newton(c_out, nu, G, h_e, J, tau_e, tau_L, tau_H, lay, min(tol, 1e-10),
                                        rounding_tol, max_iter)
        iters += more
        if status == CONVERGED:
            status = FINISHED
    return used, status, iters, phi, kkt, _finish(J, tau_e, tau_L, tau_H, lay, out, kblk, r0, t, p)


def solve_packed(opts, cands, nu, G, h_e, G_pinv, G0, J, tau_e, tau_L, tau_H, active, ints, floats, out):
    """:func:`solve_newton` (``opts[OPT_METHOD]`` 0) or :func:`solve_flow` (1), chosen in Python: one
    compiled entry point per optimiser."""
    step = solve_flow if opts[OPT_METHOD] != 0.0 else solve_newton
    return step(opts, cands, nu, G, h_e, G_pinv, G0, J, tau_e, tau_L, tau_H, active, ints, floats, out)


@kernel
def torques(c, J, tau_e, tau_L, tau_H, pat, tau_out, tauR_out):
    """``tau = J^T c + tau_e`` over J's column pattern, and ``tau_R = [tau - tau_L; tau_H - tau]``."""
    jcol_ptr, jcol_rows = pat.jcol_ptr, pat.jcol_rows
    N = tau_e.size
    for j in range(N):
        acc = tau_e[j]
        for q in range(jcol_ptr[j], jcol_ptr[j + 1]):
            r = jcol_rows[q]
            acc += J[r, j] * c[r]
        tau_out[j] = acc
        tauR_out[j] = acc - tau_L[j]
        tauR_out[N + j] = tau_H[j] - acc


@inline
def _warm_candidates(state, predictor, nm):
    """A warm step's candidates from ``state``'s history: the prediction ``2 c_{j-1} - c_{j-2}`` (with the
    predictor and two past optima), then ``c_{j-1}``."""
    h = int(state[STATE_HISTORY])
    last = state[STATE_HEAD:STATE_HEAD + nm]
    prev = state[STATE_HEAD + nm:STATE_HEAD + 2 * nm]
    if h >= 2 and predictor:
        cands = np.empty((2, nm))
        for j in range(nm):
            cands[0, j] = 2.0 * last[j] - prev[j]
            cands[1, j] = last[j]
    else:
        cands = np.empty((1, nm))
        for j in range(nm):
            cands[0, j] = last[j]
    return cands


@inline
def _warm_push(state, out, nm, used, status, phi):
    """Push a warm step's optimum (or the iteration cap's point) into ``state``'s history; False (state
    left as it was) when the step gave none."""
    if not (used >= 0 and status != NUMERICAL and math.isfinite(phi)):
        return False
    last = state[STATE_HEAD:STATE_HEAD + nm]
    prev = state[STATE_HEAD + nm:STATE_HEAD + 2 * nm]
    for j in range(nm):
        prev[j] = last[j]
        last[j] = out[j]
    state[STATE_HISTORY] = min(int(state[STATE_HISTORY]) + 1, 2)
    return True


@kernel
def warm_step_newton(config, ints, state, G, h_e, J, tau_e, tau_L, tau_H, active, out):
    """One step of a sequence from its own history, with Newton, in one call with few arguments (a call's
    cost grows with their number; this is the whole of a warm step, so it counts).

    - ``config``: the settings, the structure's floats and the cached pseudo-inverse
      (:func:`.layout.warm_config`); ``ints``: the packed structure's ints;
    - ``state = [nu (6) | h | c_{j-1} (nm) | c_{j-2} (nm)]``, ``h`` (0, 1, 2) past optima: the
      candidates are the prediction ``2 c_{j-1} - c_{j-2}`` (with the predictor and h = 2), then
      ``c_{j-1}``. A step that ends with an optimum (or the iteration cap) pushes it into the history; a
      step that converged stores its multiplier. Otherwise ``state`` is left as it was, so that the
      caller can take the step again by another path.

    Returns :func:`solve_newton`'s tuple (:data:`NO_CANDIDATE` also when the history is empty).
    """
    nm = G.shape[1]
    opts, predictor, floats, G0, G_pinv = split_warm_config(config, ints, nm)
    if int(state[STATE_HISTORY]) == 0 or state.size != STATE_HEAD + 2 * nm:
        return NO_CANDIDATE, NUMERICAL, 0, np.nan, np.inf, np.nan
    nu = state[:6].copy()
    used, status, iters, phi, kkt, lam = solve_newton(
        opts, _warm_candidates(state, predictor, nm), nu, G, h_e, G_pinv, G0, J, tau_e, tau_L, tau_H, active, ints,
        floats, out,
    )
    if _warm_push(state, out, nm, used, status, phi) and status == CONVERGED:
        for r in range(6):
            state[r] = nu[r]
    return used, status, iters, phi, kkt, lam


@kernel
def warm_step_flow(config, ints, state, G, h_e, J, tau_e, tau_L, tau_H, active, out):
    """:func:`warm_step_newton` with the paper's flow (:func:`solve_flow`); the multiplier in ``state`` is
    Newton's and is left as it is."""
    nm = G.shape[1]
    opts, predictor, floats, G0, G_pinv = split_warm_config(config, ints, nm)
    if int(state[STATE_HISTORY]) == 0 or state.size != STATE_HEAD + 2 * nm:
        return NO_CANDIDATE, NUMERICAL, 0, np.nan, np.inf, np.nan
    nu = state[:6].copy()
    used, status, iters, phi, kkt, lam = solve_flow(
        opts, _warm_candidates(state, predictor, nm), nu, G, h_e, G_pinv, G0, J, tau_e, tau_L, tau_H, active, ints,
        floats, out,
    )
    _warm_push(state, out, nm, used, status, phi)
    return used, status, iters, phi, kkt, lam


def warm_step(config, ints, state, G, h_e, J, tau_e, tau_L, tau_H, active, out):
    """:func:`warm_step_newton` or :func:`warm_step_flow`, by the method in ``config`` (chosen in Python:
    one compiled entry point per optimiser)."""
    step = warm_step_flow if config[OPT_METHOD] != 0.0 else warm_step_newton
    return step(config, ints, state, G, h_e, J, tau_e, tau_L, tau_H, active, out)


def compiled_for(kernel, args):
    """The machine code ``kernel`` (a numba dispatcher) has for the types of ``args``, as a callable that
    takes the same arguments without numba's per-call type dispatch; None when there is none yet (the
    kernel has not been called with these types) or numba does not expose it.

    numba types every argument of every call (``typeof``) to pick the compiled version. For the warm step,
    called at every step with the same types (the workspace's own arrays, and a problem's, which
    :class:`~gfocli.model.problem.GraspProblem` keeps C-contiguous, float64 or bool, read-only), that is a
    quarter of the call when the caches are cold (measured, docs/performance.md). The caller must pass
    arguments of exactly these types: the compiled code does not check them."""
    import numba

    try:
        cres = kernel.overloads.get(tuple(numba.typeof(a) for a in args))
        return None if cres is None else cres.entry_point
    except (AttributeError, TypeError, ValueError):  # another numba's internals: the dispatcher stays
        return None
