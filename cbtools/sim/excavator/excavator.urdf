<?xml version="1.0"?>
<!--
  A 20-t class hydraulic crawler excavator (proportions of a CAT 320 / Komatsu PC210 class
  machine), for cbtools' simulated pose datasets. Visual geometry only (boxes); the machine is
  kinematic. Frames: x forward, y left, z up; base_link origin on the ground under the swing
  centre. Dimensions (m):
    undercarriage: track length 4.45, gauge 2.38, shoe width 0.60 (overall width 2.98),
                   track height 0.92; slewing ring top (swing joint) 1.00 above ground
    upper structure: width 2.54, tail swing radius 2.80, cab top 3.00 above ground,
                   counterweight clearance 1.05
    boom foot pin (keypoint "cabin"): 0.35 ahead of and 0.25 right of the swing axis,
                   2.00 above ground
    boom 5.70 pin to pin (bent visual, straight kinematics), stick 2.90 pin to pin,
    bucket tip radius 1.45 (about 1.0 m3 bucket, width 1.10)
  Joint angles: swing about z (left positive); boom about -y (positive = boom up, 0 = boom
  horizontal); stick about +y relative to the boom (positive = stick folds down/in);
  bucket about +y relative to the stick (positive = curl).
-->
<robot name="excavator">
  <link name="excavator/base_link">
    <inertial><mass value="20000"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
    <visual>
      <origin xyz="0.0000 1.1900 0.4600" rpy="0.0000 0.0000 0.0000"/>
      <geometry><box size="4.450 0.600 0.920"/></geometry>
      <material name="c15_15_15_100"><color rgba="0.15 0.15 0.15 1.00"/></material>
    </visual>
    <visual>
      <origin xyz="0.0000 -1.1900 0.4600" rpy="0.0000 0.0000 0.0000"/>
      <geometry><box size="4.450 0.600 0.920"/></geometry>
      <material name="c15_15_15_100"><color rgba="0.15 0.15 0.15 1.00"/></material>
    </visual>
    <visual>
      <origin xyz="0.0000 0.0000 0.7500" rpy="0.0000 0.0000 0.0000"/>
      <geometry><box size="2.600 1.800 0.450"/></geometry>
      <material name="c30_30_30_100"><color rgba="0.30 0.30 0.30 1.00"/></material>
    </visual>
    <visual>
      <origin xyz="0.0000 0.0000 0.9600" rpy="0.0000 0.0000 0.0000"/>
      <geometry><cylinder radius="1.000" length="0.080"/></geometry>
      <material name="c30_30_30_100"><color rgba="0.30 0.30 0.30 1.00"/></material>
    </visual>
  </link>
  <joint name="swing" type="continuous">
    <parent link="excavator/base_link"/>
    <child link="excavator/upper"/>
    <origin xyz="0 0 1.0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="1e6" velocity="1.0"/>
  </joint>
  <link name="excavator/upper">
    <inertial><mass value="5000"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
    <visual>
      <origin xyz="-0.5500 0.0000 0.5500" rpy="0.0000 0.0000 0.0000"/>
      <geometry><box size="3.800 2.540 0.950"/></geometry>
      <material name="c95_72_5_100"><color rgba="0.95 0.72 0.05 1.00"/></material>
    </visual>
    <visual>
      <origin xyz="-2.1500 0.0000 0.5000" rpy="0.0000 0.0000 0.0000"/>
      <geometry><box size="0.850 2.540 1.100"/></geometry>
      <material name="c95_72_5_100"><color rgba="0.95 0.72 0.05 1.00"/></material>
    </visual>
    <visual>
      <origin xyz="0.5500 0.7200 1.5000" rpy="0.0000 0.0000 0.0000"/>
      <geometry><box size="1.550 1.000 0.950"/></geometry>
      <material name="c95_72_5_100"><color rgba="0.95 0.72 0.05 1.00"/></material>
    </visual>
    <visual>
      <origin xyz="1.2500 0.7200 1.5000" rpy="0.0000 0.0000 0.0000"/>
      <geometry><box size="0.060 0.920 0.800"/></geometry>
      <material name="c35_45_55_100"><color rgba="0.35 0.45 0.55 1.00"/></material>
    </visual>
    <visual>
      <origin xyz="0.5500 1.2250 1.5500" rpy="0.0000 0.0000 0.0000"/>
      <geometry><box size="1.300 0.020 0.700"/></geometry>
      <material name="c35_45_55_100"><color rgba="0.35 0.45 0.55 1.00"/></material>
    </visual>
    <visual>
      <origin xyz="-1.2000 -0.7000 1.1500" rpy="0.0000 0.0000 0.0000"/>
      <geometry><box size="0.900 0.900 0.250"/></geometry>
      <material name="c15_15_15_100"><color rgba="0.15 0.15 0.15 1.00"/></material>
    </visual>
  </link>
  <joint name="boom" type="revolute">
    <parent link="excavator/upper"/>
    <child link="excavator/boom"/>
    <origin xyz="0.35 -0.25 1.0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.0" upper="1.15" effort="1e6" velocity="1.0"/>
  </joint>
  <link name="excavator/boom">
    <inertial><mass value="1500"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
    <visual>
      <origin xyz="1.4750 0.0000 0.3750" rpy="0.0000 -0.2268 0.0000"/>
      <geometry><box size="3.335 0.550 0.750"/></geometry>
      <material name="c95_72_5_100"><color rgba="0.95 0.72 0.05 1.00"/></material>
    </visual>
    <visual>
      <origin xyz="4.4750 0.0000 0.3750" rpy="0.0000 0.2663 0.0000"/>
      <geometry><box size="2.850 0.500 0.650"/></geometry>
      <material name="c95_72_5_100"><color rgba="0.95 0.72 0.05 1.00"/></material>
    </visual>
    <visual>
      <origin xyz="2.2500 0.0000 0.1000" rpy="0.0000 -0.4939 0.0000"/>
      <geometry><box size="1.476 0.200 0.220"/></geometry>
      <material name="c30_30_30_100"><color rgba="0.30 0.30 0.30 1.00"/></material>
    </visual>
  </link>
  <joint name="stick" type="revolute">
    <parent link="excavator/boom"/>
    <child link="excavator/stick"/>
    <origin xyz="5.7 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.45" upper="2.65" effort="1e6" velocity="1.0"/>
  </joint>
  <link name="excavator/stick">
    <inertial><mass value="800"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
    <visual>
      <origin xyz="1.2250 0.0000 0.0750" rpy="0.0000 0.0422 0.0000"/>
      <geometry><box size="3.553 0.420 0.500"/></geometry>
      <material name="c95_72_5_100"><color rgba="0.95 0.72 0.05 1.00"/></material>
    </visual>
    <visual>
      <origin xyz="-0.3000 0.0000 0.3500" rpy="0.0000 -0.0000 0.0000"/>
      <geometry><box size="0.400 0.300 0.300"/></geometry>
      <material name="c30_30_30_100"><color rgba="0.30 0.30 0.30 1.00"/></material>
    </visual>
  </link>
  <joint name="bucket" type="revolute">
    <parent link="excavator/stick"/>
    <child link="excavator/bucket"/>
    <origin xyz="2.9 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.7" upper="2.5" effort="1e6" velocity="1.0"/>
  </joint>
  <link name="excavator/bucket">
    <inertial><mass value="500"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
    <visual>
      <origin xyz="0.4250 0.0000 0.3350" rpy="0.0000 -0.4683 0.0000"/>
      <geometry><box size="0.953 1.100 0.060"/></geometry>
      <material name="c15_15_15_100"><color rgba="0.15 0.15 0.15 1.00"/></material>
    </visual>
    <visual>
      <origin xyz="1.1500 0.0000 0.2850" rpy="0.0000 0.7235 0.0000"/>
      <geometry><box size="0.801 1.100 0.060"/></geometry>
      <material name="c15_15_15_100"><color rgba="0.15 0.15 0.15 1.00"/></material>
    </visual>
    <visual>
      <origin xyz="0.7500 0.5500 0.2700" rpy="0.0000 0.0000 0.0000"/>
      <geometry><box size="1.300 0.040 0.550"/></geometry>
      <material name="c15_15_15_100"><color rgba="0.15 0.15 0.15 1.00"/></material>
    </visual>
    <visual>
      <origin xyz="0.7500 -0.5500 0.2700" rpy="0.0000 0.0000 0.0000"/>
      <geometry><box size="1.300 0.040 0.550"/></geometry>
      <material name="c15_15_15_100"><color rgba="0.15 0.15 0.15 1.00"/></material>
    </visual>
    <visual>
      <origin xyz="1.4000 0.0000 0.0300" rpy="0.0000 0.0000 0.0000"/>
      <geometry><box size="0.120 1.120 0.060"/></geometry>
      <material name="c30_30_30_100"><color rgba="0.30 0.30 0.30 1.00"/></material>
    </visual>
  </link>
</robot>
