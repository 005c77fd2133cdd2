"""Compile, or load from numba's on-disk cache, the kernels a run uses, before its first step."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import numpy as np

from ..model.contacts import ContactSet
from ..model.grasp import grasp_matrix
from ..model.problem import GraspProblem
from . import kernels
from .sequence import SequenceSolver
from .settings import SolverSettings

#: what the first compile of a run's kernels costs on a 2-core machine, said on the terminal (measured: 45 s of
#: CPU for Newton, 64 s for the gradient flow, which also compiles Newton's finish; more under load)
#: a warm-up still running after this long [s] is compiling, not loading from the cache (0.3-1 s)
COMPILING_AFTER_S = 2.0
#: while compiling, a progress line this often [s]
PROGRESS_EVERY_S = 15.0


def warm_up(method: str = "newton", notice: Callable[[str], None] | None = None) -> None:
    """Compile, or load from numba's on-disk cache, the kernels a run uses, on a two-finger pinch: a cold
    step (phase I, then the optimiser) and a warm one. ``gfo run`` calls it during start-up, so that the
    first step's solve time is the step's and not the compiler's.

    ``notice`` (a line for the user) is called when the warm-up takes longer than a cache load, i.e. numba
    is compiling (the first run on a machine, or after gfocli's kernels changed): once at
    :data:`COMPILING_AFTER_S`, then every :data:`PROGRESS_EVERY_S` with the time so far, and at the end.
    """
    if method not in ("newton", "gradient-flow"):
        return
    if notice is None:
        _solve_a_pinch(method)
        return
    start = time.monotonic()
    done = threading.Event()
    said = threading.Event()

    def tell() -> None:
        if done.wait(COMPILING_AFTER_S):
            return
        said.set()
        notice("compiling the solver's kernels once (about a minute on a 2-core machine); numba caches them, so "
               "later runs start in about a second")
        while not done.wait(PROGRESS_EVERY_S):
            notice(f"  ... still compiling, {time.monotonic() - start:.0f} s")

    ticker = threading.Thread(target=tell, name="gfocli-compile-notice", daemon=True)
    ticker.start()
    try:
        _solve_a_pinch(method)
    finally:
        done.set()
        ticker.join()
    if said.is_set():
        notice(f"  compiled in {time.monotonic() - start:.0f} s")


def _solve_a_pinch(method: str) -> None:
    """A cold and a warm step of a two-finger pinch with ``method``: every kernel such a run calls."""
    cs = ContactSet(("pcwf", "pcwf"), np.array([0.5, 0.5]), np.array([0.01, 0.01]))
    x, z = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])
    # contact frames with z along the inward normals +x (left finger) and -x (right finger)
    R_left = np.column_stack([z, np.cross(x, z), x])
    R_right = np.column_stack([z, np.cross(-x, z), -x])
    G = grasp_matrix(cs, np.array([[-0.04, 0.0, 0.0], [0.04, 0.0, 0.0]]), np.stack([R_left, R_right]))
    J = np.zeros((cs.nm, 2))
    J[2, 0] = J[5, 1] = 0.05
    problem = GraspProblem(cs, G, J, np.array([0.0, 0.0, 4.9, 0.0, 0.0, 0.0]), np.zeros(2), -np.ones(2),
                           np.ones(2))
    seq = SequenceSolver(SolverSettings(method=method))
    for _ in range(2):
        seq.solve(problem)


def load_warm_kernel() -> None:
    """Load (or compile) the warm-step kernel alone, with the argument types of a run's warm steps, by one
    call without history that returns at once: what the first warm step of a run loads (``gfo bench run``
    measures it as part of the start-up floor)."""

    def frozen(a: np.ndarray) -> np.ndarray:  # the types of a problem's arrays (C-contiguous, read-only)
        a = np.ascontiguousarray(a)
        a.setflags(write=False)
        return a

    nm, N = 6, 3
    ints, floats = kernels.pack({name: np.zeros((0, 4) if name in ("pidx", "ct_local", "pscale") else 0)
                                 for name in (*kernels.layout.INT_FIELDS, *kernels.layout.FLOAT_FIELDS)})
    config = kernels.warm_config(np.zeros(kernels.N_OPTS), False, floats, np.zeros((6, nm)), np.zeros((nm, 6)))
    state = np.zeros(kernels.STATE_HEAD + 2 * nm)  # no past optimum: the kernel returns at once
    used = kernels.warm_step(
        config, ints, state, frozen(np.zeros((6, nm))), frozen(np.zeros(6)), frozen(np.zeros((nm, N))),
        frozen(np.zeros(N)), frozen(np.zeros(N)), frozen(np.zeros(N)), frozen(np.zeros(2 * N, dtype=bool)),
        np.empty(nm + 3 * N),
    )[0]
    if used != kernels.NO_CANDIDATE:
        raise RuntimeError(f"the warm step without history returned {used}, expected {kernels.NO_CANDIDATE}")
