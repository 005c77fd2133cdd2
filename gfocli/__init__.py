"""gfocli: grasping force optimisation for multi-arm robots with multifingered hands.

Implements Lippiello, Siciliano, Villani, "A Grasping Force Optimization Algorithm for Multiarm Robots
With Multifingered Hands", IEEE T-RO 29(1), 2013, and goes beyond it (an exact Newton solver, an exact
feasibility margin).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .results import ResultsFile

__all__ = ["__version__", "open_results"]


def __getattr__(name: str) -> Any:
    """``__version__``, looked up on first use (importlib.metadata costs start-up time ``gfo --help`` does
    not need)."""
    if name != "__version__":
        raise AttributeError(f"module 'gfocli' has no attribute {name!r}")
    from importlib.metadata import PackageNotFoundError, version

    try:
        value = version("gfocli")
    except PackageNotFoundError:  # running from a source tree that was not installed
        value = "0.1.0"
    globals()["__version__"] = value
    return value


def open_results(path: Any) -> ResultsFile:
    """Open a results file for reading: ``gfocli.open_results("run.h5").to_xarray()``.

    The same as :func:`gfocli.results.open_results` (a context manager; see ``docs/python-api.md``). h5py
    and the results module are imported on the first call, so ``import gfocli`` stays light.
    """
    from .results import open_results as _open

    return _open(path)
