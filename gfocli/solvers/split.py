"""The single-hand split of the dual-hand problem (Section VI-D, eqs. 34-35).

At each step the load ``h_e`` is shared between the hands with a weighted pseudo-inverse of the grasp
map, each hand then solves its own problem for its share, and the two solutions are composed:

- ``delta_r``, ``delta_l``: the minimum residual torque of each hand's joints at the previous step
  (equal sharing at the first step and after a step whose residuals are unknown);
- eq. (34) ``W_G = diag((delta_r + delta_l)/delta_r I_{n_r m}, (delta_r + delta_l)/delta_l I_{n_l m})``;
- eq. (35) ``G#_W = W_G^-1 G^T (G W_G^-1 G^T)^-1``;
- the split point, the paper's warm start (29) with ``G#_W`` in place of ``G#`` ("a suitable weighted
  pseudoinverse of the grasp matrix in (29)"): ``c' = (I - G#_W G) c_prev + G#_W h_e``, ``c_prev`` the
  previous step's composed solution, so the change of the load is shared in the ratio of the hands'
  torque margins while the internal (squeezing) forces between the hands are kept; hand h's share is
  ``h_h = G_h c'_h`` (``h_r + h_l = h_e``). At the first step, and after a step that is not optimal
  (a hand infeasible or not converged), ``c_prev`` is the dual-hand solution of the step: the paper's
  "initial common solution". Only the *change* of the load is shared by ``W_G``: the hands' shares of
  the load carried so far stay, so over a long trajectory the split drifts from the dual-hand optimum.
- hand h's problem: its contacts, ``G_h``, ``J_h`` (its rows and its joints), ``tau_e``, the limits,
  active flags and weights of its joints, and ``h_e = h_h``; ``c'_h`` is one of its warm starts. ``G_h``
  alone may have rank < 6; ``h_h`` is in its range by construction.

``keep_internal=False`` gives the split without the null-space term, ``c' = G#_W h_e``: it has no
internal force between the hands, and in the bottle case studies (each hand's contacts push the bottle
towards the other hand: a hand alone cannot squeeze it) every hand problem is then infeasible.

``split="plain"`` uses ``W_G = I`` (the plain pseudo-inverse, the paper's comparison). The composed
``c = [c_r; c_l]`` balances the load and keeps every active limit of both hands, but it is not the
dual-hand optimum (the paper: "not optimal in a global sense"), and a hand's problem can be infeasible
for its share although the dual-hand problem is feasible: the step is then infeasible, with a message
naming the hand.

Each hand has its own :class:`SequenceSolver` (warm starts, sigma_tau selection). With ``workers=2`` the
two hands are solved at the same time in two long-lived worker processes, each holding its hand's
:class:`SequenceSolver` across steps.
"""

from __future__ import annotations

import math
import multiprocessing
import os
import signal
import time
from dataclasses import dataclass, replace
from multiprocessing.connection import Connection
from types import TracebackType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..contacts import ContactSet
from ..cost import Cost
from ..exceptions import SolverError
from ..hands import HANDS, joint_hands
from ..problem import GraspProblem, Weights
from ..result import Limiting, SolveResult, Status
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


def step_solver_label(settings: SolverSettings) -> str:
    """Label of the configured step solver: ``newton``, or ``split-weighted/newton`` with a split."""
    label = solver_label(settings)
    return f"split-{settings.split}/{label}" if settings.split else label


def load_shares(residuals: Array, hands: NDArray[np.bool_], tau_range: Array) -> tuple[float, float] | None:
    """Load-sharing coefficients ``delta_h / (delta_r + delta_l)`` from a step's residuals (eq. 34).

    Args:
        residuals: ``[tau - tau_L; tau_H - tau]`` (2N,) [N m] of the step (infinite where unlimited).
        hands: joint-to-hand masks (2, N) over :data:`gfocli.hands.HANDS`.
        tau_range: ``tau_H - tau_L`` (N,) [N m].

    ``delta_h`` is the minimum residual over hand h's limited joints, floored at ``_DELTA_FLOOR`` times
    the hand's smallest torque range (a violated limit must not make ``W_G`` negative or infinite).
    None when unknown: non-finite residuals, or a hand without a limited joint.
    """
    N = hands.shape[1]
    if residuals.shape != (2 * N,) or np.any(np.isnan(residuals)):
        return None
    per_joint = np.minimum(residuals[:N], residuals[N:])
    limited = np.isfinite(tau_range)
    delta = np.empty(2)
    for h in range(2):
        sel = hands[h] & limited
        if not sel.any():
            return None
        delta[h] = max(float(per_joint[sel].min()), _DELTA_FLOOR * float(tau_range[sel].min()))
    total = float(delta.sum())
    return float(delta[0] / total), float(delta[1] / total)


def weighted_split(
    G: Array,
    h_e: Array,
    c_masks: tuple[NDArray[np.bool_], NDArray[np.bool_]],
    shares: tuple[float, float],
    c_prev: Array | None = None,
) -> Array:
    """The split point ``c' = (I - G#_W G) c_prev + G#_W h_e`` (nm,), eqs. (29), (34)-(35).

    ``G#_W = W_G^-1 G^T (G W_G^-1 G^T)^-1`` with ``W_G^-1 = diag(s_r I, s_l I)``, ``s_h`` the shares
    ``delta_h / (delta_r + delta_l)`` (eq. 34 inverted). ``c_prev`` None gives ``c' = G#_W h_e``. The
    Gram matrix is inverted with a pseudo-inverse (exact when ``h_e`` is in the range of G).
    """
    w_inv = np.where(c_masks[0], shares[0], 0.0) + np.where(c_masks[1], shares[1], 0.0)
    WGt = w_inv[:, None] * G.T
    if c_prev is None:
        return WGt @ psd_solve(G @ WGt, h_e)
    return c_prev + WGt @ psd_solve(G @ WGt, h_e - G @ c_prev)


@dataclass(frozen=True)
class _HandLayout:
    """Where hand h lives in the dual-hand problem: its contacts, rows of c and joints."""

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

    def candidates(self) -> list[Array]:
        own = super().candidates()
        return [*own, self.seed] if self.seed is not None else own

    def solve_from(self, problem: GraspProblem, seed: Array | None) -> SolveResult:
        self.seed = seed
        try:
            return self.solve(problem)
        finally:
            self.seed = None


class SplitSolver:
    """Solves consecutive steps with the single-hand split of Section VI-D (eqs. 34-35).

    Args:
        settings: the solver settings; ``settings.split`` chooses ``"weighted"`` (eq. 34, the default
            when unset) or ``"plain"`` load sharing, ``settings.workers`` 1 (both hands in this process,
            one after the other) or 2 (two worker processes, the hands at the same time). Each hand is
            solved with these settings by its own :class:`SequenceSolver`.
        keep_internal: share the load with the warm-start form (29) that keeps the previous step's
            internal forces (default); False shares ``c' = G#_W h_e`` alone (see the module docstring).

    The result of a step composes the hands' solutions: ``c = [c_r; c_l]``; ``tau`` and ``tau_R`` over
    every joint; ``objective`` = Phi of the composed c on the dual-hand problem as given;
    ``iterations`` and ``iterations_initial`` the *sums* over the hands (the work done; each hand's are in
    ``info["hand_iterations"]``); ``kkt_residual`` the larger of the hands'; ``n_active`` the torque
    constraints active in the hands' problems; ``solve_time`` the wall time of the whole split step
    (sharing, building the hands' problems, both solves including any inter-process traffic, composing);
    ``status`` the worse of the hands'. ``info`` holds ``load_sharing`` (the coefficients used at this
    step), ``hand_status``, ``hand_wrench`` (``h_r``, ``h_l``), ``hand_iterations``, ``hand_time`` and, with
    a sigma_tau selection, ``resolves`` (summed).

    An infeasible hand problem makes the step infeasible (NaN forces, the hand named in the message); the
    step's result is never replaced by the dual-hand one. The *next* step after a step that is not
    optimal splits the dual-hand solution of that next step afresh (as the first step does). Use as a
    context manager, or call :meth:`close`, to stop the worker processes.
    """

    def __init__(self, settings: SolverSettings, *, keep_internal: bool = True):
        self.settings = settings
        self.keep_internal = keep_internal
        self._c_prev: Array | None = None
        self.mode = settings.split or "weighted"
        self.hand_settings = replace(settings, split=None, workers=1)
        self.label = f"split-{self.mode}/{solver_label(settings)}"
        self._shares: tuple[float, float] | None = None
        # caches, checked by identity (the builder reuses its contact set and weights every step)
        self._layout_key: tuple[ContactSet, bytes] | None = None
        self._layouts: tuple[_HandLayout, _HandLayout] | None = None
        self._weights_key: tuple[Weights, object] | None = None
        self._hand_weights: tuple[Weights, Weights] | None = None
        self._local: dict[str, _HandSequence] = {}
        self._workers: dict[str, _Worker] = {}
        if settings.workers == 2:
            self._workers = {hand: _Worker(self.hand_settings, hand) for hand in HANDS}
        else:
            self._local = {hand: _HandSequence(self.hand_settings) for hand in HANDS}

    # -- lifetime ------------------------------------------------------------------------------------
    def close(self) -> None:
        """Stop the worker processes (no-op with one worker, and when already closed)."""
        workers, self._workers = self._workers, {}
        for w in workers.values():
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
        for w in self._workers.values():
            w.reset()

    @property
    def shares(self) -> tuple[float, float]:
        """Load-sharing coefficients the next step will use (right, left) [-]."""
        if self.mode == "plain" or self._shares is None:
            return (0.5, 0.5)
        return self._shares

    # -- one step ------------------------------------------------------------------------------------
    def layouts(self, problem: GraspProblem) -> tuple[_HandLayout, _HandLayout]:
        """Each hand's contacts, rows and joints in ``problem``; raises SolverError when J couples the
        hands (a joint moved by contacts of both) or a hand has no contact."""
        pattern = np.packbits(problem.J != 0).tobytes()
        cached = self._layout_key
        if cached is not None and cached[0] is problem.contacts and cached[1] == pattern and self._layouts:
            return self._layouts
        cs = problem.contacts
        owner = joint_hands(cs, problem.J, problem.joint_names)  # (2, N)
        # a joint that moves no contact and names no hand: its torque is tau_e whatever the forces; it
        # goes with the first hand's problem so that its limits are still checked
        owner[0] |= ~(owner[0] | owner[1])
        both = np.flatnonzero(owner[0] & owner[1])
        if both.size:
            names = ", ".join(problem._joint_label(int(j)) for j in both[:5])
            more = f" (+{both.size - 5} more)" if both.size > 5 else ""
            raise SolverError(
                f"the single-hand split needs each joint to move one hand's contacts only; joint {names}{more} "
                "moves contacts of both hands: solve the dual-hand problem (no --split)"
            )
        out = []
        for h, hand in enumerate(HANDS):
            mask = cs.hand_mask(hand)
            if not mask.any():
                raise SolverError(f"the single-hand split needs contacts on both hands; the {hand} hand has none")
            out.append(_HandLayout(hand, mask, cs.c_mask(mask), np.flatnonzero(owner[h]), cs.subset(mask)))
        self._layout_key, self._layouts = (problem.contacts, pattern), (out[0], out[1])
        return self._layouts

    def hand_problems(
        self, problem: GraspProblem, shares: tuple[float, float], c_prev: Array | None = None
    ) -> tuple[tuple[GraspProblem, GraspProblem], tuple[Array, Array], Array]:
        """The two hands' problems for the load shares ``shares`` from the previous composed solution
        ``c_prev`` (:func:`weighted_split`), their wrenches ``h_r``, ``h_l``, and the split point c'."""
        layouts = self.layouts(problem)
        c_split = weighted_split(problem.G, problem.h_e, (layouts[0].rows, layouts[1].rows), shares, c_prev)
        N = problem.N
        wkey = self._weights_key
        if wkey is None or wkey[0] is not problem.weights or wkey[1] is not layouts or not self._hand_weights:
            self._hand_weights = tuple(  # type: ignore[assignment]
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
        return (problems[0], problems[1]), (wrenches[0], wrenches[1]), c_split

    def solve(self, problem: GraspProblem) -> SolveResult:
        """Solve one step with the split; the next step's load sharing comes from this step's residuals."""
        t0 = time.perf_counter()
        shares = self.shares
        layouts = self.layouts(problem)
        c_prev = self._c_prev if self._c_prev is not None and self._c_prev.shape == (problem.nm,) else None
        start = ""
        if self.keep_internal and c_prev is None:
            # the initial common solution (Section VI-D): the dual-hand problem, solved once
            common = solve(problem, self.hand_settings)
            if not common.feasible:
                return replace(
                    common, solver=self.label, solve_time=time.perf_counter() - t0,
                    message=f"single-hand split: no dual-hand starting solution: {common.message}",
                    info={**common.info, "load_sharing": shares, "initial_solution": "dual-hand"},
                )
            c_prev, start = common.c, "dual-hand"
        problems, wrenches, c_split = self.hand_problems(problem, shares, c_prev)
        seeds = [c_split[lay.rows] for lay in layouts]
        if self._workers:
            for hand, p, seed in zip(HANDS, problems, seeds, strict=True):
                self._workers[hand].submit(p, seed)
            results = tuple(self._workers[hand].result() for hand in HANDS)
        else:
            results = tuple(
                self._local[hand].solve_from(p, seed) for hand, p, seed in zip(HANDS, problems, seeds, strict=True)
            )
        result = self._compose(problem, problems, results, shares, wrenches, t0)  # type: ignore[arg-type]
        if start:
            result = replace(result, info={**result.info, "initial_solution": start})
        if result.feasible:
            self._shares = load_shares(result.tau_R, self._owner_masks(problem), problem.tau_range)
        else:
            self._shares = None
        # a hand that did not converge (or had no solution) is a share it can barely carry: the next
        # step splits the dual-hand solution afresh instead of carrying this split on
        self._c_prev = result.c if result.ok else None
        return result

    # -- composing -----------------------------------------------------------------------------------
    def _owner_masks(self, problem: GraspProblem) -> NDArray[np.bool_]:
        layouts = self.layouts(problem)
        owner = np.zeros((2, problem.N), dtype=bool)
        for h, lay in enumerate(layouts):
            owner[h, lay.joints] = True
        return owner

    def _compose(
        self,
        problem: GraspProblem,
        problems: tuple[GraspProblem, GraspProblem],
        results: tuple[SolveResult, SolveResult],
        shares: tuple[float, float],
        wrenches: tuple[Array, Array],
        t0: float,
    ) -> SolveResult:
        layouts = self.layouts(problem)
        status = max((Status(r.status) for r in results), key=_SEVERITY.__getitem__)
        info: dict[str, Any] = {
            "load_sharing": shares,
            "hand_status": {hand: Status(r.status).label for hand, r in zip(HANDS, results, strict=True)},
            "hand_wrench": wrenches,
            "hand_iterations": {
                hand: (r.iterations_initial, r.iterations) for hand, r in zip(HANDS, results, strict=True)
            },
            "hand_time": {hand: r.solve_time for hand, r in zip(HANDS, results, strict=True)},
            "workers": self.settings.workers,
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
            hands = " and ".join(f"the {lay.hand} hand's problem" for lay, _ in bad)
            if status == Status.INFEASIBLE:
                message = (f"single-hand split: {hands} {what} no solution for its load share "
                           f"{tuple(round(s, 3) for s in shares)} ({message})")
            lam = [r.lambda_min for _, r in bad if math.isfinite(r.lambda_min)]
            return SolveResult(
                status=status,
                c=np.full(problem.nm, np.nan),
                tau=np.full(problem.N, np.nan),
                tau_R=np.full(2 * problem.N, np.nan),
                objective=math.nan,
                kkt_residual=math.nan,
                lambda_min=min(lam) if lam else math.nan,
                iterations_initial=iters_init,
                iterations=iters,
                solve_time=time.perf_counter() - t0,
                n_active=n_active,
                solver=self.label,
                limiting=_merge_limiting(problem.N, [(lay, r.limiting) for lay, r in bad]),
                message=message,
                info=info,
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
    """The hands' limiting contacts and constraints as indices of the dual-hand problem."""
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
    """A hand's worker: a :class:`SequenceSolver` kept across steps, driven through ``conn``.

    It ends on ``close``, when the pipe closes, or when its parent process is gone (a sibling worker may
    hold a copy of the parent's pipe end, so a killed parent does not always close the pipe).
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C and closes us
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # not the parent's handler, inherited through fork
    solver = _HandSequence(settings)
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
            solver.reset()
            continue
        try:
            reply: tuple[str, Any] = ("ok", solver.solve_from(*payload))
        except Exception as err:  # the parent re-raises it with the hand named
            reply = ("error", f"{type(err).__name__}: {err}")
        conn.send(reply)


class _Worker:
    """One long-lived worker process for one hand (spawned once, closed by :meth:`close`)."""

    def __init__(self, settings: SolverSettings, hand: str):
        self.hand = hand
        # fork where there is one: no re-import of the caller's __main__ (spawn would run an unguarded
        # script again) and a fast start; the worker touches no lock the parent may hold (it only solves)
        methods = multiprocessing.get_all_start_methods()
        ctx: Any = multiprocessing.get_context("fork" if "fork" in methods else "spawn")
        self._conn, child = ctx.Pipe(duplex=True)
        self._process = ctx.Process(
            target=_worker_main, args=(child, settings, os.getpid()), name=f"gfo-split-{hand}", daemon=True
        )
        self._process.start()
        child.close()
        self._pending = False

    def submit(self, problem: GraspProblem, seed: Array | None = None) -> None:
        if self._pending:
            raise SolverError(f"split worker of the {self.hand} hand: a step is already pending")
        try:
            self._conn.send(("solve", (problem, seed)))
        except (OSError, BrokenPipeError) as err:
            raise SolverError(f"split worker of the {self.hand} hand is gone: {err}") from err
        self._pending = True

    def result(self) -> SolveResult:
        try:
            kind, payload = self._conn.recv()
        except (EOFError, OSError) as err:
            raise SolverError(
                f"split worker of the {self.hand} hand died (exit code {self._process.exitcode})"
            ) from err
        self._pending = False
        if kind != "ok":
            raise SolverError(f"split worker of the {self.hand} hand failed: {payload}")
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
