<?xml version="1.0"?>
<!-- A 5-joint arm (6 with wrist_yaw:=true) from macros in an included file. -->
<robot name="so_arm" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:arg name="prefix" default=""/>
  <xacro:arg name="roll" default="3.14159"/>
  <xacro:arg name="wrist_yaw" default="false"/>
  <xacro:property name="prefix" value="$(arg prefix)"/>
  <xacro:property name="half_pi" value="1.5708"/>
  <xacro:include filename="$(find so_arm_description)/urdf/macros.xacro"/>
  <xacro:include filename="package://so_arm_description/urdf/gripper.xacro"/>

  <link name="${prefix}base_link">
    <visual><geometry><mesh filename="package://so_arm_description/meshes/base.stl"/></geometry></visual>
  </link>
  <xacro:segment prefix="${prefix}" name="pan" parent="base_link" xyz="0.0388353 -8.97657e-09 0.0624"
                 rpy="$(arg roll) 4.18253e-17 -3.14159" lower="-1.91986" upper="1.91986"/>
  <xacro:segment prefix="${prefix}" name="lift" parent="pan_link" xyz="-0.0303992 -0.0182778 -0.0542"
                 rpy="-${half_pi} -${half_pi} 0" axis="0 0 -1"/>
  <xacro:segment prefix="${prefix}" name="elbow" parent="lift_link" xyz="-0.11257 -0.028 0"
                 rpy="0 0 ${half_pi}" axis="0 0.7071 0.7071"/>
  <xacro:segment prefix="${prefix}" name="wrist_flex" parent="elbow_link" xyz="-0.1349 0.0052 0"
                 rpy="3.14159 0 -${half_pi}"/>
  <xacro:if value="$(arg wrist_yaw)">
    <xacro:segment prefix="${prefix}" name="wrist_yaw" parent="wrist_flex_link" xyz="0 -0.03 0"
                   rpy="-${half_pi} 0 0" axis="1 0 0"/>
  </xacro:if>
  <xacro:macro name="roll_on" params="parent">
    <xacro:segment prefix="${prefix}" name="wrist_roll" parent="${parent}" xyz="5.55112e-17 -0.0611 0.0181"
                   rpy="${half_pi} 0.0486795 3.14159"/>
  </xacro:macro>
  <xacro:if value="$(arg wrist_yaw)"><xacro:roll_on parent="wrist_yaw_link"/></xacro:if>
  <xacro:unless value="$(arg wrist_yaw)"><xacro:roll_on parent="wrist_flex_link"/></xacro:unless>
  <xacro:gripper prefix="${prefix}" parent="wrist_roll_link"/>
</robot>
