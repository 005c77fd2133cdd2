"""Rows of a block of steps that a run's file and a margins file fill alike: the problem data (limits, G,
J, tau_e, h_e, the active set) and the exact margins. Each takes the writer's buffers ``b`` and the
block's steps, stacked once."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..model.problem import GraspProblem
from .layout import MARGIN_DATASETS


def stacked(arrays: Any) -> NDArray[Any]:
    """Equal-shape arrays stacked along a new first axis: ``np.array`` of the list, which copies in one C
    loop (``np.stack`` is three times slower on the 500 small rows of a block)."""
    return np.array(arrays)


def fill_problem(b: dict[str, NDArray[Any]], s: slice, *, tau_L: NDArray[Any], tau_H: NDArray[Any],
                 active: NDArray[Any], G: NDArray[Any], J: NDArray[Any], tau_e: NDArray[Any], h_e: NDArray[Any],
                 store_problem: bool) -> None:
    """The limits and the active set of the steps of rows ``s`` (each array stacked over them), and with
    ``store_problem`` G, J, tau_e and h_e."""
    b["joint/tau_lower"][s] = tau_L
    b["joint/tau_upper"][s] = tau_H
    b["problem/active"][s] = active
    if store_problem:
        b["problem/grasp_matrix"][s] = G
        b["problem/jacobian"][s] = J
        b["problem/tau_external"][s] = tau_e
        b["problem/wrench"][s] = h_e


def problem_arrays(problems: Sequence[GraspProblem]) -> dict[str, NDArray[Any]]:
    """The arrays :func:`fill_problem` takes, stacked from single steps' problems."""
    return {name: stacked([getattr(p, name) for p in problems])
            for name in ("tau_L", "tau_H", "active", "G", "J", "tau_e", "h_e")}


def fill_margins(b: dict[str, NDArray[Any]], s: slice, margins: Mapping[str, NDArray[Any]]) -> None:
    """The ``margin/`` rows of the steps of rows ``s`` (each of :data:`MARGIN_DATASETS` stacked over them)."""
    for name in MARGIN_DATASETS:
        b[name][s] = margins[name]


def margin_arrays(margins: Sequence[Mapping[str, Any]]) -> dict[str, NDArray[Any]]:
    """The arrays :func:`fill_margins` takes, stacked from single steps' margin rows
    (:func:`gfocli.analysis.margins.margin_rows` each)."""
    return {name: stacked([m[name] for m in margins]) for name in MARGIN_DATASETS}


__all__ = ["fill_margins", "fill_problem", "margin_arrays", "problem_arrays", "stacked"]
