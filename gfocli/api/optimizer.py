"""The online API: one grasping-force solve per control step, warm-started from the previous call.

:class:`GraspOptimizer` is a thin, stable front of :class:`~gfocli.solvers.sequence.SequenceSolver` (the
per-step path of ``gfo run``, so the same answers): it checks what a structure fixes (the contacts, the
torque limits, the weights, the sizes of G and J) once, when the structure is first seen or changes, and
per call only what changes from step to step (the shapes, real dtypes and finiteness of G, J, h_e, tau_e). Every bad
input is one line naming the argument and what is expected, as a :class:`~gfocli.exceptions.ProblemError`
or :class:`~gfocli.exceptions.SolverError`; an infeasible step is a :class:`~.solution.Solution` with
status ``infeasible`` and its margin, never an exception.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..exceptions import GfoError, ProblemError, SolverError
from ..model.contacts import ContactSet
from ..model.problem import GraspProblem, Weights
from ..solvers.sequence import SequenceSolver
from ..solvers.settings import SolverSettings
from .solution import Solution

Array = NDArray[np.float64]

#: the per-step arrays of :meth:`GraspOptimizer.solve`, in its order
STEP_ARRAYS = ("G", "J", "h_e", "tau_e")

#: the dtype kinds copied to the buffers as they are (float, int, unsigned, bool); any other is converted
#: and checked (:func:`_array`): strings and objects are one-line errors, complex numbers are refused
_REAL = "fiub"


class GraspOptimizer:
    """Optimal grasping forces for one grasp, one control step at a time (Lippiello et al., T-RO 2013).

    Args:
        contacts: the n contacts: a :class:`~gfocli.model.contacts.ContactSet`, or one mapping per contact
            with ``model`` (``"pcwf"`` or ``"sfc"``), ``mu`` [-], and optionally ``mu_t`` [m] (SFC),
            ``name``, ``hand``.
        tau_lower, tau_upper: torque limits (N,) [N m], eq. (5), or scalars; infinite where a joint is
            unlimited. Given here they hold for every call that gives none of its own (the fastest
            path); else pass them to every :meth:`solve`.
        weights: the cost weights of eqs. (18)-(20): a :class:`~gfocli.model.problem.Weights` or a mapping
            with some of ``w_pf``, ``w_pt``, ``w_bF``, ``w_bT`` (scalars, or per contact / joint /
            constraint); default the paper's (1, 1, 1, 0.01).
        method: ``"newton"`` (exact, the default), ``"gradient-flow"`` (the paper's flow, eqs. 22-25) or
            ``"clarabel"`` (a conic reference, no warm start).
        joint_names: names of the N joints (for :attr:`Solution.binding`).
        settings: further solver settings (:class:`~gfocli.solvers.settings.SolverSettings`); ``method``
            and ``options`` are applied over them.
        **options: any other :class:`~gfocli.solvers.settings.SolverSettings` field (``tol``,
            ``max_iter``, ``sigma_tau``, ...), type- and range-checked.

    Each :meth:`solve` starts from the previous calls' optimum (the linear prediction ``2 c_{k-1} -
    c_{k-2}``, then ``c_{k-1}``, Section VI-C); :meth:`reset` forgets them.
    """

    def __init__(
        self,
        contacts: ContactSet | Sequence[Mapping[str, Any]],
        tau_lower: ArrayLike | None = None,
        tau_upper: ArrayLike | None = None,
        *,
        weights: Weights | Mapping[str, Any] | None = None,
        method: str = "newton",
        joint_names: Sequence[str] = (),
        settings: SolverSettings | None = None,
        **options: Any,
    ) -> None:
        self.contacts = _contact_set(contacts)
        self.weights = _weights(weights)
        base = settings if settings is not None else SolverSettings()
        if not isinstance(base, SolverSettings):
            raise SolverError(f"GraspOptimizer: settings must be a SolverSettings, got a {type(base).__name__}")
        unknown = sorted(set(options) - set(SolverSettings.keys()))
        if unknown:
            raise SolverError(
                f"GraspOptimizer: unknown solver setting {unknown[0]!r}; valid settings: "
                f"{', '.join(SolverSettings.keys())}"
            )
        try:
            self.settings = base.updated(method=method).updated(**options)
        except TypeError as err:
            raise SolverError(f"GraspOptimizer: {err}") from None
        if self.settings.split is not None:
            raise SolverError("GraspOptimizer: split: the online API solves the whole grasp; expected null")
        self.joint_names = tuple(str(n) for n in joint_names)
        self._sequence = SequenceSolver(self.settings)
        self._template: GraspProblem | None = None
        self._buffers: _StepBuffers = None  # type: ignore[assignment]  # made with the template
        self._limits: tuple[Array, Array] | None = None  # the template's
        self._ctor_limits: tuple[Array, Array] | None = None  # the constructor's: a call without limits
        self._ctor_structure: tuple[GraspProblem, _StepBuffers] | None = None  # the constructor limits'
        if (tau_lower is None) != (tau_upper is None):
            raise ProblemError("GraspOptimizer: give both tau_lower and tau_upper, or neither")
        if tau_lower is not None:
            self._ctor_limits = (_vector("tau_lower", tau_lower), _vector("tau_upper", tau_upper))

    # -- the calls of a control loop ------------------------------------------------------------------
    def solve(
        self,
        G: ArrayLike | GraspProblem,
        J: ArrayLike | None = None,
        h_e: ArrayLike | None = None,
        tau_e: ArrayLike | None = None,
        tau_lower: ArrayLike | None = None,
        tau_upper: ArrayLike | None = None,
    ) -> Solution:
        """The optimal forces of one step, warm-started from the previous call's.

        Args:
            G: grasp map (6, nm), eq. (1), the object frame's (or a whole
                :class:`~gfocli.model.problem.GraspProblem`, with nothing else).
            J: hand Jacobian (nm, N) of the torque-limited joints, contact frames, eq. (4).
            h_e: wrench the contacts must exert on the object (6,) [N, N m], in G's frame.
            tau_e: external joint torques ``M qdd + C qd + g`` (N,) [N m], eq. (4).
            tau_lower, tau_upper: this step's torque limits (N,) [N m]; default the constructor's (a call
                without them uses the constructor's, whatever the previous calls gave). When given they are
                compared with the last ones by value and validated again when they change.

        Returns:
            A :class:`~.solution.Solution`: forces, torques, status, objective; on an infeasible step its
            margin and binding set.

        Raises:
            ProblemError: wrong shapes (a G or J for another number of contacts or joints), non-finite
                entries, ``tau_lower >= tau_upper``; one line naming the argument.
        """
        if isinstance(G, GraspProblem):
            if J is not None or h_e is not None or tau_e is not None or tau_lower is not None:
                raise ProblemError("GraspOptimizer.solve: a GraspProblem is solved alone (no other arguments)")
            return self._solve(self._own(G))
        t = self._template
        limits = self._ctor_limits
        if tau_lower is not None or tau_upper is not None:
            t, limits = self._limits_changed(tau_lower, tau_upper)
        elif self._limits is not limits:  # the last call's limits were its own: back to the constructor's
            t = self._back_to_constructor_limits()
        if t is None:
            return self._solve(self._first(G, J, h_e, tau_e, limits))
        buffers = self._buffers
        arrays: tuple[Any, ...] = (G, J, h_e, tau_e)
        sG, sJ, sh, st = buffers.shapes
        try:  # real numeric arrays of the structure's shapes go straight to the buffers (which convert the dtype)
            plain = (G.shape == sG and J.shape == sJ and h_e.shape == sh and tau_e.shape == st  # type: ignore[union-attr]
                     and G.dtype.kind in _REAL and J.dtype.kind in _REAL  # type: ignore[union-attr]
                     and h_e.dtype.kind in _REAL and tau_e.dtype.kind in _REAL)  # type: ignore[union-attr]
        except AttributeError:  # lists, numbers
            plain = False
        if not plain:
            arrays = self._converted(t, arrays)
        problem = buffers.problem(*arrays)
        if problem is None:
            self._converted(t, arrays)  # raises, naming the array with a non-finite entry
            raise AssertionError("unreachable: a non-finite step passed the check")
        return self._solve(problem)

    def warm_up(self) -> None:
        """Load the solver's compiled kernels from numba's cache (about 0.3 s; on a machine's first use of
        this gfocli, compile them: about a minute on two cores) by a cold and a warm solve of a two-finger
        pinch. Call it before the control loop starts: otherwise the first call pays for the load and the
        first warm call for the warm kernel's (tens of milliseconds). What the optimiser remembers is not
        touched."""
        from ..solvers.warmup import warm_up

        warm_up(self.settings.method, blocks=False)  # the blocks are solve_trajectory's and gfo run's

    def reset(self) -> None:
        """Forget the previous calls: the next one starts cold (phase I, every limit active)."""
        self._sequence.reset()

    @property
    def n(self) -> int:
        """Number of contacts."""
        return self.contacts.n

    @property
    def nm(self) -> int:
        """Length of the stacked contact wrench c (3 per PCWF contact, 4 per SFC)."""
        return self.contacts.nm

    @property
    def N(self) -> int | None:
        """Number of torque-limited joints (None until the first call when no limits were given)."""
        if self._template is not None:
            return self._template.N
        return None if self._ctor_limits is None else self._ctor_limits[0].size

    def __repr__(self) -> str:
        return f"GraspOptimizer(n={self.n}, N={self.N}, method={self.settings.method!r})"

    # -- validation, once per structure ---------------------------------------------------------------
    def _solve(self, problem: GraspProblem) -> Solution:
        return Solution(self._sequence.solve(problem), self.contacts, problem.joint_names or self.joint_names)

    def _first(self, G: Any, J: Any, h_e: Any, tau_e: Any, limits: tuple[Array, Array] | None) -> GraspProblem:
        """The first step of a structure (these limits), validated in full; its contacts, limits and weights
        serve the next calls (:meth:`GraspProblem.from_trusted`). Nothing is kept unless it is valid: a bad
        step or bad limits leave the optimiser as it was."""
        nm = self.contacts.nm
        # copies: the template keeps its arrays read-only, and must not make the caller's so
        G_, J_, h_, te = (_array(k, v).copy() for k, v in zip(STEP_ARRAYS, (G, J, h_e, tau_e), strict=True))
        if G_.shape != (6, nm):
            raise ProblemError(
                f"GraspOptimizer.solve: G has shape {G_.shape}, expected (6, {nm}) for these {self.n} contacts"
            )
        if J_.ndim != 2 or J_.shape[0] != nm:
            raise ProblemError(
                f"GraspOptimizer.solve: J has shape {J_.shape}, expected ({nm}, N) for these {self.n} contacts"
            )
        N = J_.shape[1]
        if limits is None:
            raise ProblemError(
                "GraspOptimizer.solve: no torque limits: pass tau_lower and tau_upper (N,) [N m] here or to "
                "the constructor (inf where a joint is unlimited)"
            )
        lo, hi = limits
        sizes = {v.size for v in (lo, hi)} - {1}
        if limits is self._ctor_limits and len(sizes) == 1 and N not in sizes:  # the structure's: J is at fault
            (size,) = sizes
            raise ProblemError(
                f"GraspOptimizer.solve: J has shape {J_.shape}, expected ({nm}, {size}) for these {self.n} "
                f"contacts and {size} torque limits"
            )
        for name, v in (("tau_lower", lo), ("tau_upper", hi)):  # this call's limits do not fit its J
            if v.size not in (1, N):
                raise ProblemError(
                    f"GraspOptimizer: {name} has {v.size} entries, expected {N} (one per column of J, "
                    f"shape {J_.shape}) or a scalar"
                )
        if h_.shape != (6,):
            raise ProblemError(f"GraspOptimizer.solve: h_e has shape {h_.shape}, expected (6,) [N, N m]")
        if te.shape != (N,):
            raise ProblemError(f"GraspOptimizer.solve: tau_e has shape {te.shape}, expected ({N},) (one per joint)")
        for name, v in zip(STEP_ARRAYS, (G_, J_, h_, te), strict=True):
            _finite(name, v)
        if self.joint_names and len(self.joint_names) != N:
            raise ProblemError(f"GraspOptimizer: {len(self.joint_names)} joint names for the {N} columns of J")
        _check_weights(self.weights, self.n, N)
        try:
            problem = GraspProblem(self.contacts, G_, J_, h_, te, lo, hi, weights=self.weights,
                                   joint_names=self.joint_names)
        except ProblemError as err:
            raise ProblemError(f"GraspOptimizer: {err}") from None
        buffers = _StepBuffers(problem)
        if limits is self._ctor_limits:
            self._ctor_structure = (problem, buffers)
        self._template, self._buffers, self._limits = problem, buffers, limits
        return problem

    def _back_to_constructor_limits(self) -> GraspProblem | None:
        """The structure of the constructor's limits again (None when it has not been seen, or there are
        none: the next step is validated in full by :meth:`_first`)."""
        if self._ctor_structure is None:
            return None
        self._template, self._buffers = self._ctor_structure
        self._limits = self._ctor_limits
        return self._template

    def _converted(self, t: GraspProblem, arrays: tuple[Any, ...]) -> tuple[Array, ...]:
        """The step's arrays as float arrays, checked one by one: the shapes of the structure, finite (a
        one-line error naming the first that is not)."""
        out = []
        for name, a, like in zip(STEP_ARRAYS, arrays, (t.G, t.J, t.h_e, t.tau_e), strict=True):
            v = _array(name, a)
            if v.shape != like.shape:
                raise ProblemError(f"GraspOptimizer.solve: {name} has shape {v.shape}, expected {like.shape}"
                                   f"{_why(name, t)}")
            _finite(name, v)
            out.append(v)
        return tuple(out)

    def _limits_changed(
        self, tau_lower: ArrayLike | None, tau_upper: ArrayLike | None
    ) -> tuple[GraspProblem | None, tuple[Array, Array]]:
        """The structure for this call's limits and the limits: the last structure when they are equal (by
        value), else None (a new one, validated at its first step by :meth:`_first`, which alone keeps
        it). Nothing is changed here."""
        if tau_lower is None or tau_upper is None:
            raise ProblemError("GraspOptimizer.solve: give both tau_lower and tau_upper, or neither")
        lo, hi = _vector("tau_lower", tau_lower), _vector("tau_upper", tau_upper)
        t = self._template
        if t is not None:
            N = t.N
            same = lo.size in (1, N) and hi.size in (1, N)
            if same and np.array_equal(np.broadcast_to(lo, (N,)), t.tau_L) and np.array_equal(
                    np.broadcast_to(hi, (N,)), t.tau_H):
                return t, (lo, hi)
        return None, (lo, hi)

    def _own(self, problem: GraspProblem) -> GraspProblem:
        """A problem given whole: it must be for these contacts (the weights and limits are its own)."""
        if problem.contacts is not self.contacts and not _same_contacts(problem.contacts, self.contacts):
            raise ProblemError(
                f"GraspOptimizer.solve: the problem has {problem.n} contacts ({', '.join(problem.contacts.names)}), "
                f"expected this optimizer's {self.n} ({', '.join(self.contacts.names)})"
            )
        return problem


class _StepBuffers:
    """Where the steps of one structure are copied for the solver: two alternating sets of G, J, h_e, tau_e
    in one float64 array each, seen by the solver through read-only C-contiguous views made once (what a
    :class:`GraspProblem` keeps, :meth:`GraspProblem.from_trusted`), so that a call costs four copies and
    one dot product for its finiteness instead of per-array views and checks. Two sets: the sequence
    solver keeps the previous step's problem, which must not change under it; the caller's arrays are
    never kept."""

    def __init__(self, template: GraspProblem) -> None:
        self.shapes: tuple[tuple[int, ...], ...] = tuple(
            getattr(template, name).shape for name in STEP_ARRAYS
        )
        sizes = [int(np.prod(s)) for s in self.shapes]
        ends = np.cumsum([0, *sizes])
        self._slots = []
        for _ in range(2):
            flat = np.zeros(int(ends[-1]))
            writable = [flat[a:b].reshape(s) for a, b, s in zip(ends[:-1], ends[1:], self.shapes, strict=True)]
            readonly = []
            for w in writable:
                r = w.view()
                r.setflags(write=False)
                readonly.append(r)
            self._slots.append((flat, writable, dict(zip(STEP_ARRAYS, readonly, strict=True))))
        self._fixed = {name: getattr(template, name)
                       for name in ("contacts", "tau_L", "tau_H", "weights", "active", "joint_names")}
        self._next = 0

    def problem(self, G: Array, J: Array, h_e: Array, tau_e: Array) -> GraspProblem | None:
        """The step as a problem of the structure (arrays of its shapes), or None when an entry is not
        finite."""
        flat, (wG, wJ, wh, wt), views = self._slots[self._next]
        self._next ^= 1
        wG[...] = G
        wJ[...] = J
        wh[...] = h_e
        wt[...] = tau_e
        # NaN or inf make the sum of squares non-finite; a finite overflow (|x| > 1e154) is checked in full
        if not math.isfinite(flat @ flat) and not np.isfinite(flat).all():
            return None
        problem = object.__new__(GraspProblem)
        d = problem.__dict__
        d.update(self._fixed)
        d.update(views)
        return problem


def _why(name: str, t: GraspProblem) -> str:
    return {
        "G": f" (6, nm) for these {t.n} contacts",
        "J": f" (nm, N) for these {t.n} contacts and {t.N} joints",
        "h_e": " [N, N m]",
        "tau_e": f" (one per joint, N = {t.N})",
    }[name]


def _array(name: str, value: Any) -> Array:
    if np.iscomplexobj(value):
        raise ProblemError(f"GraspOptimizer.solve: {name} is complex; expected real numbers")
    try:
        return np.ascontiguousarray(value, dtype=float)
    except (TypeError, ValueError) as err:
        raise ProblemError(f"GraspOptimizer.solve: {name}: expected an array of numbers ({err})") from None


def _finite(name: str, v: Array) -> None:
    bad = np.flatnonzero(~np.isfinite(v))
    if bad.size:
        at = [int(i) for i in np.unravel_index(int(bad[0]), v.shape)]
        raise ProblemError(
            f"GraspOptimizer.solve: {name} has {bad.size} non-finite entries ({name}{at} = {v.flat[bad[0]]}); "
            "expected finite numbers"
        )


def _vector(name: str, value: Any) -> Array:
    if np.iscomplexobj(value):
        raise ProblemError(f"GraspOptimizer: {name} is complex; expected real numbers [N m]")
    try:
        v = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError) as err:
        raise ProblemError(f"GraspOptimizer: {name}: expected numbers [N m] ({err})") from None
    if np.any(np.isnan(v)):
        raise ProblemError(f"GraspOptimizer: {name} has NaN entries; expected numbers [N m] (inf: no limit)")
    v.setflags(write=False)
    return v


def _contact_set(contacts: Any) -> ContactSet:
    if isinstance(contacts, ContactSet):
        return contacts
    if isinstance(contacts, Mapping) or not isinstance(contacts, Sequence) or not contacts:
        raise ProblemError(
            "GraspOptimizer: contacts: expected a ContactSet or a non-empty list of mappings "
            "{model: pcwf|sfc, mu, mu_t (sfc), name, hand}"
        )
    keys = {"model", "mu", "mu_t", "name", "hand"}
    for i, c in enumerate(contacts):
        if not isinstance(c, Mapping) or "mu" not in c:
            raise ProblemError(
                f"GraspOptimizer: contacts[{i}]: expected a mapping with mu (and model, mu_t, name, hand)"
            )
        extra = sorted(set(c) - keys)
        if extra:
            raise ProblemError(
                f"GraspOptimizer: contacts[{i}]: unknown key {extra[0]!r}; expected {', '.join(sorted(keys))}"
            )
    try:
        names = tuple(str(c.get("name", f"c{i}")) for i, c in enumerate(contacts))
        return ContactSet(
            models=tuple(str(c.get("model", "pcwf")) for c in contacts),
            mu=np.array([c["mu"] for c in contacts], dtype=float),
            mu_t=np.array([c.get("mu_t", np.nan) for c in contacts], dtype=float),
            names=names, hands=tuple(str(c.get("hand", "right")) for c in contacts),
        )
    except (TypeError, ValueError) as err:
        raise ProblemError(f"GraspOptimizer: contacts: {err}") from None
    except ProblemError as err:
        raise ProblemError(f"GraspOptimizer: contacts: {err}") from None


def _weights(weights: Any) -> Weights:
    if weights is None:
        w = Weights()
    elif isinstance(weights, Weights):
        w = weights
    elif isinstance(weights, Mapping):
        unknown = sorted(set(weights) - {"w_pf", "w_pt", "w_bF", "w_bT"})
        if unknown:
            raise ProblemError(
                f"GraspOptimizer: weights: unknown weight {unknown[0]!r}; expected w_pf, w_pt, w_bF, w_bT"
            )
        w = Weights(**{k: (np.asarray(v, dtype=float) if np.ndim(v) else float(v)) for k, v in weights.items()})
    else:
        raise ProblemError(f"GraspOptimizer: weights: expected a Weights or a mapping, got a {type(weights).__name__}")
    try:
        w.check()
    except (GfoError, TypeError, ValueError) as err:
        raise ProblemError(f"GraspOptimizer: {err}") from None
    return w


def _check_weights(w: Weights, n: int, N: int) -> None:
    for name, size, what in (("w_pf", n, "contact"), ("w_bF", n, "contact"), ("w_bT", N, "joint"),
                             ("w_pt", 2 * N, "torque constraint")):
        v = np.asarray(getattr(w, name))
        if v.ndim and v.shape != (size,):
            raise ProblemError(
                f"GraspOptimizer: weights.{name}: expected one value or {size} (one per {what}), got {v.size}"
            )


def _same_contacts(a: ContactSet, b: ContactSet) -> bool:
    return (a.models == b.models and np.array_equal(a.mu, b.mu) and np.array_equal(a.mu_t, b.mu_t)
            and a.names == b.names)


__all__ = ["GraspOptimizer", "STEP_ARRAYS"]
