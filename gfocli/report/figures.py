"""The paper's plots of a run (Figs. 4-8, 12), as PNG files; several runs overlay on the same axes.

Figures are built on matplotlib's object API with the Agg canvas: no global backend or pyplot state is
touched, so reports can be made in threads, on servers, in tests.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..exceptions import GfoError
from ..results import ResultsFile
from .summary import min_residual_per_step

Array = NDArray[np.float64]
Run = tuple[str, ResultsFile]  # (label, results)

#: most points drawn per line; longer runs are subsampled for drawing only
MAX_POINTS = 20_000
DPI = 110


def _matplotlib() -> tuple[Any, Any]:
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError as err:  # pragma: no cover - matplotlib is a dependency
        raise GfoError("the report needs matplotlib: pip install matplotlib") from err
    return Figure, FigureCanvasAgg


def _figure(nrows: int = 1, ncols: int = 1, *, width: float = 7.0, height: float = 3.2, **kw: Any):
    Figure, FigureCanvasAgg = _matplotlib()
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False, **kw)
    return fig, axes


def _save(fig: Any, path: Path) -> Path:
    fig.savefig(path, dpi=DPI, format="png")
    return path


def _every(T: int) -> slice:
    return slice(None, None, max(1, -(-T // MAX_POINTS)))


def _color(i: int) -> str:
    return f"C{i % 10}"


def _legend(ax: Any, runs: Sequence[Run]) -> None:
    if len(runs) > 1 or any(r.partial for _, r in runs):
        handles, labels = ax.get_legend_handles_labels()
        if handles:
            ax.legend(fontsize="small")


def _run_label(label: str, r: ResultsFile) -> str:
    return label if r.complete else f"{label} (partial)"


def _no_data(ax: Any) -> None:
    ax.text(0.5, 0.5, "no data", ha="center", va="center", transform=ax.transAxes, color="0.5")


# -- Fig. 5: norms ----------------------------------------------------------------------------------------
def plot_norms(runs: Sequence[Run], path: Path) -> Path:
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
    bottom.set_ylabel("||tau|| [N m]")
    bottom.set_xlabel("time [s]")
    top.set_title("Norm of the contact wrenches and of the joint torques")
    for ax in (top, bottom):
        ax.grid(True, alpha=0.3)
    _legend(top, runs)
    return _save(fig, path)


def _time_series(
    runs: Sequence[Run],
    path: Path,
    series: Callable[[ResultsFile], np.ndarray],
    ylabel: str,
    title: str,
    zero_line: bool = False,
    log: bool = False,
    **style: Any,
) -> Path:
    """One quantity per step against time, one line per run (Figs. 6, 7, 8)."""
    fig, axes = _figure()
    ax = axes[0, 0]
    for i, (label, r) in enumerate(runs):
        s = _every(r.steps_done)
        ax.plot(r.time[s], series(r)[s], color=_color(i), label=_run_label(label, r), **style)
    if zero_line:
        ax.axhline(0.0, color="k", lw=0.8, ls="--")
    elif log:
        ax.set_yscale("log")  # spikes of a shared machine would flatten a linear axis
    else:
        ax.set_ylim(bottom=0)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    _legend(ax, runs)
    return _save(fig, path)


def plot_min_residual(runs: Sequence[Run], path: Path) -> Path:
    """Minimum residual torque over all limited joints over time (Fig. 6); below 0 a limit is violated."""
    return _time_series(
        runs, path, lambda r: min_residual_per_step(r.residual), "min residual torque [N m]",
        "Minimum residual torque", zero_line=True,
    )


def plot_solve_time(runs: Sequence[Run], path: Path) -> Path:
    """Wall time of each step's solve (Fig. 7)."""
    return _time_series(
        runs, path, lambda r: 1e3 * r.solve_time, "solve time per step [ms]", "Computation time", log=True,
        lw=0.8,
    )


def plot_active_constraints(runs: Sequence[Run], path: Path) -> Path:
    """Number of active torque constraints per step (Fig. 8)."""
    return _time_series(
        runs, path, lambda r: r.active_constraints, "active torque constraints [-]",
        "Number of active torque constraints", drawstyle="steps-post",
    )


# -- Fig. 12: load sharing -----------------------------------------------------------------------------------
#: line styles of the hands (several runs: one colour per run)
_HAND_STYLES = ("-", "--", ":", "-.")


def plot_load_sharing(runs: Sequence[Run], path: Path) -> Path:
    """Normalised load-sharing coefficients of every hand over time (Fig. 12): one line per hand (one
    colour per hand for a single run; with several runs one colour per run, a line style per hand)."""
    fig, axes = _figure()
    ax = axes[0, 0]
    for i, (label, r) in enumerate(runs):
        s = _every(r.steps_done)
        for h, hand in enumerate(r.hands):
            if len(runs) > 1:
                style = {"color": _color(i), "ls": _HAND_STYLES[h % len(_HAND_STYLES)],
                         "label": f"{_run_label(label, r)}, {hand} hand"}
            else:
                style = {"color": _color(h), "ls": _HAND_STYLES[(h // 10) % len(_HAND_STYLES)],
                         "label": f"{hand} hand"}
            ax.plot(r.time[s], r.load_sharing[s, h], **style)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("load-sharing coefficient [-]")
    ax.set_title("Load sharing: delta_h / (delta_1 + ... + delta_M)")
    ax.grid(True, alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize="small")
    return _save(fig, path)


# -- Fig. 4: friction cones ----------------------------------------------------------------------------------
def _contact_layout(runs: Sequence[Run]) -> dict[str, list[str]]:
    """Contact names per hand, in order of first appearance over the runs."""
    layout: dict[str, list[str]] = {}
    for _, r in runs:
        for name, hand in zip(r.contact_names, r.contact_hands, strict=True):
            names = layout.setdefault(hand, [])
            if name not in names:
                names.append(name)
    return layout


def _cone_coordinates(r: ResultsFile, i: int) -> tuple[Array, Array, float]:
    """(normal force c_z [N], tangential magnitude [N], mu) of contact i.

    For SFC the tangential magnitude includes the torsion, ``mu sqrt(|c_xy|^2/mu^2 + c_t^2/mu_t^2)``, so
    that the cone is ``tangential < mu c_z`` for both models.
    """
    w = r.wrench[:, i, :]
    mu = float(r.mu[i])
    tangential = np.hypot(w[:, 0], w[:, 1])
    if r.contact_models[i] == "sfc":
        tangential = mu * np.sqrt((tangential / mu) ** 2 + (w[:, 3] / float(r.mu_t[i])) ** 2)
    return w[:, 2], tangential, mu


def plot_friction_cones(runs: Sequence[Run], path: Path) -> Path:
    """Each contact's force trajectory inside its friction cone (Fig. 4 style): tangential force magnitude
    against normal force, with the cone edge ``mu c_z``; one subplot per contact, a row per hand."""
    layout = _contact_layout(runs)
    rows = max(1, len(layout))
    cols = max([1] + [len(v) for v in layout.values()])
    fig, axes = _figure(rows, cols, width=max(7.0, 2.4 * cols), height=2.6 * rows + 0.6)
    for ax in axes.ravel():
        ax.set_visible(False)
    any_sfc = False
    for row, (hand, names) in enumerate(layout.items()):
        for col, name in enumerate(names):
            ax = axes[row, col]
            ax.set_visible(True)
            zmax, tmax, cones = 0.0, 0.0, []
            for k, (label, r) in enumerate(runs):
                if name not in r.contact_names:
                    continue
                i = r.contact_names.index(name)
                any_sfc |= r.contact_models[i] == "sfc"
                z, t, mu = _cone_coordinates(r, i)
                s = _every(z.size)
                ok = np.isfinite(z) & np.isfinite(t)
                if ok.any():
                    zmax = max(zmax, float(np.max(z[ok])))
                    tmax = max(tmax, float(np.max(t[ok])))
                    ax.plot(z[s], t[s], color=_color(k), lw=1.0, label=_run_label(label, r))
                    first, last = np.flatnonzero(ok)[[0, -1]]
                    ax.plot(z[first], t[first], "o", color=_color(k), ms=4)
                    ax.plot(z[last], t[last], "s", color=_color(k), ms=4)
                if mu not in cones:
                    cones.append(mu)
            zlim = 1.1 * zmax if zmax > 0 else 1.0
            for mu in cones:
                ax.plot([0.0, zlim], [0.0, mu * zlim], color="0.3", lw=1.0, ls="--")
                ax.fill_between([0.0, zlim], [0.0, 0.0], [0.0, mu * zlim], color="0.85", alpha=0.4, lw=0)
            if not cones:
                _no_data(ax)
            ax.set_xlim(0.0, zlim)
            ax.set_ylim(0.0, 1.1 * max(tmax, max(cones, default=1.0) * zlim))
            mu_text = ", ".join(f"{m:g}" for m in cones)
            ax.set_title(f"{hand}: {name} (mu {mu_text})", fontsize="small")
            ax.set_xlabel("normal force c_z [N]", fontsize="small")
            if col == 0:
                ax.set_ylabel("tangential force [N]", fontsize="small")
            ax.tick_params(labelsize="small")
            ax.grid(True, alpha=0.3)
    first_ax = axes[0, 0]
    if len(runs) > 1 and first_ax.get_legend_handles_labels()[0]:
        first_ax.legend(fontsize="x-small")
    note = "; SFC: tangential includes torsion" if any_sfc else ""
    fig.suptitle(f"Contact forces in their friction cones (dashed: mu c_z; o start, s end){note}",
                 fontsize="medium")
    return _save(fig, path)


#: figure file stem -> (plotting function, caption)
FIGURES: dict[str, tuple[Callable[[Sequence[Run], Path], Path], str]] = {
    "norms": (plot_norms, "Norm of the contact wrenches and of the joint torques (Fig. 5)"),
    "min_residual": (plot_min_residual, "Minimum residual torque; below 0 a torque limit is violated (Fig. 6)"),
    "solve_time": (plot_solve_time, "Computation time per step (Fig. 7)"),
    "active_constraints": (plot_active_constraints, "Number of active torque constraints (Fig. 8)"),
    "load_sharing": (plot_load_sharing, "Normalised load-sharing coefficients of the hands (Fig. 12)"),
    "friction_cones": (plot_friction_cones, "Contact forces inside their friction cones (Fig. 4)"),
}


def make_figures(runs: Sequence[Run], out_dir: Path) -> list[Path]:
    """Every figure of :data:`FIGURES` as ``out_dir/<name>.png``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    return [fn(runs, out_dir / f"{name}.png") for name, (fn, _) in FIGURES.items()]
