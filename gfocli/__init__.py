"""gfocli: grasping force optimisation for multi-arm robots with multifingered hands.

Implements Lippiello, Siciliano, Villani, "A Grasping Force Optimization Algorithm for Multiarm Robots
With Multifingered Hands", IEEE T-RO 29(1), 2013, and goes beyond it (an exact Newton solver, an exact
feasibility margin).
"""

from typing import Any

__all__ = ["__version__"]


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
