"""Which joints are torque-limited, per hand: the ``hand_joints`` patterns of a scenario (for every hand, or
per hand), or the joints a hand's contact frames depend on that not all of its contacts share (the arm's
and torso's are shared); and the hand each of them belongs to."""

from __future__ import annotations

import re

import numpy as np
from numpy.typing import NDArray

from ..scenario import Scenario
from ..text import child_key, did_you_mean
from .robot import KinematicState, RobotModel


class HandJoints:
    """The torque-limited joints of a scenario's robot (:meth:`select`), checked against its contacts."""

    def __init__(self, scenario: Scenario, robot: RobotModel):
        self._scenario = scenario
        self._robot = robot

    def select(
        self, state: KinematicState
    ) -> tuple[NDArray[np.int64], tuple[str, ...], tuple[str, ...]]:
        """The torque-limited joints, per hand: ``hand_joints`` patterns (for every hand, or per hand), or
        the joints the hand's contact frames depend on that are not shared by all of that hand's contacts
        (the arm and torso are). Every hand gets at least one."""
        joints = self._robot.joint_names
        hands = self._scenario.hands
        depends: dict[str, list[set[int]]] = {h: [] for h in hands}
        for c in self._scenario.contacts:
            Jp = state.point_jacobian(c.frame)
            Jw = state.angular_jacobian(c.frame)
            moved = np.any(Jp != 0, axis=0) | np.any(Jw != 0, axis=0)
            depends[c.hand].append({int(j) for j in np.flatnonzero(moved)})
        self._check_contact_hands()
        per_hand: dict[str, set[int]] = {}
        for hand, sets in depends.items():
            per_hand[hand] = (set().union(*sets) - _intersection(sets)) if sets else set()
        common = {h: _intersection(sets) if sets else set() for h, sets in depends.items()}
        moving = {h: set().union(*sets) for h, sets in depends.items()}
        spec = self._scenario.hand_joints
        assigned: dict[int, str] = {}  # joints given to a hand by hand_joints: {hand: [...]}
        if isinstance(spec, tuple):
            selected: set[int] = set()
            for i, pattern in enumerate(spec):
                selected |= self._pattern_hits(pattern, f"hand_joints[{i}]")
            cols = np.array(sorted(selected), dtype=np.int64)
        else:
            listed = dict(spec) if spec is not None else {}
            chosen: set[int] = set()
            for hand in hands:
                if hand in listed:
                    for i, pattern in enumerate(listed[hand]):
                        key = f"{child_key('hand_joints', hand)}[{i}]"
                        hits = self._pattern_hits(pattern, key)
                        own = hits & moving[hand]
                        if not own:
                            raise self._scenario.error(key, f"pattern {pattern!r} matches no joint of hand {hand!r}"
                                                      f"{self._whose(hits, hand, moving)}")
                        for j in own:
                            assigned.setdefault(j, hand)
                        chosen |= own
                    continue
                if len(depends[hand]) == 1:
                    raise self._scenario.error(
                        self._first_contact_key(hand),
                        f"the {hand} hand has a single contact, so its joints cannot be told from the arm's: "
                        "list the torque-limited joints in 'hand_joints'",
                    )
                chosen |= per_hand[hand]
            cols = np.array(sorted(chosen), dtype=np.int64)
            if cols.size == 0:
                raise self._scenario.error(
                    "contacts", "the contact frames depend on no hand joint; list them in 'hand_joints'"
                )
        col_set = {int(j) for j in cols}
        for hand in hands:
            if not col_set & moving[hand]:
                names = ", ".join(c.name for c in self._scenario.contacts if c.hand == hand)
                why = (
                    f"no joint of 'hand_joints' moves its contacts ({names})" if spec is not None and (
                        isinstance(spec, tuple) or hand in spec)
                    else f"its contacts ({names}) all move with the same joints, so its joints cannot be told "
                    "from its arm's; list them in 'hand_joints'"
                )
                raise self._scenario.error(
                    self._first_contact_key(hand), f"hand {hand!r} has no torque-limited joint: {why}"
                )
        labels = [assigned.get(int(j)) or self._joint_hand(int(j), per_hand, common) for j in cols]
        # the paper's block order J = diag(J_1, ..., J_M): the first hand's joints, then the next hand's...,
        # robot order within; joints of no hand last
        rank = {h: i for i, h in enumerate(hands)}
        order = sorted(range(cols.size), key=lambda i: (rank.get(labels[i], len(hands)), int(cols[i])))
        cols = cols[order]
        return cols, tuple(joints[j] for j in cols), tuple(labels[i] for i in order)

    def _pattern_hits(self, pattern: str, key: str) -> set[int]:
        """Independent joints whose name matches ``pattern``; an error at ``key`` when none does."""
        joints = self._robot.joint_names
        rx = re.compile(pattern)
        hits = {j for j, n in enumerate(joints) if rx.fullmatch(n)}
        if not hits:
            dependent = [n for n in self._robot.all_joint_names if rx.fullmatch(n)]
            why = (f"; it matches only coupled joints ({', '.join(dependent[:3])})" if dependent
                   else joint_hint(pattern, joints))
            raise self._scenario.error(key, f"pattern {pattern!r} matches no independent joint{why}")
        return hits

    def _whose(self, hits: set[int], hand: str, moving: dict[str, set[int]]) -> str:
        """Why joints ``hits`` are not hand ``hand``'s: the hands they move, or none."""
        names = self._robot.joint_names
        first = ", ".join(names[j] for j in sorted(hits)[:3]) + (" ..." if len(hits) > 3 else "")
        others = [h for h in moving if h != hand and hits & moving[h]]
        if others:
            return f" (it matches {first}, which move{'s' if len(hits) == 1 else ''} contacts of hand " \
                   f"{' and '.join(repr(h) for h in others)})"
        return f" (it matches {first}, which move{'s' if len(hits) == 1 else ''} no contact of hand {hand!r})"

    def _first_contact_key(self, hand: str) -> str:
        return next(f"{c.key}.hand" for c in self._scenario.contacts if c.hand == hand)

    def _check_contact_hands(self) -> None:
        """A contact whose frame is on another hand's chain: it meets that hand's contacts deeper in the
        kinematic tree (frames, fixed links included) than it meets the other contacts of its own hand."""
        contacts = self._scenario.contacts
        hands = self._scenario.hands
        if len(hands) < 2:
            return
        model = getattr(self._robot, "model", None)
        if model is None or not hasattr(model, "frames"):
            return
        chains = [_frame_chain(model, self._robot.frame_id(c.frame)) for c in contacts]
        for i, c in enumerate(contacts):
            own = [chains[k] for k, o in enumerate(contacts) if k != i and o.hand == c.hand]
            if not own:
                continue  # a single-contact hand: nothing to compare with
            mine, d_own = _meet(chains[i], own)
            for g in hands:
                if g == c.hand:
                    continue
                theirs, d_g = _meet(chains[i], [chains[k] for k, o in enumerate(contacts) if o.hand == g])
                if d_g > d_own:
                    raise self._scenario.error(
                        f"{c.key}.hand",
                        f"contact {c.name!r} of hand {c.hand!r} is on frame {c.frame!r} of hand {g!r}'s chain: "
                        f"it meets hand {g!r}'s contacts at {model.frames[theirs].name!r}, the other contacts of "
                        f"hand {c.hand!r} only at {model.frames[mine].name!r} (hand: {g}?)",
                    )

    def _joint_hand(self, j: int, per_hand: dict[str, set[int]], common: dict[str, set[int]]) -> str:
        """The hand a joint belongs to: one whose contacts it moves, else the hand whose arm (the joints
        shared by all of its contacts) carries it, else the only hand with contacts; "" if unknown."""
        hands = self._scenario.hands
        for hand in hands:
            if j in per_hand[hand]:
                return hand
        model = getattr(self._robot, "model", None)
        if model is not None:
            try:
                jid = model.getJointId(self._robot.joint_names[j])
                ancestors = {model.names[a] for a in model.supports[jid]}
            except (AttributeError, IndexError, RuntimeError):
                ancestors = set()
            names = self._robot.joint_names
            owners = [h for h in hands if common[h] and {names[a] for a in common[h]} <= ancestors]
            if len(owners) == 1:
                return owners[0]
        return hands[0] if len(hands) == 1 else ""


def _frame_chain(model: object, fid: int) -> list[int]:
    """Frame ``fid`` and its ancestors up to the root frame (pinocchio's frame tree)."""
    frames = model.frames  # type: ignore[attr-defined]
    chain = [fid]
    while fid != 0 and len(chain) <= len(frames):
        frame = frames[fid]
        parent = int(frame.parentFrame if hasattr(frame, "parentFrame") else frame.previousFrame)  # pinocchio 2
        if parent == fid:
            break
        fid = parent
        chain.append(fid)
    return chain

def _meet(chain: list[int], others: list[list[int]]) -> tuple[int, int]:
    """The deepest frame of ``chain`` that is an ancestor (or self) of every chain in ``others``, and its
    depth (frames from the root)."""
    common = set(chain)
    for o in others:
        common &= set(o)
    for k, f in enumerate(chain):
        if f in common:
            return f, len(chain) - 1 - k
    return chain[-1], 0

def _intersection(sets: list[set[int]]) -> set[int]:
    out = set(sets[0])
    for s in sets[1:]:
        out &= s
    return out


def joint_hint(pattern: str, names: tuple[str, ...] | list[str]) -> str:
    """The joints closest to a pattern that matched none, as a hint."""
    return did_you_mean(pattern, names, n=3, cutoff=0.4)
