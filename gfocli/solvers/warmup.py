"""Compile, or load from numba's on-disk cache, the kernels a run uses, before its first step."""

from __future__ import annotations

import importlib
import os
import re
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence

import numpy as np

from ..model.contacts import ContactSet
from ..model.grasp import grasp_matrix
from ..model.problem import GraspProblem
from . import kernels
from .initial_point import phase_one
from .sequence import SequenceSolver
from .settings import SolverSettings
from .workspace import Workspace

#: what the first compile of a run's kernels costs on a 2-core machine, said on the terminal (measured for
#: Newton: 25-28 s of CPU in this process and 14-19 s in the helper compiling phase I beside it; 38 s of wall
#: time for the README's first run at a load average of 2.6, more under load: docs/performance.md)
#: a warm-up still running after this long [s] is compiling, not loading from the cache (0.3-1 s)
COMPILING_AFTER_S = 2.0
#: while compiling, a progress line this often [s]
PROGRESS_EVERY_S = 15.0


def warm_up(method: str = "newton", notice: Callable[[str], None] | None = None, also: Sequence[str] = (),
            blocks: bool = True) -> None:
    """Compile, or load from numba's on-disk cache, the kernels a run uses, on a two-finger pinch: a cold
    step (phase I, then the optimiser) and a warm one; a first compile runs phase I's in a helper process
    on the second core (:func:`_solve_a_pinch`). ``gfo run`` calls it during start-up, so that the
    first step's solve time is the step's and not the compiler's.

    ``notice`` (a line for the user) is called when the warm-up takes longer than a cache load, i.e. numba
    is compiling (the first run on a machine, or after gfocli's kernels changed): once at
    :data:`COMPILING_AFTER_S`, then every :data:`PROGRESS_EVERY_S` with the time so far, and at the end.
    ``blocks``: also the kernel of a run's blocks of warm steps (Newton; not needed by the online API).
    ``also``: more compile functions, as ``"module:function"`` (``gfo run`` gives its blocks' compiled
    geometry, :func:`gfocli.build.state_kernel.compile_block`): run by the helper after phase I on a first
    run, then here (a load from the cache it filled; a compile here when there was no helper).
    """
    if method not in ("newton", "gradient-flow"):
        return
    if notice is None:
        _solve_a_pinch(method, also, blocks)
        return
    start = time.monotonic()
    done = threading.Event()
    said = threading.Event()

    def tell() -> None:
        if done.wait(COMPILING_AFTER_S):
            return
        said.set()
        notice("compiling the solver's kernels once (30-60 s on a 2-core machine, in two processes); "
               "numba caches them, so later runs start in about a second")
        while not done.wait(PROGRESS_EVERY_S):
            notice(f"  ... still compiling, {time.monotonic() - start:.0f} s")

    ticker = threading.Thread(target=tell, name="gfocli-compile-notice", daemon=True)
    ticker.start()
    try:
        _solve_a_pinch(method, also, blocks)
    finally:
        done.set()
        ticker.join()
    if said.is_set():
        notice(f"  compiled in {time.monotonic() - start:.0f} s")


def _solve_a_pinch(method: str, also: Sequence[str] = (), blocks: bool = True) -> None:
    """A cold and a warm step of a two-finger pinch with ``method``: every kernel such a run calls.

    When phase I is not in numba's cache (the first run), a second process compiles it
    (:func:`compile_phase_one`) while this one compiles the optimiser's kernels from a known strictly
    feasible start (:func:`_compile_optimiser`); numba's cache files are shared on disk, so the steps
    below then load phase I from it. Should the helper fail, they compile it here: slower, not wrong."""
    problem = _pinch()
    helper = _start_helper(_helper_work(also)) if _needs_compile(kernels.phase_one_packed) else None
    try:
        if helper is not None:
            _compile_optimiser(problem, method, blocks)
            helper.wait(timeout=HELPER_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        pass
    finally:
        if helper is not None and helper.poll() is None:  # interrupted, or stuck: not left behind
            helper.kill()
            helper.wait()
    seq = SequenceSolver(SolverSettings(method=method))
    for _ in range(2):
        seq.solve(problem)
    if blocks:
        _solve_a_block(seq, problem)
    for ref in also:  # loaded from the cache the helper filled, or compiled here (no helper: phase I cached)
        module, _, function = ref.partition(":")
        getattr(importlib.import_module(module), function)()


#: how long the warm-up waits for the helper compiling phase I [s] before compiling it itself
HELPER_TIMEOUT_S = 600.0


def _pinch() -> GraspProblem:
    """A two-finger pinch holding 0.5 kg: two PCWF contacts (friction 0.5) facing each other along x, one
    joint each pushing its finger along its normal, torque limits of 1 N m."""
    cs = ContactSet(("pcwf", "pcwf"), np.array([0.5, 0.5]), np.array([0.01, 0.01]))
    x, z = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])
    # contact frames with z along the inward normals +x (left finger) and -x (right finger)
    R_left = np.column_stack([z, np.cross(x, z), x])
    R_right = np.column_stack([z, np.cross(-x, z), -x])
    G = grasp_matrix(cs, np.array([[-0.04, 0.0, 0.0], [0.04, 0.0, 0.0]]), np.stack([R_left, R_right]))
    J = np.zeros((cs.nm, 2))
    J[2, 0] = J[5, 1] = 0.05
    return GraspProblem(cs, G, J, np.array([0.0, 0.0, 4.9, 0.0, 0.0, 0.0]), np.zeros(2), -np.ones(2), np.ones(2))


#: a strictly feasible point of :func:`_pinch`: each finger squeezes with 10 N along its normal (a torque of
#: 0.5 N m of its 1) and carries half the weight, 2.45 N, along its contact frame's x (world z), within its
#: friction cone (0.5 x 10 N)
PINCH_START = np.array([2.45, 0.0, 10.0, 2.45, 0.0, 10.0])


def _compile_optimiser(problem: GraspProblem, method: str, blocks: bool = True) -> None:
    """Compile the step and warm-step kernels of ``method`` without phase I: a sequence whose history holds
    a strictly feasible point takes the full path from it (the step kernel), then the warm path (the
    warm-step kernel), with the argument types of a run's steps."""
    seq = SequenceSolver(SolverSettings(method=method))
    seq.workspace.push(PINCH_START.copy())
    for _ in range(2):
        seq.solve(problem)
    if blocks:
        _solve_a_block(seq, problem)


def _solve_a_block(seq: SequenceSolver, problem: GraspProblem) -> None:
    """Two more warm steps of ``problem`` in one compiled block (Newton: ``gfo run``'s block of warm steps,
    :meth:`SequenceSolver.solve_block`), with the argument types of a run's blocks."""
    if seq.settings.method != "newton":
        return
    T = 2
    steps = []
    for a in (problem.G, problem.h_e, problem.J, problem.tau_e, problem.tau_L, problem.tau_H):
        block = np.ascontiguousarray(np.broadcast_to(a, (T, *a.shape)), dtype=float).copy()
        block.setflags(write=False)
        steps.append(block)
    out = np.empty((T, problem.nm + 3 * problem.N))
    stats = np.empty((T, 5))
    seq.solve_block(problem, tuple(steps), 0, out, stats)


def compile_phase_one() -> None:
    """Compile (or load) phase I's kernel alone, with the argument types of a run's cold step, as
    :func:`~gfocli.solvers.solve.solve` calls it: what the warm-up's helper process does."""
    problem = _pinch()
    ws = Workspace()
    ws.structure_for(problem)
    phase_one(problem, ws.G_pinv(problem.G) @ problem.h_e, ws, 1.0)


def _helper_work(also: Sequence[str]) -> str:
    """The helper's Python: phase I's compile, then each ``"module:function"`` of ``also``."""
    calls = ["compile_phase_one()"]
    for ref in also:
        module, _, function = ref.partition(":")
        if not (re.fullmatch(r"[A-Za-z_][\w.]*", module) and function.isidentifier()):
            raise ValueError(f"{ref!r}: expected 'module:function'")
        calls.append(f"__import__('importlib').import_module({module!r}).{function}()")
    return "; ".join(calls)


def _start_helper(work: str = "compile_phase_one()") -> subprocess.Popen[bytes] | None:
    """A process compiling phase I (:func:`compile_phase_one`; ``work``: the call it makes, for the tests)
    into numba's on-disk cache, on another core, that ends with this one (:func:`die_with_parent`, also
    when this one is SIGKILLed); None when it cannot be started."""
    code = (f"from gfocli.solvers.warmup import compile_phase_one, die_with_parent; "
            f"die_with_parent({os.getpid()}); {work}")
    try:
        return subprocess.Popen(
            [sys.executable, "-c", code],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        )
    except OSError:
        return None


def die_with_parent(parent: int) -> None:
    """Make this (helper) process end when its parent ``parent`` does: on Linux by
    ``prctl(PR_SET_PDEATHSIG, SIGTERM)``, elsewhere by a daemon thread polling ``os.getppid()``; at once
    when the parent is already gone."""
    armed = False
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            armed = libc.prctl(1, int(signal.SIGTERM), 0, 0, 0) == 0  # 1: PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            armed = False
    if os.getppid() != parent:  # the parent died before the signal was armed
        os._exit(1)
    if not armed:
        def watch() -> None:
            while os.getppid() == parent:
                time.sleep(0.5)
            os._exit(1)

        threading.Thread(target=watch, name="gfocli-helper-watch", daemon=True).start()


def _needs_compile(dispatcher: object) -> bool:
    """Whether numba's on-disk cache lacks ``dispatcher`` for this machine and these kernel sources (no
    entry in its index under the current source stamp): the first run, or after the kernels changed. False
    when numba's internals are not the ones this reads (the warm-up then compiles in one process, as
    before)."""
    try:
        index = dispatcher._cache._cache_file._load_index()  # type: ignore[attr-defined]
        magic = dispatcher.targetctx.codegen().magic_tuple()  # type: ignore[attr-defined]
        return not any(key[1] == magic for key in index)
    except Exception:  # noqa: BLE001 -- another numba: no helper, nothing else changes
        return False


def load_warm_kernel() -> None:
    """Load (or compile) the kernel of ``gfo run``'s warm steps alone (the block of warm steps,
    :func:`kernels.warm_block_newton`), with the argument types of a run's blocks, by one call without
    history that returns at once: what the first block of a run loads (``gfo bench run`` measures it as
    part of the start-up floor)."""

    def frozen(a: np.ndarray) -> np.ndarray:  # the types of a block's arrays (C-contiguous, read-only)
        a = np.ascontiguousarray(a)
        a.setflags(write=False)
        return a

    nm, N = 6, 3
    ints, floats = kernels.pack({name: np.zeros((0, 4) if name in ("pidx", "ct_local", "pscale") else 0)
                                 for name in (*kernels.layout.INT_FIELDS, *kernels.layout.FLOAT_FIELDS)})
    config = kernels.warm_config(np.zeros(kernels.N_OPTS), False, floats, np.zeros((6, nm)), np.zeros((nm, 6)))
    state = np.zeros(kernels.STATE_HEAD + 2 * nm)  # no past optimum: the kernel returns at once
    stop, used = kernels.warm_block_newton(
        config, ints, state, frozen(np.zeros((1, 6, nm))), frozen(np.zeros((1, 6))), frozen(np.zeros((1, nm, N))),
        frozen(np.zeros((1, N))), frozen(np.zeros((1, N))), frozen(np.zeros((1, N))),
        frozen(np.zeros(2 * N, dtype=bool)), 0, np.empty((1, nm + 3 * N)), np.empty((1, 5)),
    )
    if stop != 0 or used != kernels.NO_CANDIDATE:
        raise RuntimeError(f"the warm block without history returned ({stop}, {used}), expected (0, "
                           f"{kernels.NO_CANDIDATE})")
