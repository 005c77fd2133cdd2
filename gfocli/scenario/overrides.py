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

The overridden tree is validated like a file (:meth:`gfocli.scenario.Scenario.from_text`): an error
names the override (:func:`blame`) and the line of the key in the file where there is one. The scenario's
``text`` (stored in results files as ``scenario_yaml``) is the effective scenario (:func:`effective_text`):
the overridden tree as YAML, with a header naming the base file and the overrides.
"""

from __future__ import annotations

import copy
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from ..exceptions import ScenarioError
from ..text import child_key, did_you_mean
from .yamltree import Dumper, Loader, nearest_line, plain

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
    text = yaml.safe_dump(plain(value), default_flow_style=True, width=10**6).strip()
    return text[:-4].strip() if text.endswith("\n...") or text.endswith(" ...") else text.removesuffix("...")


def parse_value(text: str, where: str = "--set") -> Any:
    """A YAML value written on the command line (``1e-6`` is a number, as in scenario files)."""
    try:
        return plain(yaml.load(text, Loader=Loader))  # noqa: S506 -- a SafeLoader subclass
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
                done.append(child_key(path, i))
            else:
                _set(node[i], child_key(path, i), tokens[1:], ov, done)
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
        child = child_key(path, str(k))
        if last:
            if path in RULE_MAPPINGS and kind != "all":
                node.pop(k, None)  # re-inserted last: the override wins over earlier rules
            node[k] = copy.deepcopy(ov.value)
            done.append(child)
        else:
            if k not in node or node[k] is None:
                # a missing mapping is made for a plain key (a.b=1) and for a rule mapping's [name]
                # (torque_limits.joints["j"]=0.2 where the file has no joints: rules yet)
                if tokens[1][0] != "name" and not (tokens[1][0] == "item" and child in RULE_MAPPINGS):
                    raise ScenarioError(ov.label, child, f"no key {k!r} to select items of{did_you_mean(k, node)}")
                node[k] = {}
            _set(node[k], child, tokens[1:], ov, done)


def apply_all(tree: dict[Any, Any], overrides: Sequence[Override], file: str,
              file_lines: Mapping[str, int]) -> dict[str, Override]:
    """Apply the overrides in order to a plain tree (changed in place); returns the override that last set each
    concrete key path. An override that cannot be followed is a ScenarioError at ``file``, at the line of its
    key path in the file (``file_lines``: :func:`~gfocli.scenario.yamltree.key_lines`), naming it."""
    set_by: dict[str, Override] = {}
    for ov in overrides:
        try:
            for key in apply(tree, ov):
                set_by[key] = ov
        except ScenarioError as err:
            line = nearest_line(file_lines, err.key) if err.key else None
            raise ScenarioError(file, err.key, f"{err.message} ({ov.label})", line) from None
    _placed_by_override(tree, set_by)
    return set_by


_CONTACT_AT = re.compile(r"contacts\[(\d+)\]\.at")


def _placed_by_override(tree: dict[Any, Any], set_by: Mapping[str, Override]) -> None:
    """A contact whose ``at`` an override sets is placed from geometry instead of where the file puts it:
    its ``offset`` and ``normal`` from the file are dropped (not those the overrides set too)."""
    contacts = tree.get("contacts")
    for key in set_by:
        m = _CONTACT_AT.fullmatch(key)
        if m is None or not isinstance(contacts, list) or int(m.group(1)) >= len(contacts):
            continue
        i = int(m.group(1))
        contact = contacts[i]
        if isinstance(contact, dict) and contact.get("at") is not None:
            for name in ("offset", "normal"):
                if f"contacts[{i}].{name}" not in set_by:
                    contact.pop(name, None)


def effective_text(base: str | Path, tree: Any, overrides: Sequence[Override]) -> str:
    """The effective scenario as YAML: a header naming the base file and the overrides, then the tree."""
    head = [f"# effective scenario: {base} with"]
    head += [f"#   {ov.label}" for ov in overrides]
    body = yaml.dump(plain(tree), Dumper=Dumper, sort_keys=False, default_flow_style=None, width=110)
    return "\n".join(head) + "\n" + body


def blame(err: ScenarioError, file: str, set_by: dict[str, Override]) -> ScenarioError:
    """A validation error of the overridden tree, naming the override that set its key or a parent or child
    of it (``set_by``: from :func:`apply_all`) when one did; an error naming another file as it is."""
    if err.file != file:
        return err
    culprit = _culprit(set_by, err.key)
    message = err.message if culprit is None else f"{err.message} ({culprit.label})"
    return ScenarioError(file, err.key, message, err.line)


def _culprit(set_by: dict[str, Override], key: str) -> Override | None:
    """The override that set ``key``, one of its parents or one of its children."""
    for path, ov in reversed(list(set_by.items())):
        if key == path or key.startswith(path + ".") or key.startswith(path + "[") \
                or path.startswith(key + ".") or path.startswith(key + "["):
            return ov
    return None


__all__ = ["RULE_MAPPINGS", "Override", "apply", "apply_all", "blame", "effective_text", "format_value", "parse_key",
           "parse_override", "parse_value"]
