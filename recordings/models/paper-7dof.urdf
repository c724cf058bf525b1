<?xml version="1.0"?>
<!-- grapple robot model (see schemas/README.md). SI units: kg, m, kg m^2, rad. -->
<robot name="paper-7dof">
  <link name="spacecraft">
    <inertial>
      <origin xyz="0 0 0.043" rpy="0 0 0"/>
      <mass value="1606"/>
      <inertia ixx="905" ixy="0" ixz="0" iyy="2340" iyz="0" izz="2550"/>
    </inertial>
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="0 0 0.043" rpy="0 0 0"/>
      <mass value="6.75"/>
      <inertia ixx="0.028" ixy="0.00044" ixz="0" iyy="0.028" iyz="0" izz="0.0116"/>
    </inertial>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="0 0 0.032" rpy="0 0 0"/>
      <mass value="6.75"/>
      <inertia ixx="0.028" ixy="0.00044" ixz="0" iyy="0.028" iyz="0" izz="0.0116"/>
    </inertial>
  </link>
  <link name="link3">
    <inertial>
      <origin xyz="0 0.891 0.041" rpy="0 0 0"/>
      <mass value="16.5"/>
      <inertia ixx="5.96" ixy="0" ixz="0" iyy="5.96" iyz="0.2537" izz="0.609"/>
    </inertial>
  </link>
  <link name="link4">
    <inertial>
      <origin xyz="0.891 0 0.041" rpy="0 0 0"/>
      <mass value="16.5"/>
      <inertia ixx="5.96" ixy="0" ixz="0" iyy="5.96" iyz="0.2537" izz="0.609"/>
    </inertial>
  </link>
  <link name="link5">
    <inertial>
      <origin xyz="0 0 0.041" rpy="0 0 0"/>
      <mass value="6.75"/>
      <inertia ixx="0.028" ixy="0.00044" ixz="0" iyy="0.028" iyz="0" izz="0.0116"/>
    </inertial>
  </link>
  <link name="link6">
    <inertial>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <mass value="6.75"/>
      <inertia ixx="0.028" ixy="0.00044" ixz="0" iyy="0.028" iyz="0" izz="0.0116"/>
    </inertial>
  </link>
  <link name="link7">
    <inertial>
      <origin xyz="0 0 0.045" rpy="0 0 0"/>
      <mass value="6.57"/>
      <inertia ixx="0.0085" ixy="0" ixz="0" iyy="0.0055" iyz="0" izz="0.01"/>
    </inertial>
  </link>
  <link name="object">
    <inertial>
      <origin xyz="0 -0.25 0" rpy="0 0 0"/>
      <mass value="500"/>
      <inertia ixx="100" ixy="0" ixz="0" iyy="200" iyz="0" izz="200"/>
    </inertial>
  </link>
  <joint name="joint1" type="continuous">
    <parent link="spacecraft"/>
    <child link="link1"/>
    <origin xyz="0.135 0 0.043" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>
  <joint name="joint2" type="continuous">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.135 0 0.043" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
  </joint>
  <joint name="joint3" type="continuous">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.135 0 0.032" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>
  <joint name="joint4" type="continuous">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0 1.782 0.18000000000000002" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
  </joint>
  <joint name="joint5" type="continuous">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="1.782 0 0.18000000000000002" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>
  <joint name="joint6" type="continuous">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="0 0 0.18000000000000002" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
  </joint>
  <joint name="joint7" type="continuous">
    <parent link="link6"/>
    <child link="link7"/>
    <origin xyz="0 0 0.185" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>
  <joint name="grasp" type="fixed">
    <parent link="link7"/>
    <child link="object"/>
    <origin xyz="0 0.08 0.045" rpy="0 0 0"/>
  </joint>
</robot>
