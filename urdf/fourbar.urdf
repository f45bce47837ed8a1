<?xml version="1.0"?>
<!-- Planar four-bar, serial tree crank -> coupler -> rocker; the rocker tip is pinned to ground
     by the loop "D" in fourbar.toml. Values: see fourbar.md. -->
<robot name="fourbar">
  <link name="world"/>
  <link name="crank">
    <inertial><origin xyz="0.15 0 0"/><mass value="1.0"/>
      <inertia ixx="0.0004" iyy="0.0075" izz="0.0075" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.15 0 0"/><geometry><box size="0.3 0.03 0.03"/></geometry></visual>
  </link>
  <link name="coupler">
    <inertial><origin xyz="0.4 0 0"/><mass value="2.0"/>
      <inertia ixx="0.0008" iyy="0.10666666666666667" izz="0.10666666666666667" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.4 0 0"/><geometry><box size="0.8 0.03 0.03"/></geometry></visual>
  </link>
  <link name="rocker">
    <inertial><origin xyz="0.25 0 0"/><mass value="1.5"/>
      <inertia ixx="0.0006" iyy="0.03125" izz="0.03125" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.25 0 0"/><geometry><box size="0.5 0.03 0.03"/></geometry></visual>
  </link>
  <joint name="crank" type="revolute"><parent link="world"/><child link="crank"/>
    <origin xyz="0 0 0"/><axis xyz="0 1 0"/><limit lower="-6.3" upper="6.3" effort="1000" velocity="10"/></joint>
  <joint name="coupler" type="revolute"><parent link="crank"/><child link="coupler"/>
    <origin xyz="0.3 0 0"/><axis xyz="0 1 0"/><limit lower="-6.3" upper="6.3" effort="1000" velocity="10"/></joint>
  <joint name="rocker" type="revolute"><parent link="coupler"/><child link="rocker"/>
    <origin xyz="0.8 0 0"/><axis xyz="0 1 0"/><limit lower="-6.3" upper="6.3" effort="1000" velocity="10"/></joint>
  <link name="rocker_tip"/>
  <joint name="rocker_tip_fix" type="fixed"><parent link="rocker"/><child link="rocker_tip"/><origin xyz="0.5 0 0"/></joint>
  <link name="coupler_mid"/>
  <joint name="coupler_mid_fix" type="fixed"><parent link="coupler"/><child link="coupler_mid"/><origin xyz="0.4 0 0"/></joint>
</robot>
