# Three Allegro right hands (example-robot-data) on one fixed base, 120 degrees apart around a 100 mm
# ball, turn it by 30 degrees about the vertical with the tips of their index and middle fingers.
# The robot and the trajectory are written by robots/tri_allegro/generate_tri_allegro.py: hands h1, h2,
# h3, every link and joint name prefixed with the hand's name (h1_joint_0.0, h2_link_3.0_tip, ...).
name: tri-allegro-ball
description: Three Allegro hands turn a 100 mm ball with an off-centre mass by 30 degrees about the vertical (three hands, two fingertips each).

robot:
  urdf: ../robots/tri_allegro/tri_allegro.urdf

object:
  # a 0.15 kg ball whose centre of mass sits 25 mm off its centre (a weight inside), between hands h1
  # (at 0 deg) and h2 (at 120 deg); as the ball turns from -15 to +15 deg the weight turns with it (from
  # 75 to 105 deg) and the hands' torque margins, hence their load shares, change
  mass: 0.15
  com: [0.0, 0.025, 0.0]
  inertia: [1.5e-4, 1.5e-4, 1.5e-4, 0, 0, 0]
  pose: trajectory          # the object_x.. columns of the CSV: the ball's centre and its turn

contacts:
  # fingertip frames of the index (link_3.0_tip) and middle (link_7.0_tip) fingers, normals at the
  # ball's centre; the hands are ordered as they appear: c = [c_h1; c_h2; c_h3]
  - {name: h1_index, hand: h1, frame: h1_link_3.0_tip, mu: 0.8, normal: {point: [0, 0, 0]}}
  - {name: h1_middle, hand: h1, frame: h1_link_7.0_tip, mu: 0.8, normal: {point: [0, 0, 0]}}
  - {name: h2_index, hand: h2, frame: h2_link_3.0_tip, mu: 0.8, normal: {point: [0, 0, 0]}}
  - {name: h2_middle, hand: h2, frame: h2_link_7.0_tip, mu: 0.8, normal: {point: [0, 0, 0]}}
  - {name: h3_index, hand: h3, frame: h3_link_3.0_tip, mu: 0.8, normal: {point: [0, 0, 0]}}
  - {name: h3_middle, hand: h3, frame: h3_link_7.0_tip, mu: 0.8, normal: {point: [0, 0, 0]}}

# the torque-limited joints are found per hand: the index and middle joints that move its fingertips

torque_limits:
  default: 0.1              # [N m], well below the Allegro's (the URDF says 15): the limits matter

wrench:
  gravity: [0, 0, -9.81]
  inertial: true

trajectory:
  file: data/tri-allegro-ball.csv
  derivatives: spline

solver:
  method: gradient-flow
  step_rule: dikin
  warm_start: true

weights: {w_pf: 1.0, w_pt: 1.0, w_bF: 1.0, w_bT: 0.01}
