<?xml version="1.0"?>
<robot name="broken" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <link name="base"/>
  <link name="a"/>
  <joint name="j" type="revolute">
    <parent link="base"/><child link="a"/>
    <origin xyz="0 0 ${no_such_property}" rpy="0 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
</robot>
