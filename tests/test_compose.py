"""Several robots in one scenario (``robots:``, gfocli.build.compose): the shipped two-Panda scenario
against the same robots merged into one URDF the old way, its run, its geometry, and the bad inputs."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from click.testing import CliRunner

from gfocli.build.builder import ProblemBuilder, load_robot
from gfocli.build.robot import RobotModel
from gfocli.cli import cli
from gfocli.exceptions import ScenarioError
from gfocli.model.solve_result import Status
from gfocli.results import open_results
from gfocli.scenario import Scenario
from gfocli.solvers import SequenceSolver

REPO = Path(__file__).resolve().parents[1]
DUAL = REPO / "scenarios" / "dual-panda-box.yaml"
PLACEMENTS = {"left_": ([-0.6, 0.0, 0.0], [0.0, 0.0, 0.0]), "right_": ([0.6, 0.0, 0.0], [0.0, 0.0, np.pi])}


def merged_urdf(source: Path, placements: dict[str, tuple[list[float], list[float]]]) -> str:
    """The old way: one URDF of copies of ``source``, every link and joint name prefixed, each copy's
    root link fixed to a ``world`` link at its placement (xyz, rpy)."""
    tree = ET.parse(source).getroot()
    robot = ET.Element("robot", name="merged")
    ET.SubElement(robot, "link", name="world")
    children = {j.find("child").get("link") for j in tree.findall("joint")}
    root_link = next(lk.get("name") for lk in tree.findall("link") if lk.get("name") not in children)
    for prefix, (xyz, rpy) in placements.items():
        copy = ET.fromstring(ET.tostring(tree))
        for el in copy:
            if el.tag in ("link", "joint"):
                el.set("name", prefix + el.get("name"))
            if el.tag == "joint":
                for sub in ("parent", "child"):
                    el.find(sub).set("link", prefix + el.find(sub).get("link"))
                mimic = el.find("mimic")
                if mimic is not None:
                    mimic.set("joint", prefix + mimic.get("joint"))
            if el.tag in ("link", "joint"):
                robot.append(el)
        fixed = ET.SubElement(robot, "joint", name=f"{prefix}world_joint", type="fixed")
        ET.SubElement(fixed, "parent", link="world")
        ET.SubElement(fixed, "child", link=prefix + root_link)
        ET.SubElement(fixed, "origin", xyz=" ".join(map(repr, xyz)), rpy=" ".join(map(repr, rpy)))
    return ET.tostring(robot, encoding="unicode")


def _panda_urdf() -> Path:
    return RobotModel.from_example_robot_data("panda").path


def _merged_scenario(tmp_path: Path) -> Path:
    """The shipped scenario with its ``robots:`` replaced by the merged URDF (paths made absolute)."""
    urdf = tmp_path / "dual_panda.urdf"
    urdf.write_text(merged_urdf(_panda_urdf(), PLACEMENTS))
    text = DUAL.read_text()
    robots = re.search(r"^robots:\n(?:  .*\n)+", text, re.M)
    assert robots is not None
    text = text.replace(robots.group(0), f"robot:\n  urdf: {urdf}\n  package_dirs: [{_panda_urdf().parents[4]}]\n")
    text = text.replace("file: data/", f"file: {DUAL.parent / 'data'}/")
    out = tmp_path / "dual-panda-merged.yaml"
    out.write_text(text)
    return out


def test_robots_equals_merged_urdf(tmp_path):
    """The issue's test: the shipped two-Panda scenario from ``robots:`` and from one merged URDF build
    the same problems (G, J, tau_e, h_e, limits) and the same optimal forces at every step."""
    composed = ProblemBuilder(Scenario.load(DUAL))
    merged = ProblemBuilder(Scenario.load(_merged_scenario(tmp_path)))
    assert composed.robot.kind == "composed" and merged.robot.kind == "urdf"
    assert composed.robot.joint_names == merged.robot.joint_names
    assert composed.joint_names == merged.joint_names
    assert composed.steps == merged.steps == 101
    solvers = [SequenceSolver(b.scenario.solver) for b in (composed, merged)]
    for k in range(composed.steps):
        a, b = composed.problem(k), merged.problem(k)
        for name in ("G", "J", "tau_e", "h_e", "tau_L", "tau_H"):
            np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=0, atol=1e-12, err_msg=f"{name} {k}")
        ra, rb = solvers[0].solve(a), solvers[1].solve(b)
        assert ra.status == rb.status == Status.OPTIMAL
        np.testing.assert_allclose(ra.c, rb.c, rtol=0, atol=1e-12, err_msg=f"forces {k}")
    # the arms carry their own weight: tau_e is far from zero, so its agreement is a check of the placement
    assert np.abs(composed.problem(0).tau_e).max() > 10.0


def _run(args: list[str]):
    return CliRunner().invoke(cli, [str(a) for a in args])


def test_dual_panda_box_runs(tmp_path):
    """The shipped scenario solves optimal at every step: the box is held (G c = h_e), every pad strictly
    inside its friction cone, every torque and the grippers' force within its limits; report and view
    read the results file."""
    out = tmp_path / "dual.h5"
    res = _run(["run", DUAL, "-o", out])
    assert res.exit_code == 0, res.output
    builder = ProblemBuilder(Scenario.load(DUAL))
    with open_results(out) as rf:
        assert rf.complete and np.all(rf.status == rf.status_codes["optimal"])
        wrench, torque = np.asarray(rf.wrench), np.asarray(rf.torque)
    assert wrench.shape[0] == builder.steps
    mu, mu_t = 0.6, 0.005
    grip = [i for i, n in enumerate(builder.joint_names) if n.endswith("finger_joint1")]
    assert len(grip) == 2
    for k in range(builder.steps):
        p = builder.problem(k)
        c = wrench[k].reshape(-1)
        assert np.abs(p.G @ c - p.h_e).max() < 1e-8 * max(1.0, np.abs(p.h_e).max())
        w = wrench[k].reshape(4, 4)
        assert np.all(np.hypot(w[:, 0], w[:, 1]) < mu * w[:, 2])
        assert np.all(np.abs(w[:, 3]) < mu_t * w[:, 2])
        tau = p.J.T @ c + p.tau_e
        np.testing.assert_allclose(tau, torque[k], rtol=1e-9, atol=1e-9)
        assert np.all(tau > p.tau_L) and np.all(tau < p.tau_H)
        assert np.all(np.abs(tau[grip]) < 70.0)
        assert np.all(tau[grip] < -1.0)  # the grippers squeeze: each pushes its pads on the box
    res = _run(["report", out, "-o", tmp_path / "report"])
    assert res.exit_code == 0, res.output
    assert "101 optimal" in res.output.replace("optimal 101", "101 optimal")
    assert (tmp_path / "report" / "report.html").is_file()
    view = tmp_path / "dual.html"
    res = _run(["view", out, "-o", view])
    assert res.exit_code == 0, res.output
    assert view.stat().st_size > 100_000


def test_composed_geometry_matches_merged_urdf(tmp_path):
    """The composed collision geometry: every object of each Panda, prefixed, at the world placement
    that the merged URDF's geometry has."""
    composed = load_robot(Scenario.load(DUAL))
    merged_path = tmp_path / "dual_panda.urdf"
    merged_path.write_text(merged_urdf(_panda_urdf(), PLACEMENTS))
    merged = RobotModel.from_urdf(merged_path, package_dirs=[_panda_urdf().parents[4]])
    single = RobotModel.from_example_robot_data("panda").geometry("collision")
    ga, gb = composed.geometry("collision"), merged.geometry("collision")
    assert ga.ngeoms == gb.ngeoms == 2 * single.ngeoms
    names = [o.name for o in ga.geometryObjects]
    assert names == [p + o.name for p in PLACEMENTS for o in single.geometryObjects]
    q = np.random.default_rng(1).uniform(-0.5, 0.5, len(composed.joint_names))
    placed = {}
    for robot, geom in ((composed, ga), (merged, gb)):
        data, gdata = robot.model.createData(), pin.GeometryData(geom)
        pin.forwardKinematics(robot.model, data, robot._pin_q(robot.full_configuration(q)))
        pin.updateGeometryPlacements(robot.model, data, geom, gdata)
        placed[robot.kind] = [gdata.oMg[i] for i in range(geom.ngeoms)]
    for M_a, M_b in zip(placed["composed"], placed["urdf"], strict=True):
        np.testing.assert_allclose(M_a.homogeneous, M_b.homogeneous, atol=1e-12)
    visual = RobotModel.from_example_robot_data("panda").geometry("visual")
    assert composed.geometry("visual").ngeoms == 2 * visual.ngeoms


# -- bad input: one line, exit 2, naming the file, the key and its line --------------------------------------
ROBOTS = """robots:
  - example_robot_data: panda
    prefix: left_
    placement: {position: [-0.6, 0.0, 0.0], rpy: [0, 0, 0]}
  - example_robot_data: panda
    prefix: right_
    placement: {position: [0.6, 0.0, 0.0], rpy: [0, 0, 3.141592653589793]}
"""
BAD = [  # (replace the robots block by, key, marker of the expected line, part of the message)
    (ROBOTS.replace("prefix: right_", "prefix: left_"), "robots[1].prefix",
     "prefix: left_\n    placement: {position: [0.6", "the same prefix 'left_' as robots[0]"),
    (ROBOTS.replace("prefix: right_", "prefix: left_arm_"), "robots[1].prefix", "prefix: left_arm_",
     "overlaps prefix 'left_'"),
    (ROBOTS.replace("prefix: right_", "prefix: left_panda_joint1_"), "robots[1].prefix", "prefix: left_panda",
     "overlaps"),
    (ROBOTS.replace("    prefix: left_\n", "").replace("    prefix: right_\n", ""), "robots[1]",
     "- example_robot_data: panda\n    placement: {position: [0.6", "the same prefix '' as robots[0]"),
    (ROBOTS.replace("example_robot_data: panda\n    prefix: right_", "sdf: panda.sdf\n    prefix: right_"),
     "robots[1].sdf", "sdf: panda.sdf", "unknown key 'sdf'"),
    (ROBOTS.replace("example_robot_data: panda\n    prefix: right_", "example_robot_data: pandaa\n    prefix: right_"),
     "robots[1].example_robot_data", "pandaa", "has no robot 'pandaa'"),
    (ROBOTS.replace("example_robot_data: panda\n    prefix: right_", "prefix: right_"),
     "robots[1]", "- prefix: right_", "give exactly one of 'urdf', 'example_robot_data' or 'mjcf'"),
    (ROBOTS.replace("position: [0.6, 0.0, 0.0]", "position: [0.6, 0.0]"), "robots[1].placement.position",
     "position: [0.6, 0.0]", "expected shape [3] [x, y, z], got [2]"),
    (ROBOTS.replace("rpy: [0, 0, 3.141592653589793]", "rpy: [0, zero, 3.14]"), "robots[1].placement.rpy",
     "rpy: [0, zero", "expected a number"),
    (ROBOTS.replace("placement: {position: [0.6, 0.0, 0.0], rpy: [0, 0, 3.141592653589793]}", "placement: [0.6, 0, 0]"),
     "robots[1].placement", "placement: [0.6", "expected a pose {position"),
    (ROBOTS.replace("rpy: [0, 0, 3.141592653589793]}", "rpy: [0, 0, 3.14], yaw: 1}"), "robots[1].placement.yaw",
     "yaw: 1", "unknown key 'yaw'"),
    (ROBOTS.replace("prefix: right_", "prefix: 3"), "robots[1].prefix", "prefix: 3", "expected a string"),
    (ROBOTS.replace("prefix: right_", "prefix: right arm"), "robots[1].prefix", "prefix: right arm",
     "expected letters, digits"),
    (ROBOTS.replace("  - example_robot_data: panda\n    prefix: right_", "  - panda\n  - example_robot_data: panda\n"
                    "    prefix: right_"), "robots[1]", "  - panda\n", "expected a mapping"),
    ("robots: []\n", "robots", "robots: []", "expected at least one robot"),
    ("robot: {example_robot_data: panda}\n" + ROBOTS, "robots", "robots:\n  - ex", "give either 'robot'"),
    ("", "", None, "missing required key 'robot' (or 'robots'"),
]


@pytest.mark.parametrize(("block", "key", "marker", "part"), BAD, ids=[f"{b[1]}-{b[3][:24]}" for b in BAD])
def test_bad_robots_give_one_line_error(tmp_path, block, key, marker, part):
    text = DUAL.read_text()
    text = text.replace(ROBOTS, block).replace("file: data/", f"file: {DUAL.parent / 'data'}/")
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    res = _run(["run", path, "-o", tmp_path / "bad.h5"])
    assert res.exit_code == 2, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    line = None if marker is None else text[: text.index(marker)].count("\n") + 1
    where = f"{path}:{line}: {key}: " if line is not None else f"{path}:"
    if key and line is not None:
        assert lines[0].startswith(f"gfo: error: {where}"), lines[0]
    assert part in lines[0], lines[0]
    assert not (tmp_path / "bad.h5").exists()
    if key:  # the same error through the Python API
        with pytest.raises(ScenarioError) as info:
            ProblemBuilder(Scenario.load(path))
        assert info.value.key == key


def test_prefix_that_makes_two_names_equal(tmp_path):
    """A robot whose names already carry a prefix (the merged two-Panda URDF: left_panda_...) and a Panda
    prefixed left_: the names clash, one line at the second robot's prefix."""
    urdf = tmp_path / "dual_panda.urdf"
    urdf.write_text(merged_urdf(_panda_urdf(), PLACEMENTS))
    block = f"robots:\n  - urdf: {urdf}\n  - example_robot_data: panda\n    prefix: left_\n"
    text = DUAL.read_text().replace(ROBOTS, block).replace("file: data/", f"file: {DUAL.parent / 'data'}/")
    path = tmp_path / "clash.yaml"
    path.write_text(text)
    res = _run(["run", path, "-o", tmp_path / "clash.h5"])
    assert res.exit_code == 2, res.output
    line = text[: text.index("prefix: left_\n")].count("\n") + 1
    assert res.stderr.strip() == (
        f"gfo: error: {path}:{line}: robots[1].prefix: prefix 'left_' makes frame 'left_panda_link0' equal to "
        "one of robots[0]; give the robots prefixes that keep every name apart"
    )


def test_one_entry_list_is_the_single_robot():
    """``robots:`` with one entry (no prefix, no placement) is the robot of ``robot:``."""
    text = "name: x\nrobots:\n  - example_robot_data: panda\n"
    single = "name: x\nrobot:\n  example_robot_data: panda\n"
    from gfocli.build.compose import load_robot_spec
    from gfocli.scenario.robots import robot_block
    from gfocli.scenario.yamltree import Cursor, parse

    specs = [robot_block(Cursor("x.yaml", "", parse(t, "x.yaml"), 1, {}), REPO) for t in (text, single)]
    robots = [load_robot_spec(s, lambda k, m: ScenarioError("x.yaml", k, m), Path("x.yaml")) for s in specs]
    assert robots[0].kind == "composed" and robots[1].kind == "urdf"
    assert robots[0].joint_names == robots[1].joint_names
    q = robots[1].neutral() + 0.1
    a, b = robots[0].compute(q, q, q), robots[1].compute(q, q, q)
    np.testing.assert_allclose(a.tau, b.tau, atol=1e-12)
    np.testing.assert_allclose(a.point_jacobian("panda_hand_tcp"), b.point_jacobian("panda_hand_tcp"), atol=1e-12)
