<?xml version='1.0' encoding='utf-8'?>
<robot name="paper_mobile_manipulator">
  <link name="vehicle">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="250.0"/>
      <inertia ixx="88.5" ixy="0.0" ixz="0.0" iyy="26.0" iyz="0.0" izz="104.0"/>
    </inertial>
    <visual name="vehicle_box">
      <geometry>
        <box size="1.0 2.0 0.5"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="blue">
        <color rgba="0.2 0.4 0.8 1.0"/>
      </material>
    </visual>
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="0.0 0.0 0.25" rpy="1.5707963267948966 -0.0 0.0"/>
      <mass value="7.4"/>
      <inertia ixx="1.6" ixy="0.0" ixz="0.0" iyy="0.2" iyz="0.0" izz="1.6"/>
    </inertial>
    <visual name="link1_tube">
      <geometry>
        <cylinder radius="0.1" length="0.5"/>
      </geometry>
      <origin xyz="0.0 0.0 0.25" rpy="0.0 -0.0 0.0"/>
      <material name="grey">
        <color rgba="0.6 0.6 0.65 1.0"/>
      </material>
    </visual>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="0.375 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="11.1"/>
      <inertia ixx="0.1" ixy="0.0" ixz="0.0" iyy="4.8" iyz="0.0" izz="4.8"/>
    </inertial>
    <visual name="link2_tube">
      <geometry>
        <cylinder radius="0.1" length="0.75"/>
      </geometry>
      <origin xyz="0.375 0.0 0.0" rpy="-0.0 1.5707963267948966 0.0"/>
      <material name="grey">
        <color rgba="0.6 0.6 0.65 1.0"/>
      </material>
    </visual>
  </link>
  <link name="link3">
    <inertial>
      <origin xyz="0.375 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="11.1"/>
      <inertia ixx="0.2" ixy="0.0" ixz="0.0" iyy="4.7" iyz="0.0" izz="4.7"/>
    </inertial>
    <visual name="link3_tube">
      <geometry>
        <cylinder radius="0.1" length="0.75"/>
      </geometry>
      <origin xyz="0.375 0.0 0.0" rpy="-0.0 1.5707963267948966 0.0"/>
      <material name="grey">
        <color rgba="0.6 0.6 0.65 1.0"/>
      </material>
    </visual>
  </link>
  <link name="actuator_1">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="20.0"/>
      <inertia ixx="0.08" ixy="0.0" ixz="0.0" iyy="0.08" iyz="0.0" izz="0.08"/>
    </inertial>
    <visual name="actuator_1_shape">
      <geometry>
        <sphere radius="0.1"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="orange">
        <color rgba="0.95 0.55 0.1 1.0"/>
      </material>
    </visual>
  </link>
  <link name="actuator_2">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="50.0"/>
      <inertia ixx="0.2" ixy="0.0" ixz="0.0" iyy="0.2" iyz="0.0" izz="0.2"/>
    </inertial>
    <visual name="actuator_2_shape">
      <geometry>
        <sphere radius="0.1"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="orange">
        <color rgba="0.95 0.55 0.1 1.0"/>
      </material>
    </visual>
  </link>
  <link name="actuator_3">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="20.0"/>
      <inertia ixx="0.08" ixy="0.0" ixz="0.0" iyy="0.08" iyz="0.0" izz="0.08"/>
    </inertial>
    <visual name="actuator_3_shape">
      <geometry>
        <sphere radius="0.1"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="orange">
        <color rgba="0.95 0.55 0.1 1.0"/>
      </material>
    </visual>
  </link>
  <link name="payload">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="100.0"/>
      <inertia ixx="0.4" ixy="0.0" ixz="0.0" iyy="0.4" iyz="0.0" izz="0.4"/>
    </inertial>
    <visual name="payload_shape">
      <geometry>
        <sphere radius="0.1"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="orange">
        <color rgba="0.95 0.55 0.1 1.0"/>
      </material>
    </visual>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="vehicle"/>
    <child link="link1"/>
    <origin xyz="0.0 0.0 0.25" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="5000.0" velocity="3.0" lower="-3.141592653589793" upper="3.141592653589793"/>
  </joint>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.0 0.0 0.5" rpy="1.5707963267948966 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="5000.0" velocity="3.0" lower="-3.141592653589793" upper="3.141592653589793"/>
  </joint>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.75 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="5000.0" velocity="3.0" lower="-3.141592653589793" upper="3.141592653589793"/>
  </joint>
  <joint name="actuator_1_joint" type="fixed">
    <parent link="vehicle"/>
    <child link="actuator_1"/>
    <origin xyz="0.0 0.0 0.25" rpy="0.0 -0.0 0.0"/>
  </joint>
  <joint name="actuator_2_joint" type="fixed">
    <parent link="link1"/>
    <child link="actuator_2"/>
    <origin xyz="0.0 0.0 0.5" rpy="1.5707963267948966 -0.0 0.0"/>
  </joint>
  <joint name="actuator_3_joint" type="fixed">
    <parent link="link2"/>
    <child link="actuator_3"/>
    <origin xyz="0.75 0.0 0.0" rpy="0.0 -0.0 0.0"/>
  </joint>
  <joint name="payload_joint" type="fixed">
    <parent link="link3"/>
    <child link="payload"/>
    <origin xyz="0.75 0.0 0.0" rpy="0.0 -0.0 0.0"/>
  </joint>
  <material name="grey">
    <color rgba="0.6 0.6 0.65 1.0"/>
  </material>
  <material name="orange">
    <color rgba="0.95 0.55 0.1 1.0"/>
  </material>
  <material name="blue">
    <color rgba="0.2 0.4 0.8 1.0"/>
  </material>
</robot>
