"""The margins file (``gfo check feasibility -o``): a results file whose per-step datasets are ``time`` and
the exact feasibility margins (:data:`~gfocli.results.layout.MARGIN_DATASETS`), without forces; root
attribute ``contents = "margins"`` (layout: ``docs/results.md``, "The margins file").

:class:`~gfocli.results.writer.ResultsWriter` writes it with ``forces=False``; this module says which
per-step datasets it has (:func:`margins_file_specs`) and fills a block of its steps (:func:`fill_rows`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..analysis.hands import joint_hands_from_rows
from ..model.contacts import ContactSet
from .layout import MARGINS_FILE_PROBLEM, Spec, margin_specs, step_specs
from .rows import fill_margins, fill_problem, margin_arrays, problem_arrays, stacked


def margins_file_specs(
    contacts: ContactSet, m: int, N: int, M: int, *, store_problem: bool, joint_types: Sequence[str] | None = None,
) -> dict[str, Spec]:
    """The per-step datasets of a margins file, in the order they are created: ``time``, the problem data
    with ``store_problem`` (:data:`~gfocli.results.layout.MARGINS_FILE_PROBLEM`, as a run stores them), the
    margins."""
    run = step_specs(contacts, m, N, M, store_problem=store_problem, nq=None, joint_types=joint_types)
    kept = ("time", *(MARGINS_FILE_PROBLEM if store_problem else ()))
    return {name: run[name] for name in kept} | margin_specs(contacts.n, N)


def fill_rows(
    b: dict[str, NDArray[Any]], steps: Sequence[tuple[Any, ...]], *, store_problem: bool,
    hand_rows: Any, by_name: NDArray[np.bool_],
) -> NDArray[np.bool_]:
    """Put a block of steps (``(time, problem, None, None, None, margins)`` each, as
    :meth:`~gfocli.results.writer.ResultsWriter.write_step` keeps them) into the buffers ``b``; returns the
    joints of each hand over the block (M, N), from the steps' Jacobians (``joint/hand``)."""
    B = len(steps)
    times, problems, _, _, _, margins = zip(*steps, strict=True)
    s = slice(0, B)
    b["time"][s] = times
    fill_margins(b, s, margin_arrays(margins))
    if store_problem:  # a margins file stores the limits and the active set with the problem data only
        arrays = problem_arrays(problems)
        fill_problem(b, s, **arrays, store_problem=True)
        J = arrays["J"]
    else:
        J = stacked([p.J for p in problems])
    return joint_hands_from_rows(J, hand_rows, by_name).any(axis=0)


__all__ = ["fill_rows", "margins_file_specs"]
