"""The start-up no ``gfo run`` can do without, as a program: ``python -m gfocli.bench.startup_floor``.

It imports the libraries every run uses (numpy, pinocchio, h5py, PyYAML, click, numba) and loads the
warm-step kernel from numba's disk cache (one call, with no history, that returns at once), then exits.
``gfo bench run`` times it in a child process from its start to its exit, as it times ``gfo run``: the
part of a run's wall time that no building, solving or writing can remove. With the bare pinocchio pass
it is the least a whole run can take (docs/performance.md).

The kernel is compiled here if its cache is missing or stale (about 40 s, once); ``gfo bench run`` runs
this once untimed first.
"""

from __future__ import annotations


def load() -> None:
    """Import what a run imports at least, and load the warm-step kernel (what the first warm step of a
    run loads)."""
    import click  # noqa: F401
    import h5py  # noqa: F401
    import numpy as np
    import pinocchio  # noqa: F401
    import yaml  # noqa: F401

    from ..solvers import kernels

    def frozen(a: np.ndarray) -> np.ndarray:  # the types of a problem's arrays (C-contiguous, read-only)
        a = np.ascontiguousarray(a)
        a.setflags(write=False)
        return a

    nm, N = 6, 3
    state = np.zeros(kernels.STATE_HEAD + 2 * nm)  # no past optimum: the kernel returns at once
    used = kernels.warm_step(
        np.zeros(kernels.CFG_HEAD + 12 * nm), np.zeros(1, dtype=np.int64), state, frozen(np.zeros((6, nm))),
        frozen(np.zeros(6)), frozen(np.zeros((nm, N))), frozen(np.zeros(N)), frozen(np.zeros(N)),
        frozen(np.zeros(N)), frozen(np.zeros(2 * N, dtype=bool)), np.empty(nm + 3 * N),
    )[0]
    if used != -1:
        raise RuntimeError(f"the warm step without history returned {used}, expected -1")


if __name__ == "__main__":
    load()
