"""Reports of results files: terminal summary, PNG figures (the paper's plots), one HTML page."""

from __future__ import annotations

import os
from collections.abc import Sequence
from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path

from ..exceptions import GfoError
from ..results import open_results
from ..text import one_line
from .figures import FIGURES, FORMATS, make_figures
from .html import render
from .summary import Stats, Summary, format_summary, summarise

__all__ = ["FIGURES", "FORMATS", "ReportOutput", "Stats", "Summary", "format_summary", "make_report", "summarise"]

HTML_NAME = "report.html"


@dataclass(frozen=True)
class ReportOutput:
    """What :func:`make_report` wrote."""

    figures: list[Path]
    html: Path
    summaries: list[Summary]
    #: one line per figure left out (nothing to show) or fact said instead of a figure
    notes: list[str] = field(default_factory=list)
    #: one line per dataset of a file that cannot be read and that the report does without
    warnings: list[str] = field(default_factory=list)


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


def _writable_dir(out: Path) -> None:
    """Create the report folder; a folder that cannot be created or written is bad input (one line)."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / f".gfo-write-test-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as err:
        raise GfoError(f"{out}: cannot write the report there: {err.strerror or err}") from err


def make_report(
    paths: Sequence[str | Path], out_dir: str | Path, labels: Sequence[str] | None = None, fmt: str = "png"
) -> ReportOutput:
    """Figures and an HTML report of one or several runs (overlaid, labelled by file stem by default).

    Writes ``out_dir/<figure>.<fmt>`` (``fmt``: png, svg or pdf) for every figure of
    :data:`gfocli.report.figures.FIGURES` that has something to show, and ``out_dir/report.html`` with the
    figures embedded, the summary table and a sentence per figure. Raises ResultsFileError for an
    unreadable file, GfoError for a folder that cannot be written.
    """
    if not paths:
        raise GfoError("no results file given for the report")
    if fmt not in FORMATS:
        raise GfoError(f"unknown figure format {fmt!r}; expected one of {', '.join(FORMATS)}")
    files_in = [Path(p) for p in paths]
    out = Path(out_dir)
    names = _labels(files_in, labels)
    with ExitStack() as stack:
        files = [stack.enter_context(open_results(p)) for p in files_in]
        _writable_dir(out)
        runs = list(zip(names, files, strict=True))
        summaries = [summarise(r, label) for label, r in runs]
        html_path = out / HTML_NAME
        try:  # the files' reads raise ResultsFileError: an OSError here is one of writing the output
            figures, notes = make_figures(runs, out, fmt)
            # what the report did not read must still be sound, or the user hears of it
            warnings = [f"{w}; the report does not use it" for r in files for w in r.unreadable()]
            html_path.write_text(
                render(summaries, [r.scenario_yaml for r in files], figures, notes=notes, warnings=warnings),
                encoding="utf-8",
            )
        except OSError as err:  # a read-only or missing folder, a full disk: the user's to fix
            raise GfoError(
                f"{err.filename or out}: cannot write the report: {err.strerror or one_line(err)}"
            ) from err
    return ReportOutput(
        figures=[f.path for f in figures], html=html_path, summaries=summaries, notes=notes, warnings=warnings
    )
