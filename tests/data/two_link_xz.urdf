<?xml version="1.0"?>
<!-- Test model for viz/: a planar two-link arm in the x-z plane (joints about
     y, like the case-study machines) with box, cylinder and sphere visuals. -->
<robot name="two_link_xz">
  <material name="steel"><color rgba="0.55 0.57 0.60 1"/></material>
  <material name="yellow"><color rgba="0.95 0.75 0.10 1"/></material>
  <material name="red"><color rgba="0.85 0.15 0.10 1"/></material>
  <link name="base">
    <inertial><mass value="10"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
    <visual>
      <origin xyz="0 0 0.25" rpy="0 0 0"/>
      <geometry><box size="0.6 0.4 0.5"/></geometry>
      <material name="steel"/>
    </visual>
  </link>
  <link name="boom">
    <inertial><origin xyz="0.6 0 0"/><mass value="5"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.6" iyz="0" izz="0.6"/></inertial>
    <visual>
      <origin xyz="0.6 0 0" rpy="0 0 0"/>
      <geometry><box size="1.2 0.15 0.15"/></geometry>
      <material name="yellow"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.12" length="0.3"/></geometry>
      <material name="steel"/>
    </visual>
  </link>
  <link name="arm">
    <inertial><origin xyz="0.4 0 0"/><mass value="2"/><inertia ixx="0.05" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>
    <visual>
      <origin xyz="0.4 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.06" length="0.8"/></geometry>
      <material name="yellow"/>
    </visual>
    <visual>
      <origin xyz="0.8 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.15"/></geometry>
      <material name="red"/>
    </visual>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="base"/><child link="boom"/>
    <origin xyz="0 0 0.5" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.2" upper="3.2" effort="100" velocity="10"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="boom"/><child link="arm"/>
    <origin xyz="1.2 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.2" upper="3.2" effort="100" velocity="10"/>
  </joint>
</robot>
