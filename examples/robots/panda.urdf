<?xml version="1.0"?>
<!-- A Panda-like seven-joint arm for the edrm stack (issue 42), written for this repository.
     Kinematics, limits, efforts and velocities: the Franka Emika Panda's published joint
     layout (modified DH: d1 = 0.333, d3 = 0.316, a4 = 0.0825, a5 = -0.0825, d5 = 0.384,
     a7 = 0.088, flange 0.107 m; joint 4 in [-3.0718, -0.0698] rad, joint 6 in
     [-0.0175, 3.7525] rad). Masses, centres of mass and inertias: plausible values of the
     order of the Panda's (18 kg in all with a 0.73-kg hand), each link a solid sphere of
     radius 0.07 m about its centre of mass (I = 2/5 m r^2) - not Franka's data. -->
<robot name="panda">
  <link name="panda_link0">
    <inertial>
      <mass value="2.9"/>
      <origin xyz="-0.03 0 0.04" rpy="0 0 0"/>
      <inertia ixx="0.00568" ixy="0" ixz="0" iyy="0.00568" iyz="0" izz="0.00568"/>
    </inertial>
  </link>
  <joint name="panda_joint1" type="revolute">
    <parent link="panda_link0"/>
    <child link="panda_link1"/>
    <origin xyz="0 0 0.333" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.175"/>
  </joint>
  <link name="panda_link1">
    <inertial>
      <mass value="4.97"/>
      <origin xyz="0 -0.04 -0.05" rpy="0 0 0"/>
      <inertia ixx="0.0097412" ixy="0" ixz="0" iyy="0.0097412" iyz="0" izz="0.0097412"/>
    </inertial>
  </link>
  <joint name="panda_joint2" type="revolute">
    <parent link="panda_link1"/>
    <child link="panda_link2"/>
    <origin xyz="0 0 0" rpy="-1.570796326794897 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.7628" upper="1.7628" effort="87" velocity="2.175"/>
  </joint>
  <link name="panda_link2">
    <inertial>
      <mass value="0.646"/>
      <origin xyz="0 -0.07 0.04" rpy="0 0 0"/>
      <inertia ixx="0.00126616" ixy="0" ixz="0" iyy="0.00126616" iyz="0" izz="0.00126616"/>
    </inertial>
  </link>
  <joint name="panda_joint3" type="revolute">
    <parent link="panda_link2"/>
    <child link="panda_link3"/>
    <origin xyz="0 -0.316 0" rpy="1.570796326794897 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.175"/>
  </joint>
  <link name="panda_link3">
    <inertial>
      <mass value="3.228"/>
      <origin xyz="0.04 0.03 -0.07" rpy="0 0 0"/>
      <inertia ixx="0.00632688" ixy="0" ixz="0" iyy="0.00632688" iyz="0" izz="0.00632688"/>
    </inertial>
  </link>
  <joint name="panda_joint4" type="revolute">
    <parent link="panda_link3"/>
    <child link="panda_link4"/>
    <origin xyz="0.0825 0 0" rpy="1.570796326794897 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0718" upper="-0.0698" effort="87" velocity="2.175"/>
  </joint>
  <link name="panda_link4">
    <inertial>
      <mass value="3.587"/>
      <origin xyz="-0.04 0.09 0.03" rpy="0 0 0"/>
      <inertia ixx="0.00703052" ixy="0" ixz="0" iyy="0.00703052" iyz="0" izz="0.00703052"/>
    </inertial>
  </link>
  <joint name="panda_joint5" type="revolute">
    <parent link="panda_link4"/>
    <child link="panda_link5"/>
    <origin xyz="-0.0825 0.384 0" rpy="-1.570796326794897 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="12" velocity="2.61"/>
  </joint>
  <link name="panda_link5">
    <inertial>
      <mass value="1.226"/>
      <origin xyz="0 0.04 -0.11" rpy="0 0 0"/>
      <inertia ixx="0.00240296" ixy="0" ixz="0" iyy="0.00240296" iyz="0" izz="0.00240296"/>
    </inertial>
  </link>
  <joint name="panda_joint6" type="revolute">
    <parent link="panda_link5"/>
    <child link="panda_link6"/>
    <origin xyz="0 0 0" rpy="1.570796326794897 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.0175" upper="3.7525" effort="12" velocity="2.61"/>
  </joint>
  <link name="panda_link6">
    <inertial>
      <mass value="1.666"/>
      <origin xyz="0.05 -0.01 -0.01" rpy="0 0 0"/>
      <inertia ixx="0.00326536" ixy="0" ixz="0" iyy="0.00326536" iyz="0" izz="0.00326536"/>
    </inertial>
  </link>
  <joint name="panda_joint7" type="revolute">
    <parent link="panda_link6"/>
    <child link="panda_link7"/>
    <origin xyz="0.088 0 0" rpy="1.570796326794897 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="12" velocity="2.61"/>
  </joint>
  <link name="panda_link7">
    <inertial>
      <mass value="0.735"/>
      <origin xyz="0 0 0.08" rpy="0 0 0"/>
      <inertia ixx="0.0014406" ixy="0" ixz="0" iyy="0.0014406" iyz="0" izz="0.0014406"/>
    </inertial>
  </link>
  <joint name="panda_joint8" type="fixed">
    <parent link="panda_link7"/>
    <child link="panda_link8"/>
    <origin xyz="0 0 0.107" rpy="0 0 0"/>
  </joint>
  <link name="panda_link8"/>
  <joint name="panda_hand_joint" type="fixed">
    <parent link="panda_link8"/>
    <child link="panda_hand"/>
    <origin xyz="0 0 0" rpy="0 0 -0.7853981633974483"/>
  </joint>
  <link name="panda_hand">
    <inertial>
      <mass value="0.73"/>
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <inertia ixx="0.0014308" ixy="0" ixz="0" iyy="0.0014308" iyz="0" izz="0.0014308"/>
    </inertial>
  </link>
</robot>
