"""Which contacts and joints belong to which hand, the wrench and share of the load each hand carries, and
the paper's load-sharing coefficients (eqs. 34-35, its torque-margin share).

A grasp has M >= 1 hands, named by the contacts' ``hand`` and ordered as they first appear among the
contacts (the paper's ``c = [c_1; ...; c_M]``). Shared by the single-hand split (it splits the problem by
hand) and the results file (it records each step's load sharing): one place for the rule.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from ..model.contacts import ContactSet

Array = NDArray[np.float64]

#: separator of the hands of a joint of several hands in ``joint/hand`` (``"a+b"``)
JOINT_HAND_SEPARATOR = "+"


def hand_names(hands: Sequence[str]) -> tuple[str, ...]:
    """The distinct hands of the contacts' ``hands``, in order of first appearance."""
    return tuple(dict.fromkeys(hands))


def contact_hand_names(contacts: ContactSet) -> tuple[str, ...]:
    """The hands of a contact set, in order of first appearance (``("right",)`` for an unnamed one)."""
    return hand_names(contacts.hands or ("right",) * contacts.n)


def hand_rows(contacts: ContactSet, hands: Sequence[str] | None = None) -> Array:
    """(M, nm) float: 1 on the rows of c of each hand's contacts."""
    hands = contact_hand_names(contacts) if hands is None else hands
    return np.array([contacts.c_mask(contacts.hand_mask(h)) for h in hands], dtype=np.float64).reshape(
        len(hands), contacts.nm
    )


def joint_hands(
    contacts: ContactSet, J: Array, joint_names: tuple[str, ...], hands: Sequence[str] | None = None
) -> NDArray[np.bool_]:
    """Which hand each joint belongs to, (M, N) bool over ``hands`` (default: the contacts' hands).

    A joint belongs to a hand when its column of J is nonzero on a row of one of that hand's contacts
    (a joint moving contacts of several hands belongs to each). A joint that moves no contact falls back to
    its name (:func:`hands_by_name`).
    """
    hands = contact_hand_names(contacts) if hands is None else tuple(hands)
    return joint_hands_from_rows(J, hand_rows(contacts, hands), hands_by_name(joint_names, J.shape[1], hands))


def hands_by_name(joint_names: tuple[str, ...], N: int, hands: Sequence[str]) -> NDArray[np.bool_]:
    """Hands (M, N) by joint name: the hand whose name the joint's name starts with (case-insensitive;
    the longest such name when several do, so ``h1`` does not claim ``h10_j0``)."""
    out = np.zeros((len(hands), N), dtype=bool)
    lowered = [h.lower() for h in hands]
    for j, name in enumerate(joint_names[:N]):
        n = name.lower()
        best = -1
        for h, hand in enumerate(lowered):
            if hand and n.startswith(hand) and (best < 0 or len(hand) > len(lowered[best])):
                best = h
        if best >= 0:
            out[best, j] = True
    return out


def joint_hands_from_rows(J: Array, hand_rows: Array, by_name: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """Joint-to-hand masks (M, N) of J (nm, N), or (B, M, N) of a block of steps' J (B, nm, N):
    ``hand_rows`` (M, nm) is 1 on the rows of c of each hand's contacts; ``by_name`` (M, N) the
    fallback for joints that move no contact."""
    out: NDArray[np.bool_] = np.asarray((hand_rows @ np.abs(J)) > 0)
    free = np.asarray(~out.any(axis=-2))
    if free.any():
        out = np.where(free[..., None, :], by_name, out)
    return out


def joint_hand_labels(masks: NDArray[np.bool_], hands: Sequence[str]) -> list[str]:
    """``joint/hand`` labels (N,) of joint-to-hand masks (M, N): the hand's name, the names of several
    hands joined by ``+``, or ``""``."""
    return [JOINT_HAND_SEPARATOR.join(h for h, on in zip(hands, col, strict=True) if on) for col in masks.T]


def masks_from_labels(labels: Sequence[str], hands: Sequence[str]) -> NDArray[np.bool_]:
    """Joint-to-hand masks (M, N) from ``joint/hand`` labels (the inverse of :func:`joint_hand_labels`)."""
    index = {h: i for i, h in enumerate(hands)}
    out = np.zeros((len(hands), len(labels)), dtype=bool)
    for j, label in enumerate(labels):
        for part in label.split(JOINT_HAND_SEPARATOR) if label else ():
            if part in index:
                out[index[part], j] = True
    return out


def hand_wrenches(G: Array, c: Array, hand_rows: Array) -> Array:
    """The wrench each hand applies to the object, ``G_h c_h`` (world frame, about the object's reference
    point; [N, N, N, N m, N m, N m]): (M, 6) of one step's G (6, nm) and c (nm,), or (B, M, 6) of a block
    (B, 6, nm), (B, nm). ``hand_rows`` (M, nm) is 1 on each hand's rows of c. The hands' wrenches sum to
    ``G c = h_e`` (eq. 1); NaN where c is (an infeasible step)."""
    # G_h c_h = G (rows_h * c): for each hand, the columns of its contacts only
    return np.einsum("...ij,hj,...j->...hi", G, hand_rows, c)


def hand_load_shares(wrenches: Array) -> Array:
    """The share of the load each hand carries, (M,) or (B, M) of :func:`hand_wrenches`' (..., M, 6) [-].

    The projection of hand h's force on the total force the hands apply (the load, ``f = sum_h f_h``,
    the force part of h_e), over the total's squared norm: ``f_h . f / |f|^2``. The shares sum to 1; a
    hand that pushes against the others has a negative share and they more than 1 between them. NaN
    when the hands apply no net force (|f| below 1e-12 of the largest hand force: no load to share).
    """
    f = wrenches[..., :3]
    total = f.sum(axis=-2)  # (..., 3)
    norm2 = np.einsum("...i,...i->...", total, total)
    largest = np.max(np.einsum("...hi,...hi->...h", f, f), axis=-1, initial=0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.einsum("...hi,...i->...h", f, total) / norm2[..., None]
    out[~(norm2 > 1e-24 * largest)] = np.nan
    return out


def torque_margin_shares(residual: Array, hands: NDArray[np.bool_]) -> Array:
    """The paper's load-sharing coefficients ``delta_h / (delta_1 + ... + delta_M)`` (M,) [-], Section VI-D,
    eq. (35): the **torque-margin share** of each hand (how its smallest residual torque compares with the
    others'), not the load it carries (that is :func:`hand_load_shares`).

    Args:
        residual: residual torques ``[tau - tau_L; tau_H - tau]`` (2N,) [N m], infinite where a joint is
            unlimited; or (B, 2N) for a block of steps.
        hands: joint-to-hand masks (M, N), or (B, M, N).

    ``delta_h`` is the minimum residual torque over the limited joints of hand h; every coefficient is NaN
    when a hand has no limited joint or the residuals are NaN (infeasible step). Returns (M,) or (B, M).
    """
    N = hands.shape[-1]
    per_joint = np.minimum(residual[..., :N], residual[..., N:])
    delta = np.where(hands, per_joint[..., None, :], np.inf).min(axis=-1, initial=np.inf)
    total = delta.sum(axis=-1)  # NaN residuals propagate
    bad = ~np.isfinite(total) | (total == 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = delta / total[..., None]
    out[bad] = np.nan
    return out
