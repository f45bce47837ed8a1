<?xml version="1.0"?>
<!-- Lift arm (planar x-z, rotations about y): a boom on a fixed frame, lifted by one hydraulic
     cylinder, with a payload at the boom tip. Values and reasoning: liftarm.md.
     Revolute axes are 0 -1 0: positive angles are counterclockwise in the side view
     (x forward/right, z up); the boom at +0.35 rad is raised.
     Cylinder pattern: barrel revolute on the frame at A (joint angle = cylinder axis angle),
     rod prismatic along the barrel axis, rod link frame at the rod-end pin (so cyl_rod is the
     pin-to-pin length); the loop "B" in liftarm.toml pins the rod end to the boom. -->
<robot name="liftarm">
  <material name="frame_blue"><color rgba="0.2 0.35 0.7 1"/></material>
  <material name="boom_yellow"><color rgba="0.98 0.7 0.15 1"/></material>
  <material name="steel"><color rgba="0.6 0.6 0.62 1"/></material>
  <material name="chrome"><color rgba="0.9 0.9 0.95 1"/></material>
  <material name="payload_grey"><color rgba="0.35 0.35 0.35 1"/></material>
  <material name="pin"><color rgba="0.9 0.1 0.1 1"/></material>

  <link name="frame">  <!-- fixed to the ground; origin on the ground below the boom pivot -->
    <visual>
      <origin xyz="0.1 0 0.8" rpy="0 0 0"/>
      <geometry><box size="0.3 0.3 1.6"/></geometry>
      <material name="frame_blue"/>
    </visual>
    <visual>
      <origin xyz="0.2 0 0.1" rpy="0 0 0"/>
      <geometry><box size="1.4 0.8 0.2"/></geometry>
      <material name="frame_blue"/>
    </visual>
  </link>

  <!-- pin markers on the frame: O (boom pivot), A (cylinder base) -->
  <joint name="O_mount" type="fixed">
    <parent link="frame"/><child link="O"/><origin xyz="0 0 1.5" rpy="0 0 0"/>
  </joint>
  <link name="O">
    <visual><origin xyz="0 0 0" rpy="1.570796 0 0"/>
      <geometry><cylinder radius="0.05" length="0.4"/></geometry><material name="pin"/></visual>
  </link>
  <joint name="A_mount" type="fixed">
    <parent link="frame"/><child link="A"/><origin xyz="0.5 0 0.4" rpy="0 0 0"/>
  </joint>
  <link name="A">
    <visual><origin xyz="0 0 0" rpy="1.570796 0 0"/>
      <geometry><cylinder radius="0.05" length="0.4"/></geometry><material name="pin"/></visual>
  </link>

  <!-- boom: 3.0 m from the pivot O to the tip, x along the boom -->
  <joint name="boom" type="revolute">
    <parent link="frame"/>
    <child link="boom_link"/>
    <origin xyz="0 0 1.5" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.6" upper="1.1" effort="1e6" velocity="2"/>
  </joint>
  <link name="boom_link">
    <inertial>
      <origin xyz="1.5 0 0" rpy="0 0 0"/>
      <mass value="300"/>
      <inertia ixx="4.0" ixy="0" ixz="0" iyy="227.0" iyz="0" izz="227.0"/>
    </inertial>
    <visual>
      <origin xyz="1.5 0 0" rpy="0 0 0"/>
      <geometry><box size="3.0 0.25 0.3"/></geometry>
      <material name="boom_yellow"/>
    </visual>
  </link>
  <joint name="B_mount" type="fixed">  <!-- cylinder pin on the boom; moved by parameter LB -->
    <parent link="boom_link"/><child link="B"/><origin xyz="0.8 0 0" rpy="0 0 0"/>
  </joint>
  <link name="B">
    <visual><origin xyz="0 0 0" rpy="1.570796 0 0"/>
      <geometry><cylinder radius="0.05" length="0.4"/></geometry><material name="pin"/></visual>
  </link>

  <!-- payload at the boom tip: a 0.5 m block, mass set by parameter m_payload -->
  <joint name="payload_mount" type="fixed">
    <parent link="boom_link"/><child link="payload"/><origin xyz="3.0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="payload">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="500"/>
      <inertia ixx="20.8" ixy="0" ixz="0" iyy="20.8" iyz="0" izz="20.8"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.5 0.5 0.5"/></geometry>
      <material name="payload_grey"/>
    </visual>
  </link>

  <!-- lift cylinder: barrel revolute at A, rod prismatic along the barrel axis -->
  <joint name="cyl_barrel" type="revolute">
    <parent link="frame"/>
    <child link="barrel"/>
    <origin xyz="0.5 0 0.4" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0.9" upper="1.7" effort="1e6" velocity="2"/>
  </joint>
  <link name="barrel">
    <inertial>
      <origin xyz="0.4 0 0" rpy="0 0 0"/>
      <mass value="40"/>
      <inertia ixx="0.1" ixy="0" ixz="0" iyy="2.2" iyz="0" izz="2.2"/>
    </inertial>
    <visual>
      <origin xyz="0.4 0 0" rpy="0 1.570796 0"/>
      <geometry><cylinder radius="0.07" length="0.8"/></geometry>
      <material name="steel"/>
    </visual>
  </link>
  <joint name="cyl_rod" type="prismatic">
    <parent link="barrel"/>
    <child link="rod"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0.9" upper="1.9" effort="1e6" velocity="1"/>
  </joint>
  <link name="rod">
    <inertial>
      <origin xyz="-0.4 0 0" rpy="0 0 0"/>
      <mass value="20"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="1.1" iyz="0" izz="1.1"/>
    </inertial>
    <visual>
      <origin xyz="-0.4 0 0" rpy="0 1.570796 0"/>
      <geometry><cylinder radius="0.035" length="0.8"/></geometry>
      <material name="chrome"/>
    </visual>
  </link>
  <joint name="rod_end_mount" type="fixed">
    <parent link="rod"/><child link="rod_end"/><origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="rod_end"/>
</robot>
