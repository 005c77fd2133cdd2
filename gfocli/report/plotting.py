"""The report's plotting helpers, shared by its figures (:mod:`.figures`, :mod:`.margins`) and the sweep
report: matplotlib loaded on demand, one figure layout, the colours, line styles and legend, subsampling
for drawing, and the marks of the steps that are not optimal."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..exceptions import GfoError
from ..model.solve_result import Status
from ..results import ResultsFile

Array = NDArray[np.float64]
Run = tuple[str, ResultsFile]  # (label, results)

#: most points drawn per line; longer runs are subsampled for drawing only
MAX_POINTS = 20_000
#: most time columns of the torque-use heatmap (bins keep their largest value)
MAX_COLUMNS = 1500
DPI = 110
#: file formats of the figures
FORMATS = ("png", "svg", "pdf")

#: status marks on the time plots: label -> colour
MARKED = {
    Status.MAX_ITERATIONS.label: "tab:orange",
    Status.INFEASIBLE.label: "tab:red",
    Status.NUMERICAL_ERROR.label: "tab:purple",
}


def matplotlib_classes() -> tuple[Any, Any]:
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError as err:  # pragma: no cover - matplotlib is a dependency
        raise GfoError("the report needs matplotlib: pip install matplotlib") from err
    return Figure, FigureCanvasAgg


def figure(nrows: int = 1, ncols: int = 1, *, width: float = 7.0, height: float = 3.2, **kw: Any):
    Figure, FigureCanvasAgg = matplotlib_classes()
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False, **kw)
    return fig, axes


def no_offsets(fig: Any) -> None:
    """Plain tick labels: no ``1e-5 + 5.725`` offset text on any axis."""
    from matplotlib.ticker import ScalarFormatter

    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            fmt = axis.get_major_formatter()
            if isinstance(fmt, ScalarFormatter):
                fmt.set_useOffset(False)


def save(fig: Any, path: Path) -> Path:
    """Write one PNG figure (the sweep report's); the run report writes through :func:`make_figures`."""
    fig.savefig(path, dpi=DPI, format="png")
    return path


def every(T: int) -> slice:
    return slice(None, None, max(1, -(-T // MAX_POINTS)))


def color(i: int) -> str:
    return f"C{i % 10}"


STYLES = ("-", "--", ":", "-.")


def run_label(label: str, r: ResultsFile) -> str:
    return label if r.complete else f"{label} (partial)"


def no_data(ax: Any) -> None:
    ax.text(0.5, 0.5, "no data", ha="center", va="center", transform=ax.transAxes, color="0.5")


def legend(fig: Any, ncols: int = 3) -> None:
    """One legend below the axes (never over the curves), with each label once."""
    seen: dict[str, Any] = {}
    for ax in fig.axes:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            if not lab.startswith("_") and lab not in seen:
                seen[lab] = h
    if seen:
        width = fig.get_figwidth() * 14  # characters of small text across the figure, about
        fit = max(1, int(width // (max(len(lab) for lab in seen) + 6)))
        fig.legend(list(seen.values()), list(seen), loc="outside lower center", fontsize="small",
                   ncols=max(1, min(ncols, len(seen), fit)), frameon=False)


def mark_steps(ax: Any, runs: Sequence[Run], top: bool = False) -> None:
    """Ticks at the bottom (or top) of ``ax`` at the times of the steps that are not optimal."""
    y = 1.0 if top else 0.0
    for _, r in runs:
        if not r.has_forces:
            continue  # a margins file: no solver status
        status = r.status
        for label, code in r.status_codes.items():
            if label not in MARKED:
                continue
            ks = np.flatnonzero(status == code)
            if ks.size == 0:
                continue
            ks = ks[every(ks.size)]
            ax.plot(r.time[ks], np.full(ks.size, y), ls="none", marker="|", ms=9, mew=1.2, color=MARKED[label],
                    transform=ax.get_xaxis_transform(), clip_on=False, label=f"step {label}", zorder=5)


