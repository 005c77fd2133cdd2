"""Generate ``dual_arm_dexmart.urdf``: the case-study robot of Lippiello, Siciliano, Villani (T-RO 2013).

Run ``python robots/dual_arm_dexmart/generate_urdf.py``; the output is deterministic (same bytes every
run), so the URDF is committed and a test checks it against this script.

Robot (world frame: x forward, y left, z up; all lengths [m], masses [kg], efforts [N m]):

- torso, 3 DOF: ``torso_j1`` yaw (z) at 0.75 m, ``torso_j2`` and ``torso_j3`` pitch (y), 0.35 m apart;
  chest a cylinder (radius 0.12, 0.4 tall) with a shoulder girdle; shoulders 0.35 m above ``torso_j3``
  and 0.25 m to each side.
- two 7-DOF anthropomorphic arms (``right_arm_j1`` .. ``right_arm_j7``, same for ``left_``): spherical
  shoulder (y, x, z), elbow (y, bending forwards only, q < 0), spherical wrist (z, y, x); upper arm
  0.34 (radius 0.05), forearm 0.31 (radius 0.04); hanging down at q = 0. The left arm is the mirror
  image of the right one across the sagittal (x-z) plane, axes included, so equal joint values give
  mirror-image postures.
- two DEXMART-like five-finger hands. Hand frame ``<side>_hand`` at the wrist: x from the wrist towards
  the fingers, z the palm normal (out of the palm, the grasping side); the thumb is on the -y side of the
  right hand (+y of the left). Palm 90 mm wrist-to-knuckles, 80 mm wide, 25 mm thick.
  Each finger has 4 joints ``<side>_<finger>_j1`` .. ``j4``: j1 abduction (about the palm normal), j2
  proximal flexion, j3 middle flexion, j4 distal flexion, and ``j4`` is coupled to ``j3`` by
  ``<mimic multiplier="0.8">`` (20 joints, 15 independent per hand, N = 30 for both hands).
  Flexion curls a finger towards its palmar side, which is +z of every phalanx frame.
- fingertip frames ``<side>_<finger>_tip`` (fingers: thumb, index, middle, ring, little) on the pad
  surface of the distal phalanx, 7 mm short of its end, on its palmar side. Their orientation is that of
  the distal phalanx: **+z is the pad's outward normal** (from the finger into a touched object), x
  points along the phalanx towards its end.

Effort limits: thumb joints 0.5 N m, other finger joints 0.075 N m (the paper's n = 10 case), arm joints
176/100/38 N m (LWR-like), torso 200 N m. Finger links weigh 5-20 g (knuckle 5 g, phalanges 14/8/5 g,
thumb 40 % heavier), so finger gravity torques are at most about 0.013 N m (finger stretched out
horizontally): real but small against the limits. Geometry is cylinders and boxes only.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
OUTPUT = HERE / "dual_arm_dexmart.urdf"

FINGERS = ("thumb", "index", "middle", "ring", "little")

# Finger geometry of the RIGHT hand, in the hand frame [m]: knuckle position, phalanx lengths, radii.
KNUCKLES = {
    "index": (0.090, -0.027, 0.0),
    "middle": (0.093, -0.009, 0.0),
    "ring": (0.090, 0.009, 0.0),
    "little": (0.084, 0.027, 0.0),
}
PHALANX_LENGTHS = {
    "thumb": (0.042, 0.034, 0.028),
    "index": (0.045, 0.026, 0.022),
    "middle": (0.048, 0.028, 0.023),
    "ring": (0.045, 0.027, 0.022),
    "little": (0.036, 0.021, 0.020),
}
PHALANX_RADII = (0.0095, 0.0088, 0.0082)  # proximal, middle, distal; thumb 10 % thicker
PHALANX_MASSES = (0.014, 0.008, 0.005)  # [kg]; thumb 40 % heavier
KNUCKLE_MASS = 0.005
TIP_SETBACK = 0.007  # the pad centre is this far from the end of the distal phalanx [m]
MIMIC_MULTIPLIER = 0.8  # q_j4 = 0.8 q_j3, a human-like DIP/PIP coupling

# Thumb base (right hand, hand frame): near the wrist on the thumb side, slightly palmar. At rest the
# thumb stands up from the palm, leaning out by THUMB_LEAN (x_T = (0, -sin a, cos a)), with its palmar
# side (+z_T) facing the fingers (+x of the hand): flexion, about an axis parallel to the finger
# flexion axes, curls it over towards the fingertips (opposition, as in a power grasp).
THUMB_BASE = (0.015, -0.035, 0.012)
THUMB_LEAN = math.radians(15.0)

FINGER_LIMITS = {  # (lower, upper) [rad] of j1, j2, j3, j4
    "thumb": ((-0.5, 0.5), (-0.3, 1.6), (0.0, 1.6), (0.0, 0.8 * 1.6)),
    "other": ((-0.35, 0.35), (-0.2, 1.6), (0.0, 1.7), (0.0, 0.8 * 1.7)),
}
FINGER_EFFORT = {"thumb": 0.5, "other": 0.075}  # [N m]
FINGER_VELOCITY = 3.0  # [rad/s]

ARM_EFFORT = (176.0, 176.0, 100.0, 100.0, 100.0, 38.0, 38.0)
ARM_LIMIT = (2.96, 2.09, 2.96, 2.09, 2.96, 2.09, 2.96)
ARM_VELOCITY = (1.7, 1.7, 1.7, 2.2, 2.2, 3.1, 3.1)
ELBOW_LIMITS = (-2.4, 0.0)  # anthropomorphic: the elbow bends one way only (forwards for q < 0)
TORSO_EFFORT = 200.0
CHEST_RADIUS = 0.12  # the chest is a cylinder 0.4 m tall above torso_j3 [m]
SHOULDER_Y = 0.25  # shoulder joints to each side of the chest axis [m]
TORSO_LIMITS = ((-1.57, 1.57), (-0.5, 0.8), (-0.5, 0.8))


def fmt(x: float) -> str:
    """Fixed-format numbers (no -0), so that the output is byte-for-byte deterministic."""
    v = round(float(x), 9)
    if v == 0.0:
        v = 0.0
    s = f"{v:.9f}".rstrip("0").rstrip(".")
    return s if s not in ("", "-0") else "0"


def vec(v) -> str:
    return " ".join(fmt(x) for x in v)


def rpy_of(R: np.ndarray) -> tuple[float, float, float]:
    """URDF roll-pitch-yaw (R = Rz(y) Ry(p) Rx(r)) of a rotation matrix."""
    p = math.asin(-max(-1.0, min(1.0, R[2, 0])))
    if abs(math.cos(p)) > 1e-9:
        r = math.atan2(R[2, 1], R[2, 2])
        y = math.atan2(R[1, 0], R[0, 0])
    else:  # gimbal lock: put everything in yaw
        r = 0.0
        y = math.atan2(-R[0, 1], R[1, 1])
    return r, p, y


class Urdf:
    """Collects links and joints; ``mirror=True`` reflects across the x-z plane (right -> left side)."""

    def __init__(self, name: str):
        self.name = name
        self.parts: list[str] = []

    @staticmethod
    def _m_xyz(xyz, mirror):
        return (xyz[0], -xyz[1], xyz[2]) if mirror else tuple(xyz)

    @staticmethod
    def _m_rpy(rpy, mirror):
        # M Rz(y) Ry(p) Rx(r) M = Rz(-y) Ry(p) Rx(-r) with M = diag(1, -1, 1)
        return (-rpy[0], rpy[1], -rpy[2]) if mirror else tuple(rpy)

    @staticmethod
    def _m_axis(axis, mirror):
        # a rotation axis is a pseudo-vector: mirrored axis -M a keeps the sense of rotation mirrored
        return (-axis[0], axis[1], -axis[2]) if mirror else tuple(axis)

    def link(self, name, mass, com, inertia, visuals=(), mirror=False):
        """inertia = (ixx, iyy, izz) about the centre of mass, in the link frame (principal axes)."""
        com = self._m_xyz(com, mirror)
        lines = [f'  <link name="{name}">']
        lines.append("    <inertial>")
        lines.append(f'      <origin xyz="{vec(com)}" rpy="0 0 0"/>')
        lines.append(f'      <mass value="{fmt(mass)}"/>')
        ixx, iyy, izz = inertia
        lines.append(f'      <inertia ixx="{fmt(ixx)}" ixy="0" ixz="0" iyy="{fmt(iyy)}" iyz="0" izz="{fmt(izz)}"/>')
        lines.append("    </inertial>")
        for shape, xyz, rpy in visuals:
            xyz, rpy = self._m_xyz(xyz, mirror), self._m_rpy(rpy, mirror)
            lines.append("    <visual>")
            lines.append(f'      <origin xyz="{vec(xyz)}" rpy="{vec(rpy)}"/>')
            lines.append(f"      <geometry>{shape}</geometry>")
            lines.append("    </visual>")
        lines.append("  </link>")
        self.parts.append("\n".join(lines))

    def frame_link(self, name):
        self.parts.append(f'  <link name="{name}"/>')

    def joint(
        self, name, kind, parent, child, xyz=(0, 0, 0), rpy=(0, 0, 0), axis=None, limit=None, mimic=None, mirror=False
    ):
        xyz, rpy = self._m_xyz(xyz, mirror), self._m_rpy(rpy, mirror)
        lines = [f'  <joint name="{name}" type="{kind}">']
        lines.append(f'    <parent link="{parent}"/>')
        lines.append(f'    <child link="{child}"/>')
        lines.append(f'    <origin xyz="{vec(xyz)}" rpy="{vec(rpy)}"/>')
        if axis is not None:
            lines.append(f'    <axis xyz="{vec(self._m_axis(axis, mirror))}"/>')
        if limit is not None:
            lower, upper, effort, velocity = limit
            lines.append(
                f'    <limit lower="{fmt(lower)}" upper="{fmt(upper)}" effort="{fmt(effort)}" '
                f'velocity="{fmt(velocity)}"/>'
            )
        if mimic is not None:
            lines.append(f'    <mimic joint="{mimic[0]}" multiplier="{fmt(mimic[1])}" offset="{fmt(mimic[2])}"/>')
        lines.append("  </joint>")
        self.parts.append("\n".join(lines))

    def text(self) -> str:
        head = '<?xml version="1.0"?>\n'
        head += "<!-- Generated by generate_urdf.py; do not edit by hand. -->\n"
        return head + f'<robot name="{self.name}">\n' + "\n".join(self.parts) + "\n</robot>\n"


def cylinder_inertia_x(m, r, length):
    """Solid cylinder along x, about its centre."""
    return (m * r * r / 2, m * (3 * r * r + length * length) / 12, m * (3 * r * r + length * length) / 12)


def cylinder_inertia_z(m, r, length):
    """Solid cylinder along z, about its centre."""
    return (m * (3 * r * r + length * length) / 12, m * (3 * r * r + length * length) / 12, m * r * r / 2)


def box_inertia(m, a, b, c):
    return (m * (b * b + c * c) / 12, m * (a * a + c * c) / 12, m * (a * a + b * b) / 12)


def cyl(r, length):
    return f'<cylinder radius="{fmt(r)}" length="{fmt(length)}"/>'


def box(a, b, c):
    return f'<box size="{fmt(a)} {fmt(b)} {fmt(c)}"/>'


def sphere(r):
    return f'<sphere radius="{fmt(r)}"/>'


ALONG_X = (0.0, math.pi / 2, 0.0)  # rpy that turns a URDF cylinder (along z) along x


def add_torso(u: Urdf) -> None:
    u.frame_link("world")
    u.link(
        "base_link",
        30.0,
        (0, 0, 0.375),
        box_inertia(30.0, 0.3, 0.4, 0.75),
        [(box(0.3, 0.4, 0.75), (0, 0, 0.375), (0, 0, 0))],
    )
    u.joint("base_fixed", "fixed", "world", "base_link")
    u.link(
        "torso_link1",
        5.0,
        (0, 0, 0.05),
        cylinder_inertia_z(5.0, 0.12, 0.1),
        [(cyl(0.12, 0.1), (0, 0, 0.05), (0, 0, 0))],
    )
    u.joint(
        "torso_j1",
        "revolute",
        "base_link",
        "torso_link1",
        xyz=(0, 0, 0.75),
        axis=(0, 0, 1),
        limit=(*TORSO_LIMITS[0], TORSO_EFFORT, 1.0),
    )
    u.link(
        "torso_link2",
        8.0,
        (0, 0, 0.175),
        cylinder_inertia_z(8.0, 0.11, 0.35),
        [(cyl(0.11, 0.35), (0, 0, 0.175), (0, 0, 0))],
    )
    u.joint(
        "torso_j2",
        "revolute",
        "torso_link1",
        "torso_link2",
        xyz=(0, 0, 0.10),
        axis=(0, 1, 0),
        limit=(*TORSO_LIMITS[1], TORSO_EFFORT, 1.0),
    )
    u.link(
        "torso_link3",
        10.0,
        (0, 0, 0.2),
        cylinder_inertia_z(10.0, CHEST_RADIUS, 0.4),
        [
            (cyl(CHEST_RADIUS, 0.4), (0, 0, 0.2), (0, 0, 0)),
            (box(0.1, 2 * SHOULDER_Y, 0.08), (0, 0, 0.35), (0, 0, 0)),  # shoulder girdle
        ],
    )
    u.joint(
        "torso_j3",
        "revolute",
        "torso_link2",
        "torso_link3",
        xyz=(0, 0, 0.35),
        axis=(0, 1, 0),
        limit=(*TORSO_LIMITS[2], TORSO_EFFORT, 1.0),
    )


def add_arm(u: Urdf, side: str) -> str:
    """A 7-DOF arm on ``torso_link3``; returns the name of its last link."""
    mirror = side == "left"
    axes = ((0, 1, 0), (1, 0, 0), (0, 0, 1), (0, 1, 0), (0, 0, 1), (0, 1, 0), (1, 0, 0))
    offsets = (
        (0, -SHOULDER_Y, 0.35),
        (0, 0, 0),
        (0, 0, -0.17),
        (0, 0, -0.17),
        (0, 0, -0.155),
        (0, 0, -0.155),
        (0, 0, 0),
    )
    # (mass, radius, length, com along -z) of the link after each joint
    links = (
        (2.0, 0.06, 0.10, 0.0),
        (2.0, 0.06, 0.10, -0.05),
        (2.5, 0.05, 0.17, -0.085),
        (1.5, 0.04, 0.155, -0.0775),
        (1.5, 0.04, 0.155, -0.0775),
        (0.6, 0.035, 0.06, 0.0),
        (0.3, 0.035, 0.04, -0.02),
    )
    parent = "torso_link3"
    for k in range(7):
        m, r, length, c = links[k]
        child = f"{side}_arm_link{k + 1}"
        u.link(
            child,
            m,
            (0, 0, c),
            cylinder_inertia_z(m, r, length),
            [(cyl(r, length), (0, 0, c), (0, 0, 0))],
            mirror=mirror,
        )
        lower, upper = ELBOW_LIMITS if k == 3 else (-ARM_LIMIT[k], ARM_LIMIT[k])
        u.joint(
            f"{side}_arm_j{k + 1}",
            "revolute",
            parent,
            child,
            xyz=offsets[k],
            axis=axes[k],
            limit=(lower, upper, ARM_EFFORT[k], ARM_VELOCITY[k]),
            mirror=mirror,
        )
        parent = child
    return parent


def add_hand(u: Urdf, side: str, parent: str) -> None:
    mirror = side == "left"
    s = f"{side}_"
    # Hand frame at the wrist: x_H = -z of the wrist link (along the forearm), z_H = +y (palm facing the
    # body's midline at q = 0 for the right hand), y_H = z_H x x_H.
    R_mount = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]])
    u.frame_link(f"{s}hand")
    u.joint(f"{s}hand_fixed", "fixed", parent, f"{s}hand", xyz=(0, 0, -0.03), rpy=rpy_of(R_mount), mirror=mirror)
    palm_mass = 0.45
    u.link(
        f"{s}palm",
        palm_mass,
        (0.045, 0, 0),
        box_inertia(palm_mass, 0.09, 0.08, 0.025),
        [(box(0.09, 0.08, 0.025), (0.045, 0, 0), (0, 0, 0))],
        mirror=mirror,
    )
    u.joint(f"{s}palm_fixed", "fixed", f"{s}hand", f"{s}palm", mirror=mirror)

    for finger in FINGERS:
        kind = "thumb" if finger == "thumb" else "other"
        scale_r = 1.1 if kind == "thumb" else 1.0
        scale_m = 1.4 if kind == "thumb" else 1.0
        lengths = PHALANX_LENGTHS[finger]
        if finger == "thumb":
            a = THUMB_LEAN
            x_t = np.array([0.0, -math.sin(a), math.cos(a)])
            z_t = np.array([1.0, 0.0, 0.0])
            R_base = np.column_stack([x_t, np.cross(z_t, x_t), z_t])
            base_xyz, base_rpy = THUMB_BASE, rpy_of(R_base)
        else:
            base_xyz, base_rpy = KNUCKLES[finger], (0.0, 0.0, 0.0)
        f = f"{s}{finger}"
        limits = FINGER_LIMITS[kind]
        effort = FINGER_EFFORT[kind]
        # j1: abduction about the palm normal (+z of the finger base frame)
        u.link(
            f"{f}_link0",
            KNUCKLE_MASS,
            (0, 0, 0),
            (2e-7, 2e-7, 2e-7),
            [(sphere(0.009 * scale_r), (0, 0, 0), (0, 0, 0))],
            mirror=mirror,
        )
        u.joint(
            f"{f}_j1",
            "revolute",
            f"{s}palm",
            f"{f}_link0",
            xyz=base_xyz,
            rpy=base_rpy,
            axis=(0, 0, 1),
            limit=(*limits[0], effort, FINGER_VELOCITY),
            mirror=mirror,
        )
        prev, prev_len = f"{f}_link0", 0.0
        for k in range(3):
            length = lengths[k]
            r = PHALANX_RADII[k] * scale_r
            m = PHALANX_MASSES[k] * scale_m
            child = f"{f}_link{k + 1}"
            u.link(
                child,
                m,
                (length / 2, 0, 0),
                cylinder_inertia_x(m, r, length),
                [(cyl(r, length), (length / 2, 0, 0), ALONG_X)],
                mirror=mirror,
            )
            mimic = (f"{f}_j3", MIMIC_MULTIPLIER, 0.0) if k == 2 else None
            # flexion about -y: the phalanx turns from +x towards its palmar side +z
            u.joint(
                f"{f}_j{k + 2}",
                "revolute",
                prev,
                child,
                xyz=(prev_len, 0, 0),
                axis=(0, -1, 0),
                limit=(*limits[k + 1], effort, FINGER_VELOCITY),
                mimic=mimic,
                mirror=mirror,
            )
            prev, prev_len = child, length
        r_tip = PHALANX_RADII[2] * scale_r
        u.frame_link(f"{f}_tip")
        u.joint(f"{f}_tip_fixed", "fixed", prev, f"{f}_tip", xyz=(lengths[2] - TIP_SETBACK, 0, r_tip), mirror=mirror)


def build() -> str:
    u = Urdf("dual_arm_dexmart")
    add_torso(u)
    for side in ("right", "left"):
        last = add_arm(u, side)
        add_hand(u, side, last)
    return u.text()


def main() -> None:
    OUTPUT.write_text(build())
    print(f"wrote {OUTPUT}")


if __name__ == "__main__":
    main()
