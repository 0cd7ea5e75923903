<?xml version="1.0" encoding="utf-8"?>
<!-- A 6-joint arm whose joint origins and axes are printed to 5-6 digits, as CAD exporters
     write them: rpy near +-pi and +-pi/2, negative and unnormalised axes, a prismatic joint,
     a continuous joint and fixed tool frames. Made-up numbers. -->
<robot name="arm6_cad_export">
  <link name="world"/>
  <link name="base"/>
  <link name="l1"/>
  <link name="l2"/>
  <link name="l3"/>
  <link name="l4"/>
  <link name="l5"/>
  <link name="l6"/>
  <link name="flange"/>
  <link name="tcp"/>
  <joint name="mount" type="fixed">
    <parent link="world"/>
    <child link="base"/>
    <origin xyz="0.1 -0.2 0.05" rpy="-3.14159 0 1.5708"/>
  </joint>
  <joint name="j1" type="revolute">
    <parent link="base"/>
    <child link="l1"/>
    <origin xyz="0 0 -0.1625" rpy="3.14159 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-3.14159" upper="3.14159" effort="150" velocity="3.14"/>
  </joint>
  <joint name="j2" type="revolute">
    <parent link="l1"/>
    <child link="l2"/>
    <origin xyz="0 0.0001 0" rpy="1.5708 -3.14159 3.14159"/>
    <axis xyz="0 0.7071 0.7071"/>
    <limit lower="-2.0944" upper="2.0944" effort="150" velocity="3.14"/>
  </joint>
  <joint name="j3" type="prismatic">
    <parent link="l2"/>
    <child link="l3"/>
    <origin xyz="-0.425 0 0" rpy="-1.5708 3.14159 -1.5708"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-0.1" upper="0.2" effort="100" velocity="0.5"/>
  </joint>
  <joint name="j4" type="continuous">
    <parent link="l3"/>
    <child link="l4"/>
    <origin xyz="-0.3922 0 0.1333" rpy="-3.14159 -1.5708 0"/>
    <axis xyz="0 -0.70711 0.70711"/>
  </joint>
  <joint name="j5" type="revolute">
    <parent link="l4"/>
    <child link="l5"/>
    <origin xyz="0 -0.0997 -2.04488e-11" rpy="1.5708 0 -3.14159"/>
    <axis xyz="0.57735 0.57735 -0.57735"/>
    <limit lower="-6.28319" upper="6.28319" effort="28" velocity="3.14"/>
  </joint>
  <joint name="j6" type="revolute">
    <parent link="l5"/>
    <child link="l6"/>
    <origin xyz="0 0.0996 -2.04283e-11" rpy="1.5708 3.14159 3.14159"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-6.28319" upper="6.28319" effort="28" velocity="3.14"/>
  </joint>
  <joint name="flange_joint" type="fixed">
    <parent link="l6"/>
    <child link="flange"/>
    <origin xyz="0 0 0.0996" rpy="-1.5708 -1.5708 0"/>
  </joint>
  <joint name="tcp_joint" type="fixed">
    <parent link="flange"/>
    <child link="tcp"/>
    <origin xyz="0 0 0.15" rpy="0 0 3.14159"/>
  </joint>
</robot>
