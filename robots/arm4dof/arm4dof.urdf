<?xml version="1.0"?>
<!-- sparedof's 4-DOF arm (Hosoda & Asada's Fig. 1, reconstructed; see README.md).
     Joint 1 is a yaw about z; joints 2-4 are parallel pitches about y. At q = 0 the
     three pitch links lie along +x; a positive pitch turns +x towards -z.
     A crossbar at the hand tip, parallel to the pitch axes, carries the two
     feature points point1 (+y) and point2 (-y). Units: m, rad, rad/s. -->
<robot name="arm4dof">
  <material name="grey"><color rgba="0.55 0.55 0.58 1"/></material>
  <material name="blue"><color rgba="0.20 0.40 0.85 1"/></material>
  <material name="orange"><color rgba="0.95 0.55 0.15 1"/></material>
  <material name="green"><color rgba="0.25 0.70 0.35 1"/></material>
  <material name="purple"><color rgba="0.55 0.30 0.75 1"/></material>
  <material name="black"><color rgba="0.10 0.10 0.10 1"/></material>
  <material name="red"><color rgba="0.90 0.10 0.10 1"/></material>
  <material name="yellow"><color rgba="0.95 0.85 0.10 1"/></material>

  <link name="base_link">
    <visual>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry><cylinder radius="0.08" length="0.10"/></geometry>
      <material name="grey"/>
    </visual>
    <inertial>
      <origin xyz="0 0 0.05"/>
      <mass value="2.0"/>
      <inertia ixx="0.005" iyy="0.005" izz="0.0064" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>

  <!-- yaw column from z = 0.10 m (joint 1) up to z = 0.30 m (joint 2) -->
  <link name="link1">
    <visual>
      <origin xyz="0 0 0.10" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.20"/></geometry>
      <material name="blue"/>
    </visual>
    <inertial>
      <origin xyz="0 0 0.10"/>
      <mass value="1.0"/>
      <inertia ixx="0.0038" iyy="0.0038" izz="0.001" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>

  <!-- first pitch link, 0.40 m -->
  <link name="link2">
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.04" length="0.09"/></geometry>
      <material name="orange"/>
    </visual>
    <visual>
      <origin xyz="0.20 0 0" rpy="0 0 0"/>
      <geometry><box size="0.40 0.05 0.05"/></geometry>
      <material name="orange"/>
    </visual>
    <inertial>
      <origin xyz="0.20 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.0004" iyy="0.0136" izz="0.0136" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>

  <!-- second pitch link, 0.30 m -->
  <link name="link3">
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.035" length="0.08"/></geometry>
      <material name="green"/>
    </visual>
    <visual>
      <origin xyz="0.15 0 0" rpy="0 0 0"/>
      <geometry><box size="0.30 0.04 0.04"/></geometry>
      <material name="green"/>
    </visual>
    <inertial>
      <origin xyz="0.15 0 0"/>
      <mass value="0.7"/>
      <inertia ixx="0.0002" iyy="0.0053" izz="0.0053" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>

  <!-- hand link, 0.20 m, to the crossbar -->
  <link name="hand">
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.03" length="0.07"/></geometry>
      <material name="purple"/>
    </visual>
    <visual>
      <origin xyz="0.10 0 0" rpy="0 0 0"/>
      <geometry><box size="0.20 0.03 0.03"/></geometry>
      <material name="purple"/>
    </visual>
    <inertial>
      <origin xyz="0.10 0 0"/>
      <mass value="0.4"/>
      <inertia ixx="0.0001" iyy="0.0014" izz="0.0014" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>

  <!-- crossbar at the hand tip, along the pitch axis (y), 0.10 m long -->
  <link name="crossbar">
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.008" length="0.10"/></geometry>
      <material name="black"/>
    </visual>
  </link>
  <link name="tool"/>
  <link name="point1">
    <visual>
      <geometry><sphere radius="0.012"/></geometry>
      <material name="red"/>
    </visual>
  </link>
  <link name="point2">
    <visual>
      <geometry><sphere radius="0.012"/></geometry>
      <material name="yellow"/>
    </visual>
  </link>

  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0.10" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" velocity="2.0" effort="20"/>
  </joint>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 0.20" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.9" upper="2.9" velocity="2.0" effort="20"/>
  </joint>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.40 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.9" upper="2.9" velocity="2.0" effort="10"/>
  </joint>
  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="hand"/>
    <origin xyz="0.30 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.9" upper="2.9" velocity="2.0" effort="5"/>
  </joint>
  <joint name="crossbar_joint" type="fixed">
    <parent link="hand"/>
    <child link="crossbar"/>
    <origin xyz="0.20 0 0" rpy="0 0 0"/>
  </joint>
  <joint name="tool_joint" type="fixed">
    <parent link="crossbar"/>
    <child link="tool"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <joint name="point1_joint" type="fixed">
    <parent link="crossbar"/>
    <child link="point1"/>
    <origin xyz="0 0.05 0" rpy="0 0 0"/>
  </joint>
  <joint name="point2_joint" type="fixed">
    <parent link="crossbar"/>
    <child link="point2"/>
    <origin xyz="0 -0.05 0" rpy="0 0 0"/>
  </joint>
</robot>
