<?xml version="1.0"?>
<!-- A small three-joint arm: base yaw, shoulder and elbow pitch; no gripper. At zero the arm
     points straight up. Collision geometry is primitive. -->
<robot name="arm3">
  <link name="base">
    <collision><origin xyz="0 0 0.05"/><geometry><cylinder radius="0.06" length="0.1"/></geometry></collision>
  </link>
  <link name="turret"/>
  <link name="upper_arm">
    <collision><origin xyz="0 0 0.15"/><geometry><box size="0.05 0.05 0.26"/></geometry></collision>
  </link>
  <link name="forearm">
    <collision><origin xyz="0 0 0.13"/><geometry><box size="0.04 0.04 0.22"/></geometry></collision>
  </link>
  <link name="tool"/>
  <joint name="yaw" type="revolute">
    <parent link="base"/><child link="turret"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" velocity="2.0" effort="20"/>
  </joint>
  <joint name="shoulder" type="revolute">
    <parent link="turret"/><child link="upper_arm"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.6" upper="1.6" velocity="2.0" effort="20"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="upper_arm"/><child link="forearm"/>
    <origin xyz="0 0 0.3"/><axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" velocity="2.0" effort="20"/>
  </joint>
  <joint name="tool_mount" type="fixed">
    <parent link="forearm"/><child link="tool"/>
    <origin xyz="0 0 0.25"/>
  </joint>
</robot>
