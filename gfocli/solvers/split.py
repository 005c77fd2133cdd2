"""The single-hand split of the multi-hand problem (Section VI-D, eqs. 34-35), for M >= 2 hands.

At each step the load ``h_e`` is shared between the hands with a weighted pseudo-inverse of the grasp
map, each hand then solves its own problem for its share, and the M solutions are composed (the paper
writes it for two hands, r and l; every formula is per hand):

- ``delta_h``: the minimum residual torque of hand h's joints at the previous step (equal sharing at the
  first step and after a step whose residuals are unknown); ``delta = delta_1 + ... + delta_M``;
- eq. (34) ``W_G = diag(delta/delta_1 I_{n_1 m}, ..., delta/delta_M I_{n_M m})``;
- eq. (35) ``G#_W = W_G^-1 G^T (G W_G^-1 G^T)^-1``;
- the split point, the paper's warm start (29) with ``G#_W`` in place of ``G#`` ("a suitable weighted
  pseudoinverse of the grasp matrix in (29)"): ``c' = (I - G#_W G) c_prev + G#_W h_e``, ``c_prev`` the
  previous step's composed solution, so the change of the load is shared in the ratio of the hands'
  torque margins while the internal (squeezing) forces between the hands are kept; hand h's share is
  ``h_h = G_h c'_h`` (``h_1 + ... + h_M = h_e``). At the first step, and after a step that is not optimal
  (a hand infeasible or not converged), ``c_prev`` is the multi-hand solution of the step: the paper's
  "initial common solution". Only the *change* of the load is shared by ``W_G``: the hands' shares of
  the load carried so far stay, so over a long trajectory the split drifts from the multi-hand optimum.
- hand h's problem: its contacts, ``G_h``, ``J_h`` (its rows and its joints), ``tau_e``, the limits,
  active flags and weights of its joints, and ``h_e = h_h``; ``c'_h`` is one of its warm starts. ``G_h``
  alone may have rank < 6; ``h_h`` is in its range by construction.

``keep_internal=False`` gives the split without the null-space term, ``c' = G#_W h_e``: it has no
internal force between the hands, and in the bottle case studies (each hand's contacts push the bottle
towards the other hand: a hand alone cannot squeeze it) every hand problem is then infeasible.

``split="plain"`` uses ``W_G = I`` (the plain pseudo-inverse, the paper's comparison). The composed
``c = [c_1; ...; c_M]`` balances the load and keeps every active limit of every hand, but it is not the
multi-hand optimum (the paper: "not optimal in a global sense"), and a hand's problem can be infeasible
for its share although the multi-hand problem is feasible: the step is then infeasible, with a message
naming the hand.

Each hand has its own :class:`SequenceSolver` (warm starts, sigma_tau selection). With ``workers=K >= 2``
the hands are solved at the same time in ``min(K, M)`` long-lived worker processes (hand i in worker
``i mod K``), each holding its hands' :class:`SequenceSolver` across steps.
"""

from __future__ import annotations

import math
import multiprocessing
import os
import signal
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from multiprocessing.connection import Connection
from types import TracebackType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..analysis.hands import contact_hand_names, joint_hands
from ..exceptions import SolverError
from ..model.contacts import ContactSet
from ..model.cost import Cost
from ..model.problem import GraspProblem, Weights
from ..model.solve_result import Limiting, SolveResult, Status
from .base import Array
from .projection import psd_solve
from .sequence import SequenceSolver
from .settings import SolverSettings
from .solve import solve, solver_label

#: how bad a hand's status is, for the status of the composed step (worst wins)
_SEVERITY = {Status.OPTIMAL: 0, Status.MAX_ITERATIONS: 1, Status.NUMERICAL_ERROR: 2, Status.INFEASIBLE: 3}

#: a hand whose minimum residual is <= 0 (a violated limit) gets this much of the torque range as its
#: delta, so that W_G stays finite and the hand takes the smallest share
_DELTA_FLOOR = 1e-6

#: seconds to wait for a worker to exit on close before it is terminated
_CLOSE_TIMEOUT = 5.0


Shares = tuple[float, ...]


def step_solver_label(settings: SolverSettings) -> str:
    """Label of the configured step solver: ``newton``, or ``split-weighted/newton`` with a split."""
    label = solver_label(settings)
    return f"split-{settings.split}/{label}" if settings.split else label


def load_shares(residuals: Array, hands: NDArray[np.bool_], tau_range: Array) -> Shares | None:
    """Load-sharing coefficients ``delta_h / (delta_1 + ... + delta_M)`` from a step's residuals (eq. 34).

    Args:
        residuals: ``[tau - tau_L; tau_H - tau]`` (2N,) [N m] of the step (infinite where unlimited).
        hands: joint-to-hand masks (M, N), hands in the order of c.
        tau_range: ``tau_H - tau_L`` (N,) [N m].

    ``delta_h`` is the minimum residual over hand h's limited joints, floored at ``_DELTA_FLOOR`` times
    the hand's smallest torque range (a violated limit must not make ``W_G`` negative or infinite).
    None when unknown: non-finite residuals, or a hand without a limited joint.
    """
    M, N = hands.shape
    if residuals.shape != (2 * N,) or np.any(np.isnan(residuals)):
        return None
    per_joint = np.minimum(residuals[:N], residuals[N:])
    limited = np.isfinite(tau_range)
    delta = np.empty(M)
    for h in range(M):
        sel = hands[h] & limited
        if not sel.any():
            return None
        delta[h] = max(float(per_joint[sel].min()), _DELTA_FLOOR * float(tau_range[sel].min()))
    total = float(delta.sum())
    return tuple(float(d / total) for d in delta)


def weighted_split(
    G: Array,
    h_e: Array,
    c_masks: Sequence[NDArray[np.bool_]],
    shares: Sequence[float],
    c_prev: Array | None = None,
) -> Array:
    """The split point ``c' = (I - G#_W G) c_prev + G#_W h_e`` (nm,), eqs. (29), (34)-(35).

    ``G#_W = W_G^-1 G^T (G W_G^-1 G^T)^-1`` with ``W_G^-1 = diag(s_1 I, ..., s_M I)`` over the hands' rows
    ``c_masks``, ``s_h`` the shares ``delta_h / (delta_1 + ... + delta_M)`` (eq. 34 inverted). ``c_prev``
    None gives ``c' = G#_W h_e``. The Gram matrix is inverted with a pseudo-inverse (exact when ``h_e`` is
    in the range of G).
    """
    if len(c_masks) != len(shares):
        raise ValueError(f"{len(c_masks)} hands' rows but {len(shares)} shares")
    w_inv = np.zeros(G.shape[1])
    for mask, share in zip(c_masks, shares, strict=True):
        w_inv[mask] = share
    WGt = w_inv[:, None] * G.T
    if c_prev is None:
        return WGt @ psd_solve(G @ WGt, h_e)
    return c_prev + WGt @ psd_solve(G @ WGt, h_e - G @ c_prev)


@dataclass(frozen=True)
class _HandLayout:
    """Where hand h lives in the multi-hand problem: its contacts, rows of c and joints."""

    hand: str
    contact_mask: NDArray[np.bool_]  # (n,)
    rows: NDArray[np.bool_]  # (nm,)
    joints: NDArray[np.int64]  # indices of its joints in the N
    contacts: ContactSet


def _constraint_index(joints: NDArray[np.int64], N: int) -> NDArray[np.int64]:
    """Indices in the 2N constraints ``[lower; upper]`` of the given joints' lower, then upper limits."""
    return np.concatenate([joints, N + joints])


def _restrict_weights(weights: Weights, contact_mask: NDArray[np.bool_], joints: NDArray[np.int64], N: int) -> Weights:
    """The weights of one hand: per-contact entries of its contacts, per-joint and per-constraint ones of
    its joints (scalars unchanged)."""

    def pick(value: float | Array, index: NDArray[Any]) -> float | Array:
        v = np.asarray(value, dtype=float)
        return value if v.ndim == 0 else v[index]

    return Weights(
        w_pf=pick(weights.w_pf, contact_mask),
        w_pt=pick(weights.w_pt, _constraint_index(joints, N)),
        w_bF=pick(weights.w_bF, contact_mask),
        w_bT=pick(weights.w_bT, joints),
    )


class _HandSequence(SequenceSolver):
    """A hand's :class:`SequenceSolver` that also tries the split point ``c'_h`` as a warm start (after
    its own predictions; first when it has none)."""

    seed: Array | None = None

    def candidates(self) -> Array:
        own = super().candidates()
        if self.seed is None:
            return own
        seed = np.asarray(self.seed, dtype=float)[None, :]
        return np.concatenate([own, seed]) if own.size else seed

    def solve_from(self, problem: GraspProblem, seed: Array | None) -> SolveResult:
        self.seed = seed
        try:
            return self.solve(problem)
        finally:
            self.seed = None


class SplitSolver:
    """Solves consecutive steps with the single-hand split of Section VI-D (eqs. 34-35), M >= 2 hands.

    Args:
        settings: the solver settings; ``settings.split`` chooses ``"weighted"`` (eq. 34, the default
            when unset) or ``"plain"`` load sharing, ``settings.workers`` 1 (every hand in this process,
            one after the other) or K >= 2 (``min(K, M)`` worker processes, the hands at the same time).
            Each hand is solved with these settings by its own :class:`SequenceSolver`.
        keep_internal: share the load with the warm-start form (29) that keeps the previous step's
            internal forces (default); False shares ``c' = G#_W h_e`` alone (see the module docstring).

    The hands are the contacts' hands in order of first appearance. The result of a step composes the
    hands' solutions: ``c = [c_1; ...; c_M]``; ``tau`` and ``tau_R`` over every joint; ``objective`` = Phi
    of the composed c on the multi-hand problem as given; ``iterations`` and ``iterations_initial`` the
    *sums* over the hands (the work done; each hand's are in ``info["hand_iterations"]``); ``kkt_residual``
    the largest of the hands'; ``n_active`` the torque constraints active in the hands' problems;
    ``solve_time`` the wall time of the whole split step (sharing, building the hands' problems, every
    solve including any inter-process traffic, composing); ``status`` the worst of the hands'. ``info``
    holds ``hands`` (their names), ``load_sharing`` (the coefficients used at this step, per hand),
    ``hand_status``, ``hand_wrench`` (``h_1, ..., h_M``), ``hand_iterations``, ``hand_time`` and, with a
    sigma_tau selection, ``resolves`` (summed).

    An infeasible hand problem makes the step infeasible (NaN forces, the hand named in the message); the
    step's result is never replaced by the multi-hand one. The *next* step after a step that is not
    optimal splits the multi-hand solution of that next step afresh (as the first step does). Use as a
    context manager, or call :meth:`close`, to stop the worker processes.
    """

    def __init__(self, settings: SolverSettings, *, keep_internal: bool = True):
        self.settings = settings
        self.keep_internal = keep_internal
        self._c_prev: Array | None = None
        self.mode = settings.split or "weighted"
        self.hand_settings = replace(settings, split=None, workers=1)
        self.label = f"split-{self.mode}/{solver_label(settings)}"
        self._shares: Shares | None = None
        # caches, checked by identity (the builder reuses its contact set and weights every step)
        self._layout_key: tuple[ContactSet, bytes] | None = None
        self._layouts: tuple[_HandLayout, ...] | None = None
        self._weights_key: tuple[Weights, object] | None = None
        self._hand_weights: tuple[Weights, ...] | None = None
        self._local: dict[str, _HandSequence] = {}
        # started now (a fork is cheapest before the run has grown); hands are given to them at the first
        # step, when their number is known, and workers beyond it are stopped
        self._pool: list[_Worker] = (
            [_Worker(self.hand_settings, k) for k in range(settings.workers)] if settings.workers > 1 else []
        )
        self._workers: dict[str, _Worker] = {}

    # -- lifetime ------------------------------------------------------------------------------------
    def close(self) -> None:
        """Stop the worker processes (no-op with one worker, and when already closed)."""
        pool, self._pool, self._workers = self._pool, [], {}
        for w in pool:
            w.close()

    def __enter__(self) -> SplitSolver:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def __del__(self) -> None:  # a forgotten close must not leave processes behind
        try:
            self.close()
        except Exception:
            pass

    def reset(self) -> None:
        """Forget the previous steps: equal load sharing, and each hand starts from its initial point."""
        self._shares = None
        self._c_prev = None
        for s in self._local.values():
            s.reset()
        for w in self._pool:
            w.reset()

    def _equal(self, M: int) -> Shares:
        return tuple(1.0 / M for _ in range(M))

    def shares_for(self, M: int) -> Shares:
        """Load-sharing coefficients the next step will use, per hand [-] (equal with ``plain``, at the
        first step and after a step whose residuals are unknown)."""
        if self.mode == "plain" or self._shares is None or len(self._shares) != M:
            return self._equal(M)
        return self._shares

    @property
    def shares(self) -> Shares:
        """Load-sharing coefficients the next step will use (per hand of the last step; two hands before
        the first) [-]."""
        return self.shares_for(len(self._layouts) if self._layouts else 2)

    # -- one step ------------------------------------------------------------------------------------
    @staticmethod
    def check_contacts(contacts: ContactSet) -> None:
        """SolverError unless the contacts are on two or more hands (checkable before the first step)."""
        hands = contact_hand_names(contacts)
        if len(hands) < 2:
            raise SolverError(
                f"the single-hand split needs two or more hands; this grasp has one ({hands[0]!r}): solve it "
                "without --split"
            )

    def layouts(self, problem: GraspProblem) -> tuple[_HandLayout, ...]:
        """Each hand's contacts, rows and joints in ``problem``; raises SolverError when the grasp has one
        hand, or J couples hands (a joint moved by contacts of several)."""
        pattern = np.packbits(problem.J != 0).tobytes()
        cached = self._layout_key
        if cached is not None and cached[0] is problem.contacts and cached[1] == pattern and self._layouts:
            return self._layouts
        cs = problem.contacts
        self.check_contacts(cs)
        hands = contact_hand_names(cs)
        owner = joint_hands(cs, problem.J, problem.joint_names, hands)  # (M, N)
        # a joint that moves no contact and names no hand: its torque is tau_e whatever the forces; it
        # goes with the first hand's problem so that its limits are still checked
        owner[0] |= ~owner.any(axis=0)
        shared = np.flatnonzero(owner.sum(axis=0) > 1)
        if shared.size:
            names = ", ".join(problem._joint_label(int(j)) for j in shared[:5])
            more = f" (+{shared.size - 5} more)" if shared.size > 5 else ""
            which = " and ".join(repr(h) for h, on in zip(hands, owner[:, shared[0]], strict=True) if on)
            raise SolverError(
                f"the single-hand split needs each joint to move one hand's contacts only; joint {names}{more} "
                f"moves contacts of hands {which}: solve the multi-hand problem (no --split)"
            )
        out = []
        for h, hand in enumerate(hands):
            mask = cs.hand_mask(hand)
            out.append(_HandLayout(hand, mask, cs.c_mask(mask), np.flatnonzero(owner[h]), cs.subset(mask)))
        self._layout_key, self._layouts = (problem.contacts, pattern), tuple(out)
        return self._layouts

    def hand_problems(
        self, problem: GraspProblem, shares: Sequence[float], c_prev: Array | None = None
    ) -> tuple[tuple[GraspProblem, ...], tuple[Array, ...], Array]:
        """The hands' problems for the load shares ``shares`` from the previous composed solution
        ``c_prev`` (:func:`weighted_split`), their wrenches ``h_1, ..., h_M``, and the split point c'."""
        layouts = self.layouts(problem)
        c_split = weighted_split(problem.G, problem.h_e, [lay.rows for lay in layouts], shares, c_prev)
        N = problem.N
        wkey = self._weights_key
        if wkey is None or wkey[0] is not problem.weights or wkey[1] is not layouts or not self._hand_weights:
            self._hand_weights = tuple(
                _restrict_weights(problem.weights, lay.contact_mask, lay.joints, N) for lay in layouts
            )
            self._weights_key = (problem.weights, layouts)
        assert self._hand_weights is not None
        problems, wrenches = [], []
        for lay, weights in zip(layouts, self._hand_weights, strict=True):
            G_h = problem.G[:, lay.rows]
            h_h = G_h @ c_split[lay.rows]
            j = lay.joints
            names = tuple(problem.joint_names[i] for i in j) if problem.joint_names else ()
            problems.append(
                GraspProblem(
                    contacts=lay.contacts, G=G_h, J=problem.J[lay.rows][:, j], h_e=h_h, tau_e=problem.tau_e[j],
                    tau_L=problem.tau_L[j], tau_H=problem.tau_H[j], weights=weights,
                    active=np.asarray(problem.active)[_constraint_index(j, N)], joint_names=names,
                )
            )
            wrenches.append(h_h)
        return tuple(problems), tuple(wrenches), c_split

    def _assign_workers(self, hands: Sequence[str]) -> None:
        """Hand i to worker ``i mod K``; workers beyond the number of hands are stopped."""
        if not self._pool or all(h in self._workers for h in hands):
            return
        used = self._pool[: len(hands)]
        for w in self._pool[len(hands):]:
            w.close()
        self._pool = used
        self._workers = {hand: used[i % len(used)] for i, hand in enumerate(hands)}

    def _solve_hands(
        self, layouts: Sequence[_HandLayout], problems: Sequence[GraspProblem], seeds: Sequence[Array]
    ) -> tuple[SolveResult, ...]:
        hands = [lay.hand for lay in layouts]
        if not self._pool:
            for hand in hands:
                self._local.setdefault(hand, _HandSequence(self.hand_settings))
            return tuple(
                self._local[hand].solve_from(p, seed) for hand, p, seed in zip(hands, problems, seeds, strict=True)
            )
        self._assign_workers(hands)
        jobs: dict[int, list[tuple[str, GraspProblem, Array]]] = {}
        for hand, p, seed in zip(hands, problems, seeds, strict=True):
            jobs.setdefault(id(self._workers[hand]), []).append((hand, p, seed))
        for w in self._pool:
            if id(w) in jobs:
                w.submit(jobs[id(w)])
        out: dict[str, SolveResult] = {}
        for w in self._pool:
            if id(w) in jobs:
                out.update(w.result())
        return tuple(out[hand] for hand in hands)

    def solve(self, problem: GraspProblem) -> SolveResult:
        """Solve one step with the split; the next step's load sharing comes from this step's residuals."""
        t0 = time.perf_counter()
        layouts = self.layouts(problem)
        shares = self.shares_for(len(layouts))
        c_prev = self._c_prev if self._c_prev is not None and self._c_prev.shape == (problem.nm,) else None
        start = ""
        if self.keep_internal and c_prev is None:
            # the initial common solution (Section VI-D): the multi-hand problem, solved once
            common = solve(problem, self.hand_settings)
            if not common.feasible:
                return replace(
                    common, solver=self.label, solve_time=time.perf_counter() - t0,
                    message=f"single-hand split: no multi-hand starting solution: {common.message}",
                    info={**common.info, "load_sharing": shares, "initial_solution": "dual-hand",
                          "hands": tuple(lay.hand for lay in layouts)},
                )
            c_prev, start = common.c, "dual-hand"
        problems, wrenches, c_split = self.hand_problems(problem, shares, c_prev)
        seeds = [c_split[lay.rows] for lay in layouts]
        results = self._solve_hands(layouts, problems, seeds)
        result = self._compose(problem, problems, results, shares, wrenches, t0)
        if start:
            result = replace(result, info={**result.info, "initial_solution": start})
        if result.feasible:
            self._shares = load_shares(result.tau_R, self._owner_masks(problem), problem.tau_range)
        else:
            self._shares = None
        # a hand that did not converge (or had no solution) is a share it can barely carry: the next
        # step splits the multi-hand solution afresh instead of carrying this split on
        self._c_prev = result.c if result.ok else None
        return result

    # -- composing -----------------------------------------------------------------------------------
    def _owner_masks(self, problem: GraspProblem) -> NDArray[np.bool_]:
        layouts = self.layouts(problem)
        owner = np.zeros((len(layouts), problem.N), dtype=bool)
        for h, lay in enumerate(layouts):
            owner[h, lay.joints] = True
        return owner

    def _compose(
        self,
        problem: GraspProblem,
        problems: Sequence[GraspProblem],
        results: Sequence[SolveResult],
        shares: Shares,
        wrenches: tuple[Array, ...],
        t0: float,
    ) -> SolveResult:
        layouts = self.layouts(problem)
        hands = tuple(lay.hand for lay in layouts)
        status = max((Status(r.status) for r in results), key=_SEVERITY.__getitem__)
        info: dict[str, Any] = {
            "hands": hands,
            "load_sharing": shares,
            "hand_status": {hand: Status(r.status).label for hand, r in zip(hands, results, strict=True)},
            "hand_wrench": wrenches,
            "hand_iterations": {
                hand: (r.iterations_initial, r.iterations) for hand, r in zip(hands, results, strict=True)
            },
            "hand_time": {hand: r.solve_time for hand, r in zip(hands, results, strict=True)},
            "workers": max(1, len(self._pool)),
        }
        if any("resolves" in r.info for r in results):
            info["resolves"] = sum(int(r.info.get("resolves", 0)) for r in results)
        n_active = sum(r.n_active for r in results)
        iters_init = sum(r.iterations_initial for r in results)
        iters = sum(r.iterations for r in results)
        if status in (Status.INFEASIBLE, Status.NUMERICAL_ERROR):
            bad = [(lay, r) for lay, r in zip(layouts, results, strict=True) if r.status == status]
            message = "; ".join(f"{lay.hand} hand: {r.message}" for lay, r in bad)
            what = "has" if len(bad) == 1 else "have"
            which = " and ".join(f"the {lay.hand} hand's problem" for lay, _ in bad)
            if status == Status.INFEASIBLE:
                message = (f"single-hand split: {which} {what} no solution for its load share "
                           f"{tuple(round(s, 3) for s in shares)} ({message})")
            lam = [r.lambda_min for _, r in bad if math.isfinite(r.lambda_min)]
            return SolveResult.no_solution(
                status, problem.nm, problem.N, n_active=n_active, solver=self.label, message=message,
                solve_time=time.perf_counter() - t0, lambda_min=min(lam) if lam else math.nan,
                limiting=_merge_limiting(problem.N, [(lay, r.limiting) for lay, r in bad]),
                iterations_initial=iters_init, iterations=iters, info=info,
            )
        c = np.empty(problem.nm)
        for lay, r in zip(layouts, results, strict=True):
            c[lay.rows] = r.c
        cost = Cost(problem)
        messages = [f"{lay.hand} hand: {r.message}" for lay, r in zip(layouts, results, strict=True) if r.message]
        return SolveResult(
            status=status,
            c=c,
            tau=problem.torque(c),
            tau_R=problem.residuals(c),
            objective=cost.value(c),
            kkt_residual=max(r.kkt_residual for r in results),
            lambda_min=cost.lambda_min(c),
            iterations_initial=iters_init,
            iterations=iters,
            solve_time=time.perf_counter() - t0,
            n_active=n_active,
            solver=self.label,
            message="; ".join(messages),
            info=info,
        )


def _merge_limiting(N: int, parts: list[tuple[_HandLayout, Limiting]]) -> Limiting:
    """The hands' limiting contacts and constraints as indices of the multi-hand problem."""
    contacts: list[int] = []
    constraints: list[int] = []
    for lay, lim in parts:
        cidx = np.flatnonzero(lay.contact_mask)
        contacts += [int(cidx[i]) for i in lim.contacts]
        Nh = lay.joints.size
        for k in lim.constraints:
            side, j = divmod(int(k), Nh)
            constraints.append(side * N + int(lay.joints[j]))
    return Limiting(tuple(contacts), tuple(constraints))


# -- worker processes ------------------------------------------------------------------------------------
def _worker_main(conn: Connection, settings: SolverSettings, parent: int) -> None:
    """A worker: one :class:`SequenceSolver` per hand it is given, kept across steps, driven through ``conn``.

    It ends on ``close``, when the pipe closes, or when its parent process is gone (a sibling worker may
    hold a copy of the parent's pipe end, so a killed parent does not always close the pipe).
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C and closes us
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # not the parent's handler, inherited through fork
    solvers: dict[str, _HandSequence] = {}
    while True:
        try:
            while not conn.poll(1.0):
                if os.getppid() != parent:
                    return
            kind, payload = conn.recv()
        except (EOFError, OSError):
            return
        if kind == "close":
            return
        if kind == "reset":
            for s in solvers.values():
                s.reset()
            continue
        done: dict[str, SolveResult] = {}
        hand = ""
        try:
            for hand, problem, seed in payload:
                solver = solvers.setdefault(hand, _HandSequence(settings))
                done[hand] = solver.solve_from(problem, seed)
            reply: tuple[str, Any] = ("ok", done)
        except Exception as err:  # the parent re-raises it with the hand named
            reply = ("error", f"{hand} hand: {type(err).__name__}: {err}")
        conn.send(reply)


class _Worker:
    """One long-lived worker process for one or more hands (spawned once, closed by :meth:`close`)."""

    def __init__(self, settings: SolverSettings, index: int):
        self.index = index
        # fork where there is one: no re-import of the caller's __main__ (spawn would run an unguarded
        # script again) and a fast start; the worker touches no lock the parent may hold (it only solves)
        methods = multiprocessing.get_all_start_methods()
        ctx: Any = multiprocessing.get_context("fork" if "fork" in methods else "spawn")
        self._conn, child = ctx.Pipe(duplex=True)
        self._process = ctx.Process(
            target=_worker_main, args=(child, settings, os.getpid()), name=f"gfo-split-{index}", daemon=True
        )
        self._process.start()
        child.close()
        self._pending: tuple[str, ...] = ()

    def _what(self) -> str:
        hands = " and ".join(self._pending) if self._pending else ""
        return f"split worker {self.index}" + (f" ({hands} hand)" if hands else "")

    def submit(self, jobs: Sequence[tuple[str, GraspProblem, Array | None]]) -> None:
        """Solve ``(hand, problem, seed)`` for each job, one after the other, in the worker."""
        if self._pending:
            raise SolverError(f"{self._what()}: a step is already pending")
        try:
            self._conn.send(("solve", list(jobs)))
        except (OSError, BrokenPipeError) as err:
            raise SolverError(f"{self._what()} is gone: {err}") from err
        self._pending = tuple(hand for hand, _, _ in jobs)

    def result(self) -> dict[str, SolveResult]:
        try:
            kind, payload = self._conn.recv()
        except (EOFError, OSError) as err:
            raise SolverError(f"{self._what()} died (exit code {self._process.exitcode})") from err
        what = self._what()
        self._pending = ()
        if kind != "ok":
            raise SolverError(f"{what} failed: {payload}")
        return payload

    def reset(self) -> None:
        if self._pending:  # an interrupted step: its reply is no longer wanted
            self.result()
        self._conn.send(("reset", None))

    def close(self) -> None:
        if self._process.is_alive():
            try:
                self._conn.send(("close", None))
            except OSError:
                pass
            self._process.join(_CLOSE_TIMEOUT)
            if self._process.is_alive():
                self._process.terminate()
                self._process.join(_CLOSE_TIMEOUT)
        self._conn.close()


__all__ = ["SplitSolver", "load_shares", "step_solver_label", "weighted_split"]
