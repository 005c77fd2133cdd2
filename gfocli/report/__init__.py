"""Reports of results files: terminal summary, PNG figures (the paper's plots), one HTML page."""

from __future__ import annotations

from collections.abc import Sequence
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path

from ..exceptions import GfoError
from ..results import open_results
from .figures import FIGURES, make_figures
from .html import render
from .summary import Stats, Summary, format_summary, summarise

__all__ = ["ReportOutput", "Stats", "Summary", "format_summary", "make_report", "summarise"]

HTML_NAME = "report.html"


@dataclass(frozen=True)
class ReportOutput:
    """What :func:`make_report` wrote."""

    figures: list[Path]
    html: Path
    summaries: list[Summary]


def _labels(paths: Sequence[Path], labels: Sequence[str] | None) -> list[str]:
    if labels is None:
        out = [p.stem for p in paths]
        # two runs of the same stem from different folders: tell them apart
        for i, name in enumerate(out):
            if out.count(name) > 1:
                out[i] = f"{paths[i].parent.name}/{paths[i].stem}"
        return out
    if len(labels) != len(paths):
        raise GfoError(f"{len(labels)} labels given for {len(paths)} results files")
    return [str(x) for x in labels]


def make_report(
    paths: Sequence[str | Path], out_dir: str | Path, labels: Sequence[str] | None = None
) -> ReportOutput:
    """Figures and an HTML report of one or several runs (overlaid, labelled by file stem by default).

    Writes ``out_dir/<figure>.png`` for every figure of :data:`gfocli.report.figures.FIGURES` and
    ``out_dir/report.html`` with the figures embedded. Raises ResultsFileError for an unreadable file.
    """
    if not paths:
        raise GfoError("no results file given for the report")
    files_in = [Path(p) for p in paths]
    out = Path(out_dir)
    names = _labels(files_in, labels)
    with ExitStack() as stack:
        files = [stack.enter_context(open_results(p)) for p in files_in]
        runs = list(zip(names, files, strict=True))
        summaries = [summarise(r, label) for label, r in runs]
        figures = make_figures(runs, out)
        captions = [caption for _, caption in FIGURES.values()]
        html_path = out / HTML_NAME
        html_path.write_text(
            render(summaries, [r.scenario_yaml for r in files], list(zip(figures, captions, strict=True))),
            encoding="utf-8",
        )
    return ReportOutput(figures=figures, html=html_path, summaries=summaries)
