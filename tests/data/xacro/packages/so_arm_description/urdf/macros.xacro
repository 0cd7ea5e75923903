<?xml version="1.0"?>
<robot xmlns:xacro="http://www.ros.org/wiki/xacro">
  <!-- A link and the joint above it, printed as exporters print numbers. -->
  <xacro:macro name="segment" params="prefix name parent xyz rpy axis:='0 0 1' lower:=-3.14159 upper:=3.14159 type:=revolute">
    <link name="${prefix}${name}_link">
      <visual><geometry><mesh filename="package://so_arm_description/meshes/${name}.stl"/></geometry></visual>
    </link>
    <joint name="${prefix}${name}" type="${type}">
      <parent link="${prefix}${parent}"/>
      <child link="${prefix}${name}_link"/>
      <origin xyz="${xyz}" rpy="${rpy}"/>
      <axis xyz="${axis}"/>
      <limit lower="${lower}" upper="${upper}" effort="3" velocity="4"/>
    </joint>
  </xacro:macro>
  <xacro:macro name="frame" params="prefix name parent xyz rpy">
    <link name="${prefix}${name}"/>
    <joint name="${prefix}${name}_joint" type="fixed">
      <parent link="${prefix}${parent}"/>
      <child link="${prefix}${name}"/>
      <origin xyz="${xyz}" rpy="${rpy}"/>
    </joint>
  </xacro:macro>
</robot>
