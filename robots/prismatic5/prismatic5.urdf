<?xml version="1.0"?>
<!-- prismatic5: a 5-DoF spatial arm for sparedof's URDF swap-in tests.
     Joints, base to tip: yaw (revolute, z), lift (prismatic, z), a FIXED shoulder
     offset between them and the next movable joint, pitch (revolute, y),
     telescope (prismatic, x), wrist (continuous, y). Tool frame: "tool".
     See README.md beside this file for the dimensions. -->
<robot name="prismatic5">
  <material name="grey"><color rgba="0.35 0.35 0.38 1"/></material>
  <material name="dark"><color rgba="0.18 0.18 0.2 1"/></material>
  <material name="orange"><color rgba="0.95 0.55 0.15 1"/></material>
  <material name="blue"><color rgba="0.2 0.45 0.85 1"/></material>
  <material name="green"><color rgba="0.2 0.7 0.35 1"/></material>
  <material name="red"><color rgba="0.85 0.1 0.1 1"/></material>

  <link name="base_link">
    <visual>
      <origin xyz="0 0 0.025" rpy="0 0 0"/>
      <geometry><box size="0.24 0.24 0.05"/></geometry>
      <material name="grey"/>
    </visual>
    <inertial>
      <origin xyz="0 0 0.025" rpy="0 0 0"/>
      <mass value="5.0"/>
      <inertia ixx="0.025" ixy="0" ixz="0" iyy="0.025" iyz="0" izz="0.048"/>
    </inertial>
  </link>

  <!-- 1. yaw: the column turns about the vertical -->
  <link name="column">
    <visual>
      <origin xyz="0 0 0.3" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.6"/></geometry>
      <material name="dark"/>
    </visual>
    <inertial>
      <origin xyz="0 0 0.3" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.06" ixy="0" ixz="0" iyy="0.06" iyz="0" izz="0.0016"/>
    </inertial>
  </link>
  <joint name="yaw" type="revolute">
    <parent link="base_link"/>
    <child link="column"/>
    <origin xyz="0 0 0.05" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="50" velocity="1.5"/>
  </joint>

  <!-- 2. lift: a carriage slides up the column -->
  <link name="carriage">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.12 0.12 0.1"/></geometry>
      <material name="orange"/>
    </visual>
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.002" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.0024"/>
    </inertial>
  </link>
  <joint name="lift" type="prismatic">
    <parent link="column"/>
    <child link="carriage"/>
    <origin xyz="0 0 0.15" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0" upper="0.4" effort="200" velocity="0.3"/>
  </joint>

  <!-- fixed between movable joints: the shoulder sits 0.1 m in front of the carriage -->
  <link name="shoulder">
    <visual>
      <origin xyz="0 0 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.035" length="0.1"/></geometry>
      <material name="dark"/>
    </visual>
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.0003" ixy="0" ixz="0" iyy="0.0003" iyz="0" izz="0.0003"/>
    </inertial>
  </link>
  <joint name="shoulder_mount" type="fixed">
    <parent link="carriage"/>
    <child link="shoulder"/>
    <origin xyz="0.1 0 0.02" rpy="0 0 0"/>
  </joint>

  <!-- 3. pitch: the upper arm, 0.3 m along its x -->
  <link name="upper_arm">
    <visual>
      <origin xyz="0.15 0 0" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.03" length="0.3"/></geometry>
      <material name="blue"/>
    </visual>
    <inertial>
      <origin xyz="0.15 0 0" rpy="0 0 0"/>
      <mass value="0.8"/>
      <inertia ixx="0.0004" ixy="0" ixz="0" iyy="0.006" iyz="0" izz="0.006"/>
    </inertial>
  </link>
  <joint name="pitch" type="revolute">
    <parent link="shoulder"/>
    <child link="upper_arm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.6" upper="1.6" effort="40" velocity="1.5"/>
  </joint>

  <!-- 4. telescope: the forearm slides out of the upper arm along x -->
  <link name="forearm">
    <visual>
      <origin xyz="0.1 0 0" rpy="0 1.5708 0"/>
      <geometry><box size="0.04 0.04 0.2"/></geometry>
      <material name="green"/>
    </visual>
    <inertial>
      <origin xyz="0.1 0 0" rpy="0 0 0"/>
      <mass value="0.4"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0014" iyz="0" izz="0.0014"/>
    </inertial>
  </link>
  <joint name="telescope" type="prismatic">
    <parent link="upper_arm"/>
    <child link="forearm"/>
    <origin xyz="0.3 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0.0" upper="0.25" effort="100" velocity="0.3"/>
  </joint>

  <!-- 5. wrist: a continuous pitch at the forearm's end; the hand is 0.15 m long -->
  <link name="hand">
    <visual>
      <origin xyz="0.075 0 0" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.02" length="0.15"/></geometry>
      <material name="orange"/>
    </visual>
    <inertial>
      <origin xyz="0.075 0 0" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="0.00004" ixy="0" ixz="0" iyy="0.0004" iyz="0" izz="0.0004"/>
    </inertial>
  </link>
  <joint name="wrist" type="continuous">
    <parent link="forearm"/>
    <child link="hand"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="10" velocity="2.0"/>
  </joint>

  <link name="tool">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.025"/></geometry>
      <material name="red"/>
    </visual>
  </link>
  <joint name="tool_mount" type="fixed">
    <parent link="hand"/>
    <child link="tool"/>
    <origin xyz="0.15 0 0" rpy="0 0 0"/>
  </joint>
</robot>
