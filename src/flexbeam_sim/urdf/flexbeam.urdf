<?xml version="1.0"?>
<!--
  flexbeam: the paper's rigid three-link arm holding a flexible Euler-Bernoulli beam
  (Table 1: L1 = 0.7 m, L2 = 0.6 m, L3 = 0.2 m; m1 = m2 = 8 kg, m3 = 4 kg; centres of mass at
  L1g = 0.35 m, L2g = 0.35 m, L3g = 0.17 m; I1 = I2 = I3 = 3.7e-4 kg m^2; beam l = 1 m,
  rho K = 0.5 kg/m).

  Frames. The paper's plane XOY is vertical with Y up. base_link is that plane: x = X, y = Y
  (up), z out of the plane; it is rotated from world (z up, the ROS convention) by +90 deg about
  x, so RViz shows the arm upright. joint1..3 turn about z: theta1 is the absolute angle of link 1
  from X, theta2 and theta3 are relative, positive counter-clockwise, all zero with the arm
  stretched along x. beam_root is the clamp at the end of link 3 (the point P3), x along the
  undeformed beam, y along its normal (the deflection u(t,r)); the beam topics use this frame.

  The beam visual is the undeformed beam; its deflection is drawn by the MarkerArray on
  /flexbeam/beam_markers (frame-locked to beam_root). Joint limits: effort = the default
  controller.torque_limits; the paper gives no position or velocity limits, so the position
  range is one turn either way and the velocity limit is generous.
-->
<robot name="flexbeam">

  <material name="link_grey"><color rgba="0.55 0.57 0.6 1.0"/></material>
  <material name="beam_blue"><color rgba="0.2 0.45 0.85 0.6"/></material>

  <link name="world"/>

  <joint name="world_to_base" type="fixed">
    <parent link="world"/>
    <child link="base_link"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
  </joint>

  <link name="base_link">
    <visual>
      <geometry><cylinder radius="0.06" length="0.08"/></geometry>
      <material name="link_grey"/>
    </visual>
  </link>

  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="200.0" velocity="20.0"/>
  </joint>

  <link name="link1">
    <visual>
      <origin xyz="0.35 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.03" length="0.7"/></geometry>
      <material name="link_grey"/>
    </visual>
    <inertial>
      <origin xyz="0.35 0 0" rpy="0 0 0"/>
      <mass value="8.0"/>
      <inertia ixx="0.00037" ixy="0" ixz="0" iyy="0.00037" iyz="0" izz="0.00037"/>
    </inertial>
  </link>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.7 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="200.0" velocity="20.0"/>
  </joint>

  <link name="link2">
    <visual>
      <origin xyz="0.3 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.025" length="0.6"/></geometry>
      <material name="link_grey"/>
    </visual>
    <inertial>
      <origin xyz="0.35 0 0" rpy="0 0 0"/>
      <mass value="8.0"/>
      <inertia ixx="0.00037" ixy="0" ixz="0" iyy="0.00037" iyz="0" izz="0.00037"/>
    </inertial>
  </link>

  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.6 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="200.0" velocity="20.0"/>
  </joint>

  <link name="link3">
    <visual>
      <origin xyz="0.1 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.02" length="0.2"/></geometry>
      <material name="link_grey"/>
    </visual>
    <inertial>
      <origin xyz="0.17 0 0" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.00037" ixy="0" ixz="0" iyy="0.00037" iyz="0" izz="0.00037"/>
    </inertial>
  </link>

  <joint name="beam_clamp" type="fixed">
    <parent link="link3"/>
    <child link="beam_root"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
  </joint>

  <!-- The undeformed beam, l = 1 m, rho K l = 0.5 kg; its inertia about the root is
       rho K l^3 / 3 = 0.1667 kg m^2, i.e. 0.0417 kg m^2 about its centre. -->
  <link name="beam_root">
    <visual>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <geometry><box size="1.0 0.01 0.03"/></geometry>
      <material name="beam_blue"/>
    </visual>
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.0000001" ixy="0" ixz="0" iyy="0.0416667" iyz="0" izz="0.0416667"/>
    </inertial>
  </link>

</robot>
