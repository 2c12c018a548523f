<?xml version="1.0"?>
<package format="2">
  <name>drake_grasp_models</name>
  <version>0.1.0</version>
  <description>Arm, hand and object models shipped with drake-grasp.</description>
  <maintainer email="drake-grasp@users.noreply.github.com">drake-grasp developers</maintainer>
  <license>BSD-3-Clause</license>
</package>
