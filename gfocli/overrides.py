"""``--set KEY=VALUE``: overrides of a scenario's YAML tree by key path, applied before validation.

A key path is the one the scenario's errors print (docs/scenario.md): dotted names, ``[i]`` for a list
item, ``[*]`` for every item of a list (or every value of a mapping), ``[name]`` for the list item whose
``name`` is ``name`` (``contacts[right_thumb].mu``), and ``["..."]`` for a mapping key that is not a plain
name (the regexes of ``torque_limits.joints`` and ``trajectory.q``)::

    contacts[*].mu=0.6    object.mass=0.8    steps=500    solver.method=newton
    torque_limits.joints[".*_thumb_j."]=0.4    torque_limits.default=[-0.2, 0.3]

The value is YAML (``0.6``, ``1e-6``, ``true``, ``[-0.2, 0.3]``, ``{t: [0, 1], value: [0.3, 0.5]}``).
Missing mappings and keys are created (the validator then rejects unknown ones); a list index must exist.
A key of a rule mapping (``torque_limits.joints``, ``trajectory.q``: regex -> value, later rules win) is
set as the *last* rule, so that it wins over the file's rules for the joints it matches.

The overridden tree is validated like a file (:func:`load_with_overrides`): an error names the override
and the line of the key in the file where there is one. The scenario's ``text`` (stored in results files
as ``scenario_yaml``) is the effective scenario: the overridden tree as YAML, with a header naming the
base file and the overrides.
"""

from __future__ import annotations

import copy
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from .exceptions import ScenarioError

if TYPE_CHECKING:
    from .scenario import Scenario

#: mappings whose keys are ordered rules (regex -> value, later ones win)
RULE_MAPPINGS = ("torque_limits.joints", "trajectory.q")

_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_\-]*")


@dataclass(frozen=True)
class Override:
    """One override: a key path, its new value (a YAML tree) and where it came from (for errors).

    Args:
        key: the key path (``contacts[*].mu``).
        value: the new value, already parsed from YAML.
        source: how the user wrote it (``--set contacts[*].mu=0.6``, ``sweep.yaml: grid``).
    """

    key: str
    value: Any
    source: str = ""

    @property
    def label(self) -> str:
        return self.source or f"--set {self.key}={format_value(self.value)}"


def format_value(value: Any) -> str:
    """A value as one line of YAML flow text (``0.6``, ``[-0.2, 0.3]``, ``newton``)."""
    text = yaml.safe_dump(_plain(value), default_flow_style=True, width=10**6).strip()
    return text[:-4].strip() if text.endswith("\n...") or text.endswith(" ...") else text.removesuffix("...")


def parse_value(text: str, where: str = "--set") -> Any:
    """A YAML value written on the command line (``1e-6`` is a number, as in scenario files)."""
    from .scenario import _LineLoader

    try:
        return _plain(yaml.load(text, Loader=_LineLoader))  # noqa: S506 -- a SafeLoader subclass
    except yaml.YAMLError as err:
        problem = getattr(err, "problem", None) or "invalid YAML"
        raise ScenarioError(where, "", f"invalid YAML value {text!r}: {problem}") from None


def parse_override(text: str) -> Override:
    """``KEY=VALUE`` (the first ``=`` outside brackets and quotes splits them)."""
    depth, quote = 0, ""
    for i, ch in enumerate(text):
        if quote:
            if ch == quote:
                quote = ""
        elif ch in "\"'":
            quote = ch
        elif ch == "[":
            depth += 1
        elif ch == "]":
            depth -= 1
        elif ch == "=" and depth == 0:
            key, value = text[:i].strip(), text[i + 1:]
            source = f"--set {text}"
            if not key:
                raise ScenarioError(source, "", "expected KEY=VALUE, the key is empty")
            parse_key(key, source)
            return Override(key, parse_value(value, source), source)
    raise ScenarioError(f"--set {text}", "", "expected KEY=VALUE (e.g. contacts[*].mu=0.6)")


def parse_key(key: str, source: str = "") -> list[tuple[str, Any]]:
    """Tokens of a key path: ``("name", str)``, ``("index", int)``, ``("all", None)``, ``("item", str)``
    (a list item by name, or a mapping key written in brackets)."""
    where = source or key
    out: list[tuple[str, Any]] = []
    i, n = 0, len(key)
    expect_name = True
    while i < n:
        ch = key[i]
        if ch == "[":
            end, token = _bracket(key, i, where)
            out.append(token)
            i = end
            expect_name = False
        elif ch == ".":
            if i == 0 or i == n - 1 or key[i + 1] in ".[":
                raise ScenarioError(where, key, "empty name in the key path")
            i += 1
            expect_name = True
        else:
            m = _NAME.match(key, i)
            if m is None or not expect_name:
                raise ScenarioError(where, key, f"unexpected {ch!r} at position {i} of the key path")
            out.append(("name", m.group(0)))
            i = m.end()
            expect_name = False
    if not out:
        raise ScenarioError(where, key, "empty key path")
    return out


def _bracket(key: str, i: int, where: str) -> tuple[int, tuple[str, Any]]:
    j = i + 1
    if j < len(key) and key[j] in "\"'":
        quote = key[j]
        close = key.find(quote, j + 1)
        if close < 0 or close + 1 >= len(key) or key[close + 1] != "]":
            raise ScenarioError(where, key, f"unclosed {quote}...{quote}] in the key path")
        return close + 2, ("item", key[j + 1:close])
    close = key.find("]", j)
    if close < 0:
        raise ScenarioError(where, key, "unclosed [ in the key path")
    inner = key[j:close].strip()
    if inner == "*":
        return close + 1, ("all", None)
    if re.fullmatch(r"-?[0-9]+", inner):
        return close + 1, ("index", int(inner))
    if not inner:
        raise ScenarioError(where, key, "empty [] in the key path")
    return close + 1, ("item", inner)


# -- applying ----------------------------------------------------------------------------------------------
def _plain(node: Any) -> Any:
    """The tree as plain dicts and lists (what yaml.safe_dump can write); the sweep files use it too."""
    if isinstance(node, dict):
        return {k: _plain(v) for k, v in node.items()}
    if isinstance(node, list):
        return [_plain(v) for v in node]
    return node


def _child_key(parent: str, token: str | int) -> str:
    if isinstance(token, int):
        return f"{parent}[{token}]"
    if re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", token):
        return f"{parent}.{token}" if parent else token
    return f"{parent}[{token!r}]"


def apply(tree: Any, override: Override) -> list[str]:
    """Set ``override`` in ``tree`` (a YAML mapping, changed in place); returns the concrete key paths set
    (``contacts[0].mu``, ...). Raises ScenarioError naming the override where the path cannot be followed."""
    tokens = parse_key(override.key, override.label)
    if not isinstance(tree, dict):
        raise ScenarioError(override.label, "", "the scenario is not a mapping")
    done: list[str] = []
    _set(tree, "", tokens, override, done)
    return done


def _set(node: Any, path: str, tokens: list[tuple[str, Any]], ov: Override, done: list[str]) -> None:
    kind, arg = tokens[0]
    last = len(tokens) == 1
    if isinstance(node, list):
        if kind == "all":
            targets = list(range(len(node)))
            if not targets:
                raise ScenarioError(ov.label, path, "the list is empty: [*] selects nothing")
        elif kind == "index":
            if not -len(node) <= arg < len(node):
                raise ScenarioError(ov.label, path, f"index {arg} out of range: the list has {len(node)} items")
            targets = [arg % len(node)]
        elif kind == "item":
            targets = [i for i, v in enumerate(node) if isinstance(v, dict) and v.get("name") == arg]
            if not targets:
                names = [str(v.get("name")) for v in node if isinstance(v, dict) and "name" in v]
                hint = f"; names: {', '.join(names)}" if names else ""
                raise ScenarioError(ov.label, path, f"no item named {arg!r}{hint}")
        else:
            raise ScenarioError(ov.label, path, f"is a list: expected [i], [*] or [name], got .{arg}")
        for i in targets:
            if last:
                node[i] = copy.deepcopy(ov.value)
                done.append(_child_key(path, i))
            else:
                _set(node[i], _child_key(path, i), tokens[1:], ov, done)
        return
    if not isinstance(node, dict):
        raise ScenarioError(ov.label, path, f"is a {type(node).__name__} value, not a mapping or list: "
                                            f"cannot select {arg if arg is not None else '*'} in it")
    if kind == "index":
        raise ScenarioError(ov.label, path, f"is a mapping: [{arg}] selects a list item")
    if kind == "all":
        keys = list(node)
        if not keys:
            raise ScenarioError(ov.label, path, "the mapping is empty: [*] selects nothing")
    else:
        keys = [arg]
    for k in keys:
        child = _child_key(path, str(k))
        if last:
            if path in RULE_MAPPINGS and kind != "all":
                node.pop(k, None)  # re-inserted last: the override wins over earlier rules
            node[k] = copy.deepcopy(ov.value)
            done.append(child)
        else:
            if k not in node or node[k] is None:
                if tokens[1][0] != "name":
                    import difflib

                    close = difflib.get_close_matches(str(k), [str(x) for x in node], n=1, cutoff=0.5)
                    hint = f"; did you mean {close[0]!r}?" if close else ""
                    raise ScenarioError(ov.label, child, f"no key {k!r} to select items of{hint}")
                node[k] = {}
            _set(node[k], child, tokens[1:], ov, done)


# -- loading -----------------------------------------------------------------------------------------------
def _locations(node: Any, path: str, out: dict[str, int]) -> dict[str, int]:
    """Line of every key path of a tree loaded by the scenario's line-keeping YAML loader."""
    if isinstance(node, dict):
        lines = getattr(node, "lines", {})
        for k, v in node.items():
            key = _child_key(path, str(k))
            if k in lines:
                out[key] = lines[k]
            _locations(v, key, out)
    elif isinstance(node, list):
        lines = getattr(node, "lines", [])
        for i, v in enumerate(node):
            key = _child_key(path, i)
            if i < len(lines):
                out[key] = lines[i]
            _locations(v, key, out)
    return out


def _line(locations: dict[str, int], key: str) -> int | None:
    while key:
        if key in locations:
            return locations[key]
        cut = max(key.rfind("."), key.rfind("["))
        key = key[:cut] if cut > 0 else ""
    return None


def effective_text(base: str | Path, tree: Any, overrides: Sequence[Override]) -> str:
    """The effective scenario as YAML: a header naming the base file and the overrides, then the tree."""
    head = [f"# effective scenario: {base} with"]
    head += [f"#   {ov.label}" for ov in overrides]
    body = yaml.safe_dump(_plain(tree), sort_keys=False, default_flow_style=None, width=110)
    return "\n".join(head) + "\n" + body


def load_with_overrides(text: str, path: Path, overrides: Iterable[Override | str]) -> Scenario:
    """Validate scenario text with overrides applied to its YAML tree (see the module docstring)."""
    from . import scenario as _scenario

    ovs = [parse_override(o) if isinstance(o, str) else o for o in overrides]
    file = str(path)
    try:
        tree = yaml.load(text, Loader=_scenario._LineLoader)  # noqa: S506 -- a SafeLoader subclass
    except yaml.YAMLError:
        return _scenario._parse(text, path)  # raises the file's own YAML error
    if not isinstance(tree, dict):
        return _scenario._parse(text, path)
    locations = _locations(tree, "", {})
    base_tree = copy.deepcopy(_plain(tree))
    set_by: dict[str, Override] = {}
    for ov in ovs:
        try:
            for key in apply(base_tree, ov):
                set_by[key] = ov
        except ScenarioError as err:
            line = _line(locations, err.key) if err.key else None
            raise ScenarioError(file, err.key, f"{err.message} ({ov.label})", line) from None
    new_text = effective_text(path, base_tree, ovs)
    try:
        sc = _scenario._parse(new_text, path)
    except ScenarioError as err:
        if err.file != file:  # an error inside another file (a trajectory CSV): as it is
            raise
        culprit = _culprit(set_by, err.key)
        line = _line(locations, err.key)
        message = err.message if culprit is None else f"{err.message} ({culprit.label})"
        raise ScenarioError(file, err.key, message, line) from None
    locs = dict(sc.locations)
    for key in locs:
        line = _line(locations, key)
        if line is not None:
            locs[key] = line
    return replace(sc, locations=locs)


def _culprit(set_by: dict[str, Override], key: str) -> Override | None:
    """The override that set ``key``, one of its parents or one of its children."""
    for path, ov in reversed(list(set_by.items())):
        if key == path or key.startswith(path + ".") or key.startswith(path + "[") \
                or path.startswith(key + ".") or path.startswith(key + "["):
            return ov
    return None


__all__ = ["Override", "RULE_MAPPINGS", "apply", "effective_text", "format_value", "load_with_overrides",
           "parse_key", "parse_override", "parse_value"]
