"""Scenario files: schedules, the YAML format, trajectories, and one-line errors for every bad input."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from gfocli.build.trajectory import differentiate, load_csv, load_hdf5
from gfocli.exceptions import ScenarioError
from gfocli.model.schedule import Schedule
from gfocli.scenario import Scenario

# -- a tiny three-finger hand on a one-joint arm ------------------------------------------------------
#: finger f: base at angle PHI[f] on a 50 mm circle; j1 about z (abduction), j2 about the circle's tangent
#: (flexion) 40 mm above, a 30 mm distal link to the tip frame ``f_tip`` (x along the tangent).
#: Finger "a" has a third joint ``a_j3`` coupled to ``a_j2`` (mimic, multiplier 0.5).
FINGERS = ("a", "b", "c")
PHI = (0.0, 2 * np.pi / 3, 4 * np.pi / 3)


def _inertial(mass: float = 0.02) -> str:
    return (
        f'<inertial><origin xyz="0 0 0.01"/><mass value="{mass}"/>'
        '<inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial>'
    )


def tiny_hand_urdf(prismatic: tuple[str, ...] = ()) -> str:
    """The tiny hand's URDF; the joints named in ``prismatic`` slide along their axis instead (limits in m)."""
    parts = [
        '<?xml version="1.0"?>',
        '<robot name="tiny_hand">',
        '<link name="world"/>',
        f'<link name="arm">{_inertial(0.5)}</link>',
        f'<link name="palm">{_inertial(0.2)}</link>',
        '<joint name="arm_j" type="revolute"><parent link="world"/><child link="arm"/>'
        '<origin xyz="0 0 0.5"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="50" velocity="1"/>'
        "</joint>",
        '<joint name="palm_fixed" type="fixed"><parent link="arm"/><child link="palm"/><origin xyz="0 0 0.1"/></joint>',
    ]
    for f, phi in zip(FINGERS, PHI, strict=True):
        c, s = np.cos(phi), np.sin(phi)
        parts += [
            f'<link name="{f}_l1">{_inertial()}</link>',
            f'<link name="{f}_l2">{_inertial()}</link>',
            f'<link name="{f}_tip"/>',
            f'<joint name="{f}_j1" type="revolute"><parent link="palm"/><child link="{f}_l1"/>'
            f'<origin xyz="{0.05 * c} {0.05 * s} 0" rpy="0 0 {phi}"/><axis xyz="0 0 1"/>'
            '<limit lower="-1" upper="1" effort="2" velocity="1"/></joint>',
            f'<joint name="{f}_j2" type="revolute"><parent link="{f}_l1"/><child link="{f}_l2"/>'
            '<origin xyz="0 0 0.04"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="2" velocity="1"/>'
            "</joint>",
        ]
        if f == "a":
            parts += [
                '<link name="a_l3">' + _inertial() + "</link>",
                '<joint name="a_j3" type="revolute"><parent link="a_l2"/><child link="a_l3"/>'
                '<origin xyz="0 0 0.015"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="2" '
                'velocity="1"/><mimic joint="a_j2" multiplier="0.5" offset="0"/></joint>',
                '<joint name="a_tip_fixed" type="fixed"><parent link="a_l3"/><child link="a_tip"/>'
                '<origin xyz="0 0 0.015" rpy="0 0 0"/></joint>',
            ]
        else:
            parts.append(
                f'<joint name="{f}_tip_fixed" type="fixed"><parent link="{f}_l2"/>'
                f'<child link="{f}_tip"/><origin xyz="0 0 0.03"/></joint>'
            )
    parts.append("</robot>")
    text = "\n".join(parts)
    for name in prismatic:
        text = text.replace(f'<joint name="{name}" type="revolute">', f'<joint name="{name}" type="prismatic">')
    return text


#: the tips at q = 0 are at z = 0.5 + 0.1 + 0.04 + 0.03 = 0.67 m, on a 50 mm circle around the z axis
BALL_CENTRE = (0.0, 0.0, 0.67)
JOINTS = ("arm_j", "a_j1", "a_j2", "b_j1", "b_j2", "c_j1", "c_j2")

BASE_YAML = """\
name: tiny
robot:
  urdf: tiny.urdf
object:
  mass: 0.2
  com: [0.0, 0.0, 0.01]
  inertia: [1.0e-4, 1.0e-4, 1.0e-4, 0, 0, 0]
  pose: {position: [0.0, 0.0, 0.67], rpy: [0, 0, 0]}
contacts:
  - name: a
    frame: a_tip
    mu: 0.6
    normal: {point: [0, 0, 0]}
  - name: b
    frame: b_tip
    mu: 0.6
    normal: {point: [0, 0, 0]}
  - name: c
    frame: c_tip
    mu: 0.6
    normal: {point: [0, 0, 0]}
torque_limits:
  default: urdf
  joints:
    "a_.*": 1.5
trajectory:
  file: traj.csv
solver:
  tol: 1.0e-8
weights:
  w_pf: 1.0
"""


def write_tiny_hand(
    tmp_path: Path, yaml_text: str = BASE_YAML, rows: int = 11, dt: float = 0.01, motion: bool = True
) -> Path:
    """The tiny hand's URDF, a CSV trajectory (small smooth finger motions) and a scenario; returns the
    scenario's path."""
    (tmp_path / "tiny.urdf").write_text(tiny_hand_urdf())
    t = dt * np.arange(rows)
    amp = 0.05 if motion else 0.0
    lines = ["t," + ",".join(JOINTS)]
    for tk in t:
        q = [amp * np.sin(2.0 * tk + i) for i in range(len(JOINTS))]
        q[0] = 0.0
        lines.append(",".join(f"{v:.12g}" for v in [tk, *q]))
    (tmp_path / "traj.csv").write_text("\n".join(lines) + "\n")
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml_text)
    return path


# -- schedules -----------------------------------------------------------------------------------------
def test_schedule_constant_and_piecewise_linear():
    s = Schedule.constant(2.5)
    assert s.shape == ()
    np.testing.assert_array_equal(s(np.array([-1.0, 0.0, 7.0])), [2.5, 2.5, 2.5])
    s = Schedule([0.0, 1.0, 3.0], [0.0, 2.0, 0.0])
    np.testing.assert_allclose(s([-5.0, 0.0, 0.5, 1.0, 2.0, 3.0, 9.0]), [0, 0, 1, 2, 1, 0, 0])
    np.testing.assert_allclose(s.rate([0.5, 2.0, 5.0]), [2.0, -1.0, 0.0])
    assert float(s(0.25)) == pytest.approx(0.5)


def test_schedule_vector_and_matrix_values_vectorised():
    s = Schedule([0.0, 2.0], [np.eye(3), 3 * np.eye(3)])
    out = s(np.array([[0.0, 1.0], [2.0, 5.0]]))
    assert out.shape == (2, 2, 3, 3)
    np.testing.assert_allclose(out[0, 1], 2 * np.eye(3))
    np.testing.assert_allclose(out[1, 1], 3 * np.eye(3))
    v = Schedule([1.0, 2.0], [[0, 0, 0], [1, 2, 3]])
    np.testing.assert_allclose(
        v(np.linspace(0, 3, 7)), np.clip(np.linspace(0, 3, 7) - 1, 0, 1)[:, None] * np.array([1, 2, 3])
    )


@pytest.mark.parametrize("t", [[0.0, 0.0], [1.0, 0.5], [0.0, np.nan]])
def test_schedule_rejects_bad_times(t):
    with pytest.raises(ValueError):
        Schedule(t, [1.0, 2.0])


# -- a valid scenario ------------------------------------------------------------------------------------
def test_load_valid_scenario(tmp_path):
    path = write_tiny_hand(tmp_path)
    sc = Scenario.load(path)
    assert sc.name == "tiny"
    assert sc.path == path and sc.text == path.read_text()
    assert sc.robot.urdf == tmp_path / "tiny.urdf"
    assert [c.name for c in sc.contacts] == ["a", "b", "c"]
    assert sc.contacts[1].key == "contacts[1]" and sc.contacts[1].normal.kind == "point"
    assert float(sc.object.mass(0.0)) == 0.2
    np.testing.assert_allclose(sc.object.inertia(0.0), 1e-4 * np.eye(3))
    assert sc.object.pose.source == "constant"
    assert sc.torque_limits.default == "urdf"
    assert sc.torque_limits.joints[0].pattern == "a_.*" and sc.torque_limits.joints[0].upper == 1.5
    assert sc.solver.tol == 1e-8
    lines = BASE_YAML.splitlines()
    mu_line = lines.index("  - name: c") + 3  # 1-based line of its "mu:"
    assert lines[mu_line - 1] == "    mu: 0.6"
    assert sc.locations["contacts[2].mu"] == mu_line
    assert sc.line("contacts[2].normal.point") == mu_line + 1  # nearest recorded parent: the normal


def test_schedules_rpy_sfc_table_and_generator(tmp_path):
    (tmp_path / "tiny.urdf").write_text(tiny_hand_urdf())
    (tmp_path / "w.csv").write_text("t,fx,fy,fz,mx,my,mz\n0,0,0,1,0,0,0\n1,0,0,3,0,0,0\n")
    text = """\
name: x
robot: {urdf: tiny.urdf}
object:
  mass: {t: [0, 1], value: [1, 2]}
  com: {t: [0, 1], value: [[0, 0, 0], [0, 0, 0.1]]}
  inertia: [[1, 0, 0], [0, 2, 0], [0, 0, 3]]
  frame: palm
  pose: {position: [0, 0, 0.07], rpy: [0, 0, 1.5707963267948966]}
contacts:
  - {frame: a_tip, mu: 0.5, model: sfc, mu_t: 0.01, normal: {axis: -x}, offset: [0, 0, 0.001]}
  - {frame: b_tip, mu: 0.5, normal: {object: [0, 0, 2]}}
  - {frame: c_tip, mu: 0.5, normal: {axis: [1, 1, 0]}, hand: left}
wrench: {table: w.csv}
trajectory: {generator: constant, q: {".*_j1": 0.1, a_j1: 0.2}, duration: 0.5, dt: 0.1}
"""
    sc = Scenario.from_text(text, tmp_path / "x.yaml")
    assert float(sc.object.mass(0.5)) == pytest.approx(1.5)
    np.testing.assert_allclose(sc.object.com(2.0), [0, 0, 0.1])
    assert sc.object.pose.frame == "palm"
    np.testing.assert_allclose(sc.object.pose.rotation, [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-12)
    assert sc.contacts[0].model == "sfc" and sc.contacts[0].mu_t == 0.01
    np.testing.assert_allclose(sc.contacts[0].normal.vector, [-1, 0, 0])
    np.testing.assert_allclose(sc.contacts[1].normal.vector, [0, 0, 1])
    np.testing.assert_allclose(sc.contacts[2].normal.vector, [2**-0.5, 2**-0.5, 0])
    assert sc.contacts[0].name == "a_tip"
    np.testing.assert_allclose(sc.wrench.table_values[:, 2], [1, 3])
    assert sc.trajectory.generator == "constant" and sc.trajectory.q == ((".*_j1", 0.1), ("a_j1", 0.2))


# -- bad input: one-line ScenarioError naming the file, key path and YAML line ------------------------
#: (replace old, by new, expected key path, a substring of the expected line (None: no line), message part)
BAD_CASES = [
    ("contacts:\n", "contact:\n", "contact", "contact:", "did you mean 'contacts'"),
    (
        "    mu: 0.6\n    normal: {point: [0, 0, 0]}\n  - name: b",
        "    muu: 0.6\n    normal: {point: [0, 0, 0]}\n  - name: b",
        "contacts[0].muu",
        "muu:",
        "'mu'",
    ),
    (
        "  - name: b\n    frame: b_tip\n    mu: 0.6",
        "  - name: b\n    frame: b_tip\n    mu: lots",
        "contacts[1].mu",
        "mu: lots",
        "expected a number",
    ),
    (
        "  - name: b\n    frame: b_tip\n    mu: 0.6",
        "  - name: b\n    frame: b_tip\n    mu: 0",
        "contacts[1].mu",
        "mu: 0\n",
        "> 0",
    ),
    (
        "  - name: c\n    frame: c_tip\n    mu: 0.6",
        "  - name: c\n    frame: c_tip\n    mu: -0.2",
        "contacts[2].mu",
        "mu: -0.2",
        "> 0",
    ),
    ("  urdf: tiny.urdf", "  urdf: missing.urdf", "robot.urdf", "urdf: missing.urdf", "not found"),
    ("  file: traj.csv", "  file: nothing.csv", "trajectory.file", "file: nothing.csv", "not found"),
    ('    "a_.*": 1.5', '    "a_.*": [2.0, 1.0]', "torque_limits.joints['a_.*']", '"a_.*"', "not below the upper"),
    ("  mass: 0.2", "  mass: {t: [0, 1, 1], value: [1, 2, 3]}", "object.mass.t", "mass:", "strictly increasing"),
    ("  mass: 0.2", "  mass: -1", "object.mass", "mass: -1", "> 0"),
    (
        "  inertia: [1.0e-4, 1.0e-4, 1.0e-4, 0, 0, 0]",
        "  inertia: [[1, 2, 0], [0, 1, 0], [0, 0, 1]]",
        "object.inertia",
        "inertia:",
        "symmetric",
    ),
    (
        "  - name: a\n    frame: a_tip",
        "  - name: a\n    model: pcwff\n    frame: a_tip",
        "contacts[0].model",
        "model: pcwff",
        "'pcwf'",
    ),
    (
        "  - name: a\n    frame: a_tip",
        "  - name: a\n    hand: mid dle\n    frame: a_tip",
        "contacts[0].hand",
        "hand: mid dle",
        "expected letters, digits",
    ),
    ("  tol: 1.0e-8", "  toll: 1.0e-8", "solver.toll", "toll:", "'tol'"),
    ("  tol: 1.0e-8", "  tol: -1.0", "solver.tol", "tol: -1.0", "expected a finite number > 0"),
    ("  tol: 1.0e-8", '  tol: 1.0e-8\n  warm_start: "false"', "solver.warm_start", "warm_start:",
     "expected true or false, got 'false'"),
    ("  tol: 1.0e-8", "  tol: '???'", "solver.tol", "tol: '???'", "got '???'"),
    ("  tol: 1.0e-8", "  tol: [1, 2]", "solver.tol", "tol: [1, 2]", "got a list"),
    ("  tol: 1.0e-8", "  tol: .nan", "solver.tol", "tol: .nan", "got nan"),
    ("  tol: 1.0e-8", "  tol: .inf", "solver.tol", "tol: .inf", "got inf"),
    ("  tol: 1.0e-8", "  max_iter: 2.5", "solver.max_iter", "max_iter: 2.5", "expected an integer >= 1"),
    ("  tol: 1.0e-8", "  max_iter: null", "solver.max_iter", "max_iter: null", "got nothing"),
    ("  tol: 1.0e-8", "  method: newtonn", "solver.method", "method: newtonn", "expected one of"),
    ("  tol: 1.0e-8", "  sigma_tau: 1.5", "solver.sigma_tau", "sigma_tau: 1.5", "<= 1"),
    ("  tol: 1.0e-8", "  workers: 0", "solver.workers", "workers: 0", "expected an integer >= 1"),
    ("  tol: 1.0e-8", "  warm-start: true\n  warm_start: true", "solver.warm_start", "  warm_start:",
     "given twice"),
    ("  w_pf: 1.0", "  w_pf: -1.0", "weights.w_pf", "w_pf", "> 0"),
    ("name: tiny\n", "name: tiny\ndt: -0.1\n", "dt", "dt:", "> 0"),
    ("name: tiny\n", "name: tiny\nsteps: 2.5\n", "steps", "steps:", "integer"),
    ("name: tiny\n", "name: [tiny\n", "", "robot:", "invalid YAML"),  # detected on the next line
    (
        "  - name: b\n    frame: b_tip",
        "  - name: a\n    frame: b_tip",
        "contacts[1].name",
        "name: a\n    frame: b",
        "duplicate contact name",
    ),
    (
        "  - name: b\n    frame: b_tip",
        "  - name: b\n    hand: left\n    frame: b_tip",
        "contacts[2]",
        "- name: c",
        "the contacts of hand 'right' must be listed together",
    ),
    (
        "name: tiny\n",
        'name: tiny\nhand_joints: {left: ["a_.*"]}\n',
        "hand_joints.left",
        "left:",
        "no contact is on hand 'left'; the hands are right",
    ),
    (
        "    normal: {point: [0, 0, 0]}\n  - name: c",
        "    normal: {axis: w}\n  - name: c",
        "contacts[1].normal.axis",
        "axis: w",
        "is not one of",
    ),
    ("weights:\n", "robot2: {}\nweights:\n", "robot2", "robot2", "did you mean 'robot'"),
    (
        "  pose: {position: [0.0, 0.0, 0.67], rpy: [0, 0, 0]}\n",
        "  pose: {position: [0.0, 0.0, 0.67], rpy: [0, 0, 0]}\n  shape: {type: cone, radius: 0.01}\n",
        "object.shape.type", "shape:", "is not one of cylinder, sphere, box",
    ),
    (
        "  pose: {position: [0.0, 0.0, 0.67], rpy: [0, 0, 0]}\n",
        "  pose: {position: [0.0, 0.0, 0.67], rpy: [0, 0, 0]}\n  shape: {type: sphere, size: [1, 1, 1]}\n",
        "object.shape.size", "shape:", "unknown key 'size'",
    ),
    (
        "  pose: {position: [0.0, 0.0, 0.67], rpy: [0, 0, 0]}\n",
        "  pose: {position: [0.0, 0.0, 0.67], rpy: [0, 0, 0]}\n  shape: {type: cylinder, radius: -0.01, length: 0.1}\n",
        "object.shape.radius", "shape:", "must be > 0",
    ),
    ("name: tiny\n", "name: tiny\nname: again\n", "", "name: again", "duplicate key"),
]


def _line_of(text: str, marker: str | None) -> int | None:
    """1-based line where ``marker`` (possibly several lines) starts in ``text``."""
    if marker is None:
        return None
    return text.count("\n", 0, text.index(marker)) + 1


def _check_error(err: ScenarioError, path: Path, key: str, line: int | None, part: str) -> None:
    msg = str(err)
    assert "\n" not in msg
    assert err.file == str(path) and path.name in msg
    assert err.key == key, msg
    if line is not None:
        assert err.line == line, msg
        assert f"{path.name}:{line}:" in msg
    if key:
        assert f": {key}: " in msg
    assert part in msg, msg


def expect_one_line_error(
    tmp_path: Path, replacements, key: str, marker: str | None, part: str, load=Scenario.load
) -> None:
    """The tiny hand's scenario with ``replacements`` [(old, new), ...] made (each old text must be there):
    ``load(path)`` raises the one-line ScenarioError naming the file, ``key``, the line of ``marker``
    and containing ``part``."""
    text = BASE_YAML
    for old, new in replacements:
        assert old in text
        text = text.replace(old, new, 1)
    path = write_tiny_hand(tmp_path, text)
    with pytest.raises(ScenarioError) as info:
        load(path)
    _check_error(info.value, path, key, _line_of(text, marker), part)


@pytest.mark.parametrize(("old", "new", "key", "marker", "part"), BAD_CASES, ids=[c[2] or c[4] for c in BAD_CASES])
def test_bad_scenario_gives_one_line_error(tmp_path, old, new, key, marker, part):
    expect_one_line_error(tmp_path, [(old, new)], key, marker, part)


def test_object_shape(tmp_path):
    pose = "  pose: {position: [0.0, 0.0, 0.67], rpy: [0, 0, 0]}\n"
    for shape, params in [("{type: cylinder, radius: 0.03, length: 0.2}", {"radius": 0.03, "length": 0.2}),
                          ("{type: sphere, radius: 0.03}", {"radius": 0.03}),
                          ("{type: box, size: [0.1, 0.2, 0.3]}", {"size": (0.1, 0.2, 0.3)})]:
        path = write_tiny_hand(tmp_path, BASE_YAML.replace(pose, pose + f"  shape: {shape}\n"))
        sc = Scenario.load(path)
        assert sc.object.shape is not None and dict(sc.object.shape.parameters) == params
    assert Scenario.load(write_tiny_hand(tmp_path)).object.shape is None


def test_missing_scenario_file(tmp_path):
    with pytest.raises(ScenarioError, match="cannot read"):
        Scenario.load(tmp_path / "nope.yaml")


def test_missing_required_key(tmp_path):
    text = BASE_YAML.replace("trajectory:\n  file: traj.csv\n", "")
    path = write_tiny_hand(tmp_path, text)
    with pytest.raises(ScenarioError, match="missing required key 'trajectory'") as info:
        Scenario.load(path)
    assert info.value.line == 1


# -- trajectories -----------------------------------------------------------------------------------------
def test_csv_trajectory_by_joint_name_with_given_velocities(tmp_path):
    p = tmp_path / "t.csv"
    p.write_text("t,b,a,qd:a,qd:b\n0,1,2,0.1,0.2\n0.5,1,2,0.1,0.2\n1.0,1,2,0.1,0.2\n")
    traj = load_csv(p, ("a", "b"))
    np.testing.assert_allclose(traj.q, [[2, 1]] * 3)
    np.testing.assert_allclose(traj.qd, [[0.1, 0.2]] * 3)
    assert traj.qdd is None and not traj.has_object_pose
    full = traj.with_derivatives()
    np.testing.assert_allclose(full.qdd, 0.0, atol=1e-12)


def test_hdf5_trajectory_reorders_joints(tmp_path):
    import h5py

    p = tmp_path / "t.h5"
    t = np.linspace(0, 1, 5)
    with h5py.File(p, "w") as fh:
        fh["time"] = t
        fh["q"] = np.stack([t, 2 * t], axis=1)
        fh["joint_names"] = np.array([b"x", b"y"])
        fh["object_position"] = np.zeros((5, 3))
        fh["object_quaternion"] = np.tile([0, 0, 0, 2.0], (5, 1))
        fh["contact_frames"] = np.array([b"f"])
    traj = load_hdf5(p, ("y", "x"))
    np.testing.assert_allclose(traj.q[:, 0], 2 * t)
    np.testing.assert_allclose(traj.object_quaternion[:, 3], 1.0)


def test_spline_and_savgol_derivatives():
    t = np.linspace(0.0, 2.0, 201)
    q = np.sin(3 * t)[:, None]
    _, d1, d2 = differentiate(t, q, "spline")
    inner = slice(5, -5)
    np.testing.assert_allclose(d1[inner, 0], 3 * np.cos(3 * t[inner]), atol=1e-5)
    np.testing.assert_allclose(d2[inner, 0], -9 * np.sin(3 * t[inner]), atol=1e-3)
    _, d1, d2 = differentiate(t, q, "savgol", window=9, order=4)
    np.testing.assert_allclose(d1[inner, 0], 3 * np.cos(3 * t[inner]), atol=1e-4)
    np.testing.assert_allclose(d2[inner, 0], -9 * np.sin(3 * t[inner]), atol=1e-2)
    with pytest.raises(ValueError, match="uniformly"):
        differentiate(np.array([0.0, 0.1, 0.3]), np.zeros((3, 1)), "savgol")


TRAJ_CASES = [
    # (CSV text, key inside the trajectory file, its CSV line, message part)
    ("t,arm_j,a_j1,a_j2,b_j1,b_j2,c_j1,c_j2\n0,0,0,0,0,0,0,0\nnan,0,0,0,0,0,0,0\n", "t", 3, "finite"),
    (
        "t,arm_j,a_j1,a_j2,b_j1,b_j2,c_j1,c_j2\n0,0,0,0,0,0,0,0\n0.1,0,0,0,0,0,0,0\n0.1,0,0,0,0,0,0,0\n",
        "t",
        4,
        "strictly increasing",
    ),
    ("t,arm_j,a_j1,a_j2,b_j1,b_j2,c_j1\n0,0,0,0,0,0,0\n", "columns", 1, "c_j2"),
    ("t,arm_j,a_j1,a_j2,b_j1,b_j2,c_j1,c_j2,c_j3\n0,0,0,0,0,0,0,0,0\n", "c_j3", 1, "did you mean"),
    ("t,arm_j,a_j1,a_j2,b_j1,b_j2,c_j1,c_j2\n0,0,0,x,0,0,0,0\n", "a_j2", 2, "not a number"),
]


@pytest.mark.parametrize(("csv_text", "inner_key", "inner_line", "part"), TRAJ_CASES, ids=[c[3] for c in TRAJ_CASES])
def test_bad_trajectory_gives_one_line_error(tmp_path, csv_text, inner_key, inner_line, part):
    from gfocli.build.builder import ProblemBuilder

    path = write_tiny_hand(tmp_path)
    (tmp_path / "traj.csv").write_text(csv_text)
    with pytest.raises(ScenarioError) as info:
        ProblemBuilder(Scenario.load(path))
    _check_error(info.value, path, "trajectory.file", _line_of(BASE_YAML, "file: traj.csv"), part)
    assert re.search(rf"traj\.csv:{inner_line}: {re.escape(inner_key)}: ", str(info.value)), str(info.value)


# -- bad input is one line, never an internal error (the fuzzer's findings) --------------------------------
def test_binary_and_utf16_csv_are_scenario_errors(tmp_path):
    from gfocli.build.builder import ProblemBuilder

    path = write_tiny_hand(tmp_path)
    good = (tmp_path / "traj.csv").read_text()
    for data, part in ((bytes(range(256)) * 4, "not a UTF-8 text CSV file"),
                       (good.encode("utf-16"), "not a UTF-8 text CSV file"),
                       (b"t,a\n0,\x001\n", "not a number")):
        (tmp_path / "traj.csv").write_bytes(data)
        with pytest.raises(ScenarioError, match=part) as info:
            ProblemBuilder(Scenario.load(path))
        _check_error(info.value, path, "trajectory.file", _line_of(BASE_YAML, "file: traj.csv"), part)


@pytest.mark.parametrize("bad", ["strings", "group", "huge"])
def test_bad_hdf5_trajectory_datasets(tmp_path, bad):
    import h5py

    p = tmp_path / "t.h5"
    with h5py.File(p, "w") as fh:
        fh["time"] = np.array(["0", "1"], dtype=h5py.string_dtype()) if bad == "strings" else np.arange(2.0)
        if bad == "group":
            fh.create_group("q")
        else:
            fh["q"] = np.array([[0.0, 1e300], [0.0, 0.0]]) if bad == "huge" else np.zeros((2, 2))
        fh["joint_names"] = np.array([b"x", b"y"])
    part = {"strings": "time: expected numbers", "group": "q: expected a dataset, got a group",
            "huge": "q: value out of range at row 0"}[bad]
    with pytest.raises(ScenarioError, match=part):
        load_hdf5(p, ("x", "y"))


NUMBER_CASES = [
    ("  mass: 0.2", "  mass: 1.0e308", "object.mass", "mass: 1.0e308", "out of range: |value| must be <= 1e+12"),
    ("  com: [0.0, 0.0, 0.01]", "  com: [0.0, 0.0, 1.0e308]", "object.com", "com:", "out of range"),
    ("    mu: 0.6\n    normal: {point: [0, 0, 0]}\n  - name: b",
     "    mu: 1.0e308\n    normal: {point: [0, 0, 0]}\n  - name: b", "contacts[0].mu", "mu: 1.0e308", "out of range"),
    ('    "a_.*": 1.5', '    "a_.*": 1.0e308', "torque_limits.joints['a_.*']", '"a_.*"', ".inf for no limit"),
    ("weights:\n", "wrench: {gravity: [0, 0, -1.0e308]}\nweights:\n", "wrench.gravity", "gravity", "out of range"),
    ("  mass: 0.2", "  mass: 1" + "0" * 400, "object.mass", "mass: 1", "a 401-digit integer is out of range"),
    ("trajectory:\n  file: traj.csv\n", "trajectory:\n  generator: constant\n  duration: 1\n  dt: 1.0e-12\n",
     "trajectory.dt", "dt: 1.0e-12", "at most 2000000"),
]


@pytest.mark.parametrize(("old", "new", "key", "marker", "part"), NUMBER_CASES, ids=[c[2] for c in NUMBER_CASES])
def test_absurd_numbers_are_refused_at_load(tmp_path, old, new, key, marker, part):
    expect_one_line_error(tmp_path, [(old, new)], key, marker, part)


@pytest.mark.parametrize("overrides", [(), ("steps=1",)])
def test_deep_nesting_is_a_scenario_error(tmp_path, overrides):
    path = tmp_path / "deep.yaml"
    path.write_text("name: x\nrobot: " + "[" * 5000 + "]" * 5000 + "\n")
    with pytest.raises(ScenarioError, match="nested too deeply"):
        Scenario.load(path, overrides)


def test_csv_values_out_of_range(tmp_path):
    p = tmp_path / "t.csv"
    p.write_text("t,a\n0,1\n1,1e308\n")
    with pytest.raises(ScenarioError, match=r"t\.csv:3: a: 1e308 is out of range"):
        load_csv(p, ("a",))


def test_hands_are_any_names_in_order_of_first_appearance(tmp_path):
    text = BASE_YAML.replace("  - name: a\n    frame: a_tip", "  - name: a\n    hand: h2\n    frame: a_tip", 1)
    text = text.replace("  - name: b\n    frame: b_tip", "  - name: b\n    hand: h2\n    frame: b_tip", 1)
    text = text.replace("  - name: c\n    frame: c_tip", "  - name: c\n    hand: gripper.1\n    frame: c_tip", 1)
    text = text.replace("name: tiny\n", 'name: tiny\nhand_joints: {gripper.1: ["c_.*"]}\n', 1)
    sc = Scenario.load(write_tiny_hand(tmp_path, text))
    assert sc.hands == ("h2", "gripper.1")  # h2 first: it comes first, whatever its name
    assert [c.hand for c in sc.contacts] == ["h2", "h2", "gripper.1"]
    assert sc.hand_joints == {"gripper.1": ("c_.*",)}
    one = Scenario.load(write_tiny_hand(tmp_path))
    assert one.hands == ("right",)  # no hand named: one hand, "right"
