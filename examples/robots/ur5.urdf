<?xml version="1.0"?>
<!-- A UR5-like six-joint arm for the edrm stack (issue 42), written for this repository.
     Kinematics: the UR5's published link offsets (d1 = 0.089159, a2 = 0.425, a3 = 0.39225,
     d4 = 0.10915, d5 = 0.09465, d6 = 0.0823 m) in the joint layout of the ROS-Industrial
     description (shoulder offset 0.13585 m, elbow offset 0.1197 m). Masses: the published
     link masses (3.7, 8.393, 2.275, 1.219, 1.219, 0.1879 kg). Inertias: each link a solid
     cylinder (radius, length below; Ixx = Iyy = m (3 r^2 + l^2) / 12, Izz = m r^2 / 2) -
     plausible, not the manufacturer's. Limits: +-2 pi rad (elbow +-pi), effort and velocity
     as published (150 / 28 N m, 3.15 / 3.2 rad/s). -->
<robot name="ur5">
  <link name="world"/>
  <joint name="world_joint" type="fixed">
    <parent link="world"/>
    <child link="base_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="base_link">
    <inertial>
      <mass value="4.0"/>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <inertia ixx="0.00443333" ixy="0" ixz="0" iyy="0.00443333" iyz="0" izz="0.0072"/>
    </inertial>
  </link>
  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link"/>
    <child link="shoulder_link"/>
    <origin xyz="0 0 0.089159" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307" upper="6.283185307" effort="150" velocity="3.15"/>
  </joint>
  <!-- a cylinder of radius 0.06 m and length 0.15 m -->
  <link name="shoulder_link">
    <inertial>
      <mass value="3.7"/>
      <origin xyz="0 0 0.0" rpy="0 0 0"/>
      <inertia ixx="0.0102675" ixy="0" ixz="0" iyy="0.0102675" iyz="0" izz="0.00666"/>
    </inertial>
  </link>
  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/>
    <child link="upper_arm_link"/>
    <origin xyz="0 0.13585 0" rpy="0 1.570796325 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.283185307" upper="6.283185307" effort="150" velocity="3.15"/>
  </joint>
  <!-- a cylinder of radius 0.06 m and length 0.56 m -->
  <link name="upper_arm_link">
    <inertial>
      <mass value="8.393"/>
      <origin xyz="0 0 0.28" rpy="0 0 0"/>
      <inertia ixx="0.226890767" ixy="0" ixz="0" iyy="0.226890767" iyz="0" izz="0.0151074"/>
    </inertial>
  </link>
  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/>
    <child link="forearm_link"/>
    <origin xyz="0 -0.1197 0.425" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.141592654" upper="3.141592654" effort="150" velocity="3.15"/>
  </joint>
  <!-- a cylinder of radius 0.06 m and length 0.5 m -->
  <link name="forearm_link">
    <inertial>
      <mass value="2.275"/>
      <origin xyz="0 0 0.25" rpy="0 0 0"/>
      <inertia ixx="0.0494433333" ixy="0" ixz="0" iyy="0.0494433333" iyz="0" izz="0.004095"/>
    </inertial>
  </link>
  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/>
    <child link="wrist_1_link"/>
    <origin xyz="0 0 0.39225" rpy="0 1.570796325 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.283185307" upper="6.283185307" effort="28" velocity="3.2"/>
  </joint>
  <!-- a cylinder of radius 0.06 m and length 0.12 m -->
  <link name="wrist_1_link">
    <inertial>
      <mass value="1.219"/>
      <origin xyz="0 0 0.0" rpy="0 0 0"/>
      <inertia ixx="0.0025599" ixy="0" ixz="0" iyy="0.0025599" iyz="0" izz="0.0021942"/>
    </inertial>
  </link>
  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/>
    <child link="wrist_2_link"/>
    <origin xyz="0 0.093 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307" upper="6.283185307" effort="28" velocity="3.2"/>
  </joint>
  <!-- a cylinder of radius 0.06 m and length 0.12 m -->
  <link name="wrist_2_link">
    <inertial>
      <mass value="1.219"/>
      <origin xyz="0 0 0.0" rpy="0 0 0"/>
      <inertia ixx="0.0025599" ixy="0" ixz="0" iyy="0.0025599" iyz="0" izz="0.0021942"/>
    </inertial>
  </link>
  <joint name="wrist_3_joint" type="revolute">
    <parent link="wrist_2_link"/>
    <child link="wrist_3_link"/>
    <origin xyz="0 0 0.09465" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.283185307" upper="6.283185307" effort="28" velocity="3.2"/>
  </joint>
  <!-- a cylinder of radius 0.0375 m and length 0.0345 m -->
  <link name="wrist_3_link">
    <inertial>
      <mass value="0.1879"/>
      <origin xyz="0 0 0.0" rpy="0 0 0"/>
      <inertia ixx="8.4695925e-05" ixy="0" ixz="0" iyy="8.4695925e-05" iyz="0" izz="0.000132117187"/>
    </inertial>
  </link>
  <joint name="ee_fixed_joint" type="fixed">
    <parent link="wrist_3_link"/>
    <child link="ee_link"/>
    <origin xyz="0 0.0823 0" rpy="0 0 1.570796325"/>
  </joint>
  <link name="ee_link"/>
</robot>
