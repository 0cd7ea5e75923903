<?xml version="1.0" encoding="utf-8"?>
<!-- A small 5-joint arm in the shape of the SO-101 (pan, lift, elbow, wrist flex, wrist roll,
     plus a jaw), with made-up numbers printed as CAD exporters print them: rounded pi in the
     joint origins (3.14159, 1.5708), 1e-17 residues, and meshes that are not shipped. -->
<robot name="so101_like">
  <link name="base_link">
    <visual><geometry><mesh filename="package://so101_like_description/meshes/base.stl"/></geometry></visual>
  </link>
  <link name="shoulder_link"/>
  <link name="upper_arm_link"/>
  <link name="lower_arm_link"/>
  <link name="wrist_link"/>
  <link name="gripper_link">
    <visual><geometry><mesh filename="package://so101_like_description/meshes/gripper.stl"/></geometry></visual>
  </link>
  <link name="gripper_frame_link"/>
  <link name="camera_link"/>
  <link name="jaw_link"/>

  <joint name="shoulder_pan" type="revolute">
    <parent link="base_link"/>
    <child link="shoulder_link"/>
    <origin xyz="0.0388353 -8.97657e-09 0.0624" rpy="3.14159 4.18253e-17 -3.14159"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.91986" upper="1.91986" effort="3.35" velocity="4.71"/>
  </joint>
  <joint name="shoulder_lift" type="revolute">
    <parent link="shoulder_link"/>
    <child link="upper_arm_link"/>
    <origin xyz="-0.0303992 -0.0182778 -0.0542" rpy="-1.5708 -1.5708 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.74533" upper="1.74533" effort="3.35" velocity="4.71"/>
  </joint>
  <joint name="elbow_flex" type="revolute">
    <parent link="upper_arm_link"/>
    <child link="lower_arm_link"/>
    <origin xyz="-0.11257 -0.028 1.73763e-16" rpy="-3.63608e-16 8.74301e-16 1.5708"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.69" upper="1.69" effort="3.35" velocity="4.71"/>
  </joint>
  <joint name="wrist_flex" type="revolute">
    <parent link="lower_arm_link"/>
    <child link="wrist_link"/>
    <origin xyz="-0.1349 0.0052 3.62355e-17" rpy="4.02456e-15 8.67362e-16 -1.5708"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.65806" upper="1.65806" effort="3.35" velocity="4.71"/>
  </joint>
  <joint name="wrist_roll" type="revolute">
    <parent link="wrist_link"/>
    <child link="gripper_link"/>
    <origin xyz="5.55112e-17 -0.0611 0.0181" rpy="1.5708 0.0486795 3.14159"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.74385" upper="2.84121" effort="3.35" velocity="4.71"/>
  </joint>
  <joint name="gripper_frame_joint" type="fixed">
    <parent link="gripper_link"/>
    <child link="gripper_frame_link"/>
    <origin xyz="-0.0079 -0.000218121 -0.0981274" rpy="0 3.14159 0"/>
  </joint>
  <joint name="camera_joint" type="fixed">
    <parent link="gripper_link"/>
    <child link="camera_link"/>
    <origin xyz="0 0.0395 -0.045" rpy="-1.5708 0 -3.14159"/>
  </joint>
  <joint name="gripper" type="revolute">
    <parent link="gripper_link"/>
    <child link="jaw_link"/>
    <origin xyz="0.0202 0.0188 -0.0234" rpy="1.5708 -5.24284e-08 -1.41553e-15"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.174533" upper="1.74533" effort="3.35" velocity="4.71"/>
  </joint>
</robot>
