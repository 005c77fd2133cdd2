"""``gfo run`` a block of steps at a time: the builder's block of problems, the solver's compiled block of
warm steps, the writer's block of rows (:mod:`gfocli.run` drives it).

A block is the builder's (:meth:`gfocli.build.builder.ProblemBuilder.block`, 128 steps): its G, J and tau_e
come stacked from one pass of the kinematics; the sequence solver takes its common steps, warm steps of an
unchanged structure, in one compiled call (:meth:`~gfocli.solvers.sequence.SequenceSolver.solve_block`)
and every other step (the first, a cold start after an infeasible step, a structure or a G that changed,
a numerical failure) one by one by :meth:`~gfocli.solvers.sequence.SequenceSolver.solve`, as a run step
by step would; the writer gets the block's rows at once
(:meth:`~gfocli.results.writer.ResultsWriter.write_block`). The file is the one a run step by step writes
(tested bitwise but for the solve times): a step the compiled block takes is the step the per-step warm
path would take. A step of a compiled call gets its share of the call's wall time in proportion to the
processor cycles the kernel counted around it (``solver/solve_time``).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .model.problem import GraspProblem
from .model.solve_result import SolveResult, Status
from .results.step_rows import RowsGeometry, StepRows
from .solvers.sequence import SequenceSolver
from .solvers.solve import block_step_result, status_of

Array = NDArray[np.float64]
#: :data:`gfocli.run.StepCallback` (spelled out here: the run loop imports this module, not the reverse)
StepCallback = Callable[[int, float, "SolveResult | None"], None]


@dataclass
class BlockRows:
    """What :meth:`BlockRunner.solve` made of a block: the rows of its steps done (None: none), the wall
    time building and solving them [s]; ``interrupted`` (a KeyboardInterrupt) or ``error`` (what a step
    raised, e.g. a contact point on its normal's target) when the block ended early, for the caller to
    raise once the rows done are written."""

    rows: StepRows | None
    build_time: float
    solve_time: float
    interrupted: bool = False
    error: Exception | None = None


class BlockRunner:
    """Solves the steps of a run block by block.

    Args:
        builder: a :class:`~gfocli.build.builder.ProblemBuilder` (what has ``block``).
        sequence: the run's sequence solver.
        label: the solver label the results carry.
        torque_limits: False solves with every torque constraint inactive (``gfo run --no-torque-limits``).
        geometry: also give each block's world geometry (files that store it).
        max_steps: the most steps of one call of :meth:`solve` (the run's ``flush_every_steps`` halved, as
            the writer hands its blocks over: a step solved is on disk as soon as a run step by step would
            put it there, however small the flush period).
    """

    def __init__(self, builder: Any, sequence: SequenceSolver, label: str, *, torque_limits: bool,
                 geometry: bool, max_steps: int | None = None) -> None:
        self.builder = builder
        self.max_steps = max_steps
        self.sequence = sequence
        self.label = label
        self.torque_limits = torque_limits
        self.geometry = geometry
        self._limits = tuple(np.asarray(v, dtype=float) for v in builder.tau_limits())  # the same at every step
        self._limit_rows: tuple[Array, ...] = ()  # stacked for the largest block so far (a block takes a slice)
        self._template: GraspProblem | None = None  # the last problem solved one by one

    @property
    def weights(self) -> Any:
        """The weights of the run's problems (those of the last problem solved one by one)."""
        if self._template is None:
            raise RuntimeError("no step solved yet")
        return self._template.weights

    def solve(self, k0: int, total: int, on_step: StepCallback | None = None) -> BlockRows:
        """Solve steps ``k0, k0 + 1, ...`` to the end of the builder's block that holds ``k0`` (at most to
        ``total``, at most ``max_steps``). A KeyboardInterrupt or an error of a step ends the block early:
        the rows of the steps done are kept (:class:`BlockRows`)."""
        b = self.builder
        t0 = time.perf_counter()
        blk = b.block(k0)
        stop = min(blk.stop, total, k0 + self.max_steps if self.max_steps else total)
        B = stop - k0
        sl = slice(k0 - blk.start, stop - blk.start)
        G, J, tau_e = blk.G[sl], blk.J[sl], blk.tau_e[sl]
        h_e = b.h_e[k0:stop]
        if not self._limit_rows or self._limit_rows[0].shape[0] < B:
            self._limit_rows = tuple(_rows(v, B) for v in self._limits)
        tau_L, tau_H = (v[:B] for v in self._limit_rows)
        trusted = bool(blk.finite[sl].all()) and bool((blk.bad_point[sl] < 0).all())
        nm, N = G.shape[2], J.shape[2]
        out = np.full((B, nm + 3 * N), np.nan)
        stats = np.full((B, 6), np.nan)  # the block kernel's, with each step's cycles
        status = np.zeros(B, dtype=np.int8)
        solve_time = np.zeros(B)
        iterations_initial = np.zeros(B, dtype=np.int64)
        n_active = np.zeros(B, dtype=np.int64)
        active = np.zeros((B, 2 * N), dtype=bool)
        limiting = {}
        times = b.times
        build = time.perf_counter() - t0
        solve = 0.0
        steps = (G, h_e, J, tau_e, tau_L, tau_H)
        i = 0
        interrupted = False
        error: Exception | None = None
        try:
            while i < B:
                template = self._template
                if trusted and template is not None:
                    t1 = time.perf_counter()
                    j = self.sequence.solve_block(template, steps, i, out, stats)
                    if j > i:
                        dt = time.perf_counter() - t1
                        solve += dt
                        status[i:j] = status_of(stats[i:j, 0])
                        solve_time[i:j] = _shares(dt, stats[i:j, 5])
                        n_active[i:j] = template.n_active
                        active[i:j] = template.active
                        i, taken = j, i  # done before the callbacks: an interrupt there keeps the steps
                        if on_step is not None:
                            for k in np.flatnonzero(status[taken:j] != Status.OPTIMAL) + taken:
                                on_step(k0 + int(k), float(times[k0 + k]),
                                        block_step_result(out[k], stats[k], nm, int(n_active[k]), self.label,
                                                          float(solve_time[k])))
                            on_step(k0 + j - 1, float(times[k0 + j - 1]), None)
                        continue
                t1 = time.perf_counter()
                problem = b.problem(k0 + i)
                if not self.torque_limits:
                    problem = problem.without_torque_limits()
                t2 = time.perf_counter()
                result = self.sequence.solve(problem)
                t3 = time.perf_counter()
                build += t2 - t1
                solve += t3 - t2
                self._template = problem
                out[i, :nm], out[i, nm:nm + N], out[i, nm + N:] = result.c, result.tau, result.tau_R
                stats[i, 1:5] = result.iterations, result.objective, result.kkt_residual, result.lambda_min
                status[i] = int(result.status)
                solve_time[i] = result.solve_time
                iterations_initial[i] = result.iterations_initial
                n_active[i] = result.n_active
                active[i] = problem.active
                if result.limiting.contacts or result.limiting.constraints:
                    limiting[i] = result.limiting
                i += 1
                if on_step is not None:
                    on_step(k0 + i - 1, float(times[k0 + i - 1]), result)
        except KeyboardInterrupt:
            interrupted = True
        except Exception as err:  # raised by the caller once the steps before are written
            error = err
        if i == 0:
            return BlockRows(None, build, solve, interrupted, error)
        t1 = time.perf_counter()
        d = slice(0, i)
        geometry = None
        if self.geometry:
            stop_i = k0 + i
            geometry = RowsGeometry(
                q=np.asarray(b.trajectory.q[k0:stop_i], dtype=float), contact_position=blk.points[sl][d],
                contact_frame=blk.frames[sl][d], object_position=b.object_position[k0:stop_i],
                object_rotation=b.object_rotation[k0:stop_i],
            )
        rows = StepRows(
            times=np.asarray(times[k0:k0 + i], dtype=float), G=G[d], J=J[d], h_e=h_e[d], tau_e=tau_e[d],
            tau_L=tau_L[d], tau_H=tau_H[d], active=active[d], c=out[d, :nm], tau=out[d, nm:nm + N],
            tau_R=out[d, nm + N:], status=status[d], objective=stats[d, 2], kkt_residual=stats[d, 3],
            lambda_min=stats[d, 4], solve_time=solve_time[d], iterations=stats[d, 1].astype(np.int64),
            iterations_initial=iterations_initial[d], n_active=n_active[d], limiting=limiting, geometry=geometry,
        )
        build += time.perf_counter() - t1
        return BlockRows(rows, build, solve, interrupted, error)


def _shares(dt: float, ticks: Array) -> Array:
    """A compiled call's wall time ``dt`` [s] split between its steps in proportion to their cycle counts
    (the kernel's ``stats[:, 5]``); equal shares where the processor has no cycle counter."""
    total = float(ticks.sum())
    if not (total > 0.0 and np.isfinite(total) and (ticks >= 0).all()):
        return np.full(ticks.size, dt / ticks.size)
    return dt * (ticks / total)


def _rows(v: Array, B: int) -> Array:
    """(N,) limits as a read-only C-contiguous (B, N) array (the compiled block's argument types)."""
    a = np.ascontiguousarray(np.broadcast_to(v, (B, v.size)), dtype=float)  # a copy: broadcast is strided
    a.setflags(write=False)
    return a


__all__ = ["BlockRows", "BlockRunner"]
