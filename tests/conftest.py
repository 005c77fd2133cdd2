"""Shared pytest configuration: hypothesis profiles (``ci`` by default, ``full`` for long sweeps)."""

from __future__ import annotations

import os

from hypothesis import HealthCheck, settings

settings.register_profile(
    "ci", max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True
)
settings.register_profile("full", max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


import pytest  # noqa: E402


@pytest.fixture(scope="session", autouse=True)
def _compiled_kernels() -> None:
    """Compile (or load from numba's on-disk cache) the solver kernels once, before any test: tests that
    start ``gfo`` in a subprocess then load them from the cache instead of compiling under a timeout."""
    from problems import pinch_problem

    from gfocli.solvers import SequenceSolver, SolverSettings

    for method in ("newton", "gradient-flow"):
        seq = SequenceSolver(SolverSettings(method=method))
        for mass in (0.5, 0.5, 0.6):
            seq.solve(pinch_problem(mass=mass, limit=1.0))
