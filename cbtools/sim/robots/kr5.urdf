<?xml version="1.0"?>
<!--
  KUKA KR 5 arc-class 6-axis arm (payload 5 kg, reach 1411 mm).
  Written for cbtools from the public KUKA datasheet dimensions (not a vendor file).
  Units: metres, radians, rad/s (URDF). The comments give the datasheet values in deg and deg/s.
  Frames follow the ROS-Industrial KUKA convention: at all-zero joints the upper arm and the
  forearm point along +x of base_link (stretched horizontally); A1 and A4/A6 turn about -z/-x so
  that positive angles match the KUKA controller's signs. KUKA home is A1..A6 = 0,-90,90,0,0,0 deg
  (forearm horizontal, flange pointing forward).
  Joint names A1..A6; the tool (mounting flange) frame is the link tool0, z out of the flange.
  Geometry is simple boxes/cylinders sized to the outer dimensions; masses are approximate.
  Reach check: 180 + 600 + sqrt(620^2+120^2)=632 -> 1412 mm (datasheet 1411).
-->
<robot name="kr5">
  <material name="kuka_orange"><color rgba="1.0 0.43 0.0 1.0"/></material>
  <material name="kuka_black"><color rgba="0.12 0.12 0.12 1.0"/></material>
  <material name="track_grey"><color rgba="0.55 0.55 0.6 1.0"/></material>
  <link name="base_link">
    <inertial><origin xyz="0 0 0"/><mass value="70"/><inertia ixx="1.4" ixy="0" ixz="0" iyy="1.4" iyz="0" izz="1.4"/></inertial>
    <visual><origin xyz="0 0 0.06" rpy="0 0 0"/><geometry><cylinder radius="0.18" length="0.12"/></geometry><material name="kuka_black"/></visual>
    <collision><origin xyz="0 0 0.06" rpy="0 0 0"/><geometry><cylinder radius="0.18" length="0.12"/></geometry></collision>
  </link>
  <!-- A1: +/-155 deg, 154 deg/s; axis -z (KUKA sign) -->
  <joint name="A1" type="revolute">
    <parent link="base_link"/><child link="link_1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-2.705260" upper="2.705260" velocity="2.687807" effort="400"/>
  </joint>
  <link name="link_1">
    <inertial><origin xyz="0 0 0"/><mass value="35"/><inertia ixx="0.7" ixy="0" ixz="0" iyy="0.7" iyz="0" izz="0.7"/></inertial>
    <visual><origin xyz="0.09 0 0.26" rpy="0 0 0"/><geometry><box size="0.44 0.26 0.28"/></geometry><material name="kuka_orange"/></visual>
    <collision><origin xyz="0.09 0 0.26" rpy="0 0 0"/><geometry><box size="0.44 0.26 0.28"/></geometry></collision>
  </link>
  <!-- A2: -180..+65 deg, 154 deg/s; A2 sits 180 mm forward of A1 and 400 mm above the mounting face; A2=-90 deg is the upper arm vertical -->
  <joint name="A2" type="revolute">
    <parent link="link_1"/><child link="link_2"/>
    <origin xyz="0.18 0 0.4" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.141593" upper="1.134464" velocity="2.687807" effort="400"/>
  </joint>
  <link name="link_2">
    <inertial><origin xyz="0 0 0"/><mass value="20"/><inertia ixx="0.4" ixy="0" ixz="0" iyy="0.4" iyz="0" izz="0.4"/></inertial>
    <visual><origin xyz="0.3 0 0" rpy="0 0 0"/><geometry><box size="0.76 0.16 0.16"/></geometry><material name="kuka_orange"/></visual>
    <collision><origin xyz="0.3 0 0" rpy="0 0 0"/><geometry><box size="0.76 0.16 0.16"/></geometry></collision>
  </link>
  <!-- A3: -15..+158 deg, 228 deg/s; upper arm A2-A3 600 mm -->
  <joint name="A3" type="revolute">
    <parent link="link_2"/><child link="link_3"/>
    <origin xyz="0.6 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.261799" upper="2.757620" velocity="3.979351" effort="250"/>
  </joint>
  <link name="link_3">
    <inertial><origin xyz="0 0 0"/><mass value="12"/><inertia ixx="0.24" ixy="0" ixz="0" iyy="0.24" iyz="0" izz="0.24"/></inertial>
    <visual><origin xyz="0.15 0 -0.06" rpy="0 0 0"/><geometry><box size="0.44999999999999996 0.15 0.27"/></geometry><material name="kuka_orange"/></visual>
    <collision><origin xyz="0.15 0 -0.06" rpy="0 0 0"/><geometry><box size="0.44999999999999996 0.15 0.27"/></geometry></collision>
  </link>
  <!-- A4: +/-350 deg, 343 deg/s; forearm axis 120 mm below A3, A3 to wrist centre 620 mm -->
  <joint name="A4" type="revolute">
    <parent link="link_3"/><child link="link_4"/>
    <origin xyz="0.3 0 -0.12" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-6.108652" upper="6.108652" velocity="5.986479" effort="60"/>
  </joint>
  <link name="link_4">
    <inertial><origin xyz="0 0 0"/><mass value="6"/><inertia ixx="0.12" ixy="0" ixz="0" iyy="0.12" iyz="0" izz="0.12"/></inertial>
    <visual><origin xyz="0.16 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.06" length="0.32"/></geometry><material name="kuka_orange"/></visual>
    <collision><origin xyz="0.16 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.06" length="0.32"/></geometry></collision>
  </link>
  <!-- A5: +/-130 deg, 384 deg/s; wrist centre -->
  <joint name="A5" type="revolute">
    <parent link="link_4"/><child link="link_5"/>
    <origin xyz="0.32 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.268928" upper="2.268928" velocity="6.702064" effort="60"/>
  </joint>
  <link name="link_5">
    <inertial><origin xyz="0 0 0"/><mass value="2"/><inertia ixx="0.04" ixy="0" ixz="0" iyy="0.04" iyz="0" izz="0.04"/></inertial>
    <visual><origin xyz="0.03 0 0" rpy="0 0 0"/><geometry><box size="0.16 0.1 0.1"/></geometry><material name="kuka_orange"/></visual>
    <collision><origin xyz="0.03 0 0" rpy="0 0 0"/><geometry><box size="0.16 0.1 0.1"/></geometry></collision>
  </link>
  <!-- A6: +/-350 deg, 721 deg/s; wrist centre to mounting flange 115 mm -->
  <joint name="A6" type="revolute">
    <parent link="link_5"/><child link="link_6"/>
    <origin xyz="0.06 0 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-6.108652" upper="6.108652" velocity="12.583824" effort="30"/>
  </joint>
  <link name="link_6">
    <inertial><origin xyz="0 0 0"/><mass value="0.5"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0.0275 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.04" length="0.055"/></geometry><material name="kuka_black"/></visual>
    <collision><origin xyz="0.0275 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.04" length="0.055"/></geometry></collision>
  </link>
  <!-- tool0: mounting flange; its +z is the approach direction (out of the flange) -->
  <joint name="flange" type="fixed">
    <parent link="link_6"/><child link="tool0"/>
    <origin xyz="0.055 0 0" rpy="0 1.570796327 0"/>
  </joint>
  <link name="tool0">
    <inertial><origin xyz="0 0 0"/><mass value="0.01"/><inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0002" iyz="0" izz="0.0002"/></inertial>
  </link>
</robot>
