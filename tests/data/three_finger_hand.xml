<!-- A small three-finger hand written for gfocli's tests: a carriage sliding along z, a palm, three
     fingers of three hinges each, the distal hinge coupled to the middle one by a joint equality
     (q3 = 0.8 q2 + 0.05). The same hand as URDF: three_finger_hand.urdf (the tests compare the two). -->
<mujoco model="three_finger_hand">
  <compiler angle="radian"/>
  <worldbody>
    <body name="carriage" pos="0 0 0.1">
      <joint name="carriage_z" type="slide" axis="0 0 1" range="-0.05 0.05" actuatorfrcrange="-40 40"/>
      <inertial pos="0 0 -0.02" mass="0.8" diaginertia="2e-3 2e-3 1e-3"/>
      <body name="palm" pos="0 0 0.02">
        <inertial pos="0 0 0.005" mass="0.3" diaginertia="4e-4 4e-4 6e-4"/>
        <geom name="palm_geom" type="box" size="0.04 0.04 0.01"/>
        <body name="f1_l1" pos="0.03 0 0.01">
          <joint name="f1_j1" type="hinge" axis="0 1 0" range="-1.2 1.2" actuatorfrcrange="-1.5 1.5"/>
          <inertial pos="0 0 0.02" mass="0.04" diaginertia="8e-6 8e-6 1e-6"/>
          <geom type="capsule" size="0.008 0.02" pos="0 0 0.02"/>
          <body name="f1_l2" pos="0 0 0.04">
            <joint name="f1_j2" type="hinge" axis="0 1 0" range="-1.0 1.5" actuatorfrcrange="-1 1"/>
            <inertial pos="0 0 0.015" mass="0.03" diaginertia="4e-6 4e-6 6e-7"/>
            <body name="f1_l3" pos="0 0 0.03">
              <joint name="f1_j3" type="hinge" axis="0 1 0" range="-1.0 1.5" actuatorfrcrange="-0.5 0.5"/>
              <inertial pos="0.002 0 0.012" mass="0.02" diaginertia="2e-6 2e-6 4e-7"/>
              <site name="f1_tip" pos="-0.008 0 0.025"/>
            </body>
          </body>
        </body>
        <body name="f2_l1" pos="-0.015 0.026 0.01" axisangle="0 0 1 2.0943951">
          <joint name="f2_j1" type="hinge" axis="0 1 0" range="-1.2 1.2" actuatorfrcrange="-1.5 1.5"/>
          <inertial pos="0 0 0.02" mass="0.04" diaginertia="8e-6 8e-6 1e-6"/>
          <body name="f2_l2" pos="0 0 0.04">
            <joint name="f2_j2" type="hinge" axis="0 1 0" range="-1.0 1.5" actuatorfrcrange="-1 1"/>
            <inertial pos="0 0 0.015" mass="0.03" diaginertia="4e-6 4e-6 6e-7"/>
            <body name="f2_l3" pos="0 0 0.03">
              <joint name="f2_j3" type="hinge" axis="0 1 0" range="-1.0 1.5" actuatorfrcrange="-0.5 0.5"/>
              <inertial pos="0.002 0 0.012" mass="0.02" diaginertia="2e-6 2e-6 4e-7"/>
              <site name="f2_tip" pos="-0.008 0 0.025"/>
            </body>
          </body>
        </body>
        <body name="f3_l1" pos="-0.015 -0.026 0.01" axisangle="0 0 1 -2.0943951">
          <joint name="f3_j1" type="hinge" axis="0 1 0" range="-1.2 1.2" actuatorfrcrange="-2 2"/>
          <inertial pos="0 0 0.02" mass="0.05" diaginertia="9e-6 9e-6 1.2e-6"/>
          <body name="f3_l2" pos="0 0 0.04" axisangle="1 0 0 0.3">
            <joint name="f3_j2" type="hinge" axis="0 1 0" range="-1.0 1.5" actuatorfrcrange="-1.2 1.2"/>
            <inertial pos="0 0 0.015" mass="0.03" diaginertia="4e-6 4e-6 6e-7"/>
            <body name="f3_l3" pos="0 0 0.03">
              <joint name="f3_j3" type="hinge" axis="0 1 0" range="-1.0 1.5" actuatorfrcrange="-0.6 0.6"/>
              <inertial pos="0.002 0 0.012" mass="0.02" diaginertia="2e-6 2e-6 4e-7"/>
              <site name="f3_tip" pos="-0.008 0 0.025"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <equality>
    <joint joint1="f1_j3" joint2="f1_j2" polycoef="0.05 0.8 0 0 0"/>
    <joint joint1="f2_j3" joint2="f2_j2" polycoef="0.05 0.8 0 0 0"/>
    <joint joint1="f3_j3" joint2="f3_j2" polycoef="0.05 0.8 0 0 0"/>
  </equality>
</mujoco>
