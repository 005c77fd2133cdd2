"""What one sequence of solves reuses from step to step: the structure, the pseudo-inverse of the last G,
the balance multiplier, the last optima, and the arrays of the warm kernel call.

A :class:`Workspace` builds a new :class:`~.structure.Structure` only when the problem's structure
changes (the case studies keep it for the whole run); per step only J, tau_e, G and h_e are passed on.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple, TypeVar

import numpy as np
from numpy.typing import NDArray

from ..model.problem import GraspProblem
from .kernels.layout import STATE_HEAD, STATE_HISTORY, warm_config
from .structure import Structure

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]
S = TypeVar("S")


class WarmArrays(NamedTuple):
    """The per-structure arguments of :func:`kernels.warm_step`, and what a warm step's result reports."""

    config: Array  # settings, structure floats, cached pseudo-inverse (:func:`.kernels.layout.warm_config`)
    ints: IntArray  # the structure's ints
    label: str
    n_active: int


class Workspace:
    """What one sequence of solves reuses: the structure, ``G^+`` of the last G, the last multiplier.

    Attributes:
        nu: the balance multiplier of the last optimum (``grad Phi = G^T nu`` there), the Newton
            solver's warm start; reset when the structure changes.
        rebuilds: how many structures were built (1 for a run whose structure never changes).
    """

    def __init__(self) -> None:
        self.structure: Structure | None = None
        #: the multiplier and the last optima in one array, as :func:`kernels.warm_step` reads and updates
        #: it: ``[nu (6) | h | the last h optima, newest first]``
        self.state = np.zeros(STATE_HEAD)
        self.rebuilds = 0
        self._warm: tuple[object, object, object, WarmArrays] | None = None
        self._pinv_pair: tuple[Array, Array] | None = None  # (G0, G0^+) of the cached pseudo-inverse
        self._checked: GraspProblem | None = None
        self._contacts: object = None
        self._weights: object = None

    @property
    def nu(self) -> Array:
        """The balance multiplier of the last optimum (6,) (a view: set it with ``ws.nu = value``)."""
        return self.state[:6]

    @nu.setter
    def nu(self, value: Array) -> None:
        self.state[:6] = value

    # -- the warm-start history ----------------------------------------------------------------------
    @property
    def has_history(self) -> bool:
        return bool(self.state[STATE_HISTORY] > 0)

    def history(self) -> list[Array]:
        """The last optima (at most 2), oldest first (copies)."""
        h = int(self.state[STATE_HISTORY])
        nm = (self.state.size - STATE_HEAD) // 2
        rows = [self.state[STATE_HEAD + i * nm : STATE_HEAD + (i + 1) * nm].copy() for i in range(h)]
        return rows[::-1]

    def push(self, c: Array) -> None:
        """Add an optimum to the history (the oldest of two is dropped)."""
        nm = c.size
        if self.state.size != STATE_HEAD + 2 * nm:  # first optimum, or other contacts: a new history
            state = np.zeros(STATE_HEAD + 2 * nm)
            state[:6] = self.state[:6]
            self.state = state
        s = self.state
        s[STATE_HEAD + nm :] = s[STATE_HEAD : STATE_HEAD + nm]
        s[STATE_HEAD : STATE_HEAD + nm] = c
        s[STATE_HISTORY] = min(int(s[STATE_HISTORY]) + 1, 2)

    def forget(self) -> None:
        """Drop the history and the multiplier (the next step starts from the initial point)."""
        self.state[:STATE_HEAD] = 0.0

    def ready(self, problem: GraspProblem, settings: S) -> WarmArrays | None:
        """The warm arrays of the common step, when they serve ``problem`` and ``settings`` as they are:
        the same contacts and weights objects as the structure's (:meth:`serves`), and the settings,
        structure and pseudo-inverse they were built for. Identity checks only (this is on the path of
        every step); None otherwise (:meth:`warm_arrays` then builds them)."""
        w = self._warm
        if (w is not None and w[0] is settings and w[1] is self.structure and w[2] is self._pinv_pair
                and problem.contacts is self._contacts and problem.weights is self._weights):
            return w[3]
        return None

    def warm_arrays(self, settings: S, options: Callable[[S], tuple[Array, bool, str]]) -> WarmArrays | None:
        """Build what :func:`kernels.warm_step` needs besides the step (``config``, ``ints``), and what the
        result says (the solver's label, the number of active constraints), for the last structure, these
        settings and the cached pseudo-inverse (``options(settings)``: the kernel options, the predictor
        flag, the label); kept for :meth:`ready`. None before the first structure or pseudo-inverse."""
        st, pair = self.structure, self._pinv_pair
        if st is None or pair is None:
            return None
        opts, predictor, label = options(settings)
        ints, floats = st.packed
        arrays = WarmArrays(warm_config(opts, predictor, floats, *pair), ints, label, int(st.act_joint.size))
        self._warm = (settings, st, pair, arrays)
        return arrays

    def structure_for(self, problem: GraspProblem) -> Structure:
        """The structure of ``problem``: the last one when it still applies, else a new one."""
        if problem is self._checked:
            assert self.structure is not None
            return self.structure
        st = self.structure
        if st is None or st.pidx.shape[0] != problem.n or not self._same(st, problem):
            st = self.structure = Structure.build(problem)
            self.nu = np.zeros(6)
            self.rebuilds += 1
        self._contacts, self._weights = problem.contacts, problem.weights
        self._checked = problem
        return st

    def _same(self, st: Structure, problem: GraspProblem) -> bool:
        """``st.applies_to(problem)``, with the weights and contacts compared by identity first (the
        builder passes the same objects at every step)."""
        if problem.contacts is self._contacts and problem.weights is self._weights:
            if not (np.array_equal(problem.active, st.active) and np.array_equal(problem.tau_L, st.tau_L)
                    and np.array_equal(problem.tau_H, st.tau_H)):
                return False
            return not (st.outside_flat.size and np.any(problem.J.ravel()[st.outside_flat]))
        return st.applies_to(problem)

    def serves(self, problem: GraspProblem) -> bool:
        """Whether the last structure may be tried on ``problem`` without building or comparing: the same
        contacts and weights objects (a run passes the same ones at every step). What else it depends on
        (the active set, the limits, J's pattern) the kernel checks."""
        return problem.contacts is self._contacts and problem.weights is self._weights

    @property
    def pinv_pair(self) -> tuple[Array, Array] | None:
        """``(G0, G0^+)`` of the cached pseudo-inverse, None before the first."""
        return self._pinv_pair

    def pinv_of(self, G: Array) -> tuple[Array, Array]:
        """``(G0, G0^+)``: the G whose pseudo-inverse is cached, and that pseudo-inverse (for G)."""
        self.G_pinv(G)
        assert self._pinv_pair is not None
        return self._pinv_pair

    def refresh_pinv(self, G: Array) -> None:
        """Recompute the cached pseudo-inverse for G."""
        self._pinv_pair = None
        self.G_pinv(G)

    def G_pinv(self, G: Array) -> Array:
        """``G^+`` (nm, 6), recomputed only when G changes (constant on the case studies).

        G is rebuilt from the kinematics at every step and differs from the last one by rounding; a
        pseudo-inverse of a G within ``1e-9`` (relative) is as good: it only moves points onto the
        balance, whose residual is always computed with the step's own G (the error left is of the
        order of that relative difference times the residual, and Newton removes it).
        """
        pair = self._pinv_pair
        if pair is None or pair[0].shape != G.shape or not _close(pair[0], G):
            G0 = np.array(G, dtype=float)
            pair = self._pinv_pair = (G0, np.ascontiguousarray(np.linalg.pinv(G0)))
        return pair[1]


def _close(A: Array, B: Array, rtol: float = 1e-9) -> bool:
    return bool(np.max(np.abs(A - B)) <= rtol * max(float(np.max(np.abs(A))), 1e-300))
