"""gfocli: grasping force optimisation for multi-arm robots with multifingered hands.

Implements Lippiello, Siciliano, Villani, "A Grasping Force Optimization Algorithm for Multiarm Robots
With Multifingered Hands", IEEE T-RO 29(1), 2013, and goes beyond it (an exact Newton solver, an exact
feasibility margin).
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("gfocli")
except PackageNotFoundError:  # running from a source tree that was not installed
    __version__ = "0.1.0"

__all__ = ["__version__"]
