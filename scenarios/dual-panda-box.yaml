# Two Franka Pandas (example-robot-data's `panda`), bases 1.2 m apart and facing each other, lift a
# 1.5 kg box with their grippers: each gripper pinches one end of the box from above, its two rubber
# finger pads on the box's sides (soft-finger contacts). The robots are composed into one model with
# `robots:` (prefixes left_ and right_ on every joint, frame and geometry name). The trajectory (the
# box lifted by 15 cm in 2 s, the arms following it by inverse kinematics) is written by
# scenarios/make_dual_panda_box.py.
name: dual-panda-box
description: Two Franka Pandas facing each other lift a 1.5 kg box between their grippers (two robots composed with robots:, soft-finger pads).

robots:
  - example_robot_data: panda
    prefix: left_
    placement: {position: [-0.6, 0.0, 0.0], rpy: [0, 0, 0]}
  - example_robot_data: panda
    prefix: right_
    placement: {position: [0.6, 0.0, 0.0], rpy: [0, 0, 3.141592653589793]}

object:
  # a 40 x 6 x 10 cm box of 1.5 kg, its frame at its centre (x along the line between the robots)
  mass: 1.5
  inertia: [1.375e-3, 2.125e-2, 2.045e-2, 0, 0, 0]
  pose: trajectory          # the object_x.. columns of the CSV
  shape: {type: box, size: [0.40, 0.06, 0.10]}

contacts:
  # the pads' centres: 45.25 mm along each finger's z, on its inner face (y = 0 of the finger frame);
  # the left finger pushes along its -y, the right one along its +y (the fingers close along the hand's y)
  - {name: left_lf, hand: left, frame: left_panda_leftfinger, model: sfc, mu: 0.6, mu_t: 0.005,
     offset: [0, 0, 0.04525], normal: {axis: -y}}
  - {name: left_rf, hand: left, frame: left_panda_rightfinger, model: sfc, mu: 0.6, mu_t: 0.005,
     offset: [0, 0, 0.04525], normal: {axis: y}}
  - {name: right_lf, hand: right, frame: right_panda_leftfinger, model: sfc, mu: 0.6, mu_t: 0.005,
     offset: [0, 0, 0.04525], normal: {axis: -y}}
  - {name: right_rf, hand: right, frame: right_panda_rightfinger, model: sfc, mu: 0.6, mu_t: 0.005,
     offset: [0, 0, 0.04525], normal: {axis: y}}

# a gripper's two fingers are one joint (panda_finger_joint2 mimics panda_finger_joint1), so every joint
# of a hand moves both its contacts: the torque-limited joints are listed, the arm's seven and the gripper
hand_joints: ["(left|right)_panda_joint[1-7]", "(left|right)_panda_finger_joint1"]

torque_limits:
  default: urdf             # the arms: +-87 N m (joints 1-4), +-12 N m (5-7)
  joints:
    ".*_panda_finger_joint1": 70.0   # [N] the gripper: a prismatic joint, the Franka Hand's continuous force

wrench:
  gravity: [0, 0, -9.81]
  inertial: true

trajectory:
  file: data/dual-panda-box.csv
  derivatives: spline

solver:
  method: newton
  warm_start: true
