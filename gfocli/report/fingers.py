"""The fingers of the torque-use heatmap: which joints form one kinematic chain.

Two joints are in the same finger when the sets of contacts they move are equal: the contact rows of
their column of the hand Jacobian ``problem/jacobian`` that are nonzero at some stored step. A file
without the problem data (``--no-store-problem``) falls back to the joint names.
"""

from __future__ import annotations

import re

import numpy as np
from numpy.typing import NDArray

from ..results import ResultsFile


def finger_by_name(name: str, hand: str) -> str:
    """``right_index_j2`` of hand ``right`` -> ``index``: the name without the hand and the joint number."""
    base = name
    if hand and base.lower().startswith(hand.lower()):
        base = base[len(hand):].lstrip("_-")
    base = re.sub(r"[_-]?j?\d+(\.\d+)?$", "", base)  # right_index_j2, h1_joint_3.0
    return base or name


#: |J| entries at most this (relative to the largest of the step) count as zero: a joint does not move a contact
_MOVES_TOL = 1e-9
#: steps of ``problem/jacobian`` read at a time when finding what each joint moves
_CHUNK = 512


def moved_contacts(r: ResultsFile) -> NDArray[np.bool_] | None:
    """(N, n): joint j moves contact i when some entry of contact i's rows of J in column j is nonzero at some
    stored step (``problem/jacobian``); None when the problem data are not stored."""
    if not r.has_problem or not r.steps_done:
        return None
    slices = r.contacts.slices()
    moves = np.zeros((r.shape("problem/jacobian")[2], len(slices)), dtype=bool)
    for a in range(0, r.steps_done, _CHUNK):  # read through the reader: a bad chunk is an error naming J
        block = np.abs(np.asarray(r.read_rows("problem/jacobian", a, a + _CHUNK), dtype=float))  # (B, nm, N)
        block = np.nan_to_num(block, nan=0.0)
        scale = block.max(axis=(1, 2), keepdims=True)
        nonzero = block > _MOVES_TOL * np.maximum(scale, 1e-300)
        for i, sl in enumerate(slices):
            moves[:, i] |= nonzero[:, sl, :].any(axis=(0, 1))
    return moves


def joint_order(r: ResultsFile, joints: list[int]) -> tuple[list[int], list[tuple[str, str]]]:
    """Joints grouped by hand (the hands of the file, then ``both`` and others) and by finger, and the
    (hand, finger) of each.

    A finger is a kinematic chain: joints that move the same set of contacts (the nonzero contact rows of
    their column of J over the run) belong to one finger, named by those contacts (``index``, or
    ``thumb+index`` for a palm or arm joint); groups follow their first contact (an arm or palm joint
    before the finger of its first contact), joints that move no contact come last in their hand.
    Without the problem data (``--no-store-problem``) the finger is the joint name without the hand and
    the joint number."""
    labels = r.joint_hands
    hands = list(r.hands)
    rank = {h: k for k, h in enumerate(hands)}

    def hand_of(j: int) -> str:
        lab = labels[j]
        if lab:
            return lab
        name = r.joint_names[j].lower()
        return next((h for h in hands if name.startswith(h.lower())), "")

    moves = moved_contacts(r)
    if moves is not None:
        names = r.contacts.names
        group: dict[int, tuple[str, str]] = {}
        place: dict[int, tuple[int, int]] = {}
        for j in joints:
            moved = np.flatnonzero(moves[j])
            group[j] = (hand_of(j), "+".join(names[i] for i in moved))
            # by first contact; an arm or palm joint (more contacts) before the finger of its first contact
            place[j] = (int(moved[0]), -moved.size) if moved.size else (len(names), 0)
        keys = sorted((rank.get(group[j][0], len(hands)), *place[j], group[j][1], j) for j in joints)
        return [k[-1] for k in keys], [group[k[-1]] for k in keys]
    group = {j: (hand_of(j), finger_by_name(r.joint_names[j], hand_of(j))) for j in joints}
    first_joint: dict[tuple[str, str], int] = {}
    for j in sorted(joints):  # a finger sits where its first joint is
        first_joint.setdefault(group[j], j)
    by_name = sorted((rank.get(group[j][0], len(hands)), first_joint[group[j]], j, group[j]) for j in joints)
    return [k[2] for k in by_name], [k[3] for k in by_name]


__all__ = ["finger_by_name", "joint_order", "moved_contacts"]
