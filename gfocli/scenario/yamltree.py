"""Line-aware YAML: a file parsed once into a tree that remembers the line of every key, and the cursor the
validators walk it with (its key path, its line, typed getters that raise a
:class:`~gfocli.exceptions.ScenarioError` there).

The scenario files and the sweep files are read with it. A key path is the one errors print
(``contacts[2].mu``, ``torque_limits.joints['.*_thumb_j.']``: :func:`gfocli.text.child_key`).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray

from ..build.trajectory import MAX_MAGNITUDE
from ..exceptions import ScenarioError
from ..text import child_key, did_you_mean, one_line

Array = NDArray[np.float64]


# -- the tree -------------------------------------------------------------------------------------------------
class LineMap(dict):
    """A YAML mapping that remembers its line and the line of each key."""

    line: int = 0
    lines: dict[Any, int]


class LineList(list):
    """A YAML sequence that remembers its line and the line of each item."""

    line: int = 0
    lines: list[int]


class Loader(yaml.SafeLoader):
    """PyYAML's safe loader building :class:`LineMap` and :class:`LineList` nodes, refusing duplicate and
    unhashable keys, and reading ``1e-6`` as a number."""


class Dumper(yaml.SafeDumper):
    """PyYAML's safe dumper, quoting the strings that :class:`Loader` would read as numbers (``'1e-6'``): what
    it writes reads back as the same tree."""


# YAML 1.1 (PyYAML) reads ``1e-6`` as a string: it wants a dot. Scenarios are written by people, so
# accept the exponent forms that YAML 1.2 and every programming language take as floats.
EXPONENT_FLOAT = re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$")
Loader.yaml_implicit_resolvers = {k: list(v) for k, v in yaml.SafeLoader.yaml_implicit_resolvers.items()}
Loader.add_implicit_resolver("tag:yaml.org,2002:float", EXPONENT_FLOAT, list("-+0123456789"))
Dumper.yaml_implicit_resolvers = {k: list(v) for k, v in yaml.SafeDumper.yaml_implicit_resolvers.items()}
Dumper.add_implicit_resolver("tag:yaml.org,2002:float", EXPONENT_FLOAT, list("-+0123456789"))


def _construct_mapping(loader: Loader, node: yaml.MappingNode) -> LineMap:
    loader.flatten_mapping(node)
    out = LineMap()
    out.lines = {}
    out.line = node.start_mark.line + 1
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=True)
        try:
            hash(key)
        except TypeError:
            raise yaml.constructor.ConstructorError(
                None, None, "mapping keys must be plain values", key_node.start_mark
            ) from None
        if key in out:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {key!r}", key_node.start_mark
            )
        out[key] = loader.construct_object(value_node, deep=True)
        out.lines[key] = key_node.start_mark.line + 1
    return out


def _construct_sequence(loader: Loader, node: yaml.SequenceNode) -> LineList:
    out = LineList(loader.construct_object(child, deep=True) for child in node.value)
    out.line = node.start_mark.line + 1
    out.lines = [child.start_mark.line + 1 for child in node.value]
    return out


Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)
Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_SEQUENCE_TAG, _construct_sequence)


def parse(text: str, file: str) -> Any:
    """YAML text as a line-aware tree (:class:`LineMap`, :class:`LineList`, plain scalars); invalid YAML
    is a ScenarioError at ``file`` and the line YAML names."""
    try:
        return yaml.load(text, Loader=Loader)  # noqa: S506 -- a SafeLoader subclass
    except yaml.MarkedYAMLError as err:
        mark = err.problem_mark or err.context_mark
        problem = one_line(str(err.problem or err.context or "invalid YAML"))
        raise ScenarioError(file, "", f"invalid YAML: {problem}", mark.line + 1 if mark else None) from None
    except yaml.YAMLError as err:
        raise ScenarioError(file, "", f"invalid YAML: {one_line(err)}") from None


def plain(node: Any) -> Any:
    """A fresh copy of a tree as plain dicts and lists (what yaml.safe_dump can write), no two places sharing
    a node (a YAML alias becomes a copy)."""
    if isinstance(node, dict):
        return {k: plain(v) for k, v in node.items()}
    if isinstance(node, list):
        return [plain(v) for v in node]
    return node


def key_lines(node: Any, path: str = "", out: dict[str, int] | None = None) -> dict[str, int]:
    """The line of every key path of a tree from :func:`parse` (a mapping key's line, a list item's)."""
    out = {} if out is None else out
    if isinstance(node, dict):
        lines = getattr(node, "lines", {})
        for k, v in node.items():
            key = child_key(path, str(k))
            if k in lines:
                out[key] = lines[k]
            key_lines(v, key, out)
    elif isinstance(node, list):
        lines = getattr(node, "lines", [])
        for i, v in enumerate(node):
            key = child_key(path, i)
            if i < len(lines):
                out[key] = lines[i]
            key_lines(v, key, out)
    return out


def nearest_line(lines: Mapping[str, int], key: str) -> int | None:
    """The line of a key path, or of its nearest parent that has one (None at the root)."""
    while key:
        if key in lines:
            return lines[key]
        cut = max(key.rfind("."), key.rfind("["))
        key = key[:cut] if cut > 0 else ""
    return None


def type_name(value: Any) -> str:
    """What a YAML value is, in words (``a number``, ``a list``, ``nothing``)."""
    if value is None:
        return "nothing"
    return {bool: "a boolean", int: "a number", float: "a number", str: "a string"}.get(
        type(value), "a list" if isinstance(value, list) else "a mapping" if isinstance(value, dict) else
        type(value).__name__
    )


# -- the cursor -----------------------------------------------------------------------------------------------
class Cursor:
    """A value in the YAML tree with its file, key path and line.

    Args:
        file: the file errors name.
        key: the key path (``""`` at the root).
        value: the value there (a tree of :func:`parse`, or plain data).
        line: 1-based line of the key in the file, or None.
        locations: key path -> line of every key the validators visit that is in the tree (filled in as they
            walk: :attr:`gfocli.scenario.Scenario.locations`); ``{}`` records nothing.
        file_lines: after ``--set`` overrides, the line of each key path in the file (:func:`key_lines` of
            the tree before them): lines then come from the key path (the line of the key in the file, or
            of its nearest parent there), not from the tree, whose values the overrides may have replaced.
    """

    def __init__(self, file: str, key: str, value: Any, line: int | None, locations: dict[str, int],
                 file_lines: Mapping[str, int] | None = None):
        self.file, self.key, self.value, self.line = file, key, value, line
        self.locations, self.file_lines = locations, file_lines
        if key and line is not None:
            locations.setdefault(key, line)

    def error(self, message: str) -> ScenarioError:
        return ScenarioError(self.file, self.key, message, self.line)

    def with_value(self, value: Any) -> Cursor:
        """Another value at this key path and line (a mapping's key, an array's number), recording nothing."""
        return Cursor(self.file, self.key, value, self.line, {}, self.file_lines)

    def _line_of(self, key: str, own: int | None) -> int | None:
        """The line of a child at ``key``: ``own`` (its line in the tree), else this cursor's."""
        if self.file_lines is not None:
            own = self.file_lines.get(key)
        return self.line if own is None else own

    def _child(self, token: str | int, value: Any, own: int | None, present: bool) -> Cursor:
        key = child_key(self.key, token)
        return Cursor(self.file, key, value, self._line_of(key, own), self.locations if present else {},
                      self.file_lines)

    # -- structure
    def mapping(self, allowed: Sequence[str], required: Sequence[str] = ()) -> Cursor:
        if not isinstance(self.value, dict):
            raise self.error(f"expected a mapping, got {type_name(self.value)}")
        for k in self.value:
            if k not in allowed:
                key = child_key(self.key, str(k))
                line = self._line_of(key, getattr(self.value, "lines", {}).get(k))
                raise ScenarioError(self.file, key, f"unknown key {k!r}{did_you_mean(k, allowed)}", line)
        for k in required:
            if k not in self.value:
                raise self.error(f"missing required key {k!r}")
        return self

    def has(self, name: str) -> bool:
        return isinstance(self.value, dict) and name in self.value

    def get(self, name: str) -> Cursor:
        """Child at a key; its value is None when absent (line: the parent's)."""
        present = self.has(name)
        value = self.value.get(name) if isinstance(self.value, dict) else None
        own = getattr(self.value, "lines", {}).get(name) if present else None
        return self._child(name, value, own, present)

    def items(self) -> list[tuple[Any, Cursor]]:
        lines = getattr(self.value, "lines", {})
        return [(k, self._child(str(k), v, lines.get(k), True)) for k, v in self.value.items()]

    def sequence(self) -> list[Cursor]:
        if not isinstance(self.value, list):
            raise self.error(f"expected a list, got {type_name(self.value)}")
        lines = getattr(self.value, "lines", None)
        return [self._child(i, v, lines[i] if lines is not None else None, True) for i, v in enumerate(self.value)]

    # -- scalars
    def string(self, choices: Sequence[str] | None = None) -> str:
        if not isinstance(self.value, str) or not self.value:
            raise self.error(f"expected a non-empty string, got {type_name(self.value)}")
        if choices is not None and self.value not in choices:
            raise self.error(f"{self.value!r} is not one of {', '.join(choices)}{did_you_mean(self.value, choices)}")
        return self.value

    def number(self, *, positive: bool = False, nonneg: bool = False, finite: bool = True) -> float:
        v = self.value
        if isinstance(v, str):
            try:
                v = float(v)
            except ValueError:
                raise self.error(f"expected a number, got {self.value!r}") from None
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise self.error(f"expected a number, got {type_name(v)}")
        try:
            v = float(v)
        except OverflowError:  # an integer beyond the float range
            raise self.error(f"a {len(str(v))}-digit integer is out of range: |value| must be <= "
                             f"{MAX_MAGNITUDE:g}") from None
        if math.isnan(v) or (finite and math.isinf(v)):
            raise self.error(f"expected a finite number, got {v}")
        if math.isfinite(v) and abs(v) > MAX_MAGNITUDE:
            # beyond it products (m g, J^T c, the cost's squares) overflow; no SI quantity of a grasp is
            # that large. An unbounded torque limit is .inf.
            raise self.error(f"{v:g} is out of range: |value| must be <= {MAX_MAGNITUDE:g}"
                             + (" (.inf for no limit)" if not finite else ""))
        if positive and not v > 0:
            raise self.error(f"must be > 0, got {v:g}")
        if nonneg and not v >= 0:
            raise self.error(f"must be >= 0, got {v:g}")
        return v

    def integer(self, minimum: int = 0) -> int:
        v = self.value
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.error(f"expected an integer, got {type_name(v)}")
        if v < minimum:
            raise self.error(f"must be >= {minimum}, got {v}")
        return int(v)

    def boolean(self) -> bool:
        if not isinstance(self.value, bool):
            raise self.error(f"expected true or false, got {type_name(self.value)}")
        return self.value

    def array(self, shape: tuple[int, ...] | None = None, what: str = "") -> Array:
        """A nested list of numbers of a given shape (any when None)."""
        def conv(node: Any) -> Any:
            if isinstance(node, list):
                return [conv(x) for x in node]
            return self.with_value(node).number()

        if not isinstance(self.value, list):
            raise self.error(f"expected a list of numbers{what}, got {type_name(self.value)}")
        try:
            arr = np.array(conv(self.value), dtype=float)
        except ValueError:
            raise self.error("ragged nested list") from None
        if shape is not None and arr.shape != shape:
            raise self.error(f"expected shape {list(shape)}{what}, got {list(arr.shape)}")
        return arr

    def path(self, base: Path, kind: str = "file") -> Path:
        raw = self.string()
        p = Path(raw).expanduser()
        if not p.is_absolute():
            p = base / p
        if kind == "file" and not p.is_file():
            raise self.error(f"file not found: {p}")
        if kind == "dir" and not p.is_dir():
            raise self.error(f"folder not found: {p}")
        return p

    def regex(self) -> str:
        pattern = self.string()
        try:
            re.compile(pattern)
        except re.error as err:
            raise self.error(f"invalid regular expression {pattern!r}: {err}") from None
        return pattern


__all__ = ["EXPONENT_FLOAT", "Cursor", "Dumper", "LineList", "LineMap", "Loader", "key_lines", "nearest_line", "parse",
           "plain", "type_name"]
