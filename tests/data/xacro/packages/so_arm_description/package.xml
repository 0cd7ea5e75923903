<?xml version="1.0"?>
<package format="3">
  <name>so_arm_description</name>
  <version>0.0.1</version>
  <description>Test data: a small arm described with xacro macros, arguments and includes.</description>
  <maintainer email="nobody@example.com">nobody</maintainer>
  <license>BSD-3-Clause</license>
</package>
