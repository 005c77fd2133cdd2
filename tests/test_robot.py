"""Robot models (gfocli.build.robot), the case-study URDF and the bottle-pouring trajectories."""

from __future__ import annotations

import importlib.util
import xml.etree.ElementTree as ET
from pathlib import Path

import h5py
import numpy as np
import pinocchio as pin
import pytest

from gfocli.build.robot import RobotModel
from gfocli.exceptions import RobotModelError

REPO = Path(__file__).resolve().parents[1]
DEXMART = REPO / "robots" / "dual_arm_dexmart" / "dual_arm_dexmart.urdf"
DATA = REPO / "scenarios" / "data"
FINGERS = ("thumb", "index", "middle", "ring", "little")
SIDES = ("right", "left")

CHAIN_URDF = """<?xml version="1.0"?>
<robot name="chain">
  <link name="base"/>
  <link name="a"><inertial><origin xyz="0.05 0 0"/><mass value="0.3"/>
    <inertia ixx="1e-4" ixy="0" ixz="0" iyy="2e-4" iyz="0" izz="3e-4"/></inertial></link>
  <link name="b"><inertial><origin xyz="0.04 0.01 0"/><mass value="0.2"/>
    <inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial></link>
  <link name="c"><inertial><origin xyz="0.03 0 0.01"/><mass value="0.1"/>
    <inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial></link>
  <link name="d"><inertial><origin xyz="0.02 0 0"/><mass value="0.05"/>
    <inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial></link>
  <link name="tip"/>
  <joint name="joint1" type="revolute"><parent link="base"/><child link="a"/>
    <origin xyz="0 0 0.1" rpy="0.3 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="3" velocity="1"/></joint>
  <joint name="joint2" type="continuous"><parent link="a"/><child link="b"/>
    <origin xyz="0.1 0 0"/><axis xyz="0 1 0"/></joint>
  <joint name="joint3" type="revolute"><parent link="b"/><child link="c"/>
    <origin xyz="0.08 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="0" velocity="1"/>
    <mimic joint="joint2" multiplier="0.7" offset="0.1"/></joint>
  <joint name="joint4" type="prismatic"><parent link="c"/><child link="d"/>
    <origin xyz="0.05 0 0" rpy="0 0.2 0"/><axis xyz="1 0 0"/>
    <limit lower="-0.1" upper="0.1" effort="20" velocity="1"/>
    <mimic joint="joint3" multiplier="-0.5" offset="0.02"/></joint>
  <joint name="tip_fixed" type="fixed"><parent link="d"/><child link="tip"/>
    <origin xyz="0.03 0.01 0.02" rpy="0.1 0.2 0.3"/></joint>
</robot>
"""


@pytest.fixture(scope="module")
def dexmart() -> RobotModel:
    return RobotModel.from_urdf(DEXMART)


@pytest.fixture(scope="module")
def chain(tmp_path_factory) -> RobotModel:
    path = tmp_path_factory.mktemp("chain") / "chain.urdf"
    path.write_text(CHAIN_URDF)
    return RobotModel.from_urdf(path)


def random_q(robot: RobotModel, rng: np.random.Generator) -> np.ndarray:
    lower, upper = robot.position_limits()
    lower = np.where(np.isfinite(lower), lower, -np.pi)
    upper = np.where(np.isfinite(upper), upper, np.pi)
    return lower + (upper - lower) * rng.uniform(0.1, 0.9, len(lower))


def check_jacobians_fd(robot: RobotModel, q: np.ndarray, frames, h: float = 1e-6) -> None:
    state = robot.compute(q)
    offset = np.array([0.01, -0.02, 0.015])
    for frame in frames:
        Jp, Jpo, Jw = state.point_jacobian(frame), state.point_jacobian(frame, offset), state.angular_jacobian(frame)
        assert Jp.shape == Jw.shape == (3, len(robot.joint_names))
        fd_p, fd_po, fd_w = np.zeros_like(Jp), np.zeros_like(Jp), np.zeros_like(Jp)
        for i in range(len(q)):
            dq = np.zeros(len(q))
            dq[i] = h
            Rp, pp = robot.compute(q + dq).placement(frame)
            Rm, pm = robot.compute(q - dq).placement(frame)
            fd_p[:, i] = (pp - pm) / (2 * h)
            fd_po[:, i] = (pp + Rp @ offset - pm - Rm @ offset) / (2 * h)
            fd_w[:, i] = pin.log3(Rp @ Rm.T) / (2 * h)
        np.testing.assert_allclose(Jp, fd_p, atol=1e-7)
        np.testing.assert_allclose(Jpo, fd_po, atol=1e-7)
        np.testing.assert_allclose(Jw, fd_w, atol=1e-7)


# ----------------------------------------------------------------------------------------- RobotModel
def test_chain_couplings_resolve_mimic_chains(chain):
    assert chain.all_joint_names == ("joint1", "joint2", "joint3", "joint4")
    assert chain.joint_names == ("joint1", "joint2")
    q = np.array([0.4, -0.9])
    q_all = chain.S @ q + chain.offset
    # joint3 = 0.7 joint2 + 0.1; joint4 = -0.5 joint3 + 0.02 = -0.35 joint2 - 0.03
    np.testing.assert_allclose(q_all, [0.4, -0.9, 0.7 * -0.9 + 0.1, -0.35 * -0.9 - 0.03])
    np.testing.assert_allclose(chain.full_configuration(q), q_all)
    # effort: 0 and absent count as no limit
    np.testing.assert_array_equal(chain.effort_limits(), [3.0, np.inf])


def test_chain_jacobians_match_finite_differences(chain):
    rng = np.random.default_rng(1)
    for _ in range(3):
        check_jacobians_fd(chain, random_q(chain, rng), ["tip", "c", "b"])


def test_chain_placement_matches_full_pinocchio_model(chain):
    model = pin.buildModelFromUrdf(str(chain.path))
    data = model.createData()
    q = np.array([0.3, 2.5])  # continuous joint beyond pi/2: (cos, sin) configuration
    q_all = chain.full_configuration(q)
    q_pin = np.empty(model.nq)
    for name, value in zip(chain.all_joint_names, q_all, strict=True):
        joint = model.joints[model.getJointId(name)]
        if joint.nq == 2:
            q_pin[joint.idx_q : joint.idx_q + 2] = np.cos(value), np.sin(value)
        else:
            q_pin[joint.idx_q] = value
    pin.framesForwardKinematics(model, data, q_pin)
    R, p = chain.compute(q).placement("tip")
    M = data.oMf[model.getFrameId("tip")]
    np.testing.assert_allclose(R, M.rotation, atol=1e-12)
    np.testing.assert_allclose(p, M.translation, atol=1e-12)


def test_gravity_torque_is_minus_gradient_of_potential_energy(chain):
    """tau(q, 0, 0) = dV/dq over the independent joints: checks S^T and the coupling offsets physically."""
    model, data = chain.model, chain.model.createData()

    def potential(q):
        return pin.computePotentialEnergy(model, data, chain._pin_q(chain.full_configuration(q)))

    q = np.array([0.7, -1.1])
    tau = chain.compute(q).tau
    h = 1e-6
    grad = [(potential(q + h * e) - potential(q - h * e)) / (2 * h) for e in np.eye(2)]
    np.testing.assert_allclose(tau, grad, atol=1e-7)


def test_tau_is_coupling_transpose_of_full_rnea(dexmart):
    rng = np.random.default_rng(2)
    model = pin.buildModelFromUrdf(str(DEXMART))  # an independent full model, joints matched by name
    data = model.createData()
    q, qd, qdd = random_q(dexmart, rng), rng.normal(size=47), rng.normal(size=47)
    S, offset = coupling_from_urdf(DEXMART, dexmart.joint_names, [model.names[j] for j in range(1, model.njoints)])
    tau_all = pin.rnea(model, data, S @ q + offset, S @ qd, S @ qdd)
    np.testing.assert_allclose(dexmart.compute(q, qd, qdd).tau, S.T @ tau_all, atol=1e-10)
    # the independent-joint view of the Jacobian: J_ind = J_all S
    pin.computeJointJacobians(model, data, S @ q + offset)
    pin.updateFramePlacements(model, data)
    fid = model.getFrameId("right_index_tip")
    J_all = pin.getFrameJacobian(model, data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    np.testing.assert_allclose(dexmart.compute(q).point_jacobian("right_index_tip"), J_all[:3] @ S, atol=1e-12)


def coupling_from_urdf(path, independent, all_names):
    """S and offset from the URDF's <mimic> tags, built here independently of gfocli.build.robot."""
    root = ET.parse(path).getroot()
    mimic = {}
    for joint in root.findall("joint"):
        m = joint.find("mimic")
        if m is not None:
            mimic[joint.get("name")] = (m.get("joint"), float(m.get("multiplier")), float(m.get("offset")))
    S, offset = np.zeros((len(all_names), len(independent))), np.zeros(len(all_names))
    for i, name in enumerate(all_names):
        master, k, o = mimic.get(name, (name, 1.0, 0.0))
        S[i, independent.index(master)] = k
        offset[i] = o
    return S, offset


def test_dexmart_jacobians_match_finite_differences(dexmart):
    rng = np.random.default_rng(3)
    q = random_q(dexmart, rng)
    check_jacobians_fd(dexmart, q, ["right_index_tip", "left_thumb_tip", "right_little_tip", "left_hand"])


def test_couplings_argument_adds_to_mimic_tags(tmp_path):
    urdf = tmp_path / "chain.urdf"
    urdf.write_text(CHAIN_URDF)
    robot = RobotModel.from_urdf(urdf, couplings={"joint1": ("joint2", -2.0, 0.5)})
    assert robot.joint_names == ("joint2",)
    np.testing.assert_allclose(robot.full_configuration(np.array([0.2])), [0.1, 0.2, 0.24, -0.1])
    with pytest.raises(RobotModelError, match="joint9"):
        RobotModel.from_urdf(urdf, couplings={"joint9": ("joint2", 1.0, 0.0)})


def test_mimic_of_missing_joint_names_file_joint_and_suggestion(tmp_path):
    bad = CHAIN_URDF.replace('<mimic joint="joint2"', '<mimic joint="jiont2"')
    path = tmp_path / "bad_mimic.urdf"
    path.write_text(bad)
    with pytest.raises(RobotModelError) as info:
        RobotModel.from_urdf(path)
    message = str(info.value)
    assert "\n" not in message
    assert "bad_mimic.urdf" in message and "'joint3'" in message and "'jiont2'" in message
    assert "did you mean 'joint2'" in message


def test_every_broken_mimic_tag_is_listed_at_once(tmp_path):
    bad = CHAIN_URDF.replace('<mimic joint="joint2"', '<mimic joint="jiont2"').replace(
        '<mimic joint="joint3"', '<mimic joint="tip_fixed"'
    )
    path = tmp_path / "two_bad.urdf"
    path.write_text(bad)
    with pytest.raises(RobotModelError) as info:
        RobotModel.from_urdf(path)
    message = str(info.value)
    assert "\n" not in message and "2 <mimic> tags name joints that are not movable joints" in message
    assert "'joint3' -> 'jiont2' (no such joint; did you mean 'joint2'?)" in message
    assert "'joint4' -> 'tip_fixed' (a fixed joint" in message
    assert "robot.couplings" in message


def test_couplings_replace_or_drop_broken_mimic_tags(tmp_path):
    path = tmp_path / "bad.urdf"
    path.write_text(CHAIN_URDF.replace('<mimic joint="joint2"', '<mimic joint="jiont2"'))
    # replaced: the intended coupling, joint3 = 0.7 joint2 + 0.1, and joint4's good tag on top of it
    fixed = RobotModel.from_urdf(path, couplings={"joint3": ("joint2", 0.7, 0.1)})
    good = RobotModel.from_urdf(_write(tmp_path / "good.urdf", CHAIN_URDF))
    assert fixed.joint_names == good.joint_names == ("joint1", "joint2")
    np.testing.assert_allclose(fixed.S, good.S)
    np.testing.assert_allclose(fixed.offset, good.offset)
    # dropped: joint3 becomes independent, joint4 still follows it
    dropped = RobotModel.from_urdf(path, couplings={"joint3": None})
    assert dropped.joint_names == ("joint1", "joint2", "joint3")
    np.testing.assert_allclose(dropped.full_configuration(np.array([0.1, 0.2, 0.4])), [0.1, 0.2, 0.4, -0.18])


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


ALEX_COUPLINGS = {
    f"{side}_{finger}_q2": (f"{side}_{finger}_q1", 1.05851325, 0.72349796)
    for side in ("Left", "Right") for finger in ("index", "middle", "ring", "pinky")
}


def test_alex_psyonic_hands_needs_and_takes_couplings():
    with pytest.raises(RobotModelError) as info:
        RobotModel.from_example_robot_data("alex_psyonic_hands")
    message = str(info.value)
    assert "8 <mimic> tags" in message
    assert "'Right_pinky_q2' -> 'pinky_q1' (no such joint; did you mean 'Right_pinky_q1'?)" in message
    robot = RobotModel.from_example_robot_data("alex_psyonic_hands", couplings=ALEX_COUPLINGS)
    assert len(robot.all_joint_names) - len(robot.joint_names) == 8
    i = robot.all_joint_names.index("Right_index_q2")
    q = robot.neutral()
    q[robot.joint_index("Right_index_q1")] = 0.5
    assert robot.full_configuration(q)[i] == pytest.approx(1.05851325 * 0.5 + 0.72349796)


def test_example_robot_data_suggests_the_names_containing_the_word():
    with pytest.raises(RobotModelError) as info:
        RobotModel.from_example_robot_data("g1")
    assert "did you mean 'g1_29dof_rev_1_0', 'g1_29dof_with_hand_rev_1_0'" in str(info.value)
    assert "'go1'" not in str(info.value)


def test_unknown_frame_names_the_frame_and_close_names(dexmart):
    state = dexmart.compute(dexmart.neutral())
    with pytest.raises(RobotModelError, match=r"no frame 'right_index_tipp'.*right_index_tip"):
        state.placement("right_index_tipp")
    assert not dexmart.has_frame("right_index_tipp")
    assert dexmart.has_frame("right_index_tip")


def test_loading_errors_are_robot_model_errors(tmp_path, dexmart):
    with pytest.raises(RobotModelError, match="cannot read"):
        RobotModel.from_urdf(tmp_path / "missing.urdf")
    (tmp_path / "broken.urdf").write_text("<robot name='x'><link name='a'>")
    with pytest.raises(RobotModelError, match="broken.urdf"):
        RobotModel.from_urdf(tmp_path / "broken.urdf")
    with pytest.raises(RobotModelError, match=r"expected \(47,\)"):
        dexmart.compute(np.zeros(3))
    with pytest.raises(RobotModelError, match="coupled"):
        dexmart.joint_index("right_index_j4")


def test_example_robot_data_by_name():
    robot = RobotModel.from_example_robot_data("allegro_right_hand")
    assert len(robot.joint_names) == 16
    state = robot.compute(robot.neutral())
    assert state.point_jacobian(robot.frame_names()[-1]).shape == (3, 16)
    with pytest.raises(RobotModelError, match="allegro_right_hand"):
        RobotModel.from_example_robot_data("allegro_rigth_hand")
    # package:// URIs resolve against the URDF's own folder and its parents (meshes are not loaded)
    uri = "package://example-robot-data/robots/allegro_hand_description/meshes/base_link.STL"
    assert robot.resolve_uri(uri).is_file()
    with pytest.raises(RobotModelError, match="cannot resolve"):
        robot.resolve_uri("package://no_such_package/mesh.stl")


def test_missing_example_robot_data_names_the_extra(monkeypatch):
    """example-robot-data is the extra gfocli[robots]: without it, the error says what to install."""
    import importlib.metadata
    import sys

    import yaml

    from gfocli.build.robot import example_robot_data_dir

    def not_installed(name):
        raise importlib.metadata.PackageNotFoundError(name)

    monkeypatch.delenv("EXAMPLE_ROBOT_DATA_MODEL_DIR", raising=False)
    monkeypatch.setitem(sys.modules, "example_robot_data", None)
    monkeypatch.setitem(sys.modules, "example_robot_data.path", None)
    monkeypatch.setattr(importlib.metadata, "distribution", not_installed)
    with pytest.raises(RobotModelError, match=r"pip install 'gfocli\[robots\]'"):
        example_robot_data_dir()
    # the README's first command runs without the extra: its scenarios bring their own URDF
    for name in ("bottle-pouring-n10.yaml", "bottle-pouring-n6.yaml"):
        robot = yaml.safe_load((REPO / "scenarios" / name).read_text())["robot"]
        assert "urdf" in robot and "example_robot_data" not in robot


# ----------------------------------------------------------------------------------------- the case-study robot
def test_dexmart_has_30_independent_of_40_hand_joints(dexmart):
    def hand(names):
        return [n for n in names if n.split("_")[1] in FINGERS]

    assert len(hand(dexmart.all_joint_names)) == 40
    assert len(hand(dexmart.joint_names)) == 30
    for side in SIDES:
        assert len([n for n in hand(dexmart.joint_names) if n.startswith(side)]) == 15
        for f in FINGERS:
            assert dexmart.has_frame(f"{side}_{f}_tip")
            i = dexmart.all_joint_names.index(f"{side}_{f}_j4")
            j = dexmart.joint_index(f"{side}_{f}_j3")
            assert dexmart.S[i, j] == pytest.approx(0.8)
    assert len(dexmart.joint_names) == 3 + 14 + 30
    effort = dexmart.effort_limits()
    for name, limit in zip(dexmart.joint_names, effort, strict=True):
        if "_thumb_" in name:
            assert limit == 0.5
        elif name.split("_")[1] in FINGERS:
            assert limit == 0.075


def test_dexmart_finger_gravity_torques_are_small_but_real(dexmart):
    q = dexmart.neutral()
    q[dexmart.joint_index("right_arm_j2")] = -np.pi / 2  # arm out sideways: fingers carry their weight
    tau = dexmart.compute(q).tau
    fingers = [dexmart.joint_index(f"right_{f}_j2") for f in FINGERS[1:]]
    assert np.all(np.abs(tau[fingers]) > 1e-3)
    assert np.all(np.abs(tau[fingers]) < 0.2 * 0.075)


def test_dexmart_urdf_is_up_to_date():
    spec = importlib.util.spec_from_file_location("generate_urdf", DEXMART.parent / "generate_urdf.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.build() == DEXMART.read_text()


# ----------------------------------------------------------------------------------------- trajectories
@pytest.mark.parametrize("case, n", [("n10", 10), ("n6", 6)])
def test_bottle_pouring_trajectory_keeps_fingertips_on_contact_points(dexmart, case, n):
    path = DATA / f"bottle-pouring-{case}.h5"
    assert path.stat().st_size < 8e6
    with h5py.File(path, "r") as h:
        t, q = h["time"][:], h["q"][:]
        names = tuple(s.decode() if isinstance(s, bytes) else s for s in h["joint_names"][:])
        pos, quat = h["object_position"][:], h["object_quaternion"][:]
        frames = [s.decode() if isinstance(s, bytes) else s for s in h["contact_frames"][:]]
        points, normals = h["contact_points_object"][:], h["contact_normals_object"][:]
    assert t.shape == (10001,) and t[0] == 0.0 and t[-1] == pytest.approx(10.0)
    assert q.shape == (10001, 47) and names == dexmart.joint_names
    assert pos.shape == (10001, 3) and quat.shape == (10001, 4)
    assert points.shape == normals.shape == (n, 3) and len(frames) == n
    assert frames[0] == "right_thumb_tip" and frames[n // 2] == "left_thumb_tip"
    np.testing.assert_allclose(np.linalg.norm(quat, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.hypot(points[:, 0], points[:, 1]), 0.0375, atol=1e-9)
    np.testing.assert_allclose(normals, -points * [1, 1, 0] / 0.0375, atol=1e-9)
    lower, upper = dexmart.position_limits()
    assert np.all(q > lower) and np.all(q < upper)

    # the bottle turns 135 deg and back
    angle = 2 * np.degrees(np.arccos(np.clip(quat[:, 3], -1, 1)))
    assert angle.max() == pytest.approx(135.0, abs=1e-6) and angle[0] == angle[-1] == pytest.approx(0.0)

    for k in range(0, len(t), 100):
        state = dexmart.compute(q[k])
        x, y, z, w = quat[k]
        R_O = pin.Quaternion(w, x, y, z).toRotationMatrix()
        for frame, c, normal in zip(frames, points, normals, strict=True):
            R_tip, p_tip = state.placement(frame)
            assert np.linalg.norm(p_tip - (pos[k] + R_O @ c)) < 1e-4
            # fingertip frame convention: +z is the pad normal, into the object (the palms drift a little
            # relative to the bottle during the motion, so the pads tilt by a few degrees)
            assert R_tip[:, 2] @ (R_O @ normal) > np.cos(np.radians(10.0))
