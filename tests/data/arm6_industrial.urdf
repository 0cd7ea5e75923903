<?xml version="1.0" encoding="utf-8"?>
<!-- =================================================================================== -->
<!-- |    Six-axis industrial manipulator (payload 6 kg class), kinematic description  | -->
<!-- |    Joint axes follow the manufacturer's drawings: J1 vertical, J2/J3/J5 about y, | -->
<!-- |    J4/J6 about x. Exported for simulation; masses approximate.                  | -->
<!-- =================================================================================== -->
<robot name="arm6_industrial">
  <material name="orange"><color rgba="1.0 0.423 0.039 1.0"/></material>
  <material name="black"><color rgba="0.05 0.05 0.05 1.0"/></material>

  <link name="world"/>
  <joint name="world_to_base" type="fixed">
    <parent link="world"/>
    <child link="base_link"/>
    <!-- mounted on a 0.40 m pedestal, turned 30 deg -->
    <origin xyz="0.25 -0.10 0.40" rpy="0 0 0.5235987756"/>
  </joint>

  <link name="base_link">
    <visual>
      <origin xyz="0 0 0.08" rpy="0 0 0"/>
      <geometry><cylinder radius="0.12" length="0.16"/></geometry>
      <material name="black"/>
    </visual>
    <inertial>
      <origin xyz="0 0 0.05"/>
      <mass value="12.0"/>
      <inertia ixx="0.08" ixy="0" ixz="0" iyy="0.08" iyz="0" izz="0.09"/>
    </inertial>
  </link>
  <link name="link_1">
    <visual><geometry><box size="0.2 0.2 0.25"/></geometry><material name="orange"/></visual>
    <inertial><mass value="8.0"/><inertia ixx="0.05" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.04"/></inertial>
  </link>
  <link name="link_2">
    <inertial><origin xyz="0 0 0.3"/><mass value="9.5"/><inertia ixx="0.3" ixy="0" ixz="0" iyy="0.3" iyz="0" izz="0.03"/></inertial>
  </link>
  <link name="link_3">
    <inertial><mass value="4.0"/><inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial>
  </link>
  <link name="link_4">
    <inertial><origin xyz="0.15 0 0"/><mass value="3.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.04" iyz="0" izz="0.04"/></inertial>
  </link>
  <link name="link_5">
    <inertial><mass value="1.2"/><inertia ixx="0.002" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.002"/></inertial>
  </link>
  <link name="link_6">
    <inertial><mass value="0.3"/><inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0002" iyz="0" izz="0.0002"/></inertial>
  </link>
  <link name="flange"/>
  <link name="tool0"/>
  <!-- accessories on the forearm and the wrist: branches off the main chain -->
  <link name="valve_block"/>
  <link name="camera_bracket"/>
  <link name="camera_optical_frame"/>

  <joint name="joint_1" type="revolute">
    <parent link="base_link"/>
    <child link="link_1"/>
    <origin xyz="0 0 0.330" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.967" upper="2.967" effort="300" velocity="4.36"/>
  </joint>
  <joint name="joint_2" type="revolute">
    <parent link="link_1"/>
    <child link="link_2"/>
    <origin xyz="0.075 0 0.165" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.745" upper="2.356" effort="300" velocity="4.36"/>
  </joint>
  <joint name="joint_3" type="revolute">
    <parent link="link_2"/>
    <child link="link_3"/>
    <origin xyz="0 0 0.640" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.356" upper="1.222" effort="150" velocity="4.36"/>
  </joint>
  <joint name="joint_4" type="revolute">
    <parent link="link_3"/>
    <child link="link_4"/>
    <origin xyz="0.250 0 0.160" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.316" upper="3.316" effort="60" velocity="5.58"/>
  </joint>
  <joint name="joint_5" type="revolute">
    <parent link="link_4"/>
    <child link="link_5"/>
    <origin xyz="0.390 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.094" upper="2.094" effort="60" velocity="5.58"/>
  </joint>
  <joint name="joint_6" type="revolute">
    <parent link="link_5"/>
    <child link="link_6"/>
    <origin xyz="0.086 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-6.283" upper="6.283" effort="30" velocity="7.33"/>
  </joint>
  <joint name="joint_6-flange" type="fixed">
    <parent link="link_6"/>
    <child link="flange"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <!-- ROS-Industrial convention: tool0 has z out of the flange -->
  <joint name="flange-tool0" type="fixed">
    <parent link="flange"/>
    <child link="tool0"/>
    <origin xyz="0 0 0" rpy="0 1.570796327 0"/>
  </joint>
  <joint name="link_3-valve_block" type="fixed">
    <parent link="link_3"/>
    <child link="valve_block"/>
    <origin xyz="0.05 0.09 0.02" rpy="0 0 1.5708"/>
  </joint>
  <joint name="flange-camera_bracket" type="fixed">
    <parent link="flange"/>
    <child link="camera_bracket"/>
    <origin xyz="0.02 0 0.07" rpy="0 0 0"/>
  </joint>
  <joint name="camera_bracket-optical" type="fixed">
    <parent link="camera_bracket"/>
    <child link="camera_optical_frame"/>
    <origin xyz="0.015 0.0 0.0" rpy="-1.5707963 0 -1.5707963"/>
  </joint>
</robot>
