"""The margins figure of the report: how much margin a grasp has left over time, and where it fails.

Per run, over time: the exact force margin [N] and torque margin [-] of every step (the numbers ``gfo check
feasibility`` prints; stored by ``gfo run --margins`` or ``gfo check feasibility -o``), and the reserve the
commanded forces keep, per hand: ``1 - friction use`` (of the hand's closest contact to its cone) and
``1 - torque use`` (of its joint closest to a limit), of the runs with forces (a margins file has none: its
figure is the two margins' panels). Intervals of infeasible steps are shaded; the worst
step of each margin is marked and what binds there named (in the caption, :func:`margin_notes`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ..model.solve_result import Status
from .margin_summary import summarise_margins
from .plotting import STYLES, Array, Run, color, every, figure, legend, mark_steps, run_label
from .summary import hand_joint_masks
from .uses import friction_use, torque_use


def hand_reserves(r: Any) -> tuple[dict[str, Array], dict[str, Array]]:
    """Per hand, the commanded forces' own reserve over time: ``1 - max friction use`` over its contacts and
    ``1 - max torque use`` over its limited joints ([-], NaN where the step has no forces)."""
    friction: dict[str, Array] = {}
    torque: dict[str, Array] = {}
    uses = np.array([friction_use(r, i) for i in range(len(r.contact_names))]).reshape(-1, r.steps_done)
    hands = np.asarray(r.contact_hands)
    t_use, limited = torque_use(r)
    masks = hand_joint_masks(r)
    for hand in r.hands:
        mine = uses[hands == hand]
        with np.errstate(invalid="ignore"):
            friction[hand] = 1.0 - (np.max(mine, axis=0) if mine.size else np.full(r.steps_done, np.nan))
        cols = [i for i, j in enumerate(limited) if masks[hand][j]]
        if cols:
            torque[hand] = 1.0 - np.max(t_use[:, cols], axis=1)
    return friction, torque


def _shade_infeasible(ax: Any, r: Any) -> None:
    """Shade the intervals of infeasible steps (of a margins file: the steps whose margins are not both > 0)."""
    if r.has_forces:
        bad = np.asarray(r.status) == int(Status.INFEASIBLE)
    else:
        bad = ~((np.asarray(r.force_margin) > 0) & (np.asarray(r.torque_margin) > 0))
    if not bad.any():
        return
    t = np.asarray(r.time, dtype=float)
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    edges = np.flatnonzero(np.diff(np.concatenate([[0], bad.astype(np.int8), [0]])))
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        ax.axvspan(t[a] - dt / 2, t[b - 1] + dt / 2, color="tab:red", alpha=0.12, lw=0,
                   label="infeasible steps")


def _worst(values: Array) -> int | None:
    finite = np.isfinite(values)
    return int(np.flatnonzero(finite)[np.argmin(values[finite])]) if finite.any() else None


def plot_margins(runs: Sequence[Run]) -> Any | None:
    """The margins over time (see the module); None when no run has steps."""
    runs = [(label, r) for label, r in runs if r.steps_done]
    if not runs:
        return None
    exact = any(r.has_margins for _, r in runs)
    reserve = any(r.has_forces for _, r in runs)  # the commanded forces' reserve: of the runs' files
    if not exact and not any(r.has_forces and bool(np.isfinite(r.c).any()) for _, r in runs):
        return None
    rows = 2 * exact + reserve
    fig, axes = figure(rows, 1, height=2.3 * rows + 1.2, sharex=True)
    ax_reserve = axes[-1, 0] if reserve else None
    for i, (label, r) in enumerate(runs):
        s = every(r.steps_done)
        t = np.asarray(r.time, dtype=float)
        name = run_label(label, r)
        if exact and r.has_margins:
            for ax, values, unit in ((axes[0, 0], r.force_margin, "N"), (axes[1, 0], r.torque_margin, "-")):
                ax.plot(t[s], np.where(np.isinf(values), np.nan, values)[s], color=color(i),
                        label=name if len(runs) > 1 else None)
                k = _worst(values)
                if k is not None:
                    ax.plot(t[k], values[k], marker="*", ms=9, color=color(i), ls="none")
                    ax.annotate(f"{values[k]:.3g} {unit}".replace(" -", ""), (t[k], values[k]),
                                xytext=(4, 4), textcoords="offset points", fontsize="x-small")
        friction, torque = hand_reserves(r) if ax_reserve is not None and r.has_forces else ({}, {})
        for h, hand in enumerate(r.hands if friction else ()):
            c = color(h if len(runs) == 1 else i)
            who = f"{hand} hand" if len(runs) == 1 else f"{name}, {hand}"
            ax_reserve.plot(t[s], friction[hand][s], color=c, ls=STYLES[0], label=f"{who}: 1 - friction use")
            if hand in torque:
                ax_reserve.plot(t[s], torque[hand][s], color=c, ls=STYLES[1], label=f"{who}: 1 - torque use")
        for ax in axes[:, 0]:
            _shade_infeasible(ax, r)
    if exact:
        axes[0, 0].set_ylabel("force margin [N]")
        axes[0, 0].set_title("Force margin: how far inside its cone the closest contact can be kept (limits held)",
                             fontsize="medium")
        axes[1, 0].set_ylabel("torque margin [-]")
        axes[1, 0].set_title("Torque margin: the fraction of each torque limit that can be kept (inside the cones)",
                             fontsize="medium")
        for ax in axes[:2, 0]:
            ax.axhline(0.0, color="k", lw=0.8, ls="--")
    if ax_reserve is not None:
        ax_reserve.axhline(0.0, color="k", lw=0.8, ls="--")
        ax_reserve.set_ylabel("reserve [-]")
        ax_reserve.set_title("The commanded forces' reserve per hand: 1 - friction use, 1 - torque use",
                             fontsize="medium")
    axes[-1, 0].set_xlabel("time [s]")
    for ax in axes[:, 0]:
        ax.grid(True, alpha=0.3)
        mark_steps(ax, runs)
    legend(fig, ncols=2)
    return fig


def margin_notes(runs: Sequence[Run]) -> list[str]:
    """One line per run and margin: the worst step and what binds it (for the report's notes)."""
    out = []
    for label, r in runs:
        m = summarise_margins(r) if r.steps_done else None
        for w in (m.force, m.torque) if m is not None else ():
            if w is not None:
                out.append(f"{label}: worst {w.which} margin {w.describe()}")
    return out


__all__ = ["hand_reserves", "margin_notes", "plot_margins"]
