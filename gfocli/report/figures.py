"""The report's figures of a run (the paper's Figs. 4-8, 12, and the limits' use); several runs overlay.

Each figure answers one question: does the grasp hold (status marks, minimum residual per hand), how close
to the limits (torque use per joint, friction use per contact, the cones), how is the load shared, how fast
(solve time against the real-time budget). Every plot against time marks the steps that are infeasible or
stopped at the iteration cap. A figure with nothing to show (one hand: no load to share; a constant number
of active constraints) is left out and said in one line of the report instead.

Figures are built on matplotlib's object API with the Agg canvas: no global backend or pyplot state is
touched, so reports can be made in threads, on servers, in tests.
"""

from __future__ import annotations

import io
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import GfoError
from ..results import ResultsFile
from ..units import unit_label
from .fingers import joint_order
from .margins import margin_notes, plot_margins
from .plotting import (
    DPI,
    FORMATS,
    MARKED,
    MAX_COLUMNS,
    Array,
    Run,
    mark_steps,
)
from .plotting import STYLES as _STYLES
from .plotting import color as _color
from .plotting import every as _every
from .plotting import figure as _figure
from .plotting import legend as _legend
from .plotting import no_data as _no_data
from .plotting import no_offsets as _no_offsets
from .plotting import run_label as _run_label
from .summary import hand_joint_masks, min_residual_per_step
from .uses import cone_coordinates as _cone_coordinates
from .uses import friction_use, torque_use


# -- Fig. 5: norms ----------------------------------------------------------------------------------------
def plot_norms(runs: Sequence[Run]) -> Any:
    """Norm of the contact wrenches and of the joint torques over time (Fig. 5)."""
    fig, axes = _figure(2, 1, height=5.0, sharex=True)
    top, bottom = axes[0, 0], axes[1, 0]
    sfc = False
    for i, (label, r) in enumerate(runs):
        s = _every(r.steps_done)
        sfc |= any(m == "sfc" for m in r.contact_models)
        name = _run_label(label, r)
        top.plot(r.time[s], np.linalg.norm(r.c, axis=1)[s], color=_color(i), label=name)
        bottom.plot(r.time[s], np.linalg.norm(r.torque, axis=1)[s], color=_color(i), label=name)
    top.set_ylabel("||c|| [N, N m]" if sfc else "||c|| [N]")
    bottom.set_ylabel(f"||tau|| [{unit_label(u for _, r in runs for u in r.effort_units)}]")
    bottom.set_xlabel("time [s]")
    top.set_title("Norm of the contact wrenches and of the joint torques")
    for ax in (top, bottom):
        ax.grid(True, alpha=0.3)
        mark_steps(ax, runs)
    if len(runs) > 1 or any(r.partial for _, r in runs) or _any_marked(runs):
        _legend(fig)
    return fig


def _any_marked(runs: Sequence[Run]) -> bool:
    for _, r in runs:
        codes = [c for label, c in r.status_codes.items() if label in MARKED]
        if np.isin(r.status, codes).any():
            return True
    return False


# -- Fig. 6: minimum residual per hand -------------------------------------------------------------------
def plot_min_residual(runs: Sequence[Run]) -> Any:
    """Minimum residual torque of each hand over time (Fig. 6, one line per hand); below 0 a limit is
    violated."""
    fig, axes = _figure(height=3.6)
    ax = axes[0, 0]
    for i, (label, r) in enumerate(runs):
        s = _every(r.steps_done)
        N = len(r.joint_names)
        for h, (hand, mask) in enumerate(hand_joint_masks(r).items()):
            if not mask.any():
                continue
            series = min_residual_per_step(r.residual[:, np.concatenate([mask, mask])] if N else r.residual)
            if len(runs) == 1:
                color, ls, name = _color(h), "-", f"{hand} hand"
            else:
                color, ls, name = _color(i), _STYLES[h % len(_STYLES)], f"{_run_label(label, r)}, {hand} hand"
            ax.plot(r.time[s], series[s], color=color, ls=ls, lw=1.0, label=name)
    ax.axhline(0.0, color="k", lw=0.8, ls="--")
    ax.set_xlabel("time [s]")
    ax.set_ylabel(f"min residual torque [{unit_label(u for _, r in runs for u in r.effort_units)}]")
    ax.set_title("Minimum residual torque per hand (below 0: a torque limit is violated)")
    ax.grid(True, alpha=0.3)
    mark_steps(ax, runs)
    _legend(fig, ncols=4)
    return fig


# -- torque use ------------------------------------------------------------------------------------------------


def _binned_max(values: Array, columns: int) -> tuple[Array, int]:
    """Columns of at most ``columns`` bins over time, each the largest value of its bin (peaks survive)."""
    T = values.shape[0]
    b = max(1, -(-T // columns))
    pad = (-T) % b
    v = np.pad(values, ((0, pad), (0, 0)), constant_values=np.nan) if pad else values
    with np.errstate(all="ignore"):
        out = np.fmax.reduce(v.reshape(-1, b, v.shape[1]), axis=1)
    return out, b


def plot_torque_use(runs: Sequence[Run]) -> Any | None:
    """Heatmap of each limited joint's torque use over time (1 = at its limit), joints grouped by hand and
    finger; one panel per run."""
    data = [(label, r, *torque_use(r)) for label, r in runs]
    data = [d for d in data if d[3]]
    if not data:
        return None
    rows = max(len(d[3]) for d in data)
    height = min(9.0, 1.2 + 0.16 * rows) * len(data) + 0.6
    fig, axes = _figure(len(data), 1, height=height, width=8.0, sharex=True)
    from matplotlib import colormaps

    cmap = colormaps["viridis"].with_extremes(over="red", bad="0.85")
    image = None
    for ax, (label, r, use, joints) in zip(axes[:, 0], data, strict=True):
        order, groups = joint_order(r, joints)
        cols = [joints.index(j) for j in order]
        binned, _ = _binned_max(use[:, cols], MAX_COLUMNS)
        t = r.time
        t0, t1 = (float(t[0]), float(t[-1])) if t.size else (0.0, 1.0)
        dt = (t1 - t0) / (t.size - 1) if t.size > 1 and t1 > t0 else 1.0
        image = ax.imshow(binned.T, aspect="auto", interpolation="nearest", cmap=cmap, vmin=0.0, vmax=1.0,
                          extent=(t0 - dt / 2, t1 + dt / 2, len(order) - 0.5, -0.5))
        ax.set_yticks(range(len(order)))
        ax.set_yticklabels([r.joint_names[j] for j in order], fontsize=max(4.5, min(7.0, 200 / len(order))))
        for k in range(1, len(groups)):  # white between fingers, black between hands
            if groups[k] != groups[k - 1]:
                hand_change = groups[k][0] != groups[k - 1][0]
                ax.axhline(k - 0.5, color="k" if hand_change else "w", lw=1.5 if hand_change else 0.6)
        ax.set_title(f"{_run_label(label, r)}: torque use per joint" if len(data) > 1 else
                     "Torque use per joint: |tau - mid| / half range (1 = at the limit; red: beyond)",
                     fontsize="medium")
        mark_steps(ax, [(label, r)], top=True)
    axes[-1, 0].set_xlabel("time [s]")
    fig.colorbar(image, ax=axes[:, 0].tolist(), extend="max", label="torque use [-]",
                 shrink=0.9 if len(data) == 1 else 0.5)
    if _any_marked(runs):
        _legend(fig)
    return fig


# -- friction use ----------------------------------------------------------------------------------------------
def plot_friction_use(runs: Sequence[Run]) -> Any | None:
    """Friction use of every contact over time on one axis per run (1 = on the cone)."""
    if not any(r.contact_names for _, r in runs):
        return None
    fig, axes = _figure(len(runs), 1, height=2.0 + 1.8 * len(runs), sharex=True, sharey=True)
    top = 1.0
    for ax, (label, r) in zip(axes[:, 0], runs, strict=True):
        s = _every(r.steps_done)
        hands = list(r.hands)
        for i, (name, hand) in enumerate(zip(r.contact_names, r.contact_hands, strict=True)):
            u = friction_use(r, i)
            finite = u[np.isfinite(u)]
            if finite.size:
                top = max(top, float(finite.max()))
            ax.plot(r.time[s], u[s], color=_color(i), ls=_STYLES[hands.index(hand) % len(_STYLES)], lw=1.0,
                    label=name)
        ax.axhline(1.0, color="k", lw=0.8, ls="--")
        for s_i in sorted(set(float(x) for x in r.friction_reserve) - {1.0}):  # what the forces were kept under
            ax.axhline(1.0 / s_i, color="0.4", lw=0.8, ls=":")
            ax.annotate(f"reserve {s_i:g}: 1/{s_i:g}", (0.0, 1.0 / s_i), xycoords=("axes fraction", "data"),
                        xytext=(2, 2), textcoords="offset points", fontsize="x-small", color="0.3")
        ax.set_ylabel("friction use [-]")
        ax.set_title(f"{_run_label(label, r)}" if len(runs) > 1 else
                     "Friction use ||c_t|| / (mu c_z) per contact (1 = on the cone, dashed)", fontsize="medium")
        ax.grid(True, alpha=0.3)
        mark_steps(ax, [(label, r)])
    axes[0, 0].set_ylim(0.0, 1.05 * top)
    axes[-1, 0].set_xlabel("time [s]")
    _legend(fig, ncols=6)
    return fig


def _contact_layout(runs: Sequence[Run]) -> dict[str, list[str]]:
    """Contact names per hand, in order of first appearance over the runs."""
    layout: dict[str, list[str]] = {}
    for _, r in runs:
        for name, hand in zip(r.contact_names, r.contact_hands, strict=True):
            names = layout.setdefault(hand, [])
            if name not in names:
                names.append(name)
    return layout


def plot_friction_cones(runs: Sequence[Run]) -> Any:
    """Each contact's force trajectory inside its friction cone (Fig. 4 style): tangential force magnitude
    against normal force, with the cone edge ``mu c_z``; a row per hand with shared scales, the closest
    approach to the cone marked."""
    layout = _contact_layout(runs)
    rows = max(1, len(layout))
    cols = max([1] + [len(v) for v in layout.values()])
    fig, axes = _figure(rows, cols, width=max(7.0, 2.4 * cols), height=2.7 * rows + 0.9)
    for ax in axes.ravel():
        ax.set_visible(False)
    any_sfc = False
    for row, (hand, names) in enumerate(layout.items()):
        zmax, tmax, mus = 0.0, 0.0, [1.0]
        for _, r in runs:  # the row's shared scales
            for i, (name, h) in enumerate(zip(r.contact_names, r.contact_hands, strict=True)):
                if h == hand and name in names:
                    z, t, mu = _cone_coordinates(r, i)
                    ok = np.isfinite(z) & np.isfinite(t)
                    if ok.any():
                        zmax, tmax = max(zmax, float(z[ok].max())), max(tmax, float(t[ok].max()))
                    mus.append(mu)
        zlim = 1.1 * zmax if zmax > 0 else 1.0
        tlim = 1.1 * max(tmax, 1e-12) if zmax > 0 else 1.0
        for col, name in enumerate(names):
            ax = axes[row, col]
            ax.set_visible(True)
            cones = []
            for k, (label, r) in enumerate(runs):
                if name not in r.contact_names:
                    continue
                i = r.contact_names.index(name)
                any_sfc |= r.contact_models[i] == "sfc"
                z, t, mu = _cone_coordinates(r, i)
                s = _every(z.size)
                ok = np.isfinite(z) & np.isfinite(t)
                if ok.any():
                    ax.plot(z[s], t[s], color=_color(k), lw=1.0, label=_run_label(label, r))
                    first, last = np.flatnonzero(ok)[[0, -1]]
                    ax.plot(z[first], t[first], "o", color=_color(k), ms=4)
                    ax.plot(z[last], t[last], "s", color=_color(k), ms=4)
                    use = friction_use(r, i)
                    j = int(np.nanargmax(np.where(np.isfinite(use), use, np.nan))) if np.isfinite(use).any() else -1
                    if j >= 0:
                        ax.plot(z[j], t[j], "*", color=_color(k) if len(runs) > 1 else "tab:red", ms=10,
                                mec="k", mew=0.6, label="closest to the cone")
                        right = z[j] > 0.55 * zlim  # keep the label inside the panel
                        ax.annotate(f"{use[j]:.2f} at {r.time[j]:.3g} s", (z[j], t[j]), fontsize="x-small",
                                    xytext=(-5 if right else 5, -10 if t[j] > 0.85 * tlim else 4 + 9 * k),
                                    textcoords="offset points", ha="right" if right else "left",
                                    color=_color(k) if len(runs) > 1 else "k")
                if mu not in cones:
                    cones.append(mu)
            for mu in cones:
                ax.plot([0.0, zlim], [0.0, mu * zlim], color="0.3", lw=1.0, ls="--")
                ax.fill_between([0.0, zlim], [0.0, 0.0], [0.0, mu * zlim], color="0.85", alpha=0.4, lw=0)
            if not cones:
                _no_data(ax)
            ax.set_xlim(0.0, zlim)
            ax.set_ylim(0.0, tlim)
            mu_text = ", ".join(f"{m:g}" for m in cones)
            ax.set_title(f"{hand}: {name} (mu {mu_text})", fontsize="small")
            ax.set_xlabel("normal force c_z [N]", fontsize="small")
            if col == 0:
                ax.set_ylabel("tangential force [N]", fontsize="small")
            ax.tick_params(labelsize="small")
            ax.grid(True, alpha=0.3)
    note = "; SFC: tangential includes torsion" if any_sfc else ""
    fig.suptitle(f"Contact forces in their friction cones (dashed: mu c_z; o start, s end){note}",
                 fontsize="medium")
    _legend(fig, ncols=4)
    return fig


# -- Fig. 7: solve time ------------------------------------------------------------------------------------
def step_dt(r: ResultsFile) -> float:
    """The step period [s] (the median spacing of the times; NaN for fewer than two steps)."""
    t = r.time
    return float(np.median(np.diff(t))) if t.size > 1 else float("nan")


def plot_solve_time(runs: Sequence[Run]) -> Any:
    """Empirical distribution (ECDF) of the solve time per step, with the real-time budget dt (Fig. 7)."""
    fig, axes = _figure(height=3.6)
    ax = axes[0, 0]
    budgets, tails, lows = [], [], []
    for i, (label, r) in enumerate(runs):
        ms = np.sort(1e3 * r.solve_time[np.isfinite(r.solve_time)])
        dt = step_dt(r)
        if ms.size == 0:
            continue
        y = np.arange(1, ms.size + 1) / ms.size
        within = float(np.mean(ms <= 1e3 * dt)) if np.isfinite(dt) else float("nan")
        text = (f"{_run_label(label, r)}: median {np.median(ms):.3g} ms, p99 {np.percentile(ms, 99):.3g} ms, "
                f"max {ms[-1]:.3g} ms")
        tails.append(float(np.percentile(ms, 99.9)))
        lows.append(float(ms[0]))
        if np.isfinite(within):
            text += f", {100 * within:.1f} % within dt"
        s = _every(ms.size)
        ax.step(ms[s], y[s], where="post", color=_color(i), label=text)
        if np.isfinite(dt):
            budgets.append(1e3 * dt)
    for b in sorted(set(np.round(budgets, 12))):
        ax.axvline(b, color="k", lw=1.0, ls="--", label=f"real-time budget dt = {b:.3g} ms")
    ax.set_xscale("log")
    if tails and lows[0] > 0:  # a few outliers (the first step's compilation) must not squeeze the curves
        ax.set_xlim(0.7 * min(lows + budgets), 3.0 * max(tails + budgets))
    ax.set_ylim(0.0, 1.0)
    ax.set_xlabel("solve time per step [ms]")
    ax.set_ylabel("fraction of steps [-]")
    ax.set_title("Solve time per step: fraction of steps solved within a time (ECDF)")
    ax.grid(True, which="both", alpha=0.3)
    _legend(fig, ncols=1)
    return fig


# -- Fig. 8: active constraints -------------------------------------------------------------------------------
def constant_active_constraints(runs: Sequence[Run]) -> bool:
    """Whether every run has the same number of active torque constraints at every step."""
    for _, r in runs:
        a = r.active_constraints
        if a.size and np.any(a != a[0]):
            return False
    return True


def plot_active_constraints(runs: Sequence[Run]) -> Any | None:
    """Number of active torque constraints per step (Fig. 8); left out when it never changes."""
    if constant_active_constraints(runs):
        return None
    fig, axes = _figure()
    ax = axes[0, 0]
    for i, (label, r) in enumerate(runs):
        s = _every(r.steps_done)
        ax.plot(r.time[s], r.active_constraints[s], color=_color(i), drawstyle="steps-post",
                label=_run_label(label, r))
    ax.set_ylim(bottom=0)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("active torque constraints [-]")
    ax.set_title("Number of active torque constraints")
    ax.grid(True, alpha=0.3)
    mark_steps(ax, runs)
    if len(runs) > 1 or _any_marked(runs):
        _legend(fig)
    return fig


# -- the load each hand carries, and Fig. 12 (the torque-margin share) ----------------------------------------
def shares_load(r: ResultsFile) -> bool:
    """Whether the run has a load to share between hands: two hands or more, some finite share."""
    return len(r.hands) > 1 and bool(np.isfinite(r.load_share).any() or np.isfinite(r.torque_margin_share).any())


def plot_load_share(runs: Sequence[Run]) -> Any | None:
    """Per hand over time: the share of the load it carries (top), the force it applies (middle) and the
    paper's load-sharing coefficient (35), its share of the torque margin (bottom); left out for one hand."""
    drawn = [(i, label, r) for i, (label, r) in enumerate(runs) if shares_load(r)]
    if not drawn:
        return None
    fig, axes = _figure(3, 1, height=7.0, sharex=True)
    for i, label, r in drawn:
        s = _every(r.steps_done)
        force = np.linalg.norm(r.hand_wrench[:, :, :3], axis=-1)
        for h, hand in enumerate(r.hands[: r.load_share.shape[1]]):
            if len(runs) == 1:
                color, ls, name = _color(h), "-", f"{hand} hand"
            else:
                color, ls, name = _color(i), _STYLES[h % len(_STYLES)], f"{_run_label(label, r)}, {hand} hand"
            axes[0, 0].plot(r.time[s], r.load_share[s, h], color=color, ls=ls, label=name)
            axes[1, 0].plot(r.time[s], force[s, h], color=color, ls=ls)
            axes[2, 0].plot(r.time[s], r.torque_margin_share[s, h], color=color, ls=ls)
    titles = (
        ("load share [-]", "Share of the load each hand carries: f_h . f / |f|^2 (sums to 1)"),
        ("hand force [N]", "Force each hand applies to the object, |f_h| (G_h c_h)"),
        ("torque-margin share [-]", "Torque-margin share delta_h / (delta_1 + ... + delta_M), eq. (35), Fig. 12"),
    )
    for ax, (ylabel, title) in zip(axes[:, 0], titles, strict=True):
        ax.set_ylabel(ylabel)
        ax.set_title(title, fontsize="medium")
        ax.grid(True, alpha=0.3)
        mark_steps(ax, [(label, r) for _, label, r in drawn])
    axes[-1, 0].set_xlabel("time [s]")
    _legend(fig, ncols=4)
    return fig


@dataclass(frozen=True)
class FigureSpec:
    """A report figure: how to draw it, its caption, and one sentence on what it shows and what to look
    for (the HTML report prints both)."""

    draw: Callable[[Sequence[Run]], Any | None]
    caption: str
    about: str
    #: drawn from the forces (or torques) of solved steps: left out, with a note, when no step has any
    needs_forces: bool = True
    #: drawn from margins files too (``gfo check feasibility -o``: no forces, no solver data); the other
    #: figures are drawn from the runs' files alone
    from_margins: bool = False


#: figure file stem -> spec, in the report's order
FIGURES: dict[str, FigureSpec] = {
    "norms": FigureSpec(
        plot_norms, "Norm of the contact wrenches and of the joint torques (Fig. 5)",
        "How hard the hands squeeze and how much torque it costs over the trajectory; look for jumps, which "
        "come with a change of the active constraints or a step the solver did not finish (ticks at the "
        "bottom).",
    ),
    "min_residual": FigureSpec(
        plot_min_residual, "Minimum residual torque per hand; below 0 a torque limit is violated (Fig. 6)",
        "The torque margin left to the closest limit of each hand; the grasp holds while every line stays "
        "above the dashed zero line, and the lowest point is where the grasp is closest to failing.",
    ),
    "torque_use": FigureSpec(
        plot_torque_use, "Torque use of every limited joint, grouped by hand and finger",
        "Which joint works closest to its limit and when: yellow rows are joints near a limit (1), red cells a "
        "limit exceeded; a finger whose rows are dark has torque to spare.",
    ),
    "friction_use": FigureSpec(
        plot_friction_use, "Friction use ||c_t|| / (mu c_z) of every contact",
        "How close each contact is to slipping: 1 (dashed) is the cone's edge; the contact whose line is "
        "highest slips first if the friction is lower than assumed.",
    ),
    "friction_cones": FigureSpec(
        plot_friction_cones, "Contact forces inside their friction cones (Fig. 4)",
        "Each contact's force path (o start, s end) against its cone, with the same scales along a hand; "
        "the star is the closest approach to the cone edge, labelled with its friction use and time.",
    ),
    "solve_time": FigureSpec(
        plot_solve_time, "Solve time per step against the real-time budget (Fig. 7)",
        "The fraction of steps solved within a given time; a controller at the run's rate needs the curve "
        "to reach 1 left of the dashed budget dt, and the legend gives the share of steps within it.",
        needs_forces=False,
    ),
    "active_constraints": FigureSpec(
        plot_active_constraints, "Number of active torque constraints (Fig. 8)",
        "How many torque limits the solver enforces at each step; with the dynamic selection (sigma_tau) "
        "it follows the torque use, and each change can come with a jump of the forces.",
        needs_forces=False,
    ),
    "margins": FigureSpec(
        plot_margins, "Margins over time: the exact force and torque margins, and the commanded forces' reserve",
        "With margins stored (gfo run --margins, gfo check feasibility -o): the force margin [N] and the torque "
        "margin [-] of every step, as gfo check feasibility prints them, the worst step starred; below, the "
        "reserve the commanded forces keep per hand (1 - friction use of its contact closest to slip, 1 - "
        "torque use of its joint closest to a limit). Shaded: infeasible steps. What binds at the worst step "
        "is in the notes.",
        needs_forces=False, from_margins=True,
    ),
    "load_share": FigureSpec(
        plot_load_share, "The load each hand carries, and its torque-margin share (Fig. 12)",
        "Top: the share of the load (the total force the hands apply) each hand carries, from the stored "
        "forces; a hand can carry more than 1 while another pushes against it. Middle: the force each hand "
        "applies. Bottom: the paper's load-sharing coefficient (35), each hand's share of the torque margin: "
        "near 1/M the hands are equally far from their limits, towards 0 a hand is close to its limits. The "
        "two shares answer different questions and need not agree.",
    ),
}


@dataclass(frozen=True)
class FigureOutput:
    """A figure written by :func:`make_figures`: its file, the image embedded in the HTML (bytes and
    MIME type), caption and sentence."""

    name: str
    path: Path
    image: bytes
    mime: str
    caption: str
    about: str


def skipped_note(name: str, runs: Sequence[Run]) -> str:
    """The report's line for a figure left out."""
    if name == "active_constraints":
        counts = ", ".join(
            f"{label}: {int(r.active_constraints[0]) if r.steps_done else 0}" for label, r in runs
        )
        return f"Active torque constraints constant over every step ({counts}); no figure."
    if name == "margins":
        return "No step has forces and no margins are stored: no margins figure."
    if name == "load_share":
        return "One hand: no load to share."
    return f"No data for the {name.replace('_', ' ')} figure."


def make_figures(runs: Sequence[Run], out_dir: Path, fmt: str = "png") -> tuple[list[FigureOutput], list[str]]:
    """Every applicable figure of :data:`FIGURES` as ``out_dir/<name>.<fmt>``, and a note per figure left
    out. The HTML gets the PNG (or, for ``svg``, the SVG itself)."""
    if fmt not in FORMATS:
        raise GfoError(f"unknown figure format {fmt!r}; expected one of {', '.join(FORMATS)}")
    out_dir.mkdir(parents=True, exist_ok=True)
    written, notes = [], []
    solved = [(label, r) for label, r in runs if r.has_forces]
    margins_only = [label for label, r in runs if not r.has_forces]
    if margins_only:
        left_out = ", ".join(n.replace("_", " ") for n, spec in FIGURES.items() if not spec.from_margins)
        notes.append(f"{', '.join(margins_only)}: margins only (gfo check feasibility -o), no forces: drawn in "
                     f"the margins figure alone, not in the figures of the forces and the solver ({left_out}).")
    forces = any(bool(np.isfinite(r.c).any()) for _, r in solved)
    if solved and not forces:
        left_out = ", ".join(n.replace("_", " ") for n, spec in FIGURES.items() if spec.needs_forces)
        notes.append(f"No step has forces (every step is infeasible or failed): no figure of the forces ({left_out}).")
    for name, spec in FIGURES.items():
        drawn = runs if spec.from_margins else solved
        if not drawn or (spec.needs_forces and not forces):
            continue
        fig = spec.draw(drawn)
        if fig is None:
            notes.append(skipped_note(name, drawn))
            continue
        _no_offsets(fig)
        path = out_dir / f"{name}.{fmt}"
        fig.savefig(path, dpi=DPI, format=fmt)
        if fmt == "pdf":
            buf = io.BytesIO()
            fig.savefig(buf, dpi=DPI, format="png")
            image, mime = buf.getvalue(), "image/png"
        else:
            image, mime = path.read_bytes(), "image/svg+xml" if fmt == "svg" else "image/png"
        written.append(FigureOutput(name, path, image, mime, spec.caption, spec.about))
    notes += margin_notes(runs)
    return written, notes
