<?xml version='1.0' encoding='utf-8'?>
<robot name="exp_follower">
  <link name="base_link"/>
  <link name="link_1">
    <inertial>
      <origin xyz="0.127 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <mass value="0.3"/>
      <inertia ixx="1.5e-05" ixy="0.0" ixz="0.0" iyy="0.0016129000000000002" iyz="0.0" izz="0.0016129000000000002"/>
    </inertial>
    <visual name="link_1_rod">
      <geometry>
        <cylinder radius="0.01" length="0.254"/>
      </geometry>
      <origin xyz="0.127 0.0 0.0" rpy="-0.0 1.5707963267948966 0.0"/>
      <material name="exp_follower_color">
        <color rgba="0.0 0.45 0.74 1.0"/>
      </material>
    </visual>
    <visual name="link_1_joint_disc">
      <geometry>
        <cylinder radius="0.02" length="0.03"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <material name="exp_follower_joint_color">
        <color rgba="0.15 0.15 0.15 1.0"/>
      </material>
    </visual>
  </link>
  <link name="link_2">
    <inertial>
      <origin xyz="0.07 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <mass value="0.2"/>
      <inertia ixx="1e-05" ixy="0.0" ixz="0.0" iyy="0.00032666666666666673" iyz="0.0" izz="0.00032666666666666673"/>
    </inertial>
    <visual name="link_2_rod">
      <geometry>
        <cylinder radius="0.01" length="0.14"/>
      </geometry>
      <origin xyz="0.07 0.0 0.0" rpy="-0.0 1.5707963267948966 0.0"/>
      <material name="exp_follower_color">
        <color rgba="0.0 0.45 0.74 1.0"/>
      </material>
    </visual>
    <visual name="link_2_joint_disc">
      <geometry>
        <cylinder radius="0.02" length="0.03"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <material name="exp_follower_joint_color">
        <color rgba="0.15 0.15 0.15 1.0"/>
      </material>
    </visual>
  </link>
  <link name="link_3">
    <inertial>
      <origin xyz="0.105 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <mass value="0.1"/>
      <inertia ixx="5e-06" ixy="0.0" ixz="0.0" iyy="0.0003675" iyz="0.0" izz="0.0003675"/>
    </inertial>
    <visual name="link_3_rod">
      <geometry>
        <cylinder radius="0.01" length="0.21"/>
      </geometry>
      <origin xyz="0.105 0.0 0.0" rpy="-0.0 1.5707963267948966 0.0"/>
      <material name="exp_follower_color">
        <color rgba="0.0 0.45 0.74 1.0"/>
      </material>
    </visual>
    <visual name="link_3_joint_disc">
      <geometry>
        <cylinder radius="0.02" length="0.03"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <material name="exp_follower_joint_color">
        <color rgba="0.15 0.15 0.15 1.0"/>
      </material>
    </visual>
  </link>
  <link name="link_4">
    <inertial>
      <origin xyz="0.085 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <mass value="0.08"/>
      <inertia ixx="4.000000000000001e-06" ixy="0.0" ixz="0.0" iyy="0.00019266666666666672" iyz="0.0" izz="0.00019266666666666672"/>
    </inertial>
    <visual name="link_4_rod">
      <geometry>
        <cylinder radius="0.01" length="0.17"/>
      </geometry>
      <origin xyz="0.085 0.0 0.0" rpy="-0.0 1.5707963267948966 0.0"/>
      <material name="exp_follower_color">
        <color rgba="0.0 0.45 0.74 1.0"/>
      </material>
    </visual>
    <visual name="link_4_joint_disc">
      <geometry>
        <cylinder radius="0.02" length="0.03"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <material name="exp_follower_joint_color">
        <color rgba="0.15 0.15 0.15 1.0"/>
      </material>
    </visual>
  </link>
  <link name="tip"/>
  <joint name="joint_1" type="revolute">
    <parent link="base_link"/>
    <child link="link_1"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="0.5" velocity="10.0" lower="-0.95" upper="1.57"/>
  </joint>
  <joint name="joint_2" type="revolute">
    <parent link="link_1"/>
    <child link="link_2"/>
    <origin xyz="0.254 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="0.5" velocity="10.0" lower="0.0" upper="2.53"/>
  </joint>
  <joint name="joint_3" type="revolute">
    <parent link="link_2"/>
    <child link="link_3"/>
    <origin xyz="0.14 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="0.5" velocity="10.0" lower="-0.95" upper="2.0"/>
  </joint>
  <joint name="joint_4" type="revolute">
    <parent link="link_3"/>
    <child link="link_4"/>
    <origin xyz="0.21 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="0.5" velocity="10.0" lower="-0.34" upper="1.39"/>
  </joint>
  <joint name="tip_joint" type="fixed">
    <parent link="link_4"/>
    <child link="tip"/>
    <origin xyz="0.17 0.0 0.0" rpy="0.0 0.0 0.0"/>
  </joint>
  <material name="exp_follower_color">
    <color rgba="0.0 0.45 0.74 1.0"/>
  </material>
  <material name="exp_follower_joint_color">
    <color rgba="0.15 0.15 0.15 1.0"/>
  </material>
</robot>
