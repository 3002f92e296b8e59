<?xml version="1.0"?>
<!--
  A simulated excavator bucket for the KUKA lab rig (§2.5.1: "a bucket is mounted on the robot
  arm end-effector"). Mounted on the KR120 flange: this file's base frame is tool0 (z out of the
  flange). Width 0.35 m; cutting-edge middle (keypoint "bucket_tip") at (0.10, 0, 0.40) m; the
  cavity opens towards +x, the side that A5 curls to.
-->
<robot name="kuka_bucket">
  <link name="bucket">
    <inertial><mass value="20"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
    <visual>
      <origin xyz="0.0000 0.0000 0.0200" rpy="0.0000 0.0000 0.0000"/>
      <geometry><box size="0.200 0.200 0.040"/></geometry>
      <material name="c55_55_57_100"><color rgba="0.55 0.55 0.58 1.00"/></material>
    </visual>
    <visual>
      <origin xyz="-0.0600 0.0000 0.1500" rpy="0.0000 -2.0701 0.0000"/>
      <geometry><box size="0.251 0.350 0.025"/></geometry>
      <material name="c95_75_10_100"><color rgba="0.95 0.75 0.10 1.00"/></material>
    </visual>
    <visual>
      <origin xyz="-0.0100 0.0000 0.3300" rpy="0.0000 -0.5667 0.0000"/>
      <geometry><box size="0.261 0.350 0.025"/></geometry>
      <material name="c95_75_10_100"><color rgba="0.95 0.75 0.10 1.00"/></material>
    </visual>
    <visual>
      <origin xyz="-0.0100 0.1750 0.2200" rpy="0.0000 0.0000 0.0000"/>
      <geometry><box size="0.240 0.020 0.340"/></geometry>
      <material name="c95_75_10_100"><color rgba="0.95 0.75 0.10 1.00"/></material>
    </visual>
    <visual>
      <origin xyz="-0.0100 -0.1750 0.2200" rpy="0.0000 0.0000 0.0000"/>
      <geometry><box size="0.240 0.020 0.340"/></geometry>
      <material name="c95_75_10_100"><color rgba="0.95 0.75 0.10 1.00"/></material>
    </visual>
    <visual>
      <origin xyz="0.1000 0.0000 0.4000" rpy="0.0000 0.0000 0.0000"/>
      <geometry><box size="0.040 0.360 0.020"/></geometry>
      <material name="c55_55_57_100"><color rgba="0.55 0.55 0.58 1.00"/></material>
    </visual>
  </link>
</robot>
