# The case study of Lippiello, Siciliano, Villani (T-RO 2013, Section VII): a torso with two 7-DOF arms
# and two DEXMART-like hands pours water from a bottle held with the thumb, index and little
# fingertips of each hand (n = 6).
# Robot: robots/dual_arm_dexmart (generate_urdf.py); trajectory: robots/dual_arm_dexmart/
# generate_bottle_pouring.py (10 s at 1 kHz: tilt the bottle by 135 deg about world +x in 0-3.5 s, hold
# while the water pours out in 3.5-6.5 s, tilt back in 6.5-10 s). The contact points are fixed on the
# bottle (the closed-loop IK keeps the fingertip frames on them to < 1e-7 m): G is constant, J varies.
name: bottle-pouring-n6
description: Dual-arm DEXMART pouring from a bottle of water, n = 6 PCWF contacts (thumb, index and little finger of each hand), torque limits +-0.5 N m (thumbs) and +-0.125 N m (other fingers).

robot:
  # j4 = 0.8 j3 in every finger by <mimic>: 15 independent joints per hand
  urdf: ../robots/dual_arm_dexmart/dual_arm_dexmart.urdf

object:
  # A 0.05 kg bottle (radius 37.5 mm, height 200 mm) with 0.35 kg of water. Object frame: origin at the
  # bottle's centre, z along its axis towards the cap. Tilting moves the water towards the cap; 0.15 kg
  # pours out during the hold; back upright, the remaining 0.2 kg settles at the bottom. (The masses and
  # the pads' friction are chosen so that every step is feasible under the paper's torque limits.)
  mass: {t: [3.5, 6.5], value: [0.40, 0.25]}
  com:
    t: [0.0, 3.5, 6.5, 10.0]
    value: [[0.0, 0.0, -0.053], [0.0, -0.0175, 0.031], [0.0, -0.018, 0.040], [0.0, 0.0, -0.062]]
  inertia:                                  # [Ixx, Iyy, Izz, Ixy, Ixz, Iyz] about the com
    t: [3.5, 6.5]
    value: [[1.2e-3, 1.2e-3, 2.5e-4, 0, 0, 0], [0.8e-3, 0.8e-3, 1.6e-4, 0, 0, 0]]
  pose: trajectory                          # object_position / object_quaternion of the HDF5 file
  shape: {type: cylinder, radius: 0.0375, length: 0.2}   # drawn by gfo view; contacts checked against it

contacts:
  # fingertip pad frames (rubber-like pads, mu = 1); inward normals = the bottle's surface normals at the contact points, object frame
  # (data/bottle-pouring-n6.contacts.yaml; {axis: z}, the pad normal, agrees to about 1 deg)
  - {name: right_thumb, hand: right, frame: right_thumb_tip, mu: 1.0, normal: {object: [0.564022, -0.825760, 0.000000]}}
  - {name: right_index, hand: right, frame: right_index_tip, mu: 1.0, normal: {object: [-0.921154, -0.389199, 0.000000]}}
  - {name: right_little, hand: right, frame: right_little_tip, mu: 1.0, normal: {object: [-0.999994, 0.003584, 0.000000]}}
  - {name: left_thumb, hand: left, frame: left_thumb_tip, mu: 1.0, normal: {object: [0.564022, 0.825760, 0.000000]}}
  - {name: left_index, hand: left, frame: left_index_tip, mu: 1.0, normal: {object: [-0.921154, 0.389199, 0.000000]}}
  - {name: left_little, hand: left, frame: left_little_tip, mu: 1.0, normal: {object: [-0.999994, -0.003584, 0.000000]}}

# the paper keeps all N = 30 hand joints, also those of the middle and ring fingers that do not touch
# the bottle (their torques are their own weight's): list them explicitly
hand_joints: ["(right|left)_(thumb|index|middle|ring|little)_j[1-3]"]

torque_limits:
  default: urdf
  joints:
    ".*_thumb_j[1-3]": 0.5
    ".*_(index|middle|ring|little)_j[1-3]": 0.125

wrench:
  gravity: [0, 0, -9.81]
  inertial: true

trajectory:
  file: data/bottle-pouring-n6.h5
  derivatives: spline

solver:
  # The exact optimum of the paper's cost (18) with every torque constraint active (sigma_tau unset): the
  # structured Newton solver, warm-started from step to step (1 iteration a step here). The paper's own
  # optimiser, the projected gradient flow with Dikin-type steps (25), is `gfo run --solver
  # gradient-flow` (docs/maths.md, "Convergence", compares the two on this case study).
  method: newton
  warm_start: true

weights: {w_pf: 1.0, w_pt: 1.0, w_bF: 1.0, w_bT: 0.01}
