<?xml version="1.0"?>
<!--
  A tri-axle dump truck (visual only) that can stand beside the excavator and occlude it.
  Frames: x forward (cab end), y left, z up; origin on the ground under the truck's centre.
  Dimensions (m): length 8.60, width 2.50, cab top 3.05, dump body 5.40 long with its top
  edge 2.75 above ground, wheels radius 0.53.
-->
<robot name="truck">
  <link name="truck/base_link">
    <inertial><mass value="10000"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
    <visual>
      <origin xyz="0.0000 0.0000 0.9500" rpy="0.0000 0.0000 0.0000"/>
      <geometry><box size="8.200 1.000 0.350"/></geometry>
      <material name="c15_15_15_100"><color rgba="0.15 0.15 0.15 1.00"/></material>
    </visual>
    <visual>
      <origin xyz="3.3000 0.0000 2.0500" rpy="0.0000 0.0000 0.0000"/>
      <geometry><box size="1.900 2.450 1.950"/></geometry>
      <material name="c70_10_10_100"><color rgba="0.70 0.10 0.10 1.00"/></material>
    </visual>
    <visual>
      <origin xyz="4.2600 0.0000 2.3500" rpy="0.0000 0.0000 0.0000"/>
      <geometry><box size="0.040 2.100 0.900"/></geometry>
      <material name="c35_45_55_100"><color rgba="0.35 0.45 0.55 1.00"/></material>
    </visual>
    <visual>
      <origin xyz="-1.0000 0.0000 1.2800" rpy="0.0000 0.0000 0.0000"/>
      <geometry><box size="5.400 2.500 0.120"/></geometry>
      <material name="c85_85_88_100"><color rgba="0.85 0.85 0.88 1.00"/></material>
    </visual>
    <visual>
      <origin xyz="-1.0000 1.2200 2.0000" rpy="0.0000 0.0000 0.0000"/>
      <geometry><box size="5.400 0.060 1.500"/></geometry>
      <material name="c85_85_88_100"><color rgba="0.85 0.85 0.88 1.00"/></material>
    </visual>
    <visual>
      <origin xyz="-1.0000 -1.2200 2.0000" rpy="0.0000 0.0000 0.0000"/>
      <geometry><box size="5.400 0.060 1.500"/></geometry>
      <material name="c85_85_88_100"><color rgba="0.85 0.85 0.88 1.00"/></material>
    </visual>
    <visual>
      <origin xyz="1.6700 0.0000 2.0000" rpy="0.0000 0.0000 0.0000"/>
      <geometry><box size="0.060 2.500 1.500"/></geometry>
      <material name="c85_85_88_100"><color rgba="0.85 0.85 0.88 1.00"/></material>
    </visual>
    <visual>
      <origin xyz="-3.6700 0.0000 2.0000" rpy="0.0000 0.0000 0.0000"/>
      <geometry><box size="0.060 2.500 1.500"/></geometry>
      <material name="c85_85_88_100"><color rgba="0.85 0.85 0.88 1.00"/></material>
    </visual>
    <visual>
      <origin xyz="3.2000 1.0000 0.5300" rpy="1.5708 0.0000 0.0000"/>
      <geometry><cylinder radius="0.530" length="0.400"/></geometry>
      <material name="c10_10_10_100"><color rgba="0.10 0.10 0.10 1.00"/></material>
    </visual>
    <visual>
      <origin xyz="3.2000 -1.0000 0.5300" rpy="1.5708 0.0000 0.0000"/>
      <geometry><cylinder radius="0.530" length="0.400"/></geometry>
      <material name="c10_10_10_100"><color rgba="0.10 0.10 0.10 1.00"/></material>
    </visual>
    <visual>
      <origin xyz="-0.9000 1.0000 0.5300" rpy="1.5708 0.0000 0.0000"/>
      <geometry><cylinder radius="0.530" length="0.400"/></geometry>
      <material name="c10_10_10_100"><color rgba="0.10 0.10 0.10 1.00"/></material>
    </visual>
    <visual>
      <origin xyz="-0.9000 -1.0000 0.5300" rpy="1.5708 0.0000 0.0000"/>
      <geometry><cylinder radius="0.530" length="0.400"/></geometry>
      <material name="c10_10_10_100"><color rgba="0.10 0.10 0.10 1.00"/></material>
    </visual>
    <visual>
      <origin xyz="-2.3000 1.0000 0.5300" rpy="1.5708 0.0000 0.0000"/>
      <geometry><cylinder radius="0.530" length="0.400"/></geometry>
      <material name="c10_10_10_100"><color rgba="0.10 0.10 0.10 1.00"/></material>
    </visual>
    <visual>
      <origin xyz="-2.3000 -1.0000 0.5300" rpy="1.5708 0.0000 0.0000"/>
      <geometry><cylinder radius="0.530" length="0.400"/></geometry>
      <material name="c10_10_10_100"><color rgba="0.10 0.10 0.10 1.00"/></material>
    </visual>
  </link>
</robot>
