<?xml version="1.0"?>
<robot xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:macro name="gripper" params="prefix parent">
    <xacro:frame prefix="${prefix}" name="gripper_frame" parent="${parent}" xyz="-0.0079 -0.000218121 -0.0981274" rpy="0 3.14159 0"/>
    <xacro:segment prefix="${prefix}" name="jaw" parent="${parent}" xyz="0.0202 0.0188 -0.0234"
                   rpy="1.5708 -5.24284e-08 0" lower="-0.174533" upper="1.74533"/>
  </xacro:macro>
</robot>
