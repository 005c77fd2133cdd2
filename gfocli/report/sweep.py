"""The report of a sweep folder (``gfo report DIR``): its summary drawn, and a page linking every variant.

Figures (PNG, matplotlib's object API as in :mod:`.figures`):

- two numeric swept keys: heatmaps of the feasible fraction and of the minimum cone distance
  (``cone_distance_min``, c_z - ||u|| of the solution) over them (with more keys swept, each cell shows the
  worst variant over the others);
- one numeric swept key: the feasible fraction, the minimum cone distance [N] and the minimum residual
  torque [N m] along it;
- otherwise: the feasible fraction of each variant as bars.

``report.html`` has the figures, the summary table and a link to each variant's own report
(``variants/<name>/report.html``, made by :func:`gfocli.report.make_report` when missing or older than the
variant's results file).
"""

from __future__ import annotations

import html
import math
import urllib.parse
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import GfoError

HTML_NAME = "report.html"


@dataclass(frozen=True)
class SweepReport:
    """What :func:`make_sweep_report` wrote."""

    figures: list[Path]
    html: Path
    variant_reports: dict[str, Path]


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _value(row: dict[str, Any], col: str) -> float:
    v = row.get(col)
    return float(v) if v is not None and _is_number(v) else math.nan


def swept_keys(header: list[str]) -> list[str]:
    """The summary's override columns: between ``state`` and ``steps``."""
    try:
        return header[header.index("state") + 1:header.index("steps")]
    except ValueError as err:
        raise GfoError(f"not a sweep summary (columns {', '.join(header[:4])}...)") from err


def make_sweep_report(
    sweep_dir: str | Path, out_dir: str | Path | None = None, variant_reports: bool = True
) -> SweepReport:
    """Figures and ``report.html`` of a folder written by ``gfo sweep`` (default ``DIR/report/``);
    ``variant_reports=False`` links only the variant reports already made."""
    import csv

    from ..sweep.table import SUMMARY_CSV, UNITS, read_csv
    from .plotting import figure as _figure
    from .plotting import save as _save

    d = Path(sweep_dir)
    summary = d / SUMMARY_CSV
    if not summary.is_file():
        raise GfoError(f"{d}: no {SUMMARY_CSV}: not a sweep folder (gfo sweep writes one)")
    with summary.open(newline="", encoding="utf-8") as fh:
        header = next(csv.reader(fh), [])
    keys = swept_keys(header)
    rows = read_csv(summary)
    out = Path(out_dir) if out_dir is not None else d / "report"
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise GfoError(f"{out}: cannot create the report folder: {err.strerror or err}") from err
    done = [r for r in rows if r.get("state") in ("ran", "skipped")]
    numeric = [k for k in keys if len({r.get(k) for r in done if _is_number(r.get(k))}) > 1
               and all(_is_number(r.get(k)) for r in done)]
    if not numeric:  # explicit variants: a key is numeric where it is set
        numeric = [k for k in keys if len({r.get(k) for r in done if _is_number(r.get(k))}) > 1]
    figures: list[Path] = []
    if len(numeric) >= 2:
        kx, ky = numeric[1], numeric[0]  # the first key down the rows, the second across
        xs = sorted({float(r[kx]) for r in done if _is_number(r.get(kx)) and _is_number(r.get(ky))})
        ys = sorted({float(r[ky]) for r in done if _is_number(r.get(kx)) and _is_number(r.get(ky))})
        fig, axes = _figure(1, 2, width=10.0, height=3.8)
        panels = ((axes[0, 0], "feasible_fraction", "RdYlGn"), (axes[0, 1], "cone_distance_min", "viridis"))
        for ax, col, cmap in panels:
            grid = np.full((len(ys), len(xs)), np.nan)
            for r in done:
                if not (_is_number(r.get(kx)) and _is_number(r.get(ky))):
                    continue
                i, j = ys.index(float(r[ky])), xs.index(float(r[kx]))
                v = _value(r, col)
                if col == "cone_distance_min" and _value(r, "feasible_fraction") < 1:
                    v = math.nan  # a distance over the feasible steps only would flatter the variant
                grid[i, j] = v if math.isnan(grid[i, j]) else min(grid[i, j], v)
            kw = {"vmin": 0.0, "vmax": 1.0} if col == "feasible_fraction" else {}
            im = ax.imshow(grid, origin="lower", aspect="auto", cmap=cmap, **kw)
            ax.set_xticks(range(len(xs)), [f"{x:g}" for x in xs])
            ax.set_yticks(range(len(ys)), [f"{y:g}" for y in ys])
            ax.set_xlabel(kx)
            ax.set_ylabel(ky)
            for i in range(len(ys)):
                for j in range(len(xs)):
                    text = "-" if math.isnan(grid[i, j]) else f"{grid[i, j]:.3g}"
                    ax.text(j, i, text, ha="center", va="center", fontsize=8, color="black",
                            bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": "none", "alpha": 0.7})
            title = {"feasible_fraction": "feasible fraction [-]",
                     "cone_distance_min": f"min cone distance c_z - ||u|| [{UNITS['cone_distance_min']}] "
                                          "(all steps feasible)"}[col]
            ax.set_title(title, fontsize=10)
            ax.figure.colorbar(im, ax=ax)
        figures.append(_save(fig, out / "sweep-heatmap.png"))
    elif len(numeric) == 1:
        k = numeric[0]
        pts = sorted((float(r[k]), r) for r in done if _is_number(r.get(k)))
        x = [p[0] for p in pts]
        fig, axes = _figure(1, 2, width=10.0, height=3.4)
        axes[0, 0].plot(x, [_value(r, "feasible_fraction") for _, r in pts], "o-")
        axes[0, 0].set_ylim(-0.05, 1.05)
        axes[0, 0].set_ylabel("feasible fraction [-]")
        axes[0, 1].plot(x, [_value(r, "cone_distance_min") for _, r in pts], "o-",
                        label=f"cone distance c_z - ||u|| [{UNITS['cone_distance_min']}]")
        axes[0, 1].plot(x, [_value(r, "residual_torque_min") for _, r in pts], "s-",
                        label=f"residual torque [{UNITS['residual_torque_min']}]")
        axes[0, 1].axhline(0.0, color="0.6", lw=0.8)
        axes[0, 1].set_ylabel("minimum over the steps (solution)")
        axes[0, 1].legend(fontsize=8)
        for ax in axes[0]:
            ax.set_xlabel(k)
            ax.grid(alpha=0.3)
        figures.append(_save(fig, out / "sweep-lines.png"))
    elif done:
        fig, axes = _figure(1, 1, width=max(5.0, 0.5 * len(done) + 2), height=3.4)
        ax = axes[0, 0]
        ax.bar(range(len(done)), [_value(r, "feasible_fraction") for r in done])
        ax.set_xticks(range(len(done)), [str(r["variant"]) for r in done], rotation=45, ha="right", fontsize=8)
        ax.set_ylabel("feasible fraction [-]")
        ax.set_ylim(0, 1.05)
        figures.append(_save(fig, out / "sweep-variants.png"))
    reports = _variant_reports(d, out, done, make=variant_reports)
    page = out / HTML_NAME
    page.write_text(_render(d, header, rows, figures, reports, out), encoding="utf-8")
    return SweepReport(figures, page, reports)


def _variant_reports(d: Path, out: Path, rows: list[dict[str, Any]], make: bool = True) -> dict[str, Path]:
    from . import make_report

    made: dict[str, Path] = {}
    for r in rows:
        results = d / str(r.get("results") or "")
        if not results.is_file():
            continue
        target = out / "variants" / str(r["variant"])
        page = target / HTML_NAME
        if not make and not page.is_file():
            continue
        if make and (not page.is_file() or page.stat().st_mtime < results.stat().st_mtime):
            target.mkdir(parents=True, exist_ok=True)
            page = make_report([results], target, labels=[str(r["variant"])]).html
        made[str(r["variant"])] = page
    return made


def _e(x: Any) -> str:
    return html.escape("" if x is None else (f"{x:.4g}" if isinstance(x, float) else str(x)))


def _render(d: Path, header: list[str], rows: list[dict[str, Any]], figures: list[Path],
            reports: dict[str, Path], out: Path) -> str:
    from ..sweep.table import RENAMED
    from .html import _STYLE, data_uri

    parts = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
             f"<title>sweep {_e(d.name)}</title><style>{_STYLE}</style></head><body>",
             f"<h1>Sweep {_e(d.name)}</h1>",
             f"<p>{len(rows)} variants in {_e(d)}; the summary table is <code>summary.csv</code>.</p>"]
    for png in figures:
        parts.append(f'<figure><img src="{data_uri(png.read_bytes())}" alt="{_e(png.stem)}"></figure>')
    keys = swept_keys(header)
    header = [RENAMED.get(c, c) for c in header]
    shown = ["state", *keys, "feasible_fraction", "cone_distance_min", "residual_torque_min", "friction_use_peak",
             "torque_use_peak", "solve_time_p99_ms", "wall_time_s", "error"]
    cols = [c for c in shown if c in header]
    parts.append("<h2>Variants</h2><p>Each name links to the variant's own report; every column is in "
                 "<code>summary.csv</code>.</p><table><thead><tr><th>variant</th>"
                 + "".join(f"<th>{_e(c)}</th>" for c in cols) + "</tr></thead><tbody>")
    for r in rows:
        link = reports.get(str(r.get("variant")))
        name = _e(r.get("variant"))
        if link is not None:
            name = f'<a href="{urllib.parse.quote(link.relative_to(out).as_posix())}">{name}</a>'
        parts.append(f"<tr><td>{name}</td>" + "".join(f"<td>{_e(r.get(c))}</td>" for c in cols) + "</tr>")
    parts.append("</tbody></table></body></html>")
    return "\n".join(parts) + "\n"


__all__ = ["HTML_NAME", "SweepReport", "make_sweep_report", "swept_keys"]
