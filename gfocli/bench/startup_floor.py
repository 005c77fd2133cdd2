"""The start-up no ``gfo run`` can do without, as a program: ``python -m gfocli.bench.startup_floor``.

It imports the libraries every run uses (numpy, pinocchio, h5py, PyYAML, click, numba) and loads the
kernel of the run's blocks of warm steps and the blocks' compiled geometry from numba's disk cache (one
call each, on nothing, that returns at once), then exits.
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
    import numpy  # noqa: F401
    import pinocchio  # noqa: F401
    import yaml  # noqa: F401

    from ..build.state_kernel import compile_block
    from ..solvers.warmup import load_warm_kernel

    load_warm_kernel()
    compile_block()  # the blocks' compiled geometry, which every run loads too


if __name__ == "__main__":
    load()
