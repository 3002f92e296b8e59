<?xml version="1.0"?>
<!--
  KUKA KR 120 R2700-class 6-axis arm (payload 120 kg, reach 2696 mm).
  Written for cbtools from the public KUKA datasheet dimensions (not a vendor file).
  Units: metres, radians, rad/s (URDF). The comments give the datasheet values in deg and deg/s.
  Frames follow the ROS-Industrial KUKA convention: at all-zero joints the upper arm and the
  forearm point along +x of base_link (stretched horizontally); A1 and A4/A6 turn about -z/-x so
  that positive angles match the KUKA controller's signs. KUKA home is A1..A6 = 0,-90,90,0,0,0 deg
  (forearm horizontal, flange pointing forward).
  Joint names A1..A6; the tool (mounting flange) frame is the link tool0, z out of the flange.
  Geometry is simple boxes/cylinders sized to the outer dimensions; masses are approximate.
  Reach check: A1-A2 330 + A2-A3 1150 + A3-wrist sqrt(1220^2+115^2)=1225 -> 2705 mm (datasheet 2696).
-->
<robot name="kr120">
  <material name="kuka_orange"><color rgba="1.0 0.43 0.0 1.0"/></material>
  <material name="kuka_black"><color rgba="0.12 0.12 0.12 1.0"/></material>
  <material name="track_grey"><color rgba="0.55 0.55 0.6 1.0"/></material>
  <link name="base_link">
    <inertial><origin xyz="0 0 0"/><mass value="900"/><inertia ixx="18.0" ixy="0" ixz="0" iyy="18.0" iyz="0" izz="18.0"/></inertial>
    <visual><origin xyz="0 0 0.125" rpy="0 0 0"/><geometry><cylinder radius="0.38" length="0.25"/></geometry><material name="kuka_black"/></visual>
    <collision><origin xyz="0 0 0.125" rpy="0 0 0"/><geometry><cylinder radius="0.38" length="0.25"/></geometry></collision>
  </link>
  <!-- A1: +/-185 deg, 136 deg/s; axis -z (KUKA sign: positive turns clockwise seen from above) -->
  <joint name="A1" type="revolute">
    <parent link="base_link"/><child link="link_1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-3.228859" upper="3.228859" velocity="2.373648" effort="8000"/>
  </joint>
  <link name="link_1">
    <inertial><origin xyz="0 0 0"/><mass value="450"/><inertia ixx="9.0" ixy="0" ixz="0" iyy="9.0" iyz="0" izz="9.0"/></inertial>
    <visual><origin xyz="0.165 0 0.4475" rpy="0 0 0"/><geometry><box size="0.8800000000000001 0.55 0.395"/></geometry><material name="kuka_orange"/></visual>
    <collision><origin xyz="0.165 0 0.4475" rpy="0 0 0"/><geometry><box size="0.8800000000000001 0.55 0.395"/></geometry></collision>
  </link>
  <!-- A2: -140..-5 deg, 130 deg/s; A2 sits 330 mm forward of A1 and 645 mm above the mounting face; A2=-90 deg is the upper arm vertical -->
  <joint name="A2" type="revolute">
    <parent link="link_1"/><child link="link_2"/>
    <origin xyz="0.33 0 0.645" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.443461" upper="-0.087266" velocity="2.268928" effort="8000"/>
  </joint>
  <link name="link_2">
    <inertial><origin xyz="0 0 0"/><mass value="250"/><inertia ixx="5.0" ixy="0" ixz="0" iyy="5.0" iyz="0" izz="5.0"/></inertial>
    <visual><origin xyz="0.575 0 0" rpy="0 0 0"/><geometry><box size="1.47 0.32 0.32"/></geometry><material name="kuka_orange"/></visual>
    <collision><origin xyz="0.575 0 0" rpy="0 0 0"/><geometry><box size="1.47 0.32 0.32"/></geometry></collision>
  </link>
  <!-- A3: -120..+168 deg, 120 deg/s; upper arm A2-A3 1150 mm; A3=+90 deg with A2=-90 deg puts the forearm horizontal (KUKA home) -->
  <joint name="A3" type="revolute">
    <parent link="link_2"/><child link="link_3"/>
    <origin xyz="1.15 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.094395" upper="2.932153" velocity="2.094395" effort="5000"/>
  </joint>
  <link name="link_3">
    <inertial><origin xyz="0 0 0"/><mass value="160"/><inertia ixx="3.2" ixy="0" ixz="0" iyy="3.2" iyz="0" izz="3.2"/></inertial>
    <visual><origin xyz="0.25 0 -0.0575" rpy="0 0 0"/><geometry><box size="0.8 0.3 0.415"/></geometry><material name="kuka_orange"/></visual>
    <collision><origin xyz="0.25 0 -0.0575" rpy="0 0 0"/><geometry><box size="0.8 0.3 0.415"/></geometry></collision>
  </link>
  <!-- A4: +/-350 deg, 292 deg/s; forearm axis 115 mm below A3 (datasheet offset), A3 to wrist centre 1220 mm -->
  <joint name="A4" type="revolute">
    <parent link="link_3"/><child link="link_4"/>
    <origin xyz="0.5 0 -0.115" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-6.108652" upper="6.108652" velocity="5.096361" effort="1000"/>
  </joint>
  <link name="link_4">
    <inertial><origin xyz="0 0 0"/><mass value="90"/><inertia ixx="1.8" ixy="0" ixz="0" iyy="1.8" iyz="0" izz="1.8"/></inertial>
    <visual><origin xyz="0.36 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.12" length="0.72"/></geometry><material name="kuka_orange"/></visual>
    <collision><origin xyz="0.36 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.12" length="0.72"/></geometry></collision>
  </link>
  <!-- A5: +/-125 deg, 258 deg/s; wrist centre -->
  <joint name="A5" type="revolute">
    <parent link="link_4"/><child link="link_5"/>
    <origin xyz="0.72 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.181662" upper="2.181662" velocity="4.502949" effort="1000"/>
  </joint>
  <link name="link_5">
    <inertial><origin xyz="0 0 0"/><mass value="30"/><inertia ixx="0.6" ixy="0" ixz="0" iyy="0.6" iyz="0" izz="0.6"/></inertial>
    <visual><origin xyz="0.0625 0 0" rpy="0 0 0"/><geometry><box size="0.325 0.2 0.2"/></geometry><material name="kuka_orange"/></visual>
    <collision><origin xyz="0.0625 0 0" rpy="0 0 0"/><geometry><box size="0.325 0.2 0.2"/></geometry></collision>
  </link>
  <!-- A6: +/-350 deg, 284 deg/s; wrist centre to mounting flange 215 mm -->
  <joint name="A6" type="revolute">
    <parent link="link_5"/><child link="link_6"/>
    <origin xyz="0.125 0 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-6.108652" upper="6.108652" velocity="4.956735" effort="600"/>
  </joint>
  <link name="link_6">
    <inertial><origin xyz="0 0 0"/><mass value="8"/><inertia ixx="0.16" ixy="0" ixz="0" iyy="0.16" iyz="0" izz="0.16"/></inertial>
    <visual><origin xyz="0.045 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.08" length="0.09"/></geometry><material name="kuka_black"/></visual>
    <collision><origin xyz="0.045 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.08" length="0.09"/></geometry></collision>
  </link>
  <!-- tool0: mounting flange; its +z is the approach direction (out of the flange) -->
  <joint name="flange" type="fixed">
    <parent link="link_6"/><child link="tool0"/>
    <origin xyz="0.09 0 0" rpy="0 1.570796327 0"/>
  </joint>
  <link name="tool0">
    <inertial><origin xyz="0 0 0"/><mass value="0.01"/><inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0002" iyz="0" izz="0.0002"/></inertial>
  </link>
</robot>
