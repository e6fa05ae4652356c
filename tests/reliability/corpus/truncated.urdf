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
      <mass valu