"""Generate the three-hand cell of ``scenarios/tri-allegro-ball.yaml``: three Allegro right hands of
example-robot-data on one fixed base, 120 degrees apart around a ball, and the trajectory that turns it.

Writes
- ``robots/tri_allegro/tri_allegro.urdf``: a fixed ``base_link`` and three copies of
  ``allegro_right_hand.urdf`` (example-robot-data), every link and joint name prefixed with the hand's
  name (``h1_``, ``h2_``, ``h3_``), each palm fixed to the base by a joint ``<hand>_mount``. Mesh URIs are
  kept as they are (``package://example-robot-data/robots/allegro_hand_description/meshes/...``): they
  resolve against the installed example-robot-data.
- ``scenarios/data/tri-allegro-ball.csv``: the joint trajectory (all 48 joints) and the ball's pose.

The grasp: a ball of radius ``BALL_RADIUS`` with its centre ``BALL_CENTRE`` above the base; each hand
touches it with the tips of its index and middle fingers (``link_3.0_tip``, ``link_7.0_tip``), the
contact points on the ball's equator. Each palm stands upright beside the ball and faces it, fingers
up; the nominal finger configuration ``Q_NOMINAL`` (curled, the fingertips pointing at the ball, the
two fingers drawn together) fixes where the ball sits, in front of the two fingertips at their height;
hands h2 and h3 are hand h1 turned by 120 and 240 degrees about the vertical through the ball's centre.
The ring finger is straight and the thumb folded behind the palm.

The trajectory: the ball turns from ``TURN[0]`` to ``TURN[1]`` about the vertical through its centre (a
minimum-jerk profile between holds of ``HOLD`` seconds; 15 degrees either way is about what the index
and middle abduction ranges allow), the contact points fixed on the ball; every hand's index and middle
joints follow by inverse kinematics (least squares inside the joint limits, warm-started step to step;
the fingertip frames land on the contact points to < 1e-9 m). By symmetry the three hands have the same
joint trajectory; the ball's off-centre mass (scenario) is what makes their loads differ.

Run from the repository root with gfocli importable: ``python robots/tri_allegro/generate_tri_allegro.py``.
"""

from __future__ import annotations

import copy
import csv
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from gfocli.build.robot import RobotModel, example_robot_data_dir

HERE = Path(__file__).resolve().parent
URDF_OUT = HERE / "tri_allegro.urdf"
CSV_OUT = HERE.parent.parent / "scenarios" / "data" / "tri-allegro-ball.csv"

HANDS = ("h1", "h2", "h3")
BALL_RADIUS = 0.05  # [m]
BALL_CENTRE = np.array([0.0, 0.0, 0.2])  # [m] in the base frame
TURN = np.radians((-15.0, 15.0))  # [rad] about the vertical, from and to (0: the nominal configuration)
DURATION = 2.0  # [s] of the turn
HOLD = 0.25  # [s] before and after
DT = 0.02  # [s]
TIPS = ("link_3.0_tip", "link_7.0_tip")  # index, middle
#: the fingers that move: index joint_0-3, middle joint_4-7
MOVING = tuple(f"joint_{i}.0" for i in range(8))
#: nominal configuration [rad]: index/middle abduction (drawn together) and flexion (curled so that the
#: fingertips point at the ball and keep reach for the turn); thumb folded
Q_NOMINAL = {
    "joint_0.0": -0.05, "joint_1.0": 0.5, "joint_2.0": 0.5, "joint_3.0": 0.5,
    "joint_4.0": 0.05, "joint_5.0": 0.5, "joint_6.0": 0.5, "joint_7.0": 0.5,
    "joint_12.0": 0.26, "joint_13.0": -0.1, "joint_14.0": 1.6, "joint_15.0": 1.7,
}


def source_urdf() -> Path:
    return example_robot_data_dir() / "allegro_hand_description" / "urdf" / "allegro_right_hand.urdf"


def nominal(robot: RobotModel) -> np.ndarray:
    q = robot.neutral()
    for name, v in Q_NOMINAL.items():
        q[robot.joint_index(name)] = v
    return q


def palm_placement(robot: RobotModel, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(R0, c, u): the rotation base <- palm of hand h1, the ball's centre in the palm frame, and the unit
    directions (2, 3) from the centre to the two fingertips (palm frame) at the nominal configuration.

    The palm stands upright on the +x side of the ball, facing it (palm x -> base -x, palm z -> base z):
    the fingers rise and curl towards the ball, which sits in front of the two fingertips at their height,
    the contact points on its equator."""
    state = robot.compute(q)
    P = np.array([state.placement(f)[1] for f in TIPS])
    half_gap = 0.5 * np.linalg.norm(P[0] - P[1])
    c = P.mean(axis=0) + np.array([np.sqrt(BALL_RADIUS**2 - half_gap**2), 0.0, 0.0])
    u = (P - c) / np.linalg.norm(P - c, axis=1)[:, None]
    R0 = np.diag([-1.0, -1.0, 1.0])
    return R0, c, u


def hand_pose(R0: np.ndarray, c: np.ndarray, i: int) -> tuple[np.ndarray, np.ndarray]:
    """Placement (R, p) base <- palm of hand i: x -> B + Rz_i R0 (x - c)."""
    Rz = Rotation.from_euler("z", 2 * np.pi * i / len(HANDS)).as_matrix()
    R = Rz @ R0
    return R, BALL_CENTRE - R @ c


def prefixed_urdf(src: Path, poses: list[tuple[np.ndarray, np.ndarray]]) -> ET.ElementTree:
    hand = ET.parse(src).getroot()
    robot = ET.Element("robot", {"name": "tri_allegro"})
    robot.append(ET.Comment(
        " generated by robots/tri_allegro/generate_tri_allegro.py from example-robot-data's "
        "allegro_right_hand.urdf (BSD-3-Clause); do not edit "
    ))
    base = ET.SubElement(robot, "link", {"name": "base_link"})
    inertial = ET.SubElement(base, "inertial")
    ET.SubElement(inertial, "mass", {"value": "1.0"})
    ET.SubElement(inertial, "inertia", {k: ("1e-3" if k in ("ixx", "iyy", "izz") else "0")
                                        for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")})
    root_links = {e.get("name") for e in hand.findall("link")} - {e.find("child").get("link")
                                                                 for e in hand.findall("joint")}
    (palm,) = root_links
    for name, (R, p) in zip(HANDS, poses, strict=True):
        pre = f"{name}_"
        mount = ET.SubElement(robot, "joint", {"name": f"{pre}mount", "type": "fixed"})
        ET.SubElement(mount, "parent", {"link": "base_link"})
        ET.SubElement(mount, "child", {"link": pre + palm})
        rpy = Rotation.from_matrix(R).as_euler("xyz")  # URDF rpy: fixed axes x, y, z
        ET.SubElement(mount, "origin", {"xyz": " ".join(f"{v:.9f}" for v in p),
                                        "rpy": " ".join(f"{v:.9f}" for v in rpy)})
        for element in hand:
            if element.tag not in ("link", "joint"):
                continue
            e = copy.deepcopy(element)
            e.set("name", pre + e.get("name", ""))
            for tag in ("parent", "child"):
                ref = e.find(tag)
                if ref is not None:
                    ref.set("link", pre + ref.get("link", ""))
            mimic = e.find("mimic")
            if mimic is not None:
                mimic.set("joint", pre + mimic.get("joint", ""))
            robot.append(e)
    ET.indent(robot, space="  ")
    return ET.ElementTree(robot)


def turn_angles(times: np.ndarray) -> np.ndarray:
    s = np.clip((times - HOLD) / DURATION, 0.0, 1.0)
    return TURN[0] + (TURN[1] - TURN[0]) * (10 * s**3 - 15 * s**4 + 6 * s**5)


def solve_ik(robot: RobotModel, q0: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Index and middle joints putting the fingertip frames on ``targets`` (2, 3), palm frame."""
    idx = [robot.joint_index(n) for n in MOVING]
    lower, upper = robot.position_limits()

    def residuals(x: np.ndarray) -> np.ndarray:
        q = q0.copy()
        q[idx] = x
        state = robot.compute(q)
        err = np.concatenate([state.placement(f)[1] - t for f, t in zip(TIPS, targets, strict=True)])
        return np.concatenate([err, 1e-4 * (x - q0[idx])])

    sol = least_squares(residuals, q0[idx], bounds=(lower[idx], upper[idx]), xtol=1e-15, ftol=1e-15, gtol=1e-15)
    # the small pull towards the previous step picks one of the redundant solutions; then exactly on target
    exact = least_squares(lambda x: residuals(x)[:6], sol.x, bounds=(lower[idx], upper[idx]),
                          xtol=1e-15, ftol=1e-15, gtol=1e-15)
    q = q0.copy()
    q[idx] = exact.x
    return q


def main() -> None:
    hand = RobotModel.from_example_robot_data("allegro_right_hand")
    q = nominal(hand)
    R0, c, u = palm_placement(hand, q)
    q = solve_ik(hand, q, c + BALL_RADIUS * u)  # exactly on the ball at the nominal turn (0)
    poses = [hand_pose(R0, c, i) for i in range(len(HANDS))]
    prefixed_urdf(source_urdf(), poses).write(URDF_OUT, encoding="utf-8", xml_declaration=True)
    print(f"wrote {URDF_OUT} ({URDF_OUT.stat().st_size / 1024:.0f} kB)")

    times = np.round(DT * np.arange(int(round((DURATION + 2 * HOLD) / DT)) + 1), 9)
    axis = R0.T @ np.array([0.0, 0.0, 1.0])  # the vertical in palm coordinates
    rows = []
    worst = 0.0
    for t, angle in zip(times, turn_angles(times), strict=True):
        turn = Rotation.from_rotvec(angle * axis).as_matrix()
        targets = c + BALL_RADIUS * (turn @ u.T).T
        q = solve_ik(hand, q, targets)
        state = hand.compute(q)
        worst = max(worst, max(np.linalg.norm(state.placement(f)[1] - x) for f, x in zip(TIPS, targets, strict=True)))
        rows.append((t, q.copy(), Rotation.from_euler("z", angle).as_quat()))
    lower, upper = hand.position_limits()
    idx = [hand.joint_index(n) for n in MOVING]
    margin = min(float(np.min(np.minimum(q[idx] - lower[idx], upper[idx] - q[idx]))) for _, q, _ in rows)
    print(f"fingertips on the contact points to {worst:.1e} m; smallest joint-limit margin {margin:.3f} rad")
    if worst > 1e-9:
        raise SystemExit("inverse kinematics did not reach the contact points")

    cell = RobotModel.from_urdf(URDF_OUT)
    names = cell.joint_names
    with open(CSV_OUT, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t", *names, "object_x", "object_y", "object_z", "object_qx", "object_qy", "object_qz",
                    "object_qw"])
        for t, qh, quat in rows:
            by_name = {f"{h}_{n}": qh[k] for h in HANDS for k, n in enumerate(hand.joint_names)}
            w.writerow([f"{t:.4f}", *(f"{by_name[n]:.10f}" for n in names), *(f"{v:.6f}" for v in BALL_CENTRE),
                        *(f"{v:.12f}" for v in quat)])
    # the cell's fingertips are where the single hand's are, placed
    state = cell.compute(np.array([{f"{h}_{n}": rows[0][1][k] for h in HANDS
                                    for k, n in enumerate(hand.joint_names)}[n] for n in names]))
    for h in HANDS:
        for f in TIPS:
            d = np.linalg.norm(state.placement(f"{h}_{f}")[1] - BALL_CENTRE)
            assert abs(d - BALL_RADIUS) < 1e-9, (h, f, d)
    print(f"wrote {CSV_OUT} ({len(rows)} rows, {CSV_OUT.stat().st_size / 1024:.0f} kB)")


if __name__ == "__main__":
    main()
