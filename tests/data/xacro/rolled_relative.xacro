<?xml version="1.0"?>
<!-- No packages: a relative include and a joint rolled by the rounded pi. -->
<robot name="rolled" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:arg name="roll" default="3.14159"/>
  <xacro:include filename="packages/so_arm_description/urdf/macros.xacro"/>
  <link name="base"/>
  <xacro:segment prefix="" name="a" parent="base" xyz="0 0 0.1" rpy="$(arg roll) 0 0" axis="0 0 -1"/>
  <xacro:segment prefix="" name="b" parent="a_link" xyz="0.2 0 0" rpy="0 -1.5708 3.14159" axis="0 0.7071 0.7071"/>
  <xacro:frame prefix="" name="tool" parent="b_link" xyz="0 0 0.05" rpy="-3.14159 0 0"/>
</robot>
