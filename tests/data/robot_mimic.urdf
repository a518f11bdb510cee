<?xml version="1.0"?>
<!-- mimic joints of every kind Pinocchio 4.1 imposes (tests/test_mimic.py): a revolute
     mimicking a revolute (multiplier -1.5, offset 0.3), a prismatic mimicking a revolute,
     a prismatic mimicking a prismatic, and a continuous joint mimicking a continuous one
     with a non-integer multiplier; oblique axes, rotated origins, a branch, a fixed tool -->
<robot name="robot_mimic">
  <link name="base"/>
  <link name="a"/>
  <link name="b"/>
  <link name="c"/>
  <link name="d"/>
  <link name="e"/>
  <link name="f"/>
  <link name="g"/>
  <link name="tool"/>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="a"/>
    <origin xyz="0.05 -0.02 0.1" rpy="0.1 -0.2 0.3"/>
    <axis xyz="0.3 -0.5 0.8"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/>
  </joint>
  <joint name="j2" type="revolute">
    <parent link="a"/><child link="b"/>
    <origin xyz="0.2 0.01 0.03" rpy="0.4 0.1 -0.2"/>
    <axis xyz="0 1 0"/>
    <limit lower="-5" upper="5" effort="1" velocity="1"/>
    <mimic joint="j1" multiplier="-1.5" offset="0.3"/>
  </joint>
  <joint name="j3" type="prismatic">
    <parent link="a"/><child link="e"/>
    <origin xyz="0 0.1 0" rpy="0 0 0.5"/>
    <axis xyz="1 0.2 0"/>
    <limit lower="-2" upper="2" effort="1" velocity="1"/>
    <mimic joint="j1" multiplier="0.5" offset="-0.05"/>
  </joint>
  <joint name="j4" type="prismatic">
    <parent link="b"/><child link="c"/>
    <origin xyz="0.15 0 0" rpy="0 0.3 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
  <joint name="j5" type="prismatic">
    <parent link="c"/><child link="d"/>
    <origin xyz="0 0.05 0.02" rpy="-0.3 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/>
    <mimic joint="j4" multiplier="2" offset="0.02"/>
  </joint>
  <joint name="j6" type="continuous">
    <parent link="b"/><child link="f"/>
    <origin xyz="0 0 0.12" rpy="0.2 0 0"/>
    <axis xyz="1 0 0"/>
  </joint>
  <joint name="j7" type="continuous">
    <parent link="f"/><child link="g"/>
    <origin xyz="0.1 0 0" rpy="0 0 0.7"/>
    <axis xyz="0 0.6 0.8"/>
    <mimic joint="j6" multiplier="0.5" offset="0.4"/>
  </joint>
  <joint name="tool_joint" type="fixed">
    <parent link="g"/><child link="tool"/>
    <origin xyz="0.03 0.04 0.05" rpy="0.1 0.2 0.3"/>
  </joint>
</robot>
