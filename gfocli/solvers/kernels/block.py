"""A block of a sequence's warm steps in one call (:func:`warm_block_newton`): the loop over steps of
:func:`.entry.warm_step_newton`, the warm starts chained in ``state`` inside the kernel, ending at the
first step the warm step cannot take."""

from __future__ import annotations

import math
import platform

from llvmlite import ir
from numba.core import cgutils, types
from numba.extending import intrinsic

from .codes import NUMERICAL
from .entry import warm_step_newton
from .jit import kernel

#: x86's time-stamp counter is readable from user code; elsewhere LLVM's readcyclecounter may read a
#: register user code may not (ARM's PMCCNTR_EL0 with older LLVMs: SIGILL), so the counter is x86 only
HAS_CYCLE_COUNTER = platform.machine().lower() in ("x86_64", "amd64", "i386", "i686", "x86")


@intrinsic
def cycles(typingctx):  # type: ignore[no-untyped-def]  # pragma: no cover
    """The processor's cycle counter (LLVM's ``llvm.readcyclecounter``: the time-stamp counter on x86;
    0 on other processors, :data:`HAS_CYCLE_COUNTER`), to split a block's measured time between its steps."""
    sig = types.int64()

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        if not HAS_CYCLE_COUNTER:
            return context.get_constant(types.int64, 0)
        fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(ir.IntType(64), []),
                                            "llvm.readcyclecounter")
        return builder.call(fn, [])

    return sig, codegen


@kernel
def warm_block_newton(config, ints, state, G, h_e, J, tau_e, tau_L, tau_H, active, start, out, stats):
    """Steps ``start, start + 1, ...`` of stacked arrays (``G`` (T, 6, nm), ``h_e`` (T, 6), ``J`` (T, nm, N),
    ``tau_e``, ``tau_L``, ``tau_H`` (T, N)), each one :func:`.entry.warm_step_newton` call on the same
    ``config``, ``ints``, ``state`` and ``active``, until the first step it does not finish: no strictly
    feasible candidate, a structure that changed, a stale pseudo-inverse, a numerical failure or a
    non-finite cost, the cases where :func:`gfocli.solvers.solve.warm_solve` gives None. That step leaves
    ``state`` as it was (warm_step_newton's contract), so the caller takes it by the full path and may
    call again from the next.

    ``out[k] = [c (nm), tau (N), tau_R (2N)]`` and ``stats[k] = [code, iterations, Phi, kkt, lambda_min]``
    of every step taken, and with a sixth column the step's cycles (:func:`cycles`: what the caller splits
    the block's time by). Returns (the index of the first step not taken, T when every one was; the warm
    step's candidate index or code < 0 there, 0 at T).
    """
    T = G.shape[0]
    timed = stats.shape[1] > 5
    for k in range(start, T):
        t0 = cycles()
        used, code, iters, phi, kkt, lam = warm_step_newton(config, ints, state, G[k], h_e[k], J[k], tau_e[k],
                                                            tau_L[k], tau_H[k], active, out[k])
        if used < 0 or code == NUMERICAL or not math.isfinite(phi):
            return k, used
        row = stats[k]
        row[0] = code
        row[1] = iters
        row[2] = phi
        row[3] = kkt
        row[4] = lam
        if timed:
            row[5] = cycles() - t0
    return T, 0
