"""Case-study motion of Lippiello, Siciliano, Villani (T-RO 2013, Section VII): pouring from a bottle.

Run ``python robots/dual_arm_dexmart/generate_bottle_pouring.py`` (about a minute); it writes
``scenarios/data/bottle-pouring-n10.h5`` and ``bottle-pouring-n6.h5`` (plus a ``.contacts.yaml``
sidecar each) for the robot of ``dual_arm_dexmart.urdf``. The output is deterministic.

Choices (world frame: x forward, y left, z up; lengths [m], angles [rad] unless marked):

- Bottle: a cylinder of radius 0.0375 and height 0.2, held upright at the start, centre at
  ``BOTTLE_CENTRE`` = (0.60, 0, 1.25), at arm's length in front of the chest, 0.30 m below the
  shoulders. Object frame: origin at the bottle's geometric centre, z along the bottle axis (towards
  the cap), x forward at t = 0.
- Grasp: a wrap of each hand round the bottle with fingertip contacts only. The right hand holds the
  upper half from the right side, the left hand the lower half from the left side (mirror images, so
  the two hands' fingers can cross the front of the bottle at different heights). Palms face the
  bottle (about 7 mm clear of it), fingers point forward and wrap round the front, thumbs stand up from
  the palm and wrap round the back. Contact azimuths (in the object's x-y plane from +x; left hand with
  the opposite sign): right fingers +23 to +32 deg (little finger about 0 deg), right thumb +124 deg;
  heights: right hand +0.020 (little) to +0.083 m (thumb), left hand -0.074 (little) to -0.011 m (thumb).
  The inward normals point in directions of about 56 (left thumb), 148-180 (left fingers), 180-212
  (right fingers) and 304 deg (right thumb), spanning the plane with gaps of at most 112 deg, and the
  contacts are spread along the axis: force closure with friction, each thumb opposing its own
  fingers around the cylinder.
  The finger postures come from a small grasp synthesis (per finger, least squares: pad on the
  surface, pad normal along the surface normal, pad at its target azimuth, joints mid-range, no finger
  joint inside the bottle), which also fixes the contact points; they stay FIXED on the bottle.
  - n = 10: all five fingertips of each hand.
  - n = 6: thumb, index and little of each hand; middle and ring are lifted off the bottle (j2 - 0.30,
    j3 - 0.15 rad, their pads about 26 mm off the surface) and held there by the posture task.
- Motion (10 s at 1 kHz, 10001 samples): rotate the bottle by 135 deg about the horizontal axis through
  its centre along world +x, roughly the direction of the forearms, so the hands mostly roll about
  their forearms as on a steering wheel; the cap goes to the robot's right (+135 deg about +x takes +z
  towards -y), the right hand goes down and the left one up, so the arms never cross. Quintic in time
  over 0-3.5 s; hold 3.5-6.5 s while the water pours out; rotate back 6.5-10 s.
- Arms: at the start the elbows are in front of the chest, |y| = 0.10 m (chosen in the null space of
  the palm poses), with the forearms nearly along x; the torso starts upright.
- Closed-loop inverse kinematics, one priority level after the other, Newton iterations at every sample
  until the fingertip error is below 1e-10 m: (1) the contact fingertip points on their bottle points;
  (2) each palm at its grasp pose relative to the bottle; (3) a posture task (start arm/torso posture,
  finger rest posture) that also pushes the joints away from the outer 20 % of their ranges.
  The palm targets drift slightly relative to the bottle with the tilt (1.5 deg about the bottle axis
  and 1 mm away from it at 135 deg), so the finger joints move to keep the contacts and the hand
  Jacobians vary, as in the paper (constant grasp matrix, varying Jacobians). Torso joints are
  weighted 25 times the others in the least-norm solution, so the arms do the work. The script checks
  the joint limits and a rough clearance between links (arms against the chest, right arm and hand
  against the left ones) and fails if either is hit.
- Fingertip frames (``<side>_<finger>_tip``): +z is the pad's outward normal, pointing from the finger
  into the object; at the grasp it is aligned with the bottle's inward surface normal (within 1 deg at
  rest, within 7 deg while the palms drift).

File layout (HDF5, gzip): ``time`` (T,) [s]; ``q`` (T, 47) [rad] over ``joint_names`` (the independent
joints in pinocchio order, also an attribute); ``object_position`` (T, 3) [m]; ``object_quaternion``
(T, 4) as (x, y, z, w), world frame; ``contact_frames`` (n,) tip frame names, right hand first then left
(thumb, index, middle, ring, little order); ``contact_points_object`` (n, 3) [m] and
``contact_normals_object`` (n, 3) (inward unit normals) in the object frame. Attributes: robot URDF (path
relative to the repository), bottle radius/height, rotation axis, angle and timing, fingertip frame
convention, the max CLIK error.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import h5py
import numpy as np
import pinocchio as pin

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
sys.path.insert(0, str(REPO))

sys.path.insert(0, str(HERE))

from generate_urdf import CHEST_RADIUS  # noqa: E402

from gfocli.build.robot import RobotModel  # noqa: E402

URDF = HERE / "dual_arm_dexmart.urdf"
OUT_DIR = REPO / "scenarios" / "data"

BOTTLE_RADIUS = 0.0375
BOTTLE_HEIGHT = 0.2
BOTTLE_CENTRE = np.array([0.60, 0.0, 1.25])
ROTATION_AXIS = np.array([1.0, 0.0, 0.0])  # world frame, through the bottle centre
ROTATION_ANGLE = math.radians(135.0)
T_TILT, T_HOLD_END, T_END = 3.5, 6.5, 10.0
RATE = 1000.0  # [Hz]
TORSO_WEIGHT = 25.0  # joint-space weight of the torso joints in the inverse kinematics
POSTURE_GAIN = 0.002  # per sample (1 ms) [-]

FINGERS = ("thumb", "index", "middle", "ring", "little")
CASES = {"n10": FINGERS, "n6": ("thumb", "index", "little")}
AZIMUTH = {"thumb": 130.0, "index": 35.0, "middle": 32.0, "ring": 29.0, "little": 25.0}  # right hand [deg]
THUMB_HEIGHT_H = -0.05  # thumb pad along the bottle axis, hand frame y [m]
GRASP_CENTRE_H = np.array([0.072, 0.0, 0.057])  # bottle centre in the right hand frame [m]
# Heights of the hands along the bottle axis: the right hand's little finger pad and the left hand's
# index pad this far above / below the bottle centre [m] (right hand on the upper half).
HAND_GAP = 0.02
# The palms drift relative to the bottle while it tilts (as with an arm that does not hold the hand
# perfectly still), so that the fingers must move to keep their contacts and the hand Jacobians vary:
# at full tilt, each palm is turned by PALM_DRIFT_ANGLE about the bottle axis and moved PALM_DRIFT_AWAY
# away from the bottle along its normal.
PALM_DRIFT_ANGLE = math.radians(1.5)
PALM_DRIFT_AWAY = 0.001  # [m]
LIFT = {"middle": (-0.30, -0.15), "ring": (-0.30, -0.15)}  # (j2, j3) change when not in contact [rad]

# Start guess of the right arm for the palm pose at t = 0 (the left one is its mirror image) [rad].
ARM_GUESS = np.array([-0.6, -0.3, 0.0, -1.0, 0.0, 0.0, 0.0])
ELBOW_Y = 0.10  # elbows in front of the chest, nearly behind the wrists, at the start [m]

# Hand frame -> object frame, right hand (fingers forward, thumb up, palm facing +y_O):
R_OH_RIGHT = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
MIRROR = np.diag([1.0, -1.0, 1.0])


def quintic(s: np.ndarray) -> np.ndarray:
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10 - 15 * s + 6 * s * s)


def angle_profile(t: np.ndarray) -> np.ndarray:
    """Bottle tilt [rad] over time [s]: up (quintic), hold, back down (quintic)."""
    up = quintic(t / T_TILT)
    down = quintic((t - T_HOLD_END) / (T_END - T_HOLD_END))
    return ROTATION_ANGLE * (up - down)


def object_pose(theta: float) -> tuple[np.ndarray, np.ndarray]:
    return pin.exp3(ROTATION_AXIS * theta), BOTTLE_CENTRE.copy()


class Indices:
    def __init__(self, robot: RobotModel):
        self.robot = robot
        names = robot.joint_names
        self.finger = {
            (side, f): [robot.joint_index(f"{side}_{f}_j{k}") for k in (1, 2, 3)]
            for side in ("right", "left")
            for f in FINGERS
        }
        self.arm = {side: [robot.joint_index(f"{side}_arm_j{k}") for k in range(1, 8)] for side in ("right", "left")}
        self.torso = [robot.joint_index(f"torso_j{k}") for k in (1, 2, 3)]
        self.n = len(names)


# ---------------------------------------------------------------------------------------- grasp synthesis
def synthesise_right_grasp(robot: RobotModel, ix: Indices) -> tuple[np.ndarray, dict]:
    """Finger joints of the right hand holding the bottle at ``GRASP_CENTRE_H`` (axis along y_H).

    Per finger, least squares over its 3 independent joints: the pad on the surface, the pad normal
    (+z of the tip frame) along the inward surface normal, the pad at its target azimuth (and the thumb
    at a target height), joints near mid-range, and no finger joint inside the bottle (finger radius
    plus 1.5 mm). Returns (q_fingers (15,) in FINGERS order, {finger: (p_H, R_H)} tip placements in
    the hand frame).
    """
    from scipy.optimize import least_squares

    lower, upper = robot.position_limits()
    c = GRASP_CENTRE_H
    q_all, kin_all = [], {}
    for f in FINGERS:
        idx = ix.finger[("right", f)]
        lo, hi = lower[idx], upper[idx]

        def kin(x, f=f, idx=idx):
            q = robot.neutral()
            q[idx] = x
            st = robot.compute(q)
            RH, pH = st.placement("right_hand")
            R, p = st.placement(f"right_{f}_tip")
            joints = [RH.T @ (st.placement(f"right_{f}_link{k}")[1] - pH) for k in (1, 2, 3)]
            return RH.T @ (p - pH), RH.T @ R, joints

        def residuals(x, f=f, kin=kin, lo=lo, hi=hi):
            p, R, joints = kin(x)
            d = np.array([p[0] - c[0], 0.0, p[2] - c[2]])
            rho = np.linalg.norm(d)
            res = [100.0 * (rho - BOTTLE_RADIUS), *(3.0 * (R[:, 2] + d / rho))]
            res.append(0.3 * math.remainder(math.atan2(d[2], d[0]) - math.radians(AZIMUTH[f]), 2 * math.pi))
            for pj in joints:
                res.append(100.0 * max(0.0, BOTTLE_RADIUS + 0.011 - math.hypot(pj[0] - c[0], pj[2] - c[2])))
            if f == "thumb":
                res.append(10.0 * (p[1] - THUMB_HEIGHT_H))
            res.extend(0.02 * (x - 0.5 * (lo + hi)))
            return np.array(res)

        best = None
        for start in ([0, 0.5, 0.5], [0, 1.0, 0.8], [0, 1.4, 0.3], [0.2, 0.3, 1.2], [0, 0.2, 0.2]):
            sol = least_squares(residuals, np.clip(start, lo + 0.01, hi - 0.01), bounds=(lo, hi), xtol=1e-12)
            if best is None or sol.cost < best.cost:
                best = sol
        q_all.append(best.x)
        p, R, _ = kin(best.x)
        kin_all[f] = (p, R)
    return np.concatenate(q_all), kin_all


# ---------------------------------------------------------------------------------------- CLIK
def pose_error(R_des, p_des, R, p):
    return np.concatenate([p_des - p, pin.log3(R_des @ R.T)])


def damped_pinv(J, damping=1e-6):
    U, s, Vt = np.linalg.svd(J, full_matrices=False)
    s_inv = s / (s * s + damping * damping)
    return (Vt.T * s_inv) @ U.T


class Clik:
    """Prioritised inverse kinematics at the position level (Newton iterations at every sample).

    Levels, each in the null space of the ones before: (1) the contact fingertip points; (2) the palm
    poses; (3) a joint posture (``q_rest``) with a push away from the joint limits, once per sample
    with a gain. Levels 1 and 2 are solved to convergence. Weighted least norm: torso joints cost
    ``TORSO_WEIGHT`` times more than the others, so the arms do the work.
    """

    def __init__(self, robot, ix, contact_frames, q_rest, posture_gain):
        self.robot = robot
        self.contact_frames = contact_frames
        self.palm_frames = ["right_hand", "left_hand"]
        self.q_rest = q_rest
        self.posture_gain = posture_gain
        self.lower, self.upper = robot.position_limits()
        w = np.ones(len(q_rest))
        w[ix.torso] = TORSO_WEIGHT
        self.w_isqrt = 1.0 / np.sqrt(w)  # dq = W^-1/2 dz

    def posture_rate(self, q):
        """Towards q_rest, plus a push away from the outer 20 % of each joint range. The push grows
        quadratically, so the joint accelerations stay continuous when it starts acting."""
        span = self.upper - self.lower
        rel = (q - self.lower) / span
        push = 100.0 * span * (np.maximum(0.2 - rel, 0.0) ** 2 - np.maximum(rel - 0.8, 0.0) ** 2)
        return 0.2 * (self.q_rest - q) + push

    def step(self, q, tips_des, palms_des, iterations=5, tol=1e-10):
        Wi = self.w_isqrt
        n = len(q)
        for it in range(iterations):
            st = self.robot.compute(q)
            e1 = np.concatenate([tips_des[k] - st.placement(f)[1] for k, f in enumerate(self.contact_frames)])
            e2 = np.concatenate([pose_error(*palms_des[k], *st.placement(f)) for k, f in enumerate(self.palm_frames)])
            if it > 0 and np.max(np.abs(e1)) < tol and np.max(np.abs(e2)) < 1e-9:
                break
            J1 = np.vstack([st.point_jacobian(f) for f in self.contact_frames]) * Wi
            J2 = np.vstack([np.vstack([st.point_jacobian(f), st.angular_jacobian(f)]) for f in self.palm_frames]) * Wi
            levels = [(J1, e1, 1e-8), (J2, e2, 1e-5)]
            dz, N = np.zeros(n), np.eye(n)
            for J, e, damping in levels:
                JN = J @ N
                JNp = damped_pinv(JN, damping)
                dz = dz + JNp @ (e - J @ dz)
                N = N - JNp @ JN
            if it == 0:
                dz = dz + N @ (self.posture_gain * self.posture_rate(q) / Wi)
            q = q + Wi * dz
        return q


def initial_arm_posture(robot, ix, palms, q_start, iterations=500):
    """Arm joints (torso upright) that put the palms at their poses, with the elbows out to the sides
    (``ELBOW_Y``) in the null space, clear of the chest."""
    palm_frames = ["right_hand", "left_hand"]
    elbows = [("right_arm_link4", -ELBOW_Y), ("left_arm_link4", ELBOW_Y)]
    arm = ix.arm["right"] + ix.arm["left"]
    q = q_start.copy()
    for _ in range(iterations):
        st = robot.compute(q)
        e1 = np.concatenate([pose_error(*palms[k], *st.placement(f)) for k, f in enumerate(palm_frames)])
        J1 = np.vstack([np.vstack([st.point_jacobian(f), st.angular_jacobian(f)]) for f in palm_frames])[:, arm]
        e2 = np.array([y - st.placement(f)[1][1] for f, y in elbows])
        J2 = np.vstack([st.point_jacobian(f)[1] for f, _ in elbows])[:, arm]
        J1p = damped_pinv(J1, 1e-3)
        dq = J1p @ e1
        N1 = np.eye(len(arm)) - J1p @ J1
        dq += damped_pinv(J2 @ N1, 1e-2) @ (0.1 * e2 - J2 @ dq)
        q[arm] += np.clip(dq, -0.1, 0.1)
        if np.max(np.abs(e1)) < 1e-12 and np.max(np.abs(dq)) < 1e-12:
            break
    return q


def clearances(robot: RobotModel, q_traj: np.ndarray, every: int = 50) -> dict[str, float]:
    """Smallest surface gaps [m] over the motion (every ``every`` samples), from the link radii of the
    URDF: upper arms (elbow half) and forearms against the chest cylinder, and the right arm and hand
    against the left ones. A rough collision check, on points along the links' centre lines."""
    radius = {"upper": 0.05, "fore": 0.04, "palm": 0.0125, "fingers": 0.0095}

    def along(a, b, n=12):
        return a + (b - a) * np.linspace(0.0, 1.0, n)[:, None]

    gaps: dict[str, float] = {}
    for k in range(0, len(q_traj), every):
        st = robot.compute(q_traj[k])
        R3, p3 = st.placement("torso_link3")
        parts = {}
        for side in ("right", "left"):
            P = {f: st.placement(f)[1] for f in (f"{side}_arm_link1", f"{side}_arm_link4", f"{side}_arm_link6")}
            shoulder, elbow, wrist = P[f"{side}_arm_link1"], P[f"{side}_arm_link4"], P[f"{side}_arm_link6"]
            parts[(side, "upper")] = along(0.5 * (shoulder + elbow), elbow)
            parts[(side, "fore")] = along(elbow, wrist)
            RH, pH = st.placement(f"{side}_hand")
            palm_lines = [along(pH + RH @ [0, y, 0], pH + RH @ [0.09, y, 0], 6) for y in (-0.04, 0, 0.04)]
            parts[(side, "palm")] = np.vstack(palm_lines)
            parts[(side, "fingers")] = np.array(
                [st.placement(f"{side}_{f}_{link}")[1] for f in FINGERS for link in ("link1", "link2", "link3", "tip")]
            )
            for part in ("upper", "fore"):
                local = (parts[(side, part)] - p3) @ R3
                inside = (local[:, 2] > 0.0) & (local[:, 2] < 0.4)
                if np.any(inside):
                    gap = np.min(np.hypot(local[inside, 0], local[inside, 1])) - CHEST_RADIUS - radius[part]
                    key = f"{side} {part} arm - chest"
                    gaps[key] = min(gaps.get(key, np.inf), gap)
        for a in radius:
            for b in radius:
                d = np.min(np.linalg.norm(parts[("right", a)][:, None] - parts[("left", b)][None], axis=2))
                key = f"right {a} - left {b}"
                gaps[key] = min(gaps.get(key, np.inf), d - radius[a] - radius[b])
    return gaps


def main() -> None:
    robot = RobotModel.from_urdf(URDF)
    ix = Indices(robot)
    lower, upper = robot.position_limits()

    # Grasp, in the right hand frame; the left hand is its mirror image (same finger joint values),
    # lower on the bottle.
    q_fingers, kin = synthesise_right_grasp(robot, ix)
    c_H = GRASP_CENTRE_H
    dz = {"right": HAND_GAP + kin["little"][0][1], "left": -HAND_GAP + kin["index"][0][1]}

    def palm_in_object(side: str, tilt: float) -> tuple[np.ndarray, np.ndarray]:
        """Palm pose in the object frame; it drifts a little with the tilt (0 at rest, 1 at 135 deg)."""
        R = R_OH_RIGHT @ pin.exp3(np.array([0.0, tilt * PALM_DRIFT_ANGLE, 0.0]))
        p = -R_OH_RIGHT @ c_H + R_OH_RIGHT @ np.array([0.0, 0.0, -tilt * PALM_DRIFT_AWAY])
        if side == "left":
            R, p = MIRROR @ R @ MIRROR, MIRROR @ p
        return R, p + [0, 0, dz[side]]

    contacts_obj, normals_obj = {}, {}
    report = {}
    for side in ("right", "left"):
        for f in FINGERS:
            p_H, R_tipH = kin[f]
            c = R_OH_RIGHT @ (p_H - c_H)
            z_tip = R_OH_RIGHT @ R_tipH[:, 2]
            if side == "left":
                c, z_tip = MIRROR @ c, MIRROR @ z_tip
            c = c + [0, 0, dz[side]]
            radial = np.array([c[0], c[1], 0.0])
            n_in = -radial / np.linalg.norm(radial)
            c_on = -n_in * BOTTLE_RADIUS + [0, 0, c[2]]  # exactly on the surface
            name = f"{side}_{f}_tip"
            contacts_obj[name], normals_obj[name] = c_on, n_in
            report[name] = {
                "azimuth_deg": round(math.degrees(math.atan2(c_on[1], c_on[0])), 2),
                "height_m": round(float(c_on[2]), 4),
                "pad_normal_misalignment_deg": round(math.degrees(math.acos(min(1.0, z_tip @ n_in))), 2),
                "pad_off_surface_mm": round(1e3 * (np.linalg.norm(radial) - BOTTLE_RADIUS), 3),
            }
    print(json.dumps(report, indent=1))

    t = np.arange(int(round(T_END * RATE)) + 1) / RATE
    theta = angle_profile(t)

    for case, fingers in CASES.items():
        frames = [f"{side}_{f}_tip" for side in ("right", "left") for f in fingers]
        points = np.array([contacts_obj[f] for f in frames])
        normals = np.array([normals_obj[f] for f in frames])
        # rest posture: grasp fingers; lifted fingers not in contact
        q_rest = robot.neutral()
        for side in ("right", "left"):
            for k, f in enumerate(FINGERS):
                qf = q_fingers[3 * k : 3 * k + 3].copy()
                if f not in fingers:
                    qf[1] += LIFT[f][0]
                    qf[2] += LIFT[f][1]
                q_rest[ix.finger[(side, f)]] = qf
            guess = ARM_GUESS.copy()
            q_rest[ix.arm[side]] = guess  # mirrored arm: same values give the mirror posture

        def targets(th, points=points):
            R_O, p_O = object_pose(th)
            tips = [p_O + R_O @ c for c in points]
            palms = []
            for side in ("right", "left"):
                R_OH, p_OH = palm_in_object(side, th / ROTATION_ANGLE)
                palms.append((R_O @ R_OH, p_O + R_O @ p_OH))
            return tips, palms

        # initial configuration: palms at their grasp poses (fingers at their grasp posture), elbows out
        tips0, palms0 = targets(0.0)
        q = initial_arm_posture(robot, ix, palms0, q_rest)
        arm = ix.arm["right"] + ix.arm["left"]
        q_rest[arm] = q[arm]
        print(f"{case}: initial arm posture {np.round(q[arm], 3).tolist()}")
        clik = Clik(robot, ix, frames, q_rest, posture_gain=0.05)
        for _ in range(3000):  # settle the start posture completely, so the motion starts at rest
            q_prev = q
            q = clik.step(q, tips0, palms0)
            if np.max(np.abs(q - q_prev)) < 1e-13:
                break
        clik.posture_gain = POSTURE_GAIN
        q_traj = np.empty((len(t), robot.S.shape[1]))
        err = np.empty(len(t))
        for k, th in enumerate(theta):
            tips, palms = targets(th)
            q = clik.step(q, tips, palms)
            q_traj[k] = q
            st = robot.compute(q)
            err[k] = max(np.linalg.norm(tips[i] - st.placement(f)[1]) for i, f in enumerate(frames))
        margin_lo = np.min(q_traj - lower, axis=0)
        margin_hi = np.min(upper - q_traj, axis=0)
        worst = int(np.argmin(np.minimum(margin_lo, margin_hi)))
        print(
            f"{case}: max fingertip error {err.max():.2e} m; smallest joint-limit margin "
            f"{min(margin_lo.min(), margin_hi.min()):.3f} rad ({robot.joint_names[worst]})"
        )
        if min(margin_lo.min(), margin_hi.min()) <= 0.0:
            raise SystemExit(f"{case}: a joint reaches its position limit")
        gaps = clearances(robot, q_traj)
        worst = sorted(gaps.items(), key=lambda kv: kv[1])[:3]
        print(f"{case}: smallest link gaps " + ", ".join(f"{k} {1e3 * v:.1f} mm" for k, v in worst))
        if worst[0][1] <= 0.0:
            raise SystemExit(f"{case}: links collide ({worst[0][0]})")

        quat = np.array([pin.Quaternion(object_pose(th)[0]).coeffs() for th in theta])  # (x, y, z, w)
        pos = np.tile(BOTTLE_CENTRE, (len(t), 1))
        write(case, t, q_traj, robot.joint_names, pos, quat, frames, points, normals, float(err.max()), theta)


def write(case, t, q, joint_names, pos, quat, frames, points, normals, max_err, theta) -> None:
    OUT_DIR.mkdir(parents=True, exist_ok=True)
    path = OUT_DIR / f"bottle-pouring-{case}.h5"
    gz = {"compression": "gzip", "compression_opts": 9, "shuffle": True}
    str_t = h5py.string_dtype()
    # fixed metadata so that the file bytes do not depend on the time of the run
    with h5py.File(path, "w", track_order=True) as h:
        h.create_dataset("time", data=t, **gz, track_times=False)
        h.create_dataset("q", data=q, **gz, track_times=False)
        h.create_dataset("joint_names", data=np.array(joint_names, dtype=object), dtype=str_t, track_times=False)
        h.create_dataset("object_position", data=pos, **gz, track_times=False)
        h.create_dataset("object_quaternion", data=quat, **gz, track_times=False)
        h.create_dataset("contact_frames", data=np.array(frames, dtype=object), dtype=str_t, track_times=False)
        h.create_dataset("contact_points_object", data=points, track_times=False)
        h.create_dataset("contact_normals_object", data=normals, track_times=False)
        h["time"].attrs["units"] = "s"
        h["q"].attrs["units"] = "rad"
        h["object_position"].attrs["units"] = "m"
        h["object_quaternion"].attrs["convention"] = "x, y, z, w; object frame to world frame"
        h["contact_points_object"].attrs["units"] = "m"
        h["contact_normals_object"].attrs["convention"] = "inward unit normals (into the object)"
        a = h.attrs
        a["robot_urdf"] = "robots/dual_arm_dexmart/dual_arm_dexmart.urdf"
        a["joint_names"] = np.array(joint_names, dtype=object).astype(str_t)
        a["case"] = case
        a["n_contacts"] = len(frames)
        a["bottle_radius_m"] = BOTTLE_RADIUS
        a["bottle_height_m"] = BOTTLE_HEIGHT
        a["object_frame"] = "origin at the bottle's geometric centre, z along the bottle axis towards the cap"
        a["rotation_axis_world"] = ROTATION_AXIS
        a["rotation_angle_deg"] = math.degrees(ROTATION_ANGLE)
        a["timing_s"] = np.array([0.0, T_TILT, T_HOLD_END, T_END])
        a["timing_description"] = "quintic tilt 0-3.5 s, hold 3.5-6.5 s (water pours out), quintic back 6.5-10 s"
        a["fingertip_frame_convention"] = "+z of <side>_<finger>_tip is the pad's outward normal, into the object"
        a["max_clik_error_m"] = max_err
        a["generator"] = "robots/dual_arm_dexmart/generate_bottle_pouring.py"
    sidecar = OUT_DIR / f"bottle-pouring-{case}.contacts.yaml"
    lines = [
        f"# Contacts of bottle-pouring-{case}.h5 (generated by generate_bottle_pouring.py).",
        "# Object frame: origin at the bottle's geometric centre, z along the bottle axis.",
        "# point [m] in the object frame; normal: inward unit normal in the object frame.",
        f"bottle: {{radius: {BOTTLE_RADIUS}, height: {BOTTLE_HEIGHT}}}",
        "contacts:",
    ]
    for f, p, n in zip(frames, points, normals, strict=True):
        lines.append(f"  - frame: {f}")
        lines.append(f"    point: [{', '.join(f'{v + 0.0:.9f}' for v in np.round(p, 9))}]")
        lines.append(f"    normal: [{', '.join(f'{v + 0.0:.9f}' for v in np.round(n, 9))}]")
    sidecar.write_text("\n".join(lines) + "\n")
    print(f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB) and {sidecar.name}")


if __name__ == "__main__":
    main()
