"""Small text helpers every stage shares: one-line errors, "did you mean" hints, key paths, JSON values.

Written once here so that an error reads the same whichever module raises it.
"""

from __future__ import annotations

import dataclasses
import difflib
import json
import math
import re
from collections.abc import Iterable
from pathlib import Path
from typing import Any

#: a key of a key path that needs no brackets (``contacts[2].mu``, not ``contacts[2]['mu']``)
PLAIN_KEY = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def install_hint(extra: str) -> str:
    """How to install an optional extra, for an installed gfocli and for a clone of its repository:
    ``pip install 'gfocli[sweep]' (from a clone: pip install -e '.[sweep]')``."""
    return f"pip install 'gfocli[{extra}]' (from a clone: pip install -e '.[{extra}]')"


def one_line(err: BaseException | str) -> str:
    """An error's text on one line (runs of whitespace, newlines included, become one space); the
    exception's type name when it has no text."""
    text = " ".join(str(err).split())
    if text:
        return text
    return type(err).__name__ if isinstance(err, BaseException) else ""


def did_you_mean(name: object, candidates: Iterable[object], n: int = 1, cutoff: float = 0.5) -> str:
    """``"; did you mean 'x'?"`` (up to ``n`` close spellings, closest first: ``"; did you mean 'a', 'b'?"``),
    or ``""`` when nothing is close enough (:func:`difflib.get_close_matches`)."""
    close = difflib.get_close_matches(str(name), [str(c) for c in candidates], n=n, cutoff=cutoff)
    return f"; did you mean {', '.join(repr(c) for c in close)}?" if close else ""


def child_key(parent: str, token: str | int) -> str:
    """The key path of ``token`` under ``parent``, as scenario errors print it: ``parent[2]`` for a list
    index, ``parent.name`` for a plain name (``name`` at the root), ``parent['a.*b']`` otherwise."""
    if isinstance(token, int):
        return f"{parent}[{token}]"
    if PLAIN_KEY.fullmatch(token):
        return f"{parent}.{token}" if parent else token
    return f"{parent}[{token!r}]"


def jsonable(obj: Any) -> Any:
    """Plain JSON values: NaN and infinities become null, paths and other objects their text, dataclasses
    and tuples dicts and lists, numpy scalars and arrays Python numbers and lists."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        obj = dataclasses.asdict(obj)
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple | set | frozenset):
        return [jsonable(v) for v in obj]
    if hasattr(obj, "tolist") and not isinstance(obj, str | bytes):  # numpy arrays and scalars
        return jsonable(obj.tolist())
    if isinstance(obj, bool) or obj is None or isinstance(obj, int | str):
        return obj
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    return str(obj)


def json_text(obj: Any) -> str:
    """One JSON document (:func:`jsonable` values, indented, no NaN), without a trailing newline."""
    return json.dumps(jsonable(obj), indent=2, allow_nan=False)


def write_json(path: str | Path, obj: Any) -> Path:
    """Write ``obj`` as one JSON document (:func:`json_text`) to ``path``; returns the path."""
    p = Path(path)
    p.write_text(json_text(obj) + "\n")
    return p


__all__ = ["PLAIN_KEY", "child_key", "did_you_mean", "install_hint", "json_text", "jsonable", "one_line", "write_json"]
