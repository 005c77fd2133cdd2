"""Which contacts and joints belong to which hand, and the load-sharing coefficients (eqs. 34-35).

Shared by the single-hand split (it splits the problem by hand) and the results file (it records each
step's load sharing): one place for the rule.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .contacts import ContactSet

Array = NDArray[np.float64]

#: the hands, in the order of c = [c_r; c_l]
HANDS = ("right", "left")


def joint_hands(contacts: ContactSet, J: Array, joint_names: tuple[str, ...]) -> NDArray[np.bool_]:
    """Which hand each joint belongs to, (2, N) bool over :data:`HANDS`.

    A joint belongs to a hand when its column of J is nonzero on a row of one of that hand's contacts
    (a joint moving contacts of both hands belongs to both). A joint that moves no contact falls back to its
    name: ``right...`` or ``left...``.
    """
    rows = np.array([contacts.c_mask(contacts.hand_mask(hand)) for hand in HANDS], dtype=np.float64)
    return joint_hands_from_rows(J, rows, hands_by_name(joint_names, J.shape[1]))


def hands_by_name(joint_names: tuple[str, ...], N: int) -> NDArray[np.bool_]:
    """Hands (2, N) by joint name: ``right...`` or ``left...``."""
    out = np.zeros((2, N), dtype=bool)
    for j, name in enumerate(joint_names):
        for h, hand in enumerate(HANDS):
            out[h, j] = name.lower().startswith(hand)
    return out


def joint_hands_from_rows(J: Array, hand_rows: Array, by_name: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """``hand_rows`` (2, nm) is 1 on the rows of c of each hand's contacts."""
    out = (hand_rows @ np.abs(J)) > 0
    free = ~(out[0] | out[1])
    if free.any():
        out[:, free] = by_name[:, free]
    return out


def load_sharing(residual: Array, hands: NDArray[np.bool_]) -> Array:
    """Load-sharing coefficients ``delta_h / (delta_r + delta_l)`` (2,) [-], Section VI-D, eq. (35).

    Args:
        residual: residual torques ``[tau - tau_L; tau_H - tau]`` (2N,) [N m], infinite where a joint is
            unlimited.
        hands: joint-to-hand masks (2, N) over :data:`HANDS`.

    ``delta_h`` is the minimum residual torque over the limited joints of hand h; both coefficients are NaN
    when a hand has no limited joint or the residuals are NaN (infeasible step).
    """
    N = hands.shape[1]
    per_joint = np.minimum(residual[:N], residual[N:])
    delta = np.where(hands, per_joint, np.inf).min(axis=1)  # NaN residuals propagate
    total = delta[0] + delta[1]
    if not np.isfinite(total) or total == 0:
        return np.full(2, np.nan)
    return delta / total
