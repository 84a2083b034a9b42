<?xml version="1.0"?>
<!--
  Franka Emika Panda with the Franka Hand, written for SKIL from the published kinematic figures
  (joint origins, modified DH parameters, limits; see shared/reference/FACTS.md). Collision and
  visual geometry are primitives (capsules as a cylinder plus two spheres) that bound the real
  links; inertials are plausible box approximations of the published link masses.
  Frames: panda_link8 is the flange (0.107 m below joint 7 along its z); panda_hand is rotated
  -pi/4 about z on the flange; panda_hand_tcp lies between the fingertips, 0.1034 m from the flange.
-->
<!-- The simulator draws each link in its first visual's material colour: light grey links and dark
     gripper fingers, one neutral look for every in-tree robot. -->
<robot name="panda">
  <material name="white"><color rgba="0.85 0.85 0.87 1"/></material>
  <material name="grey"><color rgba="0.5 0.5 0.5 1"/></material>
  <material name="dark"><color rgba="0.2 0.2 0.22 1"/></material>
  <material name="red"><color rgba="0.7 0.1 0.1 1"/></material>
  <link name="panda_link0">
    <inertial><origin xyz="-0.03 0 0.06"/><mass value="0.63"/><inertia ixx="0.00273" ixy="0" ixz="0" iyy="0.003129" iyz="0" izz="0.003801"/></inertial>
    <visual><origin xyz="-0.02 0 0.07" rpy="0 0 0"/><geometry><cylinder radius="0.09" length="0.14"/></geometry><material name="white"/></visual>
    <collision><origin xyz="-0.02 0 0.07" rpy="0 0 0"/><geometry><cylinder radius="0.09" length="0.14"/></geometry></collision>
  </link>
  <link name="panda_link1">
    <inertial><origin xyz="0 -0.03 -0.1"/><mass value="4.97"/><inertia ixx="0.0318494" ixy="0" ixz="0" iyy="0.0318494" iyz="0" izz="0.011928"/></inertial>
    <visual><origin xyz="0 0 -0.11" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.16"/></geometry><material name="white"/></visual>
    <visual><origin xyz="0 0 -0.19"/><geometry><sphere radius="0.06"/></geometry><material name="white"/></visual>
    <visual><origin xyz="0 0 -0.03"/><geometry><sphere radius="0.06"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0 0 -0.11" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.16"/></geometry></collision>
    <collision><origin xyz="0 0 -0.19"/><geometry><sphere radius="0.06"/></geometry></collision>
    <collision><origin xyz="0 0 -0.03"/><geometry><sphere radius="0.06"/></geometry></collision>
  </link>
  <link name="panda_link2">
    <inertial><origin xyz="0 -0.07 0.03"/><mass value="0.646"/><inertia ixx="0.00413978" ixy="0" ixz="0" iyy="0.0015504" iyz="0" izz="0.00413978"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.1"/></geometry><material name="white"/></visual>
    <visual><origin xyz="0 0 -0.05"/><geometry><sphere radius="0.06"/></geometry><material name="white"/></visual>
    <visual><origin xyz="0 0 0.05"/><geometry><sphere radius="0.06"/></geometry><material name="white"/></visual>
    <visual><origin xyz="0 -0.085 0" rpy="0 1.57079633 -1.57079633"/><geometry><cylinder radius="0.06" length="0.17"/></geometry><material name="white"/></visual>
    <visual><origin xyz="0 0 0"/><geometry><sphere radius="0.06"/></geometry><material name="white"/></visual>
    <visual><origin xyz="0 -0.17 0"/><geometry><sphere radius="0.06"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.1"/></geometry></collision>
    <collision><origin xyz="0 0 -0.05"/><geometry><sphere radius="0.06"/></geometry></collision>
    <collision><origin xyz="0 0 0.05"/><geometry><sphere radius="0.06"/></geometry></collision>
    <collision><origin xyz="0 -0.085 0" rpy="0 1.57079633 -1.57079633"/><geometry><cylinder radius="0.06" length="0.17"/></geometry></collision>
    <collision><origin xyz="0 0 0"/><geometry><sphere radius="0.06"/></geometry></collision>
    <collision><origin xyz="0 -0.17 0"/><geometry><sphere radius="0.06"/></geometry></collision>
  </link>
  <link name="panda_link3">
    <inertial><origin xyz="0.03 0.03 -0.07"/><mass value="3.228"/><inertia ixx="0.0146336" ixy="0" ixz="0" iyy="0.0146336" iyz="0" izz="0.0077472"/></inertial>
    <visual><origin xyz="0 0 -0.0925" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.105"/></geometry><material name="white"/></visual>
    <visual><origin xyz="0 0 -0.145"/><geometry><sphere radius="0.06"/></geometry><material name="white"/></visual>
    <visual><origin xyz="0 0 -0.04"/><geometry><sphere radius="0.06"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0 0 -0.0925" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.105"/></geometry></collision>
    <collision><origin xyz="0 0 -0.145"/><geometry><sphere radius="0.06"/></geometry></collision>
    <collision><origin xyz="0 0 -0.04"/><geometry><sphere radius="0.06"/></geometry></collision>
  </link>
  <link name="panda_link4">
    <inertial><origin xyz="-0.05 0.1 0.03"/><mass value="3.587"/><inertia ixx="0.0162611" ixy="0" ixz="0" iyy="0.01103" iyz="0" izz="0.0186823"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.1"/></geometry><material name="white"/></visual>
    <visual><origin xyz="0 0 -0.05"/><geometry><sphere radius="0.06"/></geometry><material name="white"/></visual>
    <visual><origin xyz="0 0 0.05"/><geometry><sphere radius="0.06"/></geometry><material name="white"/></visual>
    <visual><origin xyz="-0.04125 0.05 0" rpy="0 1.57079633 2.26059637"/><geometry><cylinder radius="0.055" length="0.129639"/></geometry><material name="white"/></visual>
    <visual><origin xyz="0 0 0"/><geometry><sphere radius="0.055"/></geometry><material name="white"/></visual>
    <visual><origin xyz="-0.0825 0.1 0"/><geometry><sphere radius="0.055"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.1"/></geometry></collision>
    <collision><origin xyz="0 0 -0.05"/><geometry><sphere radius="0.06"/></geometry></collision>
    <collision><origin xyz="0 0 0.05"/><geometry><sphere radius="0.06"/></geometry></collision>
    <collision><origin xyz="-0.04125 0.05 0" rpy="0 1.57079633 2.26059637"/><geometry><cylinder radius="0.055" length="0.129639"/></geometry></collision>
    <collision><origin xyz="0 0 0"/><geometry><sphere radius="0.055"/></geometry></collision>
    <collision><origin xyz="-0.0825 0.1 0"/><geometry><sphere radius="0.055"/></geometry></collision>
  </link>
  <link name="panda_link5">
    <inertial><origin xyz="0 0.04 -0.11"/><mass value="1.225"/><inertia ixx="0.0104227" ixy="0" ixz="0" iyy="0.0104227" iyz="0" izz="0.00247042"/></inertial>
    <visual><origin xyz="0 0 -0.135" rpy="0 0 0"/><geometry><cylinder radius="0.055" length="0.27"/></geometry><material name="white"/></visual>
    <visual><origin xyz="0 0 -0.27"/><geometry><sphere radius="0.055"/></geometry><material name="white"/></visual>
    <visual><origin xyz="0 0 0"/><geometry><sphere radius="0.055"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0 0 -0.135" rpy="0 0 0"/><geometry><cylinder radius="0.055" length="0.27"/></geometry></collision>
    <collision><origin xyz="0 0 -0.27"/><geometry><sphere radius="0.055"/></geometry></collision>
    <collision><origin xyz="0 0 0"/><geometry><sphere radius="0.055"/></geometry></collision>
  </link>
  <link name="panda_link6">
    <inertial><origin xyz="0.06 -0.01 0.01"/><mass value="1.666"/><inertia ixx="0.00277667" ixy="0" ixz="0" iyy="0.00588653" iyz="0" izz="0.00588653"/></inertial>
    <visual><origin xyz="0.044 0 0" rpy="0 1.57079633 0"/><geometry><cylinder radius="0.05" length="0.088"/></geometry><material name="white"/></visual>
    <visual><origin xyz="0 0 0"/><geometry><sphere radius="0.05"/></geometry><material name="white"/></visual>
    <visual><origin xyz="0.088 0 0"/><geometry><sphere radius="0.05"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0.044 0 0" rpy="0 1.57079633 0"/><geometry><cylinder radius="0.05" length="0.088"/></geometry></collision>
    <collision><origin xyz="0 0 0"/><geometry><sphere radius="0.05"/></geometry></collision>
    <collision><origin xyz="0.088 0 0"/><geometry><sphere radius="0.05"/></geometry></collision>
  </link>
  <link name="panda_link7">
    <inertial><origin xyz="0.01 0.01 0.08"/><mass value="0.735"/><inertia ixx="0.00110863" ixy="0" ixz="0" iyy="0.00110863" iyz="0" izz="0.00099225"/></inertial>
    <visual><origin xyz="0 0 0.025" rpy="0 0 0"/><geometry><cylinder radius="0.045" length="0.05"/></geometry><material name="white"/></visual>
    <visual><origin xyz="0 0 0"/><geometry><sphere radius="0.045"/></geometry><material name="white"/></visual>
    <visual><origin xyz="0 0 0.05"/><geometry><sphere radius="0.045"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0 0 0.025" rpy="0 0 0"/><geometry><cylinder radius="0.045" length="0.05"/></geometry></collision>
    <collision><origin xyz="0 0 0"/><geometry><sphere radius="0.045"/></geometry></collision>
    <collision><origin xyz="0 0 0.05"/><geometry><sphere radius="0.045"/></geometry></collision>
  </link>
  <link name="panda_link8">
  </link>
  <link name="panda_hand">
    <inertial><origin xyz="0 0 0.03"/><mass value="0.73"/><inertia ixx="0.00265233" ixy="0" ixz="0" iyy="0.000371083" iyz="0" izz="0.00258542"/></inertial>
    <visual><origin xyz="0 0 0.03" rpy="0 0 0"/><geometry><box size="0.05 0.2 0.06"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0 0 0.03" rpy="0 0 0"/><geometry><box size="0.05 0.2 0.06"/></geometry></collision>
  </link>
  <link name="panda_leftfinger">
    <inertial><origin xyz="0 0.0075 0.0225"/><mass value="0.015"/><inertia ixx="2.8125e-06" ixy="0" ixz="0" iyy="3.03125e-06" iyz="0" izz="7.8125e-07"/></inertial>
    <visual><origin xyz="0 0.0075 0.0225" rpy="0 0 0"/><geometry><box size="0.02 0.015 0.045"/></geometry><material name="dark"/></visual>
    <collision><origin xyz="0 0.0075 0.0225" rpy="0 0 0"/><geometry><box size="0.02 0.015 0.045"/></geometry></collision>
  </link>
  <link name="panda_rightfinger">
    <inertial><origin xyz="0 -0.0075 0.0225"/><mass value="0.015"/><inertia ixx="2.8125e-06" ixy="0" ixz="0" iyy="3.03125e-06" iyz="0" izz="7.8125e-07"/></inertial>
    <visual><origin xyz="0 -0.0075 0.0225" rpy="0 0 0"/><geometry><box size="0.02 0.015 0.045"/></geometry><material name="dark"/></visual>
    <collision><origin xyz="0 -0.0075 0.0225" rpy="0 0 0"/><geometry><box size="0.02 0.015 0.045"/></geometry></collision>
  </link>
  <link name="panda_hand_tcp">
  </link>
  <joint name="panda_joint1" type="revolute">
    <parent link="panda_link0"/>
    <child link="panda_link1"/>
    <origin xyz="0 0 0.333" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" velocity="2.175" effort="87"/>
  </joint>
  <joint name="panda_joint2" type="revolute">
    <parent link="panda_link1"/>
    <child link="panda_link2"/>
    <origin xyz="0 0 0" rpy="-1.57079633 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.7628" upper="1.7628" velocity="2.175" effort="87"/>
  </joint>
  <joint name="panda_joint3" type="revolute">
    <parent link="panda_link2"/>
    <child link="panda_link3"/>
    <origin xyz="0 -0.316 0" rpy="1.57079633 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" velocity="2.175" effort="87"/>
  </joint>
  <joint name="panda_joint4" type="revolute">
    <parent link="panda_link3"/>
    <child link="panda_link4"/>
    <origin xyz="0.0825 0 0" rpy="1.57079633 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0718" upper="-0.0698" velocity="2.175" effort="87"/>
  </joint>
  <joint name="panda_joint5" type="revolute">
    <parent link="panda_link4"/>
    <child link="panda_link5"/>
    <origin xyz="-0.0825 0.384 0" rpy="-1.57079633 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" velocity="2.61" effort="12"/>
  </joint>
  <joint name="panda_joint6" type="revolute">
    <parent link="panda_link5"/>
    <child link="panda_link6"/>
    <origin xyz="0 0 0" rpy="1.57079633 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.0175" upper="3.7525" velocity="2.61" effort="12"/>
  </joint>
  <joint name="panda_joint7" type="revolute">
    <parent link="panda_link6"/>
    <child link="panda_link7"/>
    <origin xyz="0.088 0 0" rpy="1.57079633 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" velocity="2.61" effort="12"/>
  </joint>
  <joint name="panda_joint8" type="fixed">
    <parent link="panda_link7"/>
    <child link="panda_link8"/>
    <origin xyz="0 0 0.107" rpy="0 0 0"/>
  </joint>
  <joint name="panda_hand_joint" type="fixed">
    <parent link="panda_link8"/>
    <child link="panda_hand"/>
    <origin xyz="0 0 0" rpy="0 0 -0.785398163"/>
  </joint>
  <joint name="panda_finger_joint1" type="prismatic">
    <parent link="panda_hand"/>
    <child link="panda_leftfinger"/>
    <origin xyz="0 0 0.0584" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="0.04" velocity="0.2" effort="20"/>
  </joint>
  <joint name="panda_finger_joint2" type="prismatic">
    <parent link="panda_hand"/>
    <child link="panda_rightfinger"/>
    <origin xyz="0 0 0.0584" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="0.04" velocity="0.2" effort="20"/>
  </joint>
  <joint name="panda_hand_tcp_joint" type="fixed">
    <parent link="panda_hand"/>
    <child link="panda_hand_tcp"/>
    <origin xyz="0 0 0.1034" rpy="0 0 0"/>
  </joint>
</robot>
