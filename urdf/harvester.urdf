<?xml version="1.0"?>
<!-- Combine harvester (planar x-z, rotations about y), John Deere 9870STS class.
     Every value, its tag [T]/[D]/[A]/[S] and its reasoning: harvester.md.
     Machine frame: x forward, z up, origin = front tire contact at static
     equilibrium with the feeder at -40 deg. Revolute axes are 0 -1 0, so a
     positive angle is counterclockwise in the side view (x right, z up). -->
<robot name="harvester">
  <material name="jd_green"><color rgba="0.21 0.49 0.13 1"/></material>
  <material name="jd_yellow"><color rgba="1.0 0.85 0.0 1"/></material>
  <material name="tire"><color rgba="0.12 0.12 0.12 1"/></material>
  <material name="steel"><color rgba="0.7 0.7 0.72 1"/></material>
  <material name="chrome"><color rgba="0.9 0.9 0.95 1"/></material>
  <material name="marker"><color rgba="0.9 0.1 0.1 1"/></material>
  <link name="world"/>
  <!-- heave: vertical prismatic of the pitch axis (m) -->
  <joint name="heave" type="prismatic">
    <parent link="world"/>
    <child link="heave_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.0" upper="1.0" effort="1e7" velocity="10"/>
  </joint>
  <link name="heave_link"/>  <!-- massless intermediate link -->
  <!-- pitch: revolute about -y (nose up positive) at the machine centre of
       mass at static equilibrium (the horizontal constraint acts there) -->
  <joint name="pitch" type="revolute">
    <parent link="heave_link"/>
    <child link="pitch_link"/>
    <origin xyz="-0.62 0 1.386" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.5" upper="0.5" effort="1e7" velocity="10"/>
  </joint>
  <link name="pitch_link"/>  <!-- massless; its frame is the pitch axis -->
  <joint name="body_mount" type="fixed">
    <parent link="pitch_link"/>
    <child link="body"/>
    <origin xyz="0.62 0 -1.386" rpy="0 0 0"/>
  </joint>
  <link name="body">  <!-- link frame = machine frame at q = 0 -->
    <inertial>
      <origin xyz="-1.3 0 1.6" rpy="0 0 0"/>
      <mass value="15500"/>
      <inertia ixx="40000" ixy="0" ixz="0" iyy="60000" iyz="0" izz="90000"/>
    </inertial>
    <visual>
      <origin xyz="-2.55 0 2.3" rpy="0 0 0"/>
      <geometry><box size="4.9 3 2.6"/></geometry>
      <material name="jd_green"/>
    </visual>
    <visual>
      <origin xyz="-0.75 0 3.35" rpy="0 0 0"/>
      <geometry><box size="1.3 1.8 1.3"/></geometry>
      <material name="jd_green"/>
    </visual>
    <visual>
      <origin xyz="-1.6 0 1" rpy="0 0 0"/>
      <geometry><box size="3.6 1.2 0.5"/></geometry>
      <material name="steel"/>
    </visual>
  </link>
  <joint name="front_axle_mount" type="fixed">
    <parent link="body"/>
    <child link="front_axle"/>
    <origin xyz="0 0 0.85" rpy="0 0 0"/>
  </joint>
  <link name="front_axle">
    <visual>
      <origin xyz="0 1.45 0" rpy="1.570796 0 0"/>
      <geometry><cylinder radius="0.85" length="0.7"/></geometry>
      <material name="tire"/>
    </visual>
    <visual>
      <origin xyz="0 -1.45 0" rpy="1.570796 0 0"/>
      <geometry><cylinder radius="0.85" length="0.7"/></geometry>
      <material name="tire"/>
    </visual>
  </link>
  <joint name="rear_axle_mount" type="fixed">
    <parent link="body"/>
    <child link="rear_axle"/>
    <origin xyz="-3.5274 0 0.75" rpy="0 0 0"/>
  </joint>
  <link name="rear_axle">
    <visual>
      <origin xyz="0 1.45 0" rpy="1.570796 0 0"/>
      <geometry><cylinder radius="0.75" length="0.6"/></geometry>
      <material name="tire"/>
    </visual>
    <visual>
      <origin xyz="0 -1.45 0" rpy="1.570796 0 0"/>
      <geometry><cylinder radius="0.75" length="0.6"/></geometry>
      <material name="tire"/>
    </visual>
  </link>
  <joint name="P_mount" type="fixed">
    <parent link="body"/>
    <child link="P"/>
    <origin xyz="-0.1 0 2" rpy="0 0 0"/>
  </joint>
  <link name="P"/>
  <joint name="A_mount" type="fixed">
    <parent link="body"/>
    <child link="A"/>
    <origin xyz="0.45 0 0.25" rpy="0 0 0"/>
  </joint>
  <link name="A"/>
  <!-- feeder: revolute at P; feeder_house x axis points along the feeder (P -> H) -->
  <joint name="feeder" type="revolute">
    <parent link="body"/>
    <child link="feeder_house"/>
    <origin xyz="-0.1 0 2" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.96" upper="-0.43" effort="1e7" velocity="2"/>
  </joint>
  <link name="feeder_house">
    <inertial>
      <origin xyz="1.05 0 0" rpy="0 0 0"/>
      <mass value="1400"/>
      <inertia ixx="350" ixy="0" ixz="0" iyy="400" iyz="0" izz="700"/>
    </inertial>
    <visual>
      <origin xyz="1.05 0 0" rpy="0 0 0"/>
      <geometry><box size="2.1 1.3 0.8"/></geometry>
      <material name="jd_green"/>
    </visual>
  </link>
  <joint name="B_mount" type="fixed">
    <parent link="feeder_house"/>
    <child link="B"/>
    <origin xyz="1.541 0 0" rpy="0 0 0"/>
  </joint>
  <link name="B">
    <visual>
      <origin xyz="0 0 0" rpy="1.570796 0 0"/>
      <geometry><cylinder radius="0.06" length="1.5"/></geometry>
      <material name="marker"/>
    </visual>
  </link>
  <joint name="H_mount" type="fixed">
    <parent link="feeder_house"/>
    <child link="H"/>
    <origin xyz="2.1 0 0" rpy="0 0 0"/>
  </joint>
  <link name="H"/>
  <joint name="header_mount" type="fixed">
    <parent link="feeder_house"/>
    <child link="header"/>
    <origin xyz="2.1 0 0" rpy="0 -0.698132 0"/>
  </joint>
  <link name="header">  <!-- frame at the hitch H, level at the operating point -->
    <inertial>
      <origin xyz="0.55 0 -0.25" rpy="0 0 0"/>
      <mass value="3200"/>
      <inertia ixx="30500" ixy="0" ixz="0" iyy="1000" iyz="0" izz="31000"/>
    </inertial>
    <visual>
      <origin xyz="0.5 0 -0.1" rpy="0 0 0"/>
      <geometry><box size="1.2 9 0.8"/></geometry>
      <material name="jd_yellow"/>
    </visual>
    <visual>
      <origin xyz="0.75 0 0.55" rpy="1.570796 0 0"/>
      <geometry><cylinder radius="0.35" length="9"/></geometry>
      <material name="jd_yellow"/>
    </visual>
  </link>
  <joint name="header_tip_mount" type="fixed">
    <parent link="header"/>
    <child link="header_tip"/>
    <origin xyz="1.088807 0 -0.500146" rpy="0 0 0"/>
  </joint>
  <link name="header_tip"/>
  <!-- lift cylinder: barrel revolute on the body at A, rod prismatic in the
       barrel; rod frame = rod-end pin, so cyl_rod = pin-to-pin length A-B (m) -->
  <joint name="cyl_barrel" type="revolute">
    <parent link="body"/>
    <child link="barrel"/>
    <origin xyz="0.45 0 0.25" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0.3" upper="1.4" effort="1e7" velocity="2"/>
  </joint>
  <link name="barrel">
    <inertial>
      <origin xyz="0.275 0 0" rpy="0 0 0"/>
      <mass value="60"/>
      <inertia ixx="0.108" ixy="0" ixz="0" iyy="1.566" iyz="0" izz="1.566"/>
    </inertial>
    <visual>
      <origin xyz="0.275 0 0" rpy="0 1.570796 0"/>
      <geometry><cylinder radius="0.08" length="0.55"/></geometry>
      <material name="jd_green"/>
    </visual>
  </link>
  <joint name="cyl_rod" type="prismatic">
    <parent link="barrel"/>
    <child link="rod"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0.4" upper="1.6" effort="1e7" velocity="1"/>
  </joint>
  <link name="rod">
    <inertial>
      <origin xyz="-0.275 0 0" rpy="0 0 0"/>
      <mass value="30"/>
      <inertia ixx="0.0135" ixy="0" ixz="0" iyy="0.763" iyz="0" izz="0.763"/>
    </inertial>
    <visual>
      <origin xyz="-0.275 0 0" rpy="0 1.570796 0"/>
      <geometry><cylinder radius="0.04" length="0.55"/></geometry>
      <material name="chrome"/>
    </visual>
  </link>
  <joint name="rod_end_mount" type="fixed">
    <parent link="rod"/>
    <child link="rod_end"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="rod_end"/>
</robot>
