"""The line-aware YAML tree: the lines of keys and items, 1e-6 as a number, the dumper that reads back, the
cursor's lines and the key paths it records."""

from __future__ import annotations

import pytest
import yaml

from gfocli.exceptions import ScenarioError
from gfocli.scenario.yamltree import Cursor, Dumper, key_lines, nearest_line, parse, plain

TEXT = """\
a:
  b: 1e-6
  c: [1, 2]
d:
  - x: '1e-6'
  - {y: 3, "z.*": 4}
"""


def test_parse_keeps_the_line_of_every_key_and_item():
    tree = parse(TEXT, "f.yaml")
    assert tree["a"]["b"] == 1e-6 and tree["d"][0]["x"] == "1e-6"  # an exponent is a number, unless quoted
    lines = key_lines(tree)
    assert lines == {"a": 1, "a.b": 2, "a.c": 3, "a.c[0]": 3, "a.c[1]": 3, "d": 4, "d[0]": 5, "d[0].x": 5,
                     "d[1]": 6, "d[1].y": 6, "d[1]['z.*']": 6}
    assert nearest_line(lines, "a.c.new.key") == 3 and nearest_line(lines, "new") is None
    assert nearest_line(lines, "") is None


@pytest.mark.parametrize(
    "text, expected",
    [
        ("a: 1\na: 2\n", "f.yaml:2: invalid YAML: duplicate key 'a'"),
        ("a: [1\n", "f.yaml:2: invalid YAML: expected ',' or ']', but got '<stream end>'"),
        ("? [1, 2]\n: 3\n", "f.yaml:1: invalid YAML: mapping keys must be plain values"),
    ],
)
def test_invalid_yaml_is_a_scenario_error_at_its_line(text, expected):
    with pytest.raises(ScenarioError) as info:
        parse(text, "f.yaml")
    assert str(info.value) == expected


def test_the_dumper_writes_what_reads_back_the_same():
    tree = plain(parse(TEXT, "f"))
    text = yaml.dump(tree, Dumper=Dumper)
    assert "x: '1e-6'" in text and parse(text, "f") == tree
    assert yaml.safe_dump(tree) != text  # PyYAML's own dumper writes x: 1e-6, which reads back as a number


def test_cursor_lines_and_the_keys_it_records():
    tree = parse(TEXT, "f.yaml")
    seen: dict[str, int] = {}
    root = Cursor("f.yaml", "", tree, 1, seen)
    assert [item.number() for item in root.get("a").get("c").sequence()] == [1.0, 2.0]
    missing = root.get("a").get("new")
    assert (missing.key, missing.value, missing.line) == ("a.new", None, 1)
    assert seen == {"a": 1, "a.c": 3, "a.c[0]": 3, "a.c[1]": 3}  # only keys that are in the tree
    with pytest.raises(ScenarioError) as info:
        root.get("d").sequence()[1].mapping(("y", "z"))
    assert str(info.value) == "f.yaml:6: d[1]['z.*']: unknown key 'z.*'; did you mean 'z'?"


def test_cursor_with_the_files_lines_after_the_tree_changed():
    """With ``file_lines`` a key's line is its key path's in the file, or its nearest parent's there."""
    tree = parse(TEXT, "f.yaml")
    lines = key_lines(tree)
    changed = plain(tree)
    changed["a"]["c"] = {"new": [5]}
    changed["e"] = 1
    seen: dict[str, int] = {}
    root = Cursor("f.yaml", "", changed, None, seen, lines)
    assert root.get("a").get("c").get("new").sequence()[0].line == 3
    assert root.get("e").line is None and root.get("d").sequence()[1].line == 6
    assert "e" not in seen and seen["a.c.new[0]"] == 3
    with pytest.raises(ScenarioError) as info:
        root.get("e").string()
    assert str(info.value) == "f.yaml: e: expected a non-empty string, got a number"
