<?xml version="1.0"?>
<!-- Hydraulic excavator arm (planar x-z, rotations about y), scaled x1.3128
     from KennyVilella/excavator_simulator_mujoco (model/excavator/README.md).
     Every value, its tag [T]/[D]/[A]/[S] and reasoning: excavator.md.
     Revolute axes are 0 -1 0: positive angles are counterclockwise in the side
     view (x forward/right, z up); the boom at +30 deg is raised. Link frames:
     x along the link line (C->H, H->M, M->L, K->J, L->J, cylinder axis).
     Cylinder rod frames sit at the rod-end pin: <cyl>_rod = pin-to-pin length. -->
<robot name="excavator">
  <material name="cat_yellow"><color rgba="0.98 0.65 0.15 1"/></material>
  <material name="dark"><color rgba="0.2 0.2 0.2 1"/></material>
  <material name="bucket_grey"><color rgba="0.35 0.35 0.35 1"/></material>
  <material name="steel"><color rgba="0.6 0.6 0.62 1"/></material>
  <material name="chrome"><color rgba="0.9 0.9 0.95 1"/></material>
  <material name="pin"><color rgba="0.9 0.1 0.1 1"/></material>
  <link name="chassis">  <!-- fixed to the ground; origin on the ground below the slew axis -->
    <visual>
      <origin xyz="-1 0 1.75" rpy="0 0 0"/>
      <geometry><box size="3.2 2.6 1.5"/></geometry>
      <material name="cat_yellow"/>
    </visual>
    <visual>
      <origin xyz="0.25 0 2.35" rpy="0 0 0"/>
      <geometry><box size="1 0.9 1.2"/></geometry>
      <material name="cat_yellow"/>
    </visual>
    <visual>
      <origin xyz="-0.3 0 0.5" rpy="0 0 0"/>
      <geometry><box size="4.5 2.8 1"/></geometry>
      <material name="dark"/>
    </visual>
  </link>
  <joint name="C_mount" type="fixed">
    <parent link="chassis"/>
    <child link="C"/>
    <origin xyz="0.427448 0 1.517597" rpy="0 0 0"/>
  </joint>
  <link name="C">
    <visual>
      <origin xyz="0 0 0" rpy="1.570796 0 0"/>
      <geometry><cylinder radius="0.07" length="0.5"/></geometry>
      <material name="pin"/>
    </visual>
  </link>
  <joint name="D_mount" type="fixed">
    <parent link="chassis"/>
    <child link="D"/>
    <origin xyz="1.05024 0 1.206463" rpy="0 0 0"/>
  </joint>
  <link name="D">
    <visual>
      <origin xyz="0 0 0" rpy="1.570796 0 0"/>
      <geometry><cylinder radius="0.07" length="0.5"/></geometry>
      <material name="pin"/>
    </visual>
  </link>
  <joint name="boom" type="revolute">
    <parent link="chassis"/>
    <child link="boom_link"/>
    <origin xyz="0.427448 0 1.517597" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.6" upper="1.4" effort="1e7" velocity="2"/>
  </joint>
  <link name="boom_link">
    <inertial>
      <origin xyz="2.269831 0 0.607826" rpy="0 0 0"/>
      <mass value="3620.059317"/>
      <inertia ixx="339.243936" ixy="0" ixz="0" iyy="6894.060668" iyz="0" izz="6589.910933"/>
    </inertial>
    <visual>
      <origin xyz="1.3 0 0.475" rpy="0 -0.350314 0"/>
      <geometry><box size="2.768122 0.45 0.55"/></geometry>
      <material name="cat_yellow"/>
    </visual>
    <visual>
      <origin xyz="3.823858 0 0.475" rpy="0 0.370221 0"/>
      <geometry><box size="2.625607 0.45 0.5"/></geometry>
      <material name="cat_yellow"/>
    </visual>
  </link>
  <joint name="E_mount" type="fixed">
    <parent link="boom_link"/>
    <child link="E"/>
    <origin xyz="2.01121 0 0.900581" rpy="0 0 0"/>
  </joint>
  <link name="E">
    <visual>
      <origin xyz="0 0 0" rpy="1.570796 0 0"/>
      <geometry><cylinder radius="0.06" length="0.5"/></geometry>
      <material name="pin"/>
    </visual>
  </link>
  <joint name="F_mount" type="fixed">
    <parent link="boom_link"/>
    <child link="F"/>
    <origin xyz="2.842212 0 1.239283" rpy="0 0 0"/>
  </joint>
  <link name="F">
    <visual>
      <origin xyz="0 0 0" rpy="1.570796 0 0"/>
      <geometry><cylinder radius="0.06" length="0.5"/></geometry>
      <material name="pin"/>
    </visual>
  </link>
  <joint name="arm" type="revolute">
    <parent link="boom_link"/>
    <child link="arm_link"/>
    <origin xyz="5.047716 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.6" upper="-0.3" effort="1e7" velocity="2"/>
  </joint>
  <link name="arm_link">
    <inertial>
      <origin xyz="0.624893 0 0.156223" rpy="0 0 0"/>
      <mass value="1991.032624"/>
      <inertia ixx="58.490334" ixy="0" ixz="0" iyy="1177.605386" iyz="0" izz="1130.813119"/>
    </inertial>
    <visual>
      <origin xyz="-0.261676 0 0.271491" rpy="0 -0.168441 0"/>
      <geometry><box size="0.936608 0.35 0.35"/></geometry>
      <material name="cat_yellow"/>
    </visual>
    <visual>
      <origin xyz="1.410174 0 0.175" rpy="0 0.143612 0"/>
      <geometry><box size="2.445524 0.35 0.4"/></geometry>
      <material name="cat_yellow"/>
    </visual>
    <visual>
      <origin xyz="-0.161676 0 0.046491" rpy="0 0.255127 0"/>
      <geometry><box size="1.160931 0.3 0.3"/></geometry>
      <material name="cat_yellow"/>
    </visual>
    <visual>
      <origin xyz="-0.3 0 0.55" rpy="0 -1.570796 0"/>
      <geometry><box size="0.5 0.2 0.15"/></geometry>
      <material name="cat_yellow"/>
    </visual>
  </link>
  <joint name="G_mount" type="fixed">
    <parent link="arm_link"/>
    <child link="G"/>
    <origin xyz="-0.723353 0 0.192982" rpy="0 0 0"/>
  </joint>
  <link name="G">
    <visual>
      <origin xyz="0 0 0" rpy="1.570796 0 0"/>
      <geometry><cylinder radius="0.05" length="0.5"/></geometry>
      <material name="pin"/>
    </visual>
  </link>
  <joint name="I_mount" type="fixed">
    <parent link="arm_link"/>
    <child link="I"/>
    <origin xyz="-0.3 0 0.8" rpy="0 0 0"/>
  </joint>
  <link name="I">
    <visual>
      <origin xyz="0 0 0" rpy="1.570796 0 0"/>
      <geometry><cylinder radius="0.05" length="0.5"/></geometry>
      <material name="pin"/>
    </visual>
  </link>
  <joint name="K_mount" type="fixed">
    <parent link="arm_link"/>
    <child link="K"/>
    <origin xyz="1.1 0 0" rpy="0 0 0"/>
  </joint>
  <link name="K">
    <visual>
      <origin xyz="0 0 0" rpy="1.570796 0 0"/>
      <geometry><cylinder radius="0.05" length="0.5"/></geometry>
      <material name="pin"/>
    </visual>
  </link>
  <joint name="bucket" type="revolute">
    <parent link="arm_link"/>
    <child link="bucket_link"/>
    <origin xyz="2.620349 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.5" upper="2.8" effort="1e7" velocity="2"/>
  </joint>
  <link name="bucket_link">
    <inertial>
      <origin xyz="0.303257 0 -0.61439" rpy="0 0 0"/>
      <mass value="1018.141683"/>
      <inertia ixx="300.25038" ixy="0" ixz="0" iyy="253.458113" iyz="0" izz="214.464557"/>
    </inertial>
    <visual>
      <origin xyz="0.320892 0 -0.650118" rpy="0 1.11229 0"/>
      <geometry><box size="1.45 1.2 0.08"/></geometry>
      <material name="bucket_grey"/>
    </visual>
    <visual>
      <origin xyz="0.675266 0 -0.357565" rpy="0 1.10954 0"/>
      <geometry><box size="0.798587 1.2 0.08"/></geometry>
      <material name="bucket_grey"/>
    </visual>
    <visual>
      <origin xyz="0.747382 0 -1.007683" rpy="0 1.917198 0"/>
      <geometry><box size="0.622056 1.2 0.08"/></geometry>
      <material name="bucket_grey"/>
    </visual>
  </link>
  <joint name="L_mount" type="fixed">
    <parent link="bucket_link"/>
    <child link="L"/>
    <origin xyz="0.497551 0 0" rpy="0 0 0"/>
  </joint>
  <link name="L">
    <visual>
      <origin xyz="0 0 0" rpy="1.570796 0 0"/>
      <geometry><cylinder radius="0.05" length="0.5"/></geometry>
      <material name="pin"/>
    </visual>
  </link>
  <joint name="bucket_tip_mount" type="fixed">
    <parent link="bucket_link"/>
    <child link="bucket_tip"/>
    <origin xyz="0.641783 0 -1.300236" rpy="0 0 0"/>
  </joint>
  <link name="bucket_tip"/>
  <joint name="guide" type="revolute">
    <parent link="arm_link"/>
    <child link="guide_link"/>
    <origin xyz="1.1 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1" upper="3" effort="1e7" velocity="2"/>
  </joint>
  <link name="guide_link">
    <inertial>
      <origin xyz="0.55 0 0" rpy="0 0 0"/>
      <mass value="40"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="4.033333" iyz="0" izz="4.033333"/>
    </inertial>
    <visual>
      <origin xyz="0.55 0 0" rpy="0 0 0"/>
      <geometry><box size="1.1 0.12 0.1"/></geometry>
      <material name="steel"/>
    </visual>
  </link>
  <joint name="guide_J_mount" type="fixed">
    <parent link="guide_link"/>
    <child link="guide_J"/>
    <origin xyz="1.1 0 0" rpy="0 0 0"/>
  </joint>
  <link name="guide_J">
    <visual>
      <origin xyz="0 0 0" rpy="1.570796 0 0"/>
      <geometry><cylinder radius="0.05" length="0.5"/></geometry>
      <material name="pin"/>
    </visual>
  </link>
  <joint name="coupler" type="revolute">
    <parent link="bucket_link"/>
    <child link="coupler_link"/>
    <origin xyz="0.497551 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.5" upper="3" effort="1e7" velocity="2"/>
  </joint>
  <link name="coupler_link">
    <inertial>
      <origin xyz="0.725 0 0" rpy="0 0 0"/>
      <mass value="40"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="7.008333" iyz="0" izz="7.008333"/>
    </inertial>
    <visual>
      <origin xyz="0.725 0 0" rpy="0 0 0"/>
      <geometry><box size="1.45 0.12 0.1"/></geometry>
      <material name="steel"/>
    </visual>
  </link>
  <joint name="coupler_J_mount" type="fixed">
    <parent link="coupler_link"/>
    <child link="coupler_J"/>
    <origin xyz="1.45 0 0" rpy="0 0 0"/>
  </joint>
  <link name="coupler_J"/>
  <joint name="boom_cyl_barrel" type="revolute">
    <parent link="chassis"/>
    <child link="boom_cyl_barrel"/>
    <origin xyz="1.05024 0 1.206463" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.2" upper="3.2" effort="1e7" velocity="2"/>
  </joint>
  <link name="boom_cyl_barrel">
    <inertial>
      <origin xyz="0.521182 0 0" rpy="0 0 0"/>
      <mass value="262.4543"/>
      <inertia ixx="10.918196" ixy="0" ixz="0" iyy="33.144522" iyz="0" izz="42.892911"/>
    </inertial>
    <visual>
      <origin xyz="0.521182 0 0" rpy="0 1.570796 0"/>
      <geometry><cylinder radius="0.11" length="1.042363"/></geometry>
      <material name="cat_yellow"/>
    </visual>
  </link>
  <joint name="boom_cyl_rod" type="prismatic">
    <parent link="boom_cyl_barrel"/>
    <child link="boom_cyl_rod"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0.9" upper="2.5" effort="1e7" velocity="1"/>
  </joint>
  <link name="boom_cyl_rod">
    <inertial>
      <origin xyz="-0.720727 0 0" rpy="0 0 0"/>
      <mass value="65.613575"/>
      <inertia ixx="2.729549" ixy="0" ixz="0" iyy="19.886713" iyz="0" izz="22.616262"/>
    </inertial>
    <visual>
      <origin xyz="-0.720727 0 0" rpy="0 1.570796 0"/>
      <geometry><cylinder radius="0.07" length="1.441454"/></geometry>
      <material name="chrome"/>
    </visual>
  </link>
  <joint name="boom_cyl_end_mount" type="fixed">
    <parent link="boom_cyl_rod"/>
    <child link="boom_cyl_end"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="boom_cyl_end"/>
  <joint name="arm_cyl_barrel" type="revolute">
    <parent link="boom_link"/>
    <child link="arm_cyl_barrel"/>
    <origin xyz="2.842212 0 1.239283" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.2" upper="3.2" effort="1e7" velocity="2"/>
  </joint>
  <link name="arm_cyl_barrel">
    <inertial>
      <origin xyz="0.762737 0 0" rpy="0 0 0"/>
      <mass value="142.539836"/>
      <inertia ixx="0.272955" ixy="0" ixz="0" iyy="37.433814" iyz="0" izz="37.433814"/>
    </inertial>
    <visual>
      <origin xyz="0.762737 0 0" rpy="0 1.570796 0"/>
      <geometry><cylinder radius="0.09" length="1.525474"/></geometry>
      <material name="cat_yellow"/>
    </visual>
  </link>
  <joint name="arm_cyl_rod" type="prismatic">
    <parent link="arm_cyl_barrel"/>
    <child link="arm_cyl_rod"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="1" upper="2.6" effort="1e7" velocity="1"/>
  </joint>
  <link name="arm_cyl_rod">
    <inertial>
      <origin xyz="-0.586822 0 0" rpy="0 0 0"/>
      <mass value="67.876112"/>
      <inertia ixx="0.116981" ixy="0" ixz="0" iyy="16.377293" iyz="0" izz="16.377293"/>
    </inertial>
    <visual>
      <origin xyz="-0.586822 0 0" rpy="0 1.570796 0"/>
      <geometry><cylinder radius="0.055" length="1.173643"/></geometry>
      <material name="chrome"/>
    </visual>
  </link>
  <joint name="arm_cyl_end_mount" type="fixed">
    <parent link="arm_cyl_rod"/>
    <child link="arm_cyl_end"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="arm_cyl_end"/>
  <joint name="bucket_cyl_barrel" type="revolute">
    <parent link="arm_link"/>
    <child link="bucket_cyl_barrel"/>
    <origin xyz="-0.3 0 0.8" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.2" upper="3.2" effort="1e7" velocity="2"/>
  </joint>
  <link name="bucket_cyl_barrel">
    <inertial>
      <origin xyz="0.43585 0 0" rpy="0 0 0"/>
      <mass value="56.563427"/>
      <inertia ixx="0.077987" ixy="0" ixz="0" iyy="7.408776" iyz="0" izz="7.408776"/>
    </inertial>
    <visual>
      <origin xyz="0.43585 0 0" rpy="0 1.570796 0"/>
      <geometry><cylinder radius="0.07" length="0.871699"/></geometry>
      <material name="cat_yellow"/>
    </visual>
  </link>
  <joint name="bucket_cyl_rod" type="prismatic">
    <parent link="bucket_cyl_barrel"/>
    <child link="bucket_cyl_rod"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0.8" upper="2.3" effort="1e7" velocity="1"/>
  </joint>
  <link name="bucket_cyl_rod">
    <inertial>
      <origin xyz="-0.430598 0 0" rpy="0 0 0"/>
      <mass value="36.200593"/>
      <inertia ixx="0.077987" ixy="0" ixz="0" iyy="5.069162" iyz="0" izz="5.069162"/>
    </inertial>
    <visual>
      <origin xyz="-0.430598 0 0" rpy="0 1.570796 0"/>
      <geometry><cylinder radius="0.045" length="0.861197"/></geometry>
      <material name="chrome"/>
    </visual>
  </link>
  <joint name="bucket_cyl_end_mount" type="fixed">
    <parent link="bucket_cyl_rod"/>
    <child link="bucket_cyl_end"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="bucket_cyl_end"/>
</robot>
