"""Write scenarios/data/dual-panda-box.csv: two Pandas lift a box (the trajectory of
scenarios/dual-panda-box.yaml).

The robots are composed from the scenario's own ``robots:`` block. Each gripper holds one end of the box
from above (the hand's z down, its fingers closing along the world y, opened to the box's half width);
the box's centre rises by LIFT with a minimum-jerk profile between T_START and T_END, and at every
sample each arm's seven joints follow by inverse kinematics (least squares on the position and
orientation of its ``panda_hand_tcp`` frame, warm-started from the previous sample), so that the pads
stay where they touch the box.

Run from the repository root with gfocli importable: ``PYTHONPATH=. python scenarios/make_dual_panda_box.py``.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pinocchio as pin
from scipy.optimize import least_squares

from gfocli.build.compose import load_robot_spec
from gfocli.exceptions import ScenarioError
from gfocli.scenario.robots import robot_block
from gfocli.scenario.yamltree import Cursor, parse

HERE = Path(__file__).resolve().parent
SCENARIO = HERE / "dual-panda-box.yaml"
OUT = HERE / "data" / "dual-panda-box.csv"
CENTRE = np.array([0.0, 0.0, 0.30])  # [m] the box's centre at the start
LIFT = 0.15  # [m]
GRASP_X = 0.15  # [m] the pads' centres, from the box's centre along x
GRASP_Z = 0.02  # [m] ... and above it
HALF_WIDTH = 0.03  # [m] half the box's width: each finger's opening
DURATION, T_START, T_END, DT = 2.0, 0.25, 1.75, 0.02  # [s]
ARM = [f"panda_joint{i}" for i in range(1, 8)]
REST = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 1.9, 0.785])  # [rad] a posture the IK is pulled towards


def min_jerk(t: np.ndarray) -> np.ndarray:
    s = np.clip((t - T_START) / (T_END - T_START), 0.0, 1.0)
    return s**3 * (10 - 15 * s + 6 * s**2)


def main() -> None:
    spec = robot_block(Cursor(str(SCENARIO), "", parse(SCENARIO.read_text(), str(SCENARIO)), 1, {}), HERE)
    robot = load_robot_spec(spec, lambda key, msg: ScenarioError(str(SCENARIO), key, msg), SCENARIO)
    times = DT * np.arange(int(round(DURATION / DT)) + 1)
    centres = CENTRE + np.outer(LIFT * min_jerk(times), [0.0, 0.0, 1.0])
    sides = {"left_": -1.0, "right_": 1.0}  # the end of the box each robot holds
    q = robot.neutral()
    for prefix in sides:
        q[[robot.joint_index(prefix + j) for j in ARM]] = REST
        q[robot.joint_index(prefix + "panda_finger_joint1")] = HALF_WIDTH
    rows = []
    for t, c in zip(times, centres, strict=True):
        for prefix, side in sides.items():
            cols = [robot.joint_index(prefix + j) for j in ARM]
            target = c + np.array([side * GRASP_X, 0.0, GRASP_Z])
            # the hand's z down, its x along the world +x for the left robot, -x for the right one
            R_target = np.diag([-side, side, -1.0])
            fid = prefix + "panda_hand_tcp"

            def residuals(x: np.ndarray, cols=cols, target=target, R_target=R_target, fid=fid) -> np.ndarray:
                qq = q.copy()
                qq[cols] = x
                R, p = robot.compute(qq).placement(fid)
                return np.concatenate([p - target, 0.3 * pin.log3(R_target.T @ R), 1e-4 * (x - REST)])

            lower, upper = robot.position_limits()
            sol = least_squares(residuals, q[cols], bounds=(lower[cols], upper[cols]), xtol=1e-14, ftol=1e-14,
                                gtol=1e-14)
            q[cols] = sol.x
            err = np.linalg.norm(residuals(sol.x)[:6])
            if err > 1e-6:
                raise SystemExit(f"{prefix}: inverse kinematics missed by {err:.2e} at t = {t:.2f} s")
        rows.append((t, q.copy(), c))
    OUT.parent.mkdir(parents=True, exist_ok=True)
    with open(OUT, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t", *robot.joint_names, "object_x", "object_y", "object_z",
                    "object_qx", "object_qy", "object_qz", "object_qw"])
        for t, qt, c in rows:
            w.writerow([f"{t:.4f}", *(f"{v:.12f}" for v in qt), *(f"{v:.12f}" for v in c), "0", "0", "0", "1"])
    print(f"wrote {OUT} ({len(rows)} rows)")


if __name__ == "__main__":
    main()
