"""The exact feasibility margins of a step as rows of the results file (``gfo run --margins``, ``gfo check
feasibility -o``): :func:`gfocli.analysis.feasibility.load_margins`, the numbers ``gfo check feasibility``
prints, with their status codes and binding sets (layout: :data:`gfocli.results.layout.MARGIN_DATASETS`)."""

from __future__ import annotations

import numpy as np

from .feasibility import LoadMargin, LoadMargins

#: the status codes (as :data:`gfocli.results.layout.MARGIN_STATUS`, in this order)
MARGIN_STATUS = ("solved", "unbounded", "no-limits", "torque-infeasible", "cone-infeasible", "balance-infeasible",
                 "solver-error")


def status_code(status: str) -> int:
    """The code of a margin's status (``solver: ...`` -> ``solver-error``)."""
    return MARGIN_STATUS.index(status) if status in MARGIN_STATUS else MARGIN_STATUS.index("solver-error")


def margin_rows(margins: LoadMargins, n: int, N: int) -> dict[str, np.ndarray]:
    """The step's rows of the ``margin/`` datasets: each margin, its status code and its binding contacts
    (n,) and torque constraints (2N,) as masks."""
    out: dict[str, np.ndarray] = {}
    for which, m in (("force", margins.force), ("torque", margins.torque)):
        out |= _rows(which, m, n, N)
    return out


def _rows(which: str, m: LoadMargin, n: int, N: int) -> dict[str, np.ndarray]:
    contacts = np.zeros(n, dtype=bool)
    joints = np.zeros(2 * N, dtype=bool)
    for b in m.binding:
        if b.contact is not None:
            contacts[b.contact] = True
        elif b.constraint is not None:
            joints[b.constraint] = True
    return {
        f"margin/{which}": np.asarray(m.margin, dtype=np.float64),
        f"margin/{which}_status": np.asarray(status_code(m.status), dtype=np.int32),
        f"margin/{which}_binding_contact": contacts,
        f"margin/{which}_binding_joint": joints,
    }


__all__ = ["MARGIN_STATUS", "margin_rows", "status_code"]
