"""Units per joint type: a prismatic joint's effort is in N and its position in m, everywhere (the results
file's units, the export headers, the xarray attrs, the report, ``--find torque``); revolute and continuous
joints N m and rad; files without the joint types read as revolute."""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path

import h5py
import pytest
from click.testing import CliRunner
from test_scenario import tiny_hand_urdf, write_tiny_hand

from gfocli.cli import cli
from gfocli.report import format_summary, summarise
from gfocli.results import open_results
from gfocli.units import effort_unit, joint_types_or_default, position_unit, unit_label

#: the tiny hand's joint c_j2 made prismatic (a sliding fingertip); a_j1 stays revolute
PRISMATIC = "c_j2"


def strs(values) -> list[str]:
    return [v.decode() if isinstance(v, bytes) else str(v) for v in values]


def invoke(*args: object):
    return CliRunner().invoke(cli, [str(a) for a in args])


@pytest.fixture(scope="module")
def slider(tmp_path_factory) -> Path:
    """The tiny hand with one prismatic joint: its scenario."""
    folder = tmp_path_factory.mktemp("slider")
    path = write_tiny_hand(folder)
    (folder / "tiny.urdf").write_text(tiny_hand_urdf(prismatic=(PRISMATIC,)))
    return path


@pytest.fixture(scope="module")
def slider_results(slider) -> Path:
    out = slider.with_name("slider.h5")
    result = invoke("run", slider, "-o", out, "-q")
    assert result.exit_code == 0, result.output
    return out


def test_the_unit_of_each_joint_type():
    assert [effort_unit(t) for t in ("revolute", "continuous", "prismatic", None)] == ["N m", "N m", "N", "N m"]
    assert [position_unit(t) for t in ("revolute", "continuous", "prismatic", None)] == ["rad", "rad", "m", "rad"]
    assert unit_label(["N m", "N m"]) == "N m" and unit_label(["N m", "N"]) == "N, N m" and unit_label([]) == "N m"
    assert joint_types_or_default(None, 2) == ("revolute", "revolute")
    assert joint_types_or_default(("prismatic",), 2) == ("revolute", "revolute")  # the wrong length: unknown


def test_the_results_file_stores_each_joints_type_and_unit(slider_results):
    with h5py.File(slider_results, "r") as f:
        names = strs(f["joint/name"][:])
        types = strs(f["joint/type"][:])
        assert dict(zip(names, types, strict=True))[PRISMATIC] == "prismatic"
        assert set(types) == {"revolute", "prismatic"}
        by_joint = strs(f["joint/torque"].attrs["units_by_joint"])
        assert by_joint == ["N" if n == PRISMATIC else "N m" for n in names]
        assert strs(f["joint/residual"].attrs["units_by_constraint"]) == by_joint + by_joint
        q_names = strs(f["robot/joint_name"][:])
        assert strs(f["robot/q"].attrs["units_by_configuration"]) == ["m" if n == PRISMATIC else "rad" for n in q_names]
        assert strs(f["robot/joint_type"][:])[q_names.index(PRISMATIC)] == "prismatic"
    r = open_results(slider_results)
    assert r.joint_types[r.joint_names.index(PRISMATIC)] == "prismatic"
    assert r.effort_units[r.joint_names.index("a_j1")] == "N m"


def test_export_headers_carry_each_joints_unit(slider_results, tmp_path):
    out = tmp_path / "slider.csv"
    assert invoke("export", slider_results, "-o", out).exit_code == 0
    with out.open() as fh:
        header = next(csv.reader(fh))
    for name in ("joint_torque", "joint_tau_upper", "joint_tau_lower"):
        assert f"{name}:{PRISMATIC} [N]" in header and f"{name}:a_j1 [N m]" in header
    assert f"joint_residual:{PRISMATIC}:upper [N]" in header and "joint_residual:a_j1:lower [N m]" in header
    assert f"robot_q:{PRISMATIC} [m]" in header and "robot_q:a_j1 [rad]" in header


def test_xarray_attrs_carry_each_joints_unit(slider_results):
    pytest.importorskip("xarray")
    ds = open_results(slider_results).to_xarray()
    by_joint = list(ds["joint_torque"].attrs["units_by_joint"])
    joints = [str(j) for j in ds["joint"].values]
    assert by_joint[joints.index(PRISMATIC)] == "N" and by_joint[joints.index("a_j1")] == "N m"


def test_the_report_labels_mixed_efforts(slider_results):
    text = format_summary(summarise(open_results(slider_results)))
    assert "joint torque norm [N, N m]" in text and "min residual torque [N, N m]" in text


def test_a_file_without_joint_types_reads_as_revolute(slider_results, tmp_path):
    old = tmp_path / "old.h5"
    old.write_bytes(slider_results.read_bytes())
    with h5py.File(old, "a") as f:
        del f["joint/type"]
    r = open_results(old)
    assert set(r.joint_types) == {"revolute"} and set(r.effort_units) == {"N m"}
    assert "joint torque norm [N m]" in format_summary(summarise(r))


def test_find_torque_names_every_joint_with_its_unit(slider):
    result = invoke("check", "feasibility", slider, "--find", "torque")
    assert result.exit_code == 0, result.output
    line = next(s for s in result.stdout.splitlines() if "upper limits" in s)
    assert line.strip().startswith("that is upper limits: a_j1 ")
    cells = dict(re.findall(r"(\w+) [0-9.e+-]+ (N m|N)(?:,|$)", line.split(": ", 1)[1]))
    assert cells == {"a_j1": "N m", "a_j2": "N m", "b_j1": "N m", "b_j2": "N m", "c_j1": "N m", PRISMATIC: "N"}
    doc = json.loads(invoke("check", "feasibility", slider, "--find", "torque", "--json").stdout)
    assert doc["units"][PRISMATIC] == "N" and doc["units"]["a_j1"] == "N m"
    assert set(doc["units"]) == set(doc["values"])
