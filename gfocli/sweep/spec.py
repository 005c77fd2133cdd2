"""The sweep file (docs/sweeps.md) and the variants it spans.

    scenario: ../scenarios/bottle-pouring-n6.yaml   # the base, relative to the sweep file
    set: {steps: 300}                               # overrides of every variant (optional)
    grid:                                           # the cartesian product (optional)
      contacts[*].mu: [0.4, 0.6, 0.8, 1.0]
      object.mass: [0.3, 0.4, 0.5]
    zip: {}                                         # keys that vary together, equal lengths (optional)
    variants: []                                    # explicit override mappings, added (optional)

The variants are the product of the grid's axes and the zip (one axis), in file order (the last key
varies fastest), then the explicit ``variants``; a variant equal to an earlier one is dropped. Each is
named by its own overrides, ``mu=0.6,mass=0.4`` (each key by the shortest tail of its path that tells it
from the other swept keys), or ``v000``, ``v001``... when those names would collide or be too long.
"""

from __future__ import annotations

import itertools
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from ..exceptions import ScenarioError
from ..scenario.overrides import Override, format_value, parse_key
from ..scenario.yamltree import Cursor, parse, plain

#: longest readable variant name [characters]; longer names fall back to an index
MAX_NAME = 100

SWEEP_KEYS = ("scenario", "set", "grid", "zip", "variants")


@dataclass(frozen=True)
class Variant:
    """One run of a sweep.

    Args:
        index: position in the sweep (0-based).
        name: file-name-safe label (``mu=0.6,mass=0.4``); its results file is ``<name>.h5``.
        values: the swept keys it sets -> their values (the summary's columns).
        overrides: every override of the run: the sweep's ``set``, then its own values.
    """

    index: int
    name: str
    values: dict[str, Any]
    overrides: tuple[Override, ...]


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep file.

    Args:
        path: the sweep file; scenario: the base scenario (resolved against the sweep file's folder).
        common: overrides of every variant (``set``).
        keys: the swept keys, in order (the summary's override columns).
        variants: the runs.
    """

    path: Path
    scenario: Path
    common: tuple[Override, ...]
    keys: tuple[str, ...]
    variants: tuple[Variant, ...] = field(default_factory=tuple)

    @property
    def default_output(self) -> Path:
        """``sweeps/mu.yaml`` -> ``sweeps/mu/``: next to the sweep file, named after it."""
        return self.path.with_suffix("")


def load_sweep(path: str | Path) -> SweepSpec:
    """Read and validate a sweep file (a ScenarioError with file, key and line when it is wrong)."""
    p = Path(path)
    file = str(p)
    try:
        text = p.read_text()
    except OSError as err:
        raise ScenarioError(file, "", f"cannot read the sweep file: {err.strerror or err}") from err
    try:
        data = parse(text, file)
    except ScenarioError as err:
        # a key path with [ or * in it is a flow sequence in a flow mapping: say so
        lines = text.splitlines()
        line = lines[err.line - 1] if err.line is not None and err.line <= len(lines) else ""
        if "[*" not in line and "[\"" not in line:
            raise
        hint = "; in a flow mapping {...} quote a key path with [ or * in it ('contacts[*].mu': ...)"
        raise ScenarioError(err.file, err.key, err.message + hint, err.line) from None
    root = Cursor(file, "", data, 1, {})
    if data is None:
        raise root.error("the sweep file is empty")
    root.mapping(SWEEP_KEYS, required=("scenario",))
    base = p.parent if p.parent != Path("") else Path(".")
    scenario = root.get("scenario").path(base)

    def overrides_of(at: Cursor, section: str) -> list[Override]:
        if at.value is None:
            return []
        if not isinstance(at.value, dict):
            raise at.error("expected a mapping of scenario key paths to values")
        out = []
        for key, item in at.items():
            _check_key(item, str(key))
            out.append(Override(str(key), plain(item.value), f"{p.name}: {section}: {key}={format_value(item.value)}"))
        return out

    common = overrides_of(root.get("set"), "set")
    axes: list[list[dict[str, Any]]] = []
    keys: list[str] = []
    for section in ("grid", "zip"):
        at = root.get(section)
        if at.value is None:
            continue
        if not isinstance(at.value, dict):
            raise at.error("expected a mapping of scenario key paths to lists of values")
        lists: dict[str, list[Any]] = {}
        for key, item in at.items():
            _check_key(item, str(key))
            if not isinstance(item.value, list) or not item.value:
                raise item.error("expected a non-empty list of values")
            if str(key) in keys:
                raise item.error("the key is swept twice (in grid and zip)")
            lists[str(key)] = [plain(v) for v in item.value]
            keys.append(str(key))
        if not lists:
            continue
        if section == "grid":
            axes += [[{k: v} for v in values] for k, values in lists.items()]
        else:
            lengths = {k: len(v) for k, v in lists.items()}
            if len(set(lengths.values())) > 1:
                raise at.error("the lists of zip must have equal lengths, got "
                               + ", ".join(f"{k}: {n}" for k, n in lengths.items()))
            n = next(iter(lengths.values()))
            axes.append([{k: lists[k][i] for k in lists} for i in range(n)])
    combos: list[dict[str, Any]] = []
    if axes:
        for parts in itertools.product(*axes):
            merged: dict[str, Any] = {}
            for d in parts:
                merged.update(d)
            combos.append(merged)
    vat = root.get("variants")
    if vat.value is not None:
        for item in vat.sequence():
            if not isinstance(item.value, dict):
                raise item.error("expected a mapping of scenario key paths to values")
            values = {}
            for key, sub in item.items():
                _check_key(sub, str(key))
                values[str(key)] = plain(sub.value)
                if str(key) not in keys:
                    keys.append(str(key))
            combos.append(values)
    if not combos:
        combos = [{}]
    unique: list[dict[str, Any]] = []
    seen: set[str] = set()
    for values in combos:
        sig = yaml.safe_dump(values, sort_keys=True)
        if sig not in seen:
            seen.add(sig)
            unique.append(values)
    names = variant_names(unique, keys)
    variants = []
    for i, (values, name) in enumerate(zip(unique, names, strict=True)):
        own = [Override(k, v, f"{p.name}: variant {name}: {k}={format_value(v)}") for k, v in values.items()]
        variants.append(Variant(i, name, values, tuple(common) + tuple(own)))
    return SweepSpec(p, scenario, tuple(common), tuple(keys), tuple(variants))


def _check_key(at: Cursor, key: str) -> None:
    try:
        parse_key(key)
    except ScenarioError as err:
        raise at.error(f"invalid key path {key!r}: {err.message}") from None


def _token_text(kind: str, arg: Any) -> str:
    if kind == "index":
        return str(arg)
    if kind == "all":
        return ""
    return re.sub(r"[^A-Za-z0-9]+", "_", str(arg)).strip("_")  # a regex key: its words


def key_labels(keys: list[str] | tuple[str, ...]) -> dict[str, str]:
    """Each key's shortest path tail (``contacts[*].mu`` -> ``mu``) that no other key shares."""
    tails = {k: [t for t in (_token_text(kind, arg) for kind, arg in parse_key(k)) if t] for k in keys}
    out: dict[str, str] = {}
    for k, parts in tails.items():
        for n in range(1, len(parts) + 1):
            label = ".".join(parts[-n:])
            if all(label != ".".join(o[-n:]) for other, o in tails.items() if other != k):
                break
        out[k] = label or "value"
    return out


def _value_text(value: Any) -> str:
    if isinstance(value, int | float) and not isinstance(value, bool):
        return format_value(value)
    text = format_value(value).replace(" ", "")
    text = text.strip("[]{}") if isinstance(value, list | dict) else text
    return re.sub(r"[^A-Za-z0-9_.+,:-]+", "-", text).strip("-") or "none"


def variant_names(combos: list[dict[str, Any]], keys: list[str]) -> list[str]:
    """Readable, file-name-safe names; ``v000``... when they would collide or exceed :data:`MAX_NAME`."""
    labels = key_labels(keys)
    names = [",".join(f"{labels[k]}={_value_text(v)}" for k, v in values.items()) or "base" for values in combos]
    if len(set(names)) == len(names) and all(len(n) <= MAX_NAME for n in names):
        return names
    width = max(3, len(str(len(combos) - 1)))
    return [f"v{i:0{width}d}" for i in range(len(combos))]


__all__ = ["MAX_NAME", "SweepSpec", "Variant", "key_labels", "load_sweep", "variant_names"]
