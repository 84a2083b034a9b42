<?xml version="1.0"?>
<!--
  Rethink Sawyer arm with a two-finger gripper, as MetaWorld uses it, written for SKIL from the
  published sawyer_description figures (Apache-2.0: joint origins, limits, velocity limits and the
  collision primitives; see shared/reference/FACTS.md). The gripper is a primitive stand-in for
  MetaWorld's: fingers are prismatic along the hand's y, r_close in [0, 0.04] and l_close in
  [-0.03, 0] (positive r / negative l close), as in MetaWorld.
  Frames: `base` is MetaWorld's benchmark frame: the arm base is rotated +pi/2 about z so the arm
  reaches along +y (MetaWorld's hand works at y 0.5..0.7); the table top is z = 0.
  right_gripper_tcp lies between the fingertips.
-->
<!-- The simulator draws each link in its first visual's material colour: light grey links and dark
     gripper fingers, one neutral look for every in-tree robot. -->
<robot name="sawyer">
  <material name="white"><color rgba="0.85 0.85 0.87 1"/></material>
  <material name="grey"><color rgba="0.5 0.5 0.5 1"/></material>
  <material name="dark"><color rgba="0.2 0.2 0.22 1"/></material>
  <material name="red"><color rgba="0.7 0.1 0.1 1"/></material>
  <link name="base">
  </link>
  <link name="right_arm_base_link">
    <inertial><origin xyz="0 0 0.1"/><mass value="2.07"/><inertia ixx="0.014352" ixy="0" ixz="0" iyy="0.014352" iyz="0" izz="0.008832"/></inertial>
    <visual><origin xyz="0 0 0.12" rpy="0 0 0"/><geometry><cylinder radius="0.08" length="0.24"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0 0 0.12" rpy="0 0 0"/><geometry><cylinder radius="0.08" length="0.24"/></geometry></collision>
  </link>
  <link name="right_l0">
    <inertial><origin xyz="0.024 0.011 0.191"/><mass value="5.32"/><inertia ixx="0.0512493" ixy="0" ixz="0" iyy="0.0512493" iyz="0" izz="0.0226987"/></inertial>
    <visual><origin xyz="0.08 0 0.23"/><geometry><sphere radius="0.07"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0.08 0 0.23"/><geometry><sphere radius="0.07"/></geometry></collision>
  </link>
  <link name="right_l1">
    <inertial><origin xyz="-0.002 -0.062 0.12"/><mass value="4.505"/><inertia ixx="0.0289822" ixy="0" ixz="0" iyy="0.0289822" iyz="0" izz="0.0147163"/></inertial>
    <visual><origin xyz="0 0 0.1225"/><geometry><sphere radius="0.07"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0 0 0.1225"/><geometry><sphere radius="0.07"/></geometry></collision>
  </link>
  <link name="right_l2">
    <inertial><origin xyz="0 -0.01 0.08"/><mass value="1.745"/><inertia ixx="0.0189042" ixy="0" ixz="0" iyy="0.0189042" iyz="0" izz="0.004188"/></inertial>
    <visual><origin xyz="0 0 0.08" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.34"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0 0 0.08" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.34"/></geometry></collision>
  </link>
  <link name="right_l3">
    <inertial><origin xyz="-0.004 -0.028 -0.117"/><mass value="2.51"/><inertia ixx="0.0113787" ixy="0" ixz="0" iyy="0.0113787" iyz="0" izz="0.006024"/></inertial>
    <visual><origin xyz="0 -0.01 -0.12"/><geometry><sphere radius="0.06"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0 -0.01 -0.12"/><geometry><sphere radius="0.06"/></geometry></collision>
  </link>
  <link name="right_l4">
    <inertial><origin xyz="0 0.026 0.136"/><mass value="1.117"/><inertia ixx="0.00913147" ixy="0" ixz="0" iyy="0.00913147" iyz="0" izz="0.00150795"/></inertial>
    <visual><origin xyz="0 0 0.11" rpy="0 0 0"/><geometry><cylinder radius="0.045" length="0.3"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0 0 0.11" rpy="0 0 0"/><geometry><cylinder radius="0.045" length="0.3"/></geometry></collision>
  </link>
  <link name="right_l5">
    <inertial><origin xyz="0.006 0 0.094"/><mass value="1.562"/><inertia ixx="0.0037488" ixy="0" ixz="0" iyy="0.0037488" iyz="0" izz="0.0037488"/></inertial>
    <visual><origin xyz="0 0 0.1"/><geometry><sphere radius="0.06"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0 0 0.1"/><geometry><sphere radius="0.06"/></geometry></collision>
  </link>
  <link name="right_l6">
    <inertial><origin xyz="-0.008 0.01 0"/><mass value="0.317"/><inertia ixx="0.000385683" ixy="0" ixz="0" iyy="0.000385683" iyz="0" izz="0.000639283"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.055" length="0.05"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.055" length="0.05"/></geometry></collision>
  </link>
  <link name="right_hand">
  </link>
  <link name="right_gripper_base">
    <inertial><origin xyz="0 0 0.022"/><mass value="0.35"/><inertia ixx="0.000348133" ixy="0" ixz="0" iyy="0.000129383" iyz="0" izz="0.000364583"/></inertial>
    <visual><origin xyz="0 0 0.022" rpy="0 0 0"/><geometry><box size="0.05 0.1 0.044"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0 0 0.022" rpy="0 0 0"/><geometry><box size="0.05 0.1 0.044"/></geometry></collision>
  </link>
  <link name="right_gripper_r_finger">
    <inertial><origin xyz="0 -0.005 0.025"/><mass value="0.02"/><inertia ixx="4.33333e-06" ixy="0" ixz="0" iyy="4.83333e-06" iyz="0" izz="8.33333e-07"/></inertial>
    <visual><origin xyz="0 -0.005 0.025" rpy="0 0 0"/><geometry><box size="0.02 0.01 0.05"/></geometry><material name="dark"/></visual>
    <collision><origin xyz="0 -0.005 0.025" rpy="0 0 0"/><geometry><box size="0.02 0.01 0.05"/></geometry></collision>
  </link>
  <link name="right_gripper_l_finger">
    <inertial><origin xyz="0 0.005 0.025"/><mass value="0.02"/><inertia ixx="4.33333e-06" ixy="0" ixz="0" iyy="4.83333e-06" iyz="0" izz="8.33333e-07"/></inertial>
    <visual><origin xyz="0 0.005 0.025" rpy="0 0 0"/><geometry><box size="0.02 0.01 0.05"/></geometry><material name="dark"/></visual>
    <collision><origin xyz="0 0.005 0.025" rpy="0 0 0"/><geometry><box size="0.02 0.01 0.05"/></geometry></collision>
  </link>
  <link name="right_gripper_tcp">
  </link>
  <joint name="base_to_arm" type="fixed">
    <parent link="base"/>
    <child link="right_arm_base_link"/>
    <origin xyz="0 0 0" rpy="0 0 1.57079633"/>
  </joint>
  <joint name="right_j0" type="revolute">
    <parent link="right_arm_base_link"/>
    <child link="right_l0"/>
    <origin xyz="0 0 0.08" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0503" upper="3.0503" velocity="1.74" effort="80"/>
  </joint>
  <joint name="right_j1" type="revolute">
    <parent link="right_l0"/>
    <child link="right_l1"/>
    <origin xyz="0.081 0.05 0.237" rpy="-1.57079633 1.57079633 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.8095" upper="2.2736" velocity="1.328" effort="80"/>
  </joint>
  <joint name="right_j2" type="revolute">
    <parent link="right_l1"/>
    <child link="right_l2"/>
    <origin xyz="0 -0.14 0.1425" rpy="1.57079633 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0426" upper="3.0426" velocity="1.957" effort="40"/>
  </joint>
  <joint name="right_j3" type="revolute">
    <parent link="right_l2"/>
    <child link="right_l3"/>
    <origin xyz="0 -0.042 0.26" rpy="-1.57079633 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0439" upper="3.0439" velocity="1.957" effort="40"/>
  </joint>
  <joint name="right_j4" type="revolute">
    <parent link="right_l3"/>
    <child link="right_l4"/>
    <origin xyz="0 -0.125 -0.1265" rpy="1.57079633 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9761" upper="2.9761" velocity="3.485" effort="9"/>
  </joint>
  <joint name="right_j5" type="revolute">
    <parent link="right_l4"/>
    <child link="right_l5"/>
    <origin xyz="0 0.031 0.275" rpy="-1.57079633 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9761" upper="2.9761" velocity="3.485" effort="9"/>
  </joint>
  <joint name="right_j6" type="revolute">
    <parent link="right_l5"/>
    <child link="right_l6"/>
    <origin xyz="0 -0.11 0.1053" rpy="-1.57079633 -0.17453 3.14159265"/>
    <axis xyz="0 0 1"/>
    <limit lower="-4.7124" upper="4.7124" velocity="4.545" effort="9"/>
  </joint>
  <joint name="right_hand" type="fixed">
    <parent link="right_l6"/>
    <child link="right_hand"/>
    <origin xyz="0 0 0.0245" rpy="0 0 1.57079633"/>
  </joint>
  <joint name="right_gripper_base_joint" type="fixed">
    <parent link="right_hand"/>
    <child link="right_gripper_base"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <joint name="r_close" type="prismatic">
    <parent link="right_gripper_base"/>
    <child link="right_gripper_r_finger"/>
    <origin xyz="0 -0.04 0.044" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="0.04" velocity="0.5" effort="20"/>
  </joint>
  <joint name="l_close" type="prismatic">
    <parent link="right_gripper_base"/>
    <child link="right_gripper_l_finger"/>
    <origin xyz="0 0.04 0.044" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.03" upper="0" velocity="0.5" effort="20"/>
  </joint>
  <joint name="right_gripper_tcp_joint" type="fixed">
    <parent link="right_hand"/>
    <child link="right_gripper_tcp"/>
    <origin xyz="0 0 0.09" rpy="0 0 0"/>
  </joint>
</robot>
