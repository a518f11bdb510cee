<?xml version="1.0"?>
<!-- a small tree exercising URDF joint types for tests/test_robot.py -->
<robot name="mbkin_joints">
  <link name="base"/>
  <link name="l1"/>
  <link name="l2"/>
  <link name="l3"/>
  <link name="l4"/>
  <link name="l5"/>
  <link name="tool"/>
  <joint name="rev_unaligned" type="revolute">
    <parent link="base"/><child link="l1"/>
    <origin xyz="0.1 0.2 0.3" rpy="0.1 0.2 0.3"/>
    <axis xyz="0.3 -0.5 0.8"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/>
  </joint>
  <joint name="cont" type="continuous">
    <parent link="l1"/><child link="l2"/>
    <origin xyz="0 0.3 0" rpy="0.5 0 0"/>
    <axis xyz="1 0 0"/>
  </joint>
  <joint name="prism_unaligned" type="prismatic">
    <parent link="l2"/><child link="l3"/>
    <origin xyz="0.2 0 0.1" rpy="0 0.3 0"/>
    <axis xyz="0 0.6 0.8"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
  <joint name="float_mid" type="floating">
    <parent link="l3"/><child link="l4"/>
    <origin xyz="0 0 0.2" rpy="0.2 0.1 0"/>
  </joint>
  <joint name="planar_mid" type="planar">
    <parent link="l4"/><child link="l5"/>
    <origin xyz="0.1 0 0" rpy="0 0 0.4"/>
    <axis xyz="0 0 1"/>
  </joint>
  <joint name="tool_fixed" type="fixed">
    <parent link="l5"/><child link="tool"/>
    <origin xyz="0.05 0.02 0.1" rpy="0.3 0 0.2"/>
  </joint>
</robot>
