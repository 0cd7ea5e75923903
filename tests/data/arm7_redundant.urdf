<?xml version="1.0" ?>
<!-- Generated from arm7.xacro; hand-edited: gripper reduced to its fingers. -->
<robot name="arm7">
  <link name="arm7_link0"/>
  <link name="arm7_link1"/>
  <link name="arm7_link2"/>
  <link name="arm7_link3"/>
  <link name="arm7_link4"/>
  <link name="arm7_link5"/>
  <link name="arm7_link6"/>
  <link name="arm7_link7"/>
  <link name="arm7_link8"/>
  <joint name="arm7_joint1" type="revolute">
    <origin rpy="0 0 0" xyz="0 0 0.333"/>
    <parent link="arm7_link0"/>
    <child link="arm7_link1"/>
    <axis xyz="0 0 1"/>
    <limit effort="87" lower="-2.8973" upper="2.8973" velocity="2.1750"/>
    <dynamics damping="0.1"/>
  </joint>
  <joint name="arm7_joint2" type="revolute">
    <origin rpy="-1.57079632679 0 0" xyz="0 0 0"/>
    <parent link="arm7_link1"/>
    <child link="arm7_link2"/>
    <axis xyz="0 0 1"/>
    <limit effort="87" lower="-1.7628" upper="1.7628" velocity="2.1750"/>
  </joint>
  <joint name="arm7_joint3" type="revolute">
    <origin rpy="1.57079632679 0 0" xyz="0 -0.316 0"/>
    <parent link="arm7_link2"/>
    <child link="arm7_link3"/>
    <axis xyz="0 0 1"/>
    <limit effort="87" lower="-2.8973" upper="2.8973" velocity="2.1750"/>
  </joint>
  <joint name="arm7_joint4" type="revolute">
    <origin rpy="1.57079632679 0 0" xyz="0.0825 0 0"/>
    <parent link="arm7_link3"/>
    <child link="arm7_link4"/>
    <axis xyz="0 0 1"/>
    <limit effort="87" lower="-3.0718" upper="-0.0698" velocity="2.1750"/>
  </joint>
  <joint name="arm7_joint5" type="revolute">
    <origin rpy="-1.57079632679 0 0" xyz="-0.0825 0.384 0"/>
    <parent link="arm7_link4"/>
    <child link="arm7_link5"/>
    <axis xyz="0 0 1"/>
    <limit effort="12" lower="-2.8973" upper="2.8973" velocity="2.6100"/>
  </joint>
  <!-- the wrist of this variant is tilted: joint 6 axis is not a coordinate axis -->
  <joint name="arm7_joint6" type="revolute">
    <origin rpy="1.57079632679 0.12 -0.05" xyz="0 0 0"/>
    <parent link="arm7_link5"/>
    <child link="arm7_link6"/>
    <axis xyz="0 0.28 0.96"/>
    <limit effort="12" lower="-0.0175" upper="3.7525" velocity="2.6100"/>
  </joint>
  <joint name="arm7_joint7" type="revolute">
    <origin rpy="1.57079632679 0 0" xyz="0.088 0 0"/>
    <parent link="arm7_link6"/>
    <child link="arm7_link7"/>
    <axis xyz="0 0 -1"/>
    <limit effort="12" lower="-2.8973" upper="2.8973" velocity="2.6100"/>
  </joint>
  <joint name="arm7_joint8" type="fixed">
    <origin rpy="0 0 0" xyz="0 0 0.107"/>
    <parent link="arm7_link7"/>
    <child link="arm7_link8"/>
  </joint>
  <joint name="arm7_hand_joint" type="fixed">
    <parent link="arm7_link8"/>
    <child link="arm7_hand"/>
    <origin rpy="0 0 -0.785398163397" xyz="0 0 0"/>
  </joint>
  <link name="arm7_hand">
    <inertial>
      <mass value="0.73"/>
      <origin xyz="0 0 0.04"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.0025" iyz="0" izz="0.0017"/>
    </inertial>
  </link>
  <link name="arm7_hand_tcp"/>
  <joint name="arm7_hand_tcp_joint" type="fixed">
    <origin rpy="0 0 0" xyz="0 0 0.1034"/>
    <parent link="arm7_hand"/>
    <child link="arm7_hand_tcp"/>
  </joint>
  <link name="arm7_leftfinger"/>
  <link name="arm7_rightfinger"/>
  <joint name="arm7_finger_joint1" type="prismatic">
    <parent link="arm7_hand"/>
    <child link="arm7_leftfinger"/>
    <origin rpy="0 0 0" xyz="0 0 0.0584"/>
    <axis xyz="0 1 0"/>
    <limit effort="100" lower="0.0" upper="0.04" velocity="0.2"/>
  </joint>
  <joint name="arm7_finger_joint2" type="prismatic">
    <parent link="arm7_hand"/>
    <child link="arm7_rightfinger"/>
    <origin rpy="0 0 0" xyz="0 0 0.0584"/>
    <axis xyz="0 -1 0"/>
    <limit effort="100" lower="0.0" upper="0.04" velocity="0.2"/>
    <mimic joint="arm7_finger_joint1"/>
  </joint>
</robot>
