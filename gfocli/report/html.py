"""One self-contained HTML report: run attributes, summary table, figures as base64 data URIs with a
caption and a sentence each."""

from __future__ import annotations

import base64
import html
from collections.abc import Sequence
from typing import TYPE_CHECKING

from .summary import OPEN_FOR_WRITE_NOTE, Summary, state_line, summary_rows

if TYPE_CHECKING:
    from .figures import FigureOutput

_STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 72em; color: #222; }
table { border-collapse: collapse; margin: 0.5em 0 1.5em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: left; vertical-align: top; }
th { background: #f3f3f3; }
.banner { background: #fff3cd; border: 1px solid #e0b000; padding: 0.6em 1em; margin: 0.5em 0;
          font-weight: bold; }
figure { margin: 1em 0 2em; }
figure img { max-width: 100%; }
figcaption { color: #555; }
figcaption b { color: #222; }
.notes li { color: #555; }
pre { background: #f7f7f7; padding: 0.8em; overflow-x: auto; }
"""


def _e(x: object) -> str:
    return html.escape(str(x))


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    head = "".join(f"<th>{_e(h)}</th>" for h in header)
    body = "".join(
        "<tr>" + f"<th>{_e(r[0])}</th>" + "".join(f"<td>{_e(c)}</td>" for c in r[1:]) + "</tr>" for r in rows
    )
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def data_uri(image: bytes, mime: str = "image/png") -> str:
    return f"data:{mime};base64," + base64.b64encode(image).decode("ascii")


def render(
    summaries: Sequence[Summary],
    scenarios: Sequence[str],
    figures: Sequence[FigureOutput],
    title: str = "gfocli report",
    notes: Sequence[str] = (),
    warnings: Sequence[str] = (),
) -> str:
    """The HTML text. ``scenarios`` holds each run's scenario YAML; ``notes`` the lines said instead of a
    figure; ``warnings`` the datasets of a file that cannot be read (one banner, before everything)."""
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{_e(title)}</title><style>{_STYLE}</style></head><body>",
        f"<h1>{_e(title)}</h1>",
    ]
    if warnings:
        parts.append('<div class="banner corrupt">Corrupt data: ' + "; ".join(_e(w) for w in warnings) + ".</div>")
    for s in summaries:
        if s.partial:
            parts.append(
                f'<div class="banner">Partial results: {_e(s.label)} ({_e(s.path)}) holds {s.steps_done} of '
                f"{s.steps_total} steps; the {'check' if s.contents == 'margins' else 'run'} was interrupted before "
                "it finished.</div>"
            )
        if s.open_for_write:
            parts.append(f'<div class="banner">{_e(s.label)}: {_e(OPEN_FOR_WRITE_NOTE)}.</div>')
    labels = [s.label for s in summaries]
    parts.append("<h2>Runs</h2>")
    parts.append(
        _table(
            ["", *labels],
            [
                ["file", *(s.path for s in summaries)],
                ["scenario", *(s.scenario or "-" for s in summaries)],
                ["solver", *(s.solver or "-" for s in summaries)],
                ["created (UTC)", *(s.created_utc for s in summaries)],
                ["gfocli version", *(s.gfocli_version for s in summaries)],
                ["state", *(state_line(s) for s in summaries)],
            ],
        )
    )
    parts.append("<h2>Summary</h2>")
    rows = [dict(summary_rows(s)) for s in summaries]  # runs can have different rows (infeasible steps, hands)
    keys = list(dict.fromkeys(k for r in rows for k in r))
    parts.append(_table(["quantity", *labels], [[k, *(r.get(k, "-") for r in rows)] for k in keys]))
    parts.append("<h2>Figures</h2>")
    if notes:
        parts.append('<ul class="notes">' + "".join(f"<li>{_e(n)}</li>" for n in notes) + "</ul>")
    for fig in figures:
        parts.append(
            f'<figure id="{_e(fig.name)}"><img src="{data_uri(fig.image, fig.mime)}" alt="{_e(fig.caption)}">'
            f"<figcaption><b>{_e(fig.caption)}.</b> {_e(fig.about)}</figcaption></figure>"
        )
    parts.append("<h2>Scenarios</h2>")
    for s, text in zip(summaries, scenarios, strict=True):
        parts.append(f"<details><summary>{_e(s.label)}</summary><pre>{_e(text)}</pre></details>")
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"
