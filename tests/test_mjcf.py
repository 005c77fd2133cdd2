"""MJCF robots (``mjcf: file.xml``, gfocli.build.sources): the project's three-finger hand as MJCF against the
same hand as URDF, its joint equalities as couplings, and the equalities that are not couplings."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from gfocli.build.builder import ProblemBuilder
from gfocli.build.robot import RobotModel
from gfocli.build.sources import load_mjcf
from gfocli.cli import cli
from gfocli.exceptions import RobotModelError
from gfocli.scenario import Scenario

DATA = Path(__file__).resolve().parent / "data"
MJCF = DATA / "three_finger_hand.xml"
URDF = DATA / "three_finger_hand.urdf"
INDEPENDENT = ("carriage_z", "f1_j1", "f1_j2", "f2_j1", "f2_j2", "f3_j1", "f3_j2")

SCENARIO = """name: three-finger
robot:
{robot}
object:
  mass: 0.05
  inertia: [1.0e-5, 1.0e-5, 1.0e-5, 0, 0, 0]
  pose: {{position: [0.0, 0.0, 0.22], rpy: [0, 0, 0]}}
contacts:
  - {{name: f1, frame: f1_tip, mu: 0.8, normal: {{point: [0, 0, 0]}}}}
  - {{name: f2, frame: f2_tip, mu: 0.8, normal: {{point: [0, 0, 0]}}}}
  - {{name: f3, frame: f3_tip, model: sfc, mu: 0.8, mu_t: 0.004, normal: {{point: [0, 0, 0]}}}}
trajectory:
  file: traj.csv
"""


def _write(tmp_path: Path, robot: str, name: str = "s.yaml") -> Path:
    """A scenario on the hand (``robot`` block lines) with a 21-step trajectory that moves every
    independent joint (so that qd, qdd and the couplings' offsets all enter tau_e)."""
    t = np.linspace(0.0, 0.2, 21)
    amp = np.array([0.02, 0.3, 0.4, -0.3, 0.5, 0.2, 0.6])
    q = amp * np.sin(2 * np.pi * np.outer(t / 0.2, np.arange(1, 8) / 3.0)) + np.array([0, 0.1, 0.3, 0.1, 0.3, 0.1, 0.3])
    rows = ["t," + ",".join(INDEPENDENT)]
    rows += [",".join(f"{v:.12g}" for v in (tk, *qk)) for tk, qk in zip(t, q, strict=True)]
    (tmp_path / "traj.csv").write_text("\n".join(rows) + "\n")
    path = tmp_path / name
    path.write_text(SCENARIO.format(robot=robot))
    return path


def _problems_equal(a: ProblemBuilder, b: ProblemBuilder) -> None:
    assert a.steps == b.steps == 21
    assert a.joint_names == b.joint_names
    for k in range(a.steps):
        pa, pb = a.problem(k), b.problem(k)
        for name in ("G", "J", "tau_e", "h_e", "tau_L", "tau_H"):
            np.testing.assert_allclose(getattr(pa, name), getattr(pb, name), rtol=0, atol=1e-12, err_msg=f"{name} {k}")


def test_mjcf_hand_equals_urdf_hand(tmp_path):
    """The same hand from MJCF and from URDF: the same joints, couplings, limits and the same problems
    (G, J, tau_e, limits) at every step of a moving trajectory."""
    mj = ProblemBuilder(Scenario.load(_write(tmp_path, f"  mjcf: {MJCF}", "m.yaml")), check_rank=False)
    ur = ProblemBuilder(Scenario.load(_write(tmp_path, f"  urdf: {URDF}", "u.yaml")), check_rank=False)
    assert mj.robot.kind == "mjcf" and ur.robot.kind == "urdf"
    assert mj.robot.joint_names == ur.robot.joint_names == INDEPENDENT
    assert mj.robot.couplings == ur.robot.couplings == {f"f{i}_j3": (f"f{i}_j2", 0.8, 0.05) for i in (1, 2, 3)}
    np.testing.assert_array_equal(mj.robot.effort_limits(), ur.robot.effort_limits())
    np.testing.assert_array_equal(np.array(mj.robot.position_limits()), np.array(ur.robot.position_limits()))
    assert mj.robot.joint_types == ur.robot.joint_types == ("prismatic",) + ("revolute",) * 6
    _problems_equal(mj, ur)
    assert np.abs(mj.problem(10).tau_e).max() > 1e-3  # gravity and motion on every joint: not a trivial match


def test_mjcf_in_robots_equals_urdf_in_robots(tmp_path):
    """An MJCF source in ``robots:`` with a prefix and a placement is the URDF source with the same."""
    entry = "  - {source}\n    prefix: h_\n    placement: {{position: [0.1, -0.2, 0.3], rpy: [0.2, -0.1, 0.7]}}\n"
    def scenario(source: str, name: str) -> Path:
        path = _write(tmp_path, "", name)
        text = path.read_text().replace("robot:\n\n", "robots:\n" + entry.format(source=source))
        text = text.replace("frame: f", "frame: h_f")
        path.write_text(text)
        (tmp_path / "traj.csv").write_text((tmp_path / "traj.csv").read_text().replace(",f", ",h_f").replace(
            "carriage", "h_carriage"))
        return path

    mj = ProblemBuilder(Scenario.load(scenario(f"mjcf: {MJCF}", "m.yaml")), check_rank=False)
    ur = ProblemBuilder(Scenario.load(scenario(f"urdf: {URDF}", "u.yaml")), check_rank=False)
    assert mj.robot.kind == ur.robot.kind == "composed"
    assert mj.robot.joint_names == tuple("h_" + n for n in INDEPENDENT)
    _problems_equal(mj, ur)
    geom = mj.robot.geometry("collision")
    assert "h_palm_geom" in [o.name for o in geom.geometryObjects]


def test_mjcf_couplings_override_and_drop():
    """``couplings`` replaces an equality (another multiplier) or drops it (an independent joint)."""
    robot = load_mjcf(MJCF, couplings={"f1_j3": None, "f2_j3": ("f2_j2", 0.5, 0.0)})
    assert "f1_j3" in robot.joint_names and robot.couplings["f2_j3"] == ("f2_j2", 0.5, 0.0)
    q = robot.neutral() + 0.2
    q_all = robot.full_configuration(q)
    i3, i2 = robot.all_joint_names.index("f2_j3"), robot.all_joint_names.index("f2_j2")
    assert q_all[i3] == pytest.approx(0.5 * q_all[i2], abs=1e-15)


def test_mjcf_geometry_and_view(tmp_path):
    """The MJCF hand's geometry through pinocchio, drawn by ``gfo view SCENARIO``."""
    geom = load_mjcf(MJCF).geometry("visual")
    assert [o.name for o in geom.geometryObjects][0] == "palm_geom"
    path = _write(tmp_path, f"  mjcf: {MJCF}")
    res = CliRunner().invoke(cli, ["view", str(path), "-o", str(tmp_path / "v.html")])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "v.html").stat().st_size > 10_000


BAD_EQUALITIES = [
    ('<connect body1="f1_l3" body2="f2_l3" anchor="0 0 0"/>', "<connect body1='f1_l3'", "is not a joint coupling"),
    ('<weld body1="f1_l3"/>', "<weld body1='f1_l3'>", "is not a joint coupling"),
    ('<joint joint1="f1_j1" polycoef="0.1 0 0 0 0"/>', "<joint joint1='f1_j1'", "holds joint 'f1_j1' fixed"),
    ('<joint joint1="f1_j1" joint2="f2_j1" polycoef="0 1 0.5 0 0"/>', "polycoef [0.0, 1.0, 0.5, 0.0, 0.0]",
     "is not linear"),
]


@pytest.mark.parametrize(("equality", "names", "part"), BAD_EQUALITIES, ids=[b[2] for b in BAD_EQUALITIES])
def test_equality_that_is_not_a_coupling(tmp_path, equality, names, part):
    """One line, exit 2, naming the scenario's key, the MJCF file and the equality."""
    xml = tmp_path / "hand.xml"
    xml.write_text(MJCF.read_text().replace("  <equality>\n", f"  <equality>\n    {equality}\n"))
    with pytest.raises(RobotModelError, match=part):
        load_mjcf(xml)
    path = _write(tmp_path, f"  mjcf: {xml}")
    res = CliRunner().invoke(cli, ["run", str(path), "-o", str(tmp_path / "r.h5")])
    assert res.exit_code == 2, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert lines[0].startswith(f"gfo: error: {path}:3: robot.mjcf: {xml}: <equality> element 0 "), lines[0]
    assert names in lines[0] and part in lines[0], lines[0]


def test_inactive_equality_is_ignored(tmp_path):
    """An equality with ``active="false"`` constrains nothing: its joint is independent."""
    xml = tmp_path / "hand.xml"
    coef = 'polycoef="0.05 0.8 0 0 0"'
    xml.write_text(MJCF.read_text().replace(f"{coef}/>", f'{coef} active="false"/>', 1))
    robot = load_mjcf(xml)
    assert "f1_j3" in robot.joint_names and "f2_j3" not in robot.joint_names


def test_not_an_mjcf_file(tmp_path):
    with pytest.raises(RobotModelError, match=r"not an MJCF file \(root element <robot>"):
        load_mjcf(URDF)
    path = _write(tmp_path, f"  mjcf: {URDF}")
    res = CliRunner().invoke(cli, ["run", str(path), "-o", str(tmp_path / "r.h5")])
    assert res.exit_code == 2 and "robot.mjcf" in res.stderr and len(res.stderr.strip().splitlines()) == 1


def test_a_run_never_writes_over_the_mjcf_file(tmp_path):
    """The MJCF file is one of the run's inputs (``gfo run -o hand.xml`` is refused like ``-o robot.urdf``)."""
    from gfocli.inputs import scenario_inputs

    scenario = Scenario.load(_write(tmp_path, f"  mjcf: {MJCF}"))
    assert MJCF in scenario_inputs(scenario)


def test_urdf_hand_loads_as_before():
    """The URDF twin is an ordinary URDF robot (the reference of the comparison above)."""
    robot = RobotModel.from_urdf(URDF)
    assert robot.joint_names == INDEPENDENT and robot.kind == "urdf" and robot.parts == ()


def _one_line_run(tmp_path: Path, xml: Path, *words: str) -> None:
    path = _write(tmp_path, f"  mjcf: {xml}")
    res = CliRunner().invoke(cli, ["run", str(path), "-o", str(tmp_path / "r.h5")])
    assert res.exit_code == 2, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert lines[0].startswith(f"gfo: error: {path}:3: robot.mjcf: {xml}: "), lines[0]
    for w in words:
        assert w in lines[0], lines[0]


def test_an_include_is_refused(tmp_path):
    """``<include>`` would hide the included file's equalities (couplings silently missing)."""
    (tmp_path / "eq.xml").write_text('<mujoco><equality><joint joint1="f1_j1" joint2="f2_j1"/></equality></mujoco>\n')
    xml = tmp_path / "hand.xml"
    xml.write_text(MJCF.read_text().replace('  <compiler angle="radian"/>\n',
                                            '  <compiler angle="radian"/>\n  <include file="eq.xml"/>\n'))
    with pytest.raises(RobotModelError, match=r"hand.xml: <include file='eq.xml'> is not supported yet"):
        load_mjcf(xml)
    _one_line_run(tmp_path, xml, "<include file='eq.xml'> is not supported yet")


@pytest.mark.parametrize("default", ['<default><joint ref="0.1"/></default>',
                                     '<default><default class="finger"><joint ref="0.2"/></default></default>'])
def test_a_default_joint_ref_is_refused(tmp_path, default):
    """A ``ref`` set by a default class would shift the coupled joints' polynomial unseen."""
    xml = tmp_path / "hand.xml"
    xml.write_text(MJCF.read_text().replace('  <compiler angle="radian"/>\n',
                                            f'  <compiler angle="radian"/>\n  {default}\n'))
    with pytest.raises(RobotModelError, match=r"<default class='(main|finger)'> sets a joint ref"):
        load_mjcf(xml)
    _one_line_run(tmp_path, xml, "sets a joint ref")


def test_a_non_numeric_polycoef(tmp_path):
    """A polycoef that is not numbers is a bad input (exit 2, naming the equality), not an internal error."""
    xml = tmp_path / "hand.xml"
    xml.write_text(MJCF.read_text().replace('polycoef="0.05 0.8 0 0 0"', 'polycoef="0.05 x 0 0 0"', 1))
    with pytest.raises(RobotModelError, match=r"<equality> element 0 <joint joint1='f1_j3'.*>: polycoef: 'x' is "
                                              "not a number"):
        load_mjcf(xml)
    _one_line_run(tmp_path, xml, "<equality> element 0", "polycoef: 'x' is not a number")
