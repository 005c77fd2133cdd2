# The Alex humanoid with PSYONIC Ability hands (example-robot-data, alex_psyonic_hands) pinches a
# small ball with the right thumb, index and middle fingertips; arms and torso at rest, 0.2 s.
#
# The URDF's <mimic> tags are broken: each finger's q2 joint mimics "index_q1", "middle_q1", ... which do
# not exist (the joints are Left_index_q1, Right_index_q1, ...). robot.couplings gives the intended
# couplings (the tags' multiplier and offset, the joint of the same hand), which replace the tags: no
# edit of the URDF is needed (docs/scenario.md, "Broken <mimic> tags").
name: alex-psyonic-pinch
description: Alex with PSYONIC hands (example-robot-data), right-hand three-fingertip pinch of a 40 g ball.

robot:
  example_robot_data: alex_psyonic_hands
  couplings:
    Left_index_q2: {joint: Left_index_q1, multiplier: 1.05851325, offset: 0.72349796}
    Left_middle_q2: {joint: Left_middle_q1, multiplier: 1.05851325, offset: 0.72349796}
    Left_ring_q2: {joint: Left_ring_q1, multiplier: 1.05851325, offset: 0.72349796}
    Left_pinky_q2: {joint: Left_pinky_q1, multiplier: 1.05851325, offset: 0.72349796}
    Right_index_q2: {joint: Right_index_q1, multiplier: 1.05851325, offset: 0.72349796}
    Right_middle_q2: {joint: Right_middle_q1, multiplier: 1.05851325, offset: 0.72349796}
    Right_ring_q2: {joint: Right_ring_q1, multiplier: 1.05851325, offset: 0.72349796}
    Right_pinky_q2: {joint: Right_pinky_q1, multiplier: 1.05851325, offset: 0.72349796}

object:
  mass: 0.04
  inertia: [1.0e-5, 1.0e-5, 1.0e-5, 0, 0, 0]
  pose: {position: [0.0092, -0.2713, -0.2394], rpy: [0, 0, 0]}   # the centroid of the three fingertips

contacts:
  - {name: index, frame: Right_index_anchor, mu: 0.8, normal: {point: [0, 0, 0]}}
  - {name: middle, frame: Right_middle_anchor, mu: 0.8, normal: {point: [0, 0, 0]}}
  - {name: thumb, frame: Right_thumb_anchor, mu: 0.8, normal: {point: [0, 0, 0]}}

torque_limits:
  default: urdf             # the URDF's efforts: 6 N m (fingers), 1.2 N m (thumb rotator)

trajectory:
  generator: constant       # the pinch held for 0.2 s
  duration: 0.2
  dt: 0.01
  q:
    Right_index_q1: 0.2
    Right_middle_q1: 0.4
    Right_thumb_q1: 0.0
    Right_thumb_q2: 1.25

solver:
  method: newton
