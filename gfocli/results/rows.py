"""Rows of a block of steps that a run's file and a margins file fill alike: the problem data (limits, G,
J, tau_e, h_e, the active set) and the exact margins. Each takes the writer's buffers ``b`` and the
block's steps, stacked once."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..model.problem import GraspProblem
from .layout import MARGIN_DATASETS


def stacked(arrays: Any) -> NDArray[Any]:
    """Equal-shape arrays stacked along a new first axis: ``np.array`` of the list, which copies in one C
    loop (``np.stack`` is three times slower on the 500 small rows of a block)."""
    return np.array(arrays)


def fill_problem(b: dict[str, NDArray[Any]], problems: Sequence[GraspProblem], G: NDArray[Any], J: NDArray[Any],
                 *, store_problem: bool) -> None:
    """The limits and the active set of every step, and with ``store_problem`` G, J, tau_e and h_e (G and J
    already stacked: the caller needs them too)."""
    B = len(problems)
    b["joint/tau_lower"][:B] = stacked([p.tau_L for p in problems])
    b["joint/tau_upper"][:B] = stacked([p.tau_H for p in problems])
    b["problem/active"][:B] = stacked([p.active for p in problems])
    if store_problem:
        b["problem/grasp_matrix"][:B] = G
        b["problem/jacobian"][:B] = J
        b["problem/tau_external"][:B] = stacked([p.tau_e for p in problems])
        b["problem/wrench"][:B] = stacked([p.h_e for p in problems])


def fill_margins(b: dict[str, NDArray[Any]], margins: Sequence[dict[str, Any]]) -> None:
    """The ``margin/`` rows of every step (:func:`gfocli.analysis.margins.margin_rows` each)."""
    B = len(margins)
    for name in MARGIN_DATASETS:
        b[name][:B] = stacked([m[name] for m in margins])


__all__ = ["fill_margins", "fill_problem", "stacked"]
