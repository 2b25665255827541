<?xml version='1.0' encoding='utf-8'?>
<robot name="exp_leader_2">
  <link name="base_link"/>
  <link name="link_1">
    <inertial>
      <origin xyz="0.185 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <mass value="0.32"/>
      <inertia ixx="1.6000000000000003e-05" ixy="0.0" ixz="0.0" iyy="0.0036506666666666666" iyz="0.0" izz="0.0036506666666666666"/>
    </inertial>
    <visual name="link_1_rod">
      <geometry>
        <cylinder radius="0.01" length="0.37"/>
      </geometry>
      <origin xyz="0.185 0.0 0.0" rpy="-0.0 1.5707963267948966 0.0"/>
      <material name="exp_leader_2_color">
        <color rgba="0.93 0.69 0.13 1.0"/>
      </material>
    </visual>
    <visual name="link_1_joint_disc">
      <geometry>
        <cylinder radius="0.02" length="0.03"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="1.5707963267948966 0.0 0.0"/>
      <material name="exp_leader_2_joint_color">
        <color rgba="0.15 0.15 0.15 1.0"/>
      </material>
    </visual>
  </link>
  <link name="link_2">
    <inertial>
      <origin xyz="0.185 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <mass value="0.32"/>
      <inertia ixx="1.6000000000000003e-05" ixy="0.0" ixz="0.0" iyy="0.0036506666666666666" iyz="0.0" izz="0.0036506666666666666"/>
    </inertial>
    <visual name="link_2_rod">
      <geometry>
        <cylinder radius="0.01" length="0.37"/>
      </geometry>
      <origin xyz="0.185 0.0 0.0" rpy="-0.0 1.5707963267948966 0.0"/>
      <material name="exp_leader_2_color">
        <color rgba="0.93 0.69 0.13 1.0"/>
      </material>
    </visual>
    <visual name="link_2_joint_disc">
      <geometry>
        <cylinder radius="0.02" length="0.03"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="1.5707963267948966 0.0 0.0"/>
      <material name="exp_leader_2_joint_color">
        <color rgba="0.15 0.15 0.15 1.0"/>
      </material>
    </visual>
  </link>
  <link name="link_3">
    <inertial>
      <origin xyz="0.185 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <mass value="0.32"/>
      <inertia ixx="1.6000000000000003e-05" ixy="0.0" ixz="0.0" iyy="0.0036506666666666666" iyz="0.0" izz="0.0036506666666666666"/>
    </inertial>
    <visual name="link_3_rod">
      <geometry>
        <cylinder radius="0.01" length="0.37"/>
      </geometry>
      <origin xyz="0.185 0.0 0.0" rpy="-0.0 1.5707963267948966 0.0"/>
      <material name="exp_leader_2_color">
        <color rgba="0.93 0.69 0.13 1.0"/>
      </material>
    </visual>
    <visual name="link_3_joint_disc">
      <geometry>
        <cylinder radius="0.02" length="0.03"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="1.5707963267948966 0.0 0.0"/>
      <material name="exp_leader_2_joint_color">
        <color rgba="0.15 0.15 0.15 1.0"/>
      </material>
    </visual>
  </link>
  <link name="tip"/>
  <joint name="joint_1" type="revolute">
    <parent link="base_link"/>
    <child link="link_1"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 -1.0 0.0"/>
    <limit effort="20.0" velocity="10.0" lower="-6.283185307179586" upper="6.283185307179586"/>
  </joint>
  <joint name="joint_2" type="revolute">
    <parent link="link_1"/>
    <child link="link_2"/>
    <origin xyz="0.37 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 -1.0 0.0"/>
    <limit effort="20.0" velocity="10.0" lower="-6.283185307179586" upper="6.283185307179586"/>
  </joint>
  <joint name="joint_3" type="revolute">
    <parent link="link_2"/>
    <child link="link_3"/>
    <origin xyz="0.37 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 -1.0 0.0"/>
    <limit effort="20.0" velocity="10.0" lower="-6.283185307179586" upper="6.283185307179586"/>
  </joint>
  <joint name="tip_joint" type="fixed">
    <parent link="link_3"/>
    <child link="tip"/>
    <origin xyz="0.37 0.0 0.0" rpy="0.0 0.0 0.0"/>
  </joint>
  <material name="exp_leader_2_color">
    <color rgba="0.93 0.69 0.13 1.0"/>
  </material>
  <material name="exp_leader_2_joint_color">
    <color rgba="0.15 0.15 0.15 1.0"/>
  </material>
</robot>
