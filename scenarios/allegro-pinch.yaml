# The Allegro right hand (example-robot-data) holds a small ball with its thumb, index and middle
# fingertips. The hand is fixed, palm at the world origin, fingers up (gravity along -z).
# The trajectory (a held pose, 1 s) is written by scenarios/make_allegro_pinch.py.
name: allegro-pinch
description: Allegro right hand, three-fingertip grasp of a 60 mm ball; the ball fills up over 1 s.

robot:
  example_robot_data: allegro_right_hand

object:
  # a hollow 60 mm ball filled with sand from 40 g to 80 g between 0.2 s and 0.8 s
  mass: {t: [0.2, 0.8], value: [0.04, 0.08]}
  com: [0.0, 0.0, 0.0]
  inertia: {t: [0.2, 0.8], value: [[1.2e-5, 1.2e-5, 1.2e-5, 0, 0, 0], [2.0e-5, 2.0e-5, 2.0e-5, 0, 0, 0]]}
  pose: trajectory          # the object_x.. columns of the CSV: the ball's centre, fixed in the world
  shape: {type: sphere, radius: 0.03}     # drawn by gfo view; contacts checked against it (contact/gap)

contacts:
  # fingertip frames are at the tip of the last link; the normal points at the ball's centre
  - {name: index, hand: right, frame: link_3.0_tip, model: pcwf, mu: 0.8, normal: {point: [0, 0, 0]}}
  - {name: middle, hand: right, frame: link_7.0_tip, model: pcwf, mu: 0.8, normal: {point: [0, 0, 0]}}
  - {name: thumb, hand: right, frame: link_15.0_tip, model: pcwf, mu: 0.8, normal: {point: [0, 0, 0]}}

torque_limits:
  default: 0.7              # [N m], about the Allegro's continuous joint torque (the URDF says 15)
  joints:
    "joint_1[2-5]\\.0": 1.0   # the thumb is stronger

wrench:
  gravity: [0, 0, -9.81]
  inertial: true

trajectory:
  file: data/allegro-pinch.csv
  derivatives: spline

solver:
  method: newton
  warm_start: true

weights: {w_pf: 1.0, w_pt: 1.0, w_bF: 1.0, w_bT: 0.01}
