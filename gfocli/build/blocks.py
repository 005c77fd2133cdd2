"""The data of :class:`~gfocli.build.builder.ProblemBuilder`'s blocks of steps: what a run computes once
(:class:`RunConstants`) and what a block holds (:class:`ProblemBlock`), with the small helpers they use."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


@dataclass(frozen=True)
class RunConstants:
    """What the block path computes once per run: pinocchio data, contact frame ids, per contact its
    chain (the pinocchio velocity rows that move it, the hand-joint columns of J they reach, and the
    couplings between them), the hand-joint columns of the couplings (S_cols, (nv, N)), G's force and
    torsion columns; :meth:`packed`: the arrays of the compiled geometry."""

    model: Any
    data: Any
    data_dyn: Any
    frame_ids: tuple[int, ...]
    chains: tuple[tuple[NDArray[np.int64], NDArray[np.int64], Array], ...]
    S_cols: Array
    force_cols: NDArray[np.int64]
    sfc_cols: NDArray[np.int64]
    _packed: tuple[NDArray[np.int64], Array] | None = None

    def packed(self, builder: Any) -> tuple[NDArray[np.int64], Array]:
        """The contacts' chains and normals packed for the compiled geometry (:func:`.state_kernel.pack`),
        from ``builder``'s contacts (a :class:`~gfocli.build.builder.ProblemBuilder`), made once (imports
        numba: only the compiled paths ask)."""
        if self._packed is None:
            from . import state_kernel

            axis, obj, _ = builder._normal_kinds
            kinds = np.where(axis, state_kernel.AXIS, np.where(obj, state_kernel.OBJECT, state_kernel.POINT))
            cs = builder.contact_set
            packed = state_kernel.pack(kinds.astype(np.int64), builder._sfc, cs.offsets[:-1].astype(np.int64),
                                       builder._offsets, builder._normal_vectors, self.chains)
            object.__setattr__(self, "_packed", packed)
        assert self._packed is not None
        return self._packed


@dataclass(frozen=True)
class ProblemBlock:
    """G (B, 6, nm), J (B, nm, N), tau_e (B, N) of steps start..stop-1 (read-only); bad_point: see _frames_block;
    finite: per step, G, J, tau_e and h_e are finite; positions (B, n, 3), rotations (B, n, 3, 3): the
    contact points and frames in the object frame; points (B, n, 3), frames (B, n, 3, 3): in the world
    (what :meth:`ProblemBuilder.geometry` gives)."""

    start: int
    stop: int
    G: Array
    J: Array
    tau_e: Array
    bad_point: NDArray[np.int64]
    finite: NDArray[np.bool_]
    positions: Array
    rotations: Array
    points: Array
    frames: Array


def parent_joint(frame: Any) -> int:
    """The joint a pinocchio frame is attached to (``parentJoint`` in pinocchio 3, ``parent`` before)."""
    joint = getattr(frame, "parentJoint", None)
    return int(frame.parent if joint is None else joint)


def frozen(a: Array) -> Array:
    """``a`` as a read-only C-contiguous float64 view (a copy only where it is not C-contiguous float64)."""
    v = np.ascontiguousarray(a, dtype=np.float64).view()
    v.setflags(write=False)
    return v


__all__ = ["ProblemBlock", "RunConstants", "frozen", "parent_joint"]
