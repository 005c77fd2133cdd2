"""``--set KEY=VALUE``: key paths, wildcards, rule keys, validation errors naming the override, the
effective scenario stored in the results file."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml
from click.testing import CliRunner
from test_scenario import BASE_YAML, _line_of, write_tiny_hand

from gfocli.cli import cli
from gfocli.exceptions import ScenarioError
from gfocli.scenario import Override, Scenario, apply, parse_key, parse_override

REPO = Path(__file__).resolve().parents[1]
N6 = REPO / "scenarios" / "bottle-pouring-n6.yaml"


def load(*sets: str) -> Scenario:
    return Scenario.load(N6, list(sets))


def test_parse_key_tokens():
    assert parse_key("contacts[*].mu") == [("name", "contacts"), ("all", None), ("name", "mu")]
    assert parse_key("contacts[2].normal.object") == [("name", "contacts"), ("index", 2), ("name", "normal"),
                                                      ("name", "object")]
    assert parse_key('torque_limits.joints[".*_thumb_j."]') == [("name", "torque_limits"), ("name", "joints"),
                                                                ("item", ".*_thumb_j.")]
    assert parse_override("steps=500") == Override("steps", 500, "--set steps=500")
    # the first = outside brackets and quotes splits key and value; the value is YAML
    ov = parse_override('trajectory.q["a=b"]=1e-6')
    assert ov.key == 'trajectory.q["a=b"]' and ov.value == 1e-6
    assert parse_override("torque_limits.default=[-0.2, 0.3]").value == [-0.2, 0.3]
    for bad in ("steps", "=3", "contacts[*.mu=1", "a..b=1", "contacts[]=1"):
        with pytest.raises(ScenarioError):
            parse_override(bad)


def test_wildcards_names_and_new_keys():
    tree = {"contacts": [{"name": "a", "mu": 1.0}, {"name": "b", "mu": 1.0}], "object": {"mass": 0.4}}
    assert apply(tree, Override("contacts[*].mu", 0.6)) == ["contacts[0].mu", "contacts[1].mu"]
    assert apply(tree, Override("contacts[b].mu", 0.7)) == ["contacts[1].mu"]
    assert apply(tree, Override("solver.method", "newton")) == ["solver.method"]  # created
    assert tree["contacts"][0]["mu"] == 0.6 and tree["contacts"][1]["mu"] == 0.7
    assert tree["solver"] == {"method": "newton"}


def test_overrides_reach_the_validated_scenario():
    sc = load("contacts[*].mu=0.6", "object.mass=0.8", "steps=300", "solver.method=newton")
    assert [c.mu for c in sc.contacts] == [0.6] * 6
    assert float(sc.object.mass(np.array([5.0]))[0]) == 0.8  # the schedule replaced by a constant
    assert sc.steps == 300 and sc.solver.method == "newton"
    # the untouched keys keep their values and their lines in the file
    base = Scenario.load(N6)
    assert [c.name for c in sc.contacts] == [c.name for c in base.contacts]
    assert sc.line("contacts[2].mu") == base.line("contacts[2].mu")
    # the stored text is the effective scenario: a YAML tree with the overrides, naming them
    data = yaml.safe_load(sc.text)
    assert [c["mu"] for c in data["contacts"]] == [0.6] * 6 and data["steps"] == 300
    assert "--set contacts[*].mu=0.6" in sc.text.splitlines()[1]
    assert Scenario.from_text(sc.text, N6).contacts[0].mu == 0.6  # and it is a valid scenario itself


def test_rule_key_is_set_last_and_wins():
    """A regex key of torque_limits.joints is (re)inserted as the last rule, so it wins for its joints."""
    sc = load('torque_limits.joints[".*_thumb_j."]=0.4')
    rules = sc.torque_limits.joints
    assert rules[-1].pattern == ".*_thumb_j." and (rules[-1].lower, rules[-1].upper) == (-0.4, 0.4)
    assert len(rules) == 3  # added: the file's rules stay
    # an existing key is moved to the end with its new value
    sc = load('torque_limits.joints[".*_thumb_j[1-3]"]=[-0.3, 0.2]')
    rules = sc.torque_limits.joints
    assert len(rules) == 2 and rules[-1].pattern == ".*_thumb_j[1-3]" and (rules[-1].lower, rules[-1].upper) == (
        -0.3, 0.2)
    # every rule at once
    sc = load("torque_limits.joints[*]=0.1")
    assert all((r.lower, r.upper) == (-0.1, 0.1) for r in sc.torque_limits.joints)



def test_rule_key_makes_the_rule_mapping_a_file_does_not_have():
    """``torque_limits.joints["j"]=x`` on a scenario whose limits are only a default: the rule mapping is made."""
    sc = Scenario.load(REPO / "scenarios" / "tri-allegro-ball.yaml", ['torque_limits.joints["h3_joint_7.0"]=0.2'])
    rules = sc.torque_limits.joints
    assert [(r.pattern, r.lower, r.upper) for r in rules] == [("h3_joint_7.0", -0.2, 0.2)]
    assert sc.torque_limits.default == (-0.1, 0.1)  # the default stays for the other joints

@pytest.mark.parametrize(
    "override, at, key, part",
    [
        ("contacts[*].mu=-1", "contacts[0].mu", "contacts[0].mu", "must be > 0, got -1 (--set contacts[*].mu=-1)"),
        ("contacts[9].mu=1", "contacts", "contacts", "index 9 out of range: the list has 6 items"),
        ("contacts[right_thum].mu=1", "contacts", "contacts", "no item named 'right_thum'"),
        ("object.mas=1", "object", "object.mas", "unknown key 'mas'; did you mean 'mass'? (--set object.mas=1)"),
        ("steps=1.5", None, "steps", "expected an integer, got a number (--set steps=1.5)"),
        ("contact[*].mu=1", None, "contact", "did you mean 'contacts'?"),
    ],
)
def test_bad_override_is_a_one_line_error_naming_it(override, at, key, part):
    """The line is the file's line of the key (or of its parent) that the override set; none for a new key."""
    line = Scenario.load(N6).line(at) if at else None
    with pytest.raises(ScenarioError) as info:
        load(override)
    err = info.value
    assert line is None or line > 1
    assert err.file == str(N6) and err.key == key and err.line == line
    assert part in str(err)


def test_overridden_scenario_keeps_the_lines_of_the_file():
    """Every key path keeps its line in the file, an overridden one too; a key an override created has the
    line of its nearest parent in the file (none under the root: the file has no line for it)."""
    base = Scenario.load(N6)
    sc = load("contacts[*].mu=0.6", "object.mass={t: [0, 1], value: [0.3, 0.5]}", "solver.tol=1e-6", "steps=300")
    assert set(sc.locations) - set(base.locations) == {"solver.tol"}
    assert all(sc.locations[k] == base.locations[k] for k in sc.locations if k in base.locations)
    assert sc.line("contacts[4].mu") == base.line("contacts[4].mu") == 37
    assert sc.line("object.mass.t") == base.line("object.mass.t") == 20
    assert sc.line("solver.tol") == base.line("solver") == 58
    assert sc.line("steps") is None and sc.error("steps", "x").line is None


@pytest.mark.parametrize(
    "value, key, marker",
    [
        ("{frame: a_tip, mu: -1, normal: {point: [0, 0, 0]}}", "contacts[0].mu", "    mu: 0.6"),
        ("{frame: a_tip, mu: 0.5, normal: {axis: w}}", "contacts[0].normal.axis", "    normal: {point"),
        ("{frame: a_tip, mu: 0.5, normal: {point: [0, 0, 0]}, muu: 1}", "contacts[0].muu", "  - name: a"),
    ],
)
def test_error_under_a_replaced_subtree_is_at_the_files_line_of_its_key(tmp_path, value, key, marker):
    """A subtree replaced by an override has no lines of its own: an error in it is at the line of its key
    path in the file (contacts[0].mu is on its own line there), else at the nearest parent's."""
    path = write_tiny_hand(tmp_path)
    with pytest.raises(ScenarioError) as info:
        Scenario.load(path, [f"contacts[0]={value}"])
    err = info.value
    assert (err.file, err.key, err.line) == (str(path), key, _line_of(BASE_YAML, marker))
    assert str(err).endswith(f"(--set contacts[0]={value})")


def test_overrides_change_a_copy_without_aliases(tmp_path):
    """A YAML alias is a copy: an override through the anchor's place does not change the alias's."""
    text = BASE_YAML.replace("normal: {point: [0, 0, 0]}", "normal: &n {point: [0, 0, 0]}", 1)
    text = text.replace("    normal: {point: [0, 0, 0]}", "    normal: *n", 1)
    path = write_tiny_hand(tmp_path, text)
    sc = Scenario.load(path, ["contacts[0].normal.point=[0, 0, 0.7]"])
    np.testing.assert_array_equal(sc.contacts[0].normal.vector, [0, 0, 0.7])
    np.testing.assert_array_equal(sc.contacts[1].normal.vector, [0, 0, 0])


def test_strings_that_read_as_numbers_stay_strings():
    """The value validated is the one the user wrote ('1e-6' quoted is a string, as in a file), and the
    effective text quotes it so that it reads back the same."""
    sc = load("name='1e-6'")
    assert sc.name == "1e-6" and "name: '1e-6'" in sc.text.splitlines()
    assert Scenario.from_text(sc.text, N6).name == "1e-6"
    with pytest.raises(ScenarioError, match="name: expected a non-empty string, got a number"):
        load("name=1e-6")


def test_run_stores_the_effective_scenario_and_errors_exit_2(tmp_path):
    out = tmp_path / "x.h5"
    res = CliRunner().invoke(cli, ["-q", "run", str(N6), "--set", "contacts[*].mu=0.8", "--set", "steps=3",
                                   "--set", "solver.method=newton", "-o", str(out)])
    assert res.exit_code == 0, res.output
    with h5py.File(out, "r") as f:
        data = yaml.safe_load(f.attrs["scenario_yaml"])
        assert int(f.attrs["steps_done"]) == 3
        np.testing.assert_array_equal(f["contact/mu"][()], 0.8)
    assert [c["mu"] for c in data["contacts"]] == [0.8] * 6 and data["solver"]["method"] == "newton"
    res = CliRunner().invoke(cli, ["run", str(N6), "--set", "contacts[*].mu=-1", "-o", str(tmp_path / "y.h5")])
    assert res.exit_code == 2
    lines = res.stderr.strip().splitlines()
    line = Scenario.load(N6).line("contacts[0].mu")
    assert len(lines) == 1 and lines[0].startswith(f"gfo: error: {N6}:{line}: contacts[0].mu: must be > 0")
    assert "--set contacts[*].mu=-1" in lines[0]
    assert not (tmp_path / "y.h5").exists()
