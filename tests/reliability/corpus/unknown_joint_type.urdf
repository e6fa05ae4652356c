<?xml version="1.0"?>
<robot name="mini">
  <link name="vehicle">
    <inertial>
      <mass value="250"/>
      <inertia ixx="88.5" ixy="0" ixz="0" iyy="26" iyz="0" izz="104"/>
    </inertial>
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="0.25 0 0" rpy="0 0 0"/>
      <mass value="10"/>
      <inertia ixx="0.1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/>
    </inertial>
  </link>
  <link name="payload">
    <inertial>
      <mass value="5"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
  </link>
  <joint name="joint1" type="hinge">
    <parent link="vehicle"/>
    <child link="link1"/>
    <origin xyz="0 0 0.25" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="1000" velocity="3" lower="-3.14" upper="3.14"/>
  </joint>
  <joint name="payload_joint" type="fixed">
    <parent link="link1"/>
    <child link="payload"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
  </joint>
</robot>
