"""Write scenarios/data/allegro-pinch.csv: the Allegro right hand holding a small ball with its thumb,
index and middle fingertips (the trajectory of scenarios/allegro-pinch.yaml).

The finger configuration is found by least squares: the three fingertip frames' origins lie on a sphere
of radius RADIUS around a free centre, the thumb opposite the two fingers, inside the joint limits.
The ring finger is held at zero. The pose is held for DURATION seconds, sampled every DT; the ball's
centre (the object frame origin, identity orientation) goes into the object pose columns.

Run from the repository root with gfocli importable: ``PYTHONPATH=. python scenarios/make_allegro_pinch.py``.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from gfocli.build.robot import RobotModel

RADIUS = 0.03  # [m] distance of the fingertip frames from the ball's centre
DURATION = 1.0  # [s]
DT = 0.02  # [s]
TIPS = {"index": "link_3.0_tip", "middle": "link_7.0_tip", "thumb": "link_15.0_tip"}
OUT = Path(__file__).resolve().parent / "data" / "allegro-pinch.csv"


def solve(robot: RobotModel) -> tuple[np.ndarray, np.ndarray]:
    lower, upper = robot.position_limits()
    free = [robot.joint_index(f"joint_{i}.0") for i in (0, 1, 2, 3, 4, 5, 6, 7, 12, 13, 14, 15)]
    q_mid = robot.neutral()

    def unpack(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q = q_mid.copy()
        q[free] = x[:-3]
        return q, x[-3:]

    def residuals(x: np.ndarray) -> np.ndarray:
        q, centre = unpack(x)
        state = robot.compute(q)
        p = {k: state.placement(f)[1] for k, f in TIPS.items()}
        res = [100.0 * (np.linalg.norm(p[k] - centre) - RADIUS) for k in TIPS]  # on the ball: a hard target
        # the thumb opposite the two fingers, the fingers a little apart
        res.extend(2.0 * ((p["thumb"] - centre) + 0.5 * (p["index"] + p["middle"]) - centre))
        res.append(2.0 * (np.linalg.norm(p["index"] - p["middle"]) - 0.035))
        res.extend(0.01 * (x[:-3] - 0.5 * (lower[free] + upper[free])))
        return np.array(res)

    x0 = np.concatenate([0.5 * (lower[free] + upper[free]), [0.06, 0.02, 0.09]])
    lb = np.concatenate([lower[free], [-1.0] * 3])
    ub = np.concatenate([upper[free], [1.0] * 3])
    sol = least_squares(residuals, x0, bounds=(lb, ub), xtol=1e-12, ftol=1e-12)
    q, centre = unpack(sol.x)
    state = robot.compute(q)
    for k, f in TIPS.items():
        d = np.linalg.norm(state.placement(f)[1] - centre)
        print(f"{k}: distance to the centre {d * 1000:.2f} mm")
    return q, centre


def main() -> None:
    robot = RobotModel.from_example_robot_data("allegro_right_hand")
    q, centre = solve(robot)
    times = DT * np.arange(int(round(DURATION / DT)) + 1)
    OUT.parent.mkdir(parents=True, exist_ok=True)
    with open(OUT, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t", *robot.joint_names, "object_x", "object_y", "object_z",
                    "object_qx", "object_qy", "object_qz", "object_qw"])
        for t in times:
            w.writerow([f"{t:.4f}", *(f"{v:.9f}" for v in q), *(f"{v:.9f}" for v in centre),
                        "0", "0", "0", "1"])
    print(f"wrote {OUT} ({len(times)} rows); ball centre {np.round(centre, 4).tolist()}")


if __name__ == "__main__":
    main()
