<?xml version="1.0"?>
<!-- The three-finger hand of three_finger_hand.xml written as URDF (<mimic> for the joint equalities). -->
<robot name="three_finger_hand">
  <link name="world"/>
  <joint name="carriage_z" type="prismatic">
    <parent link="world"/>
    <child link="carriage"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.05" upper="0.05" effort="40" velocity="1"/>
  </joint>
  <link name="carriage"><inertial><origin xyz="0 0 -0.02"/><mass value="0.8"/><inertia ixx="2e-3" iyy="2e-3" izz="1e-3" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="palm_joint" type="fixed"><parent link="carriage"/><child link="palm"/><origin xyz="0 0 0.02"/></joint>
  <link name="palm"><inertial><origin xyz="0 0 0.005"/><mass value="0.3"/><inertia ixx="4e-4" iyy="4e-4" izz="6e-4" ixy="0" ixz="0" iyz="0"/></inertial><collision><geometry><box size="0.08 0.08 0.02"/></geometry></collision></link>
  <joint name="f1_j1" type="revolute"><parent link="palm"/><child link="f1_l1"/><origin xyz="0.03 0 0.01" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-1.2" upper="1.2" effort="1.5" velocity="1"/></joint>
  <link name="f1_l1"><inertial><origin xyz="0 0 0.02"/><mass value="0.04"/><inertia ixx="8e-6" iyy="8e-6" izz="1e-6" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="f1_j2" type="revolute"><parent link="f1_l1"/><child link="f1_l2"/><origin xyz="0 0 0.04" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-1.0" upper="1.5" effort="1" velocity="1"/></joint>
  <link name="f1_l2"><inertial><origin xyz="0 0 0.015"/><mass value="0.03"/><inertia ixx="4e-6" iyy="4e-6" izz="6e-7" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="f1_j3" type="revolute"><parent link="f1_l2"/><child link="f1_l3"/><origin xyz="0 0 0.03"/><axis xyz="0 1 0"/><limit lower="-1.0" upper="1.5" effort="0.5" velocity="1"/><mimic joint="f1_j2" multiplier="0.8" offset="0.05"/></joint>
  <link name="f1_l3"><inertial><origin xyz="0.002 0 0.012"/><mass value="0.02"/><inertia ixx="2e-6" iyy="2e-6" izz="4e-7" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="f1_tip_joint" type="fixed"><parent link="f1_l3"/><child link="f1_tip"/><origin xyz="-0.008 0 0.025"/></joint>
  <link name="f1_tip"/>
  <joint name="f2_j1" type="revolute"><parent link="palm"/><child link="f2_l1"/><origin xyz="-0.015 0.026 0.01" rpy="0 0 2.0943951"/><axis xyz="0 1 0"/><limit lower="-1.2" upper="1.2" effort="1.5" velocity="1"/></joint>
  <link name="f2_l1"><inertial><origin xyz="0 0 0.02"/><mass value="0.04"/><inertia ixx="8e-6" iyy="8e-6" izz="1e-6" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="f2_j2" type="revolute"><parent link="f2_l1"/><child link="f2_l2"/><origin xyz="0 0 0.04" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-1.0" upper="1.5" effort="1" velocity="1"/></joint>
  <link name="f2_l2"><inertial><origin xyz="0 0 0.015"/><mass value="0.03"/><inertia ixx="4e-6" iyy="4e-6" izz="6e-7" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="f2_j3" type="revolute"><parent link="f2_l2"/><child link="f2_l3"/><origin xyz="0 0 0.03"/><axis xyz="0 1 0"/><limit lower="-1.0" upper="1.5" effort="0.5" velocity="1"/><mimic joint="f2_j2" multiplier="0.8" offset="0.05"/></joint>
  <link name="f2_l3"><inertial><origin xyz="0.002 0 0.012"/><mass value="0.02"/><inertia ixx="2e-6" iyy="2e-6" izz="4e-7" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="f2_tip_joint" type="fixed"><parent link="f2_l3"/><child link="f2_tip"/><origin xyz="-0.008 0 0.025"/></joint>
  <link name="f2_tip"/>
  <joint name="f3_j1" type="revolute"><parent link="palm"/><child link="f3_l1"/><origin xyz="-0.015 -0.026 0.01" rpy="0 0 -2.0943951"/><axis xyz="0 1 0"/><limit lower="-1.2" upper="1.2" effort="2" velocity="1"/></joint>
  <link name="f3_l1"><inertial><origin xyz="0 0 0.02"/><mass value="0.05"/><inertia ixx="9e-6" iyy="9e-6" izz="1.2e-6" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="f3_j2" type="revolute"><parent link="f3_l1"/><child link="f3_l2"/><origin xyz="0 0 0.04" rpy="0.3 0 0"/><axis xyz="0 1 0"/><limit lower="-1.0" upper="1.5" effort="1.2" velocity="1"/></joint>
  <link name="f3_l2"><inertial><origin xyz="0 0 0.015"/><mass value="0.03"/><inertia ixx="4e-6" iyy="4e-6" izz="6e-7" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="f3_j3" type="revolute"><parent link="f3_l2"/><child link="f3_l3"/><origin xyz="0 0 0.03"/><axis xyz="0 1 0"/><limit lower="-1.0" upper="1.5" effort="0.6" velocity="1"/><mimic joint="f3_j2" multiplier="0.8" offset="0.05"/></joint>
  <link name="f3_l3"><inertial><origin xyz="0.002 0 0.012"/><mass value="0.02"/><inertia ixx="2e-6" iyy="2e-6" izz="4e-7" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="f3_tip_joint" type="fixed"><parent link="f3_l3"/><child link="f3_tip"/><origin xyz="-0.008 0 0.025"/></joint>
  <link name="f3_tip"/>
</robot>
