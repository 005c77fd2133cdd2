"""Compiled kernels of the per-step solve: Phi (eq. 18), its derivatives, and the structured Newton, flow
and phase-I loops, on the packed structure of a step.

Everything here is a pure function of contiguous float64/int64 arrays (and the :class:`.layout.Layout`
named tuple of them), compiled by numba with IEEE arithmetic (never an exception) and ``cache=True``: a
second process pays no compilation (:mod:`.jit`). The Python classes around them
(:mod:`gfocli.solvers.structure`, :mod:`gfocli.solvers.workspace`) pack a problem once per structure and
unpack the result; the readable dense formulation (:mod:`gfocli.model.cost`) is the oracle every kernel
is tested against.

- :mod:`.layout`: the packed structure, written once (what Python packs, what the kernels unpack);
- :mod:`.codes`: the return codes;
- :mod:`.barrier`: P's blocks, Phi, its gradient and Hessian blocks; :mod:`.linalg`: cluster factors, the
  6 x 6 Schur complement of the balance; :mod:`.line`: line searches to the boundary of P > 0;
- :mod:`.newton`, :mod:`.phase_one`, :mod:`.flow`: the three loops; :mod:`.entry`: what Python calls (one
  entry point per optimiser, so that a run compiles only the one it uses); :mod:`.block`: a block of warm
  steps of stacked arrays in one call.

The balance ``G c = h_e`` (eq. 1) is eliminated with a 6 x 6 Schur complement ``S = sum_C G_C H_C^-1
G_C^T``: the cost of an iteration is linear in the number of contacts for bounded cluster size.
"""

from . import jit  # noqa: F401 -- first: numba's cache of every kernel keyed by the whole package
from .block import warm_block_newton
from .codes import (
    CONVERGED,
    FEASIBLE,
    FINISHED,
    INFEASIBLE,
    MAX_ITER,
    MESSAGES,
    NO_CANDIDATE,
    NO_DESCENT,
    NUMERICAL,
    STALE_PINV,
    STRUCTURE_CHANGED,
    UNDECIDED,
)
from .entry import (
    compiled_for,
    flow_packed,
    newton_packed,
    phase_one_packed,
    solve_flow,
    solve_newton,
    solve_packed,
    warm_step,
    warm_step_flow,
    warm_step_newton,
)
from .layout import N_OPTS, STATE_HEAD, STATE_HISTORY, Layout, options, pack, unpack, warm_config

__all__ = [
    "CONVERGED", "FEASIBLE", "FINISHED", "INFEASIBLE", "MAX_ITER", "MESSAGES", "NO_CANDIDATE", "NO_DESCENT",
    "NUMERICAL", "N_OPTS", "STALE_PINV", "STATE_HEAD", "STATE_HISTORY", "STRUCTURE_CHANGED", "UNDECIDED", "Layout",
    "compiled_for", "flow_packed", "newton_packed", "options", "pack", "phase_one_packed", "solve_flow",
    "solve_newton", "solve_packed", "unpack", "warm_block_newton", "warm_config", "warm_step", "warm_step_flow",
    "warm_step_newton",
]
