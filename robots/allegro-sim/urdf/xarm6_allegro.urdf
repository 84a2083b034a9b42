<?xml version="1.0"?>
<!--
  UFactory xArm6 with a 16-DoF Wonik Allegro right hand on its flange, as DexArt uses it, written for
  SKIL from the published figures (xArm6 joint origins and limits; Allegro finger layout, link
  lengths and limits; see shared/reference/FACTS.md). Geometry is primitive (capsules as a cylinder
  plus two spheres, boxes for finger segments); inertials are plausible box approximations.
  Frames: `palm` (the TCP of this model) is the centre of the palm, whose inner face is +x;
  fingers extend along +z of the hand and flex towards +x.
-->
<!-- The simulator draws each link in its first visual's material colour: light grey links and dark
     gripper fingers, one neutral look for every in-tree robot. -->
<robot name="xarm6_allegro">
  <material name="white"><color rgba="0.85 0.85 0.87 1"/></material>
  <material name="grey"><color rgba="0.5 0.5 0.5 1"/></material>
  <material name="dark"><color rgba="0.2 0.2 0.22 1"/></material>
  <material name="red"><color rgba="0.7 0.1 0.1 1"/></material>
  <link name="link_base">
    <inertial><origin xyz="0 0 0.07"/><mass value="2.7"/><inertia ixx="0.0094725" ixy="0" ixz="0" iyy="0.0094725" iyz="0" izz="0.00882"/></inertial>
    <visual><origin xyz="0 0 0.075" rpy="0 0 0"/><geometry><cylinder radius="0.07" length="0.15"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0 0 0.075" rpy="0 0 0"/><geometry><cylinder radius="0.07" length="0.15"/></geometry></collision>
  </link>
  <link name="link1">
    <inertial><origin xyz="0 0.02 -0.05"/><mass value="2.3"/><inertia ixx="0.00998583" ixy="0" ixz="0" iyy="0.00998583" iyz="0" izz="0.00463833"/></inertial>
    <visual><origin xyz="0 0 -0.05" rpy="0 0 0"/><geometry><cylinder radius="0.055" length="0.1"/></geometry><material name="white"/></visual>
    <visual><origin xyz="0 0 -0.1"/><geometry><sphere radius="0.055"/></geometry><material name="white"/></visual>
    <visual><origin xyz="0 0 0"/><geometry><sphere radius="0.055"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0 0 -0.05" rpy="0 0 0"/><geometry><cylinder radius="0.055" length="0.1"/></geometry></collision>
    <collision><origin xyz="0 0 -0.1"/><geometry><sphere radius="0.055"/></geometry></collision>
    <collision><origin xyz="0 0 0"/><geometry><sphere radius="0.055"/></geometry></collision>
  </link>
  <link name="link2">
    <inertial><origin xyz="0.03 -0.14 0"/><mass value="2.1"/><inertia ixx="0.0178675" ixy="0" ixz="0" iyy="0.004235" iyz="0" izz="0.0178675"/></inertial>
    <visual><origin xyz="0.02675 -0.14225 0" rpy="0 1.57079633 -1.38491787"/><geometry><cylinder radius="0.055" length="0.289487"/></geometry><material name="white"/></visual>
    <visual><origin xyz="0 0 0"/><geometry><sphere radius="0.055"/></geometry><material name="white"/></visual>
    <visual><origin xyz="0.0535 -0.2845 0"/><geometry><sphere radius="0.055"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0.02675 -0.14225 0" rpy="0 1.57079633 -1.38491787"/><geometry><cylinder radius="0.055" length="0.289487"/></geometry></collision>
    <collision><origin xyz="0 0 0"/><geometry><sphere radius="0.055"/></geometry></collision>
    <collision><origin xyz="0.0535 -0.2845 0"/><geometry><sphere radius="0.055"/></geometry></collision>
  </link>
  <link name="link3">
    <inertial><origin xyz="0.05 0.06 0"/><mass value="1.98"/><inertia ixx="0.00825" ixy="0" ixz="0" iyy="0.0033" iyz="0" izz="0.00825"/></inertial>
    <visual><origin xyz="0.03875 0.06 0" rpy="0 1.57079633 0.997355801"/><geometry><cylinder radius="0.05" length="0.14285"/></geometry><material name="white"/></visual>
    <visual><origin xyz="0 0 0"/><geometry><sphere radius="0.05"/></geometry><material name="white"/></visual>
    <visual><origin xyz="0.0775 0.12 0"/><geometry><sphere radius="0.05"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0.03875 0.06 0" rpy="0 1.57079633 0.997355801"/><geometry><cylinder radius="0.05" length="0.14285"/></geometry></collision>
    <collision><origin xyz="0 0 0"/><geometry><sphere radius="0.05"/></geometry></collision>
    <collision><origin xyz="0.0775 0.12 0"/><geometry><sphere radius="0.05"/></geometry></collision>
  </link>
  <link name="link4">
    <inertial><origin xyz="0 0 -0.12"/><mass value="1.44"/><inertia ixx="0.007884" ixy="0" ixz="0" iyy="0.007884" iyz="0" izz="0.001944"/></inertial>
    <visual><origin xyz="0 0 -0.125" rpy="0 0 0"/><geometry><cylinder radius="0.045" length="0.19"/></geometry><material name="white"/></visual>
    <visual><origin xyz="0 0 -0.22"/><geometry><sphere radius="0.045"/></geometry><material name="white"/></visual>
    <visual><origin xyz="0 0 -0.03"/><geometry><sphere radius="0.045"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0 0 -0.125" rpy="0 0 0"/><geometry><cylinder radius="0.045" length="0.19"/></geometry></collision>
    <collision><origin xyz="0 0 -0.22"/><geometry><sphere radius="0.045"/></geometry></collision>
    <collision><origin xyz="0 0 -0.03"/><geometry><sphere radius="0.045"/></geometry></collision>
  </link>
  <link name="link5">
    <inertial><origin xyz="0.04 0.05 0"/><mass value="1.39"/><inertia ixx="0.00320858" ixy="0" ixz="0" iyy="0.00260625" iyz="0" izz="0.00393833"/></inertial>
    <visual><origin xyz="0.038 0.0485 0" rpy="0 1.57079633 0.906194454"/><geometry><cylinder radius="0.045" length="0.123227"/></geometry><material name="white"/></visual>
    <visual><origin xyz="0 0 0"/><geometry><sphere radius="0.045"/></geometry><material name="white"/></visual>
    <visual><origin xyz="0.076 0.097 0"/><geometry><sphere radius="0.045"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0.038 0.0485 0" rpy="0 1.57079633 0.906194454"/><geometry><cylinder radius="0.045" length="0.123227"/></geometry></collision>
    <collision><origin xyz="0 0 0"/><geometry><sphere radius="0.045"/></geometry></collision>
    <collision><origin xyz="0.076 0.097 0"/><geometry><sphere radius="0.045"/></geometry></collision>
  </link>
  <link name="link6">
    <inertial><origin xyz="0 0 -0.01"/><mass value="0.17"/><inertia ixx="0.000103417" ixy="0" ixz="0" iyy="0.000103417" iyz="0" izz="0.000181333"/></inertial>
    <visual><origin xyz="0 0 -0.015" rpy="0 0 0"/><geometry><cylinder radius="0.04" length="0.03"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0 0 -0.015" rpy="0 0 0"/><geometry><cylinder radius="0.04" length="0.03"/></geometry></collision>
  </link>
  <link name="allegro_base_link">
    <inertial><origin xyz="-0.0093 0 -0.0475"/><mass value="0.4154"/><inertia ixx="0.000754436" ixy="0" ixz="0" iyy="0.00037004" iyz="0" izz="0.000499645"/></inertial>
    <visual><origin xyz="-0.0093 0 -0.0475" rpy="0 0 0"/><geometry><box size="0.0408 0.113 0.095"/></geometry><material name="white"/></visual>
    <collision><origin xyz="-0.0093 0 -0.0475" rpy="0 0 0"/><geometry><box size="0.0408 0.113 0.095"/></geometry></collision>
  </link>
  <link name="palm">
  </link>
  <link name="link_0">
    <inertial><origin xyz="0 0 0.0082"/><mass value="0.0119"/><inertia ixx="6.47677e-07" ixy="0" ixz="0" iyy="6.47677e-07" iyz="0" izz="7.61917e-07"/></inertial>
    <visual><origin xyz="0 0 0.0082" rpy="0 0 0"/><geometry><box size="0.0196 0.0196 0.0164"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0 0 0.0082" rpy="0 0 0"/><geometry><box size="0.0196 0.0196 0.0164"/></geometry></collision>
  </link>
  <link name="link_1">
    <inertial><origin xyz="0 0 0.027"/><mass value="0.065"/><inertia ixx="1.78759e-05" ixy="0" ixz="0" iyy="1.78759e-05" iyz="0" izz="4.16173e-06"/></inertial>
    <visual><origin xyz="0 0 0.027" rpy="0 0 0"/><geometry><box size="0.0196 0.0196 0.054"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0 0 0.027" rpy="0 0 0"/><geometry><box size="0.0196 0.0196 0.054"/></geometry></collision>
  </link>
  <link name="link_2">
    <inertial><origin xyz="0 0 0.0192"/><mass value="0.0355"/><inertia ixx="5.49871e-06" ixy="0" ixz="0" iyy="5.49871e-06" iyz="0" izz="2.27295e-06"/></inertial>
    <visual><origin xyz="0 0 0.0192" rpy="0 0 0"/><geometry><box size="0.0196 0.0196 0.0384"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0 0 0.0192" rpy="0 0 0"/><geometry><box size="0.0196 0.0196 0.0384"/></geometry></collision>
  </link>
  <link name="link_3">
    <inertial><origin xyz="0 0 0.012"/><mass value="0.0096"/><inertia ixx="1.7408e-06" ixy="0" ixz="0" iyy="1.7408e-06" iyz="0" izz="9.216e-07"/></inertial>
    <visual><origin xyz="0 0 0.0095" rpy="0 0 0"/><geometry><cylinder radius="0.012" length="0.019"/></geometry><material name="white"/></visual>
    <visual><origin xyz="0 0 0"/><geometry><sphere radius="0.012"/></geometry><material name="white"/></visual>
    <visual><origin xyz="0 0 0.019"/><geometry><sphere radius="0.012"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0 0 0.0095" rpy="0 0 0"/><geometry><cylinder radius="0.012" length="0.019"/></geometry></collision>
    <collision><origin xyz="0 0 0"/><geometry><sphere radius="0.012"/></geometry></collision>
    <collision><origin xyz="0 0 0.019"/><geometry><sphere radius="0.012"/></geometry></collision>
  </link>
  <joint name="joint_0" type="revolute">
    <parent link="allegro_base_link"/>
    <child link="link_0"/>
    <origin xyz="0 0.0435 -0.001542" rpy="-0.0872664626 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.47" upper="0.47" velocity="7" effort="15"/>
  </joint>
  <joint name="joint_1" type="revolute">
    <parent link="link_0"/>
    <child link="link_1"/>
    <origin xyz="0 0 0.0164" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.196" upper="1.61" velocity="7" effort="15"/>
  </joint>
  <joint name="joint_2" type="revolute">
    <parent link="link_1"/>
    <child link="link_2"/>
    <origin xyz="0 0 0.054" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.174" upper="1.709" velocity="7" effort="15"/>
  </joint>
  <joint name="joint_3" type="revolute">
    <parent link="link_2"/>
    <child link="link_3"/>
    <origin xyz="0 0 0.0384" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.227" upper="1.618" velocity="7" effort="15"/>
  </joint>
  <link name="link_4">
    <inertial><origin xyz="0 0 0.0082"/><mass value="0.0119"/><inertia ixx="6.47677e-07" ixy="0" ixz="0" iyy="6.47677e-07" iyz="0" izz="7.61917e-07"/></inertial>
    <visual><origin xyz="0 0 0.0082" rpy="0 0 0"/><geometry><box size="0.0196 0.0196 0.0164"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0 0 0.0082" rpy="0 0 0"/><geometry><box size="0.0196 0.0196 0.0164"/></geometry></collision>
  </link>
  <link name="link_5">
    <inertial><origin xyz="0 0 0.027"/><mass value="0.065"/><inertia ixx="1.78759e-05" ixy="0" ixz="0" iyy="1.78759e-05" iyz="0" izz="4.16173e-06"/></inertial>
    <visual><origin xyz="0 0 0.027" rpy="0 0 0"/><geometry><box size="0.0196 0.0196 0.054"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0 0 0.027" rpy="0 0 0"/><geometry><box size="0.0196 0.0196 0.054"/></geometry></collision>
  </link>
  <link name="link_6">
    <inertial><origin xyz="0 0 0.0192"/><mass value="0.0355"/><inertia ixx="5.49871e-06" ixy="0" ixz="0" iyy="5.49871e-06" iyz="0" izz="2.27295e-06"/></inertial>
    <visual><origin xyz="0 0 0.0192" rpy="0 0 0"/><geometry><box size="0.0196 0.0196 0.0384"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0 0 0.0192" rpy="0 0 0"/><geometry><box size="0.0196 0.0196 0.0384"/></geometry></collision>
  </link>
  <link name="link_7">
    <inertial><origin xyz="0 0 0.012"/><mass value="0.0096"/><inertia ixx="1.7408e-06" ixy="0" ixz="0" iyy="1.7408e-06" iyz="0" izz="9.216e-07"/></inertial>
    <visual><origin xyz="0 0 0.0095" rpy="0 0 0"/><geometry><cylinder radius="0.012" length="0.019"/></geometry><material name="white"/></visual>
    <visual><origin xyz="0 0 0"/><geometry><sphere radius="0.012"/></geometry><material name="white"/></visual>
    <visual><origin xyz="0 0 0.019"/><geometry><sphere radius="0.012"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0 0 0.0095" rpy="0 0 0"/><geometry><cylinder radius="0.012" length="0.019"/></geometry></collision>
    <collision><origin xyz="0 0 0"/><geometry><sphere radius="0.012"/></geometry></collision>
    <collision><origin xyz="0 0 0.019"/><geometry><sphere radius="0.012"/></geometry></collision>
  </link>
  <joint name="joint_4" type="revolute">
    <parent link="allegro_base_link"/>
    <child link="link_4"/>
    <origin xyz="0 0 0.0007" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.47" upper="0.47" velocity="7" effort="15"/>
  </joint>
  <joint name="joint_5" type="revolute">
    <parent link="link_4"/>
    <child link="link_5"/>
    <origin xyz="0 0 0.0164" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.196" upper="1.61" velocity="7" effort="15"/>
  </joint>
  <joint name="joint_6" type="revolute">
    <parent link="link_5"/>
    <child link="link_6"/>
    <origin xyz="0 0 0.054" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.174" upper="1.709" velocity="7" effort="15"/>
  </joint>
  <joint name="joint_7" type="revolute">
    <parent link="link_6"/>
    <child link="link_7"/>
    <origin xyz="0 0 0.0384" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.227" upper="1.618" velocity="7" effort="15"/>
  </joint>
  <link name="link_8">
    <inertial><origin xyz="0 0 0.0082"/><mass value="0.0119"/><inertia ixx="6.47677e-07" ixy="0" ixz="0" iyy="6.47677e-07" iyz="0" izz="7.61917e-07"/></inertial>
    <visual><origin xyz="0 0 0.0082" rpy="0 0 0"/><geometry><box size="0.0196 0.0196 0.0164"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0 0 0.0082" rpy="0 0 0"/><geometry><box size="0.0196 0.0196 0.0164"/></geometry></collision>
  </link>
  <link name="link_9">
    <inertial><origin xyz="0 0 0.027"/><mass value="0.065"/><inertia ixx="1.78759e-05" ixy="0" ixz="0" iyy="1.78759e-05" iyz="0" izz="4.16173e-06"/></inertial>
    <visual><origin xyz="0 0 0.027" rpy="0 0 0"/><geometry><box size="0.0196 0.0196 0.054"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0 0 0.027" rpy="0 0 0"/><geometry><box size="0.0196 0.0196 0.054"/></geometry></collision>
  </link>
  <link name="link_10">
    <inertial><origin xyz="0 0 0.0192"/><mass value="0.0355"/><inertia ixx="5.49871e-06" ixy="0" ixz="0" iyy="5.49871e-06" iyz="0" izz="2.27295e-06"/></inertial>
    <visual><origin xyz="0 0 0.0192" rpy="0 0 0"/><geometry><box size="0.0196 0.0196 0.0384"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0 0 0.0192" rpy="0 0 0"/><geometry><box size="0.0196 0.0196 0.0384"/></geometry></collision>
  </link>
  <link name="link_11">
    <inertial><origin xyz="0 0 0.012"/><mass value="0.0096"/><inertia ixx="1.7408e-06" ixy="0" ixz="0" iyy="1.7408e-06" iyz="0" izz="9.216e-07"/></inertial>
    <visual><origin xyz="0 0 0.0095" rpy="0 0 0"/><geometry><cylinder radius="0.012" length="0.019"/></geometry><material name="white"/></visual>
    <visual><origin xyz="0 0 0"/><geometry><sphere radius="0.012"/></geometry><material name="white"/></visual>
    <visual><origin xyz="0 0 0.019"/><geometry><sphere radius="0.012"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0 0 0.0095" rpy="0 0 0"/><geometry><cylinder radius="0.012" length="0.019"/></geometry></collision>
    <collision><origin xyz="0 0 0"/><geometry><sphere radius="0.012"/></geometry></collision>
    <collision><origin xyz="0 0 0.019"/><geometry><sphere radius="0.012"/></geometry></collision>
  </link>
  <joint name="joint_8" type="revolute">
    <parent link="allegro_base_link"/>
    <child link="link_8"/>
    <origin xyz="0 -0.0435 -0.001542" rpy="0.0872664626 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.47" upper="0.47" velocity="7" effort="15"/>
  </joint>
  <joint name="joint_9" type="revolute">
    <parent link="link_8"/>
    <child link="link_9"/>
    <origin xyz="0 0 0.0164" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.196" upper="1.61" velocity="7" effort="15"/>
  </joint>
  <joint name="joint_10" type="revolute">
    <parent link="link_9"/>
    <child link="link_10"/>
    <origin xyz="0 0 0.054" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.174" upper="1.709" velocity="7" effort="15"/>
  </joint>
  <joint name="joint_11" type="revolute">
    <parent link="link_10"/>
    <child link="link_11"/>
    <origin xyz="0 0 0.0384" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.227" upper="1.618" velocity="7" effort="15"/>
  </joint>
  <link name="link_12">
    <inertial><origin xyz="-0.0179 0.009 0.0145"/><mass value="0.0176"/><inertia ixx="4.73183e-06" ixy="0" ixz="0" iyy="4.91611e-06" iyz="0" izz="3.57521e-06"/></inertial>
    <visual><origin xyz="-0.0179 0.009 0.0145" rpy="0 0 0"/><geometry><box size="0.0358 0.034 0.0455"/></geometry><material name="white"/></visual>
    <collision><origin xyz="-0.0179 0.009 0.0145" rpy="0 0 0"/><geometry><box size="0.0358 0.034 0.0455"/></geometry></collision>
  </link>
  <link name="link_13">
    <inertial><origin xyz="0 0 0.00885"/><mass value="0.0119"/><inertia ixx="6.91638e-07" ixy="0" ixz="0" iyy="6.91638e-07" iyz="0" izz="7.61917e-07"/></inertial>
    <visual><origin xyz="0 0 0.00885" rpy="0 0 0"/><geometry><box size="0.0196 0.0196 0.0177"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0 0 0.00885" rpy="0 0 0"/><geometry><box size="0.0196 0.0196 0.0177"/></geometry></collision>
  </link>
  <link name="link_14">
    <inertial><origin xyz="0 0 0.0257"/><mass value="0.038"/><inertia ixx="9.58271e-06" ixy="0" ixz="0" iyy="9.58271e-06" iyz="0" izz="2.43301e-06"/></inertial>
    <visual><origin xyz="0 0 0.0257" rpy="0 0 0"/><geometry><box size="0.0196 0.0196 0.0514"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0 0 0.0257" rpy="0 0 0"/><geometry><box size="0.0196 0.0196 0.0514"/></geometry></collision>
  </link>
  <link name="link_15">
    <inertial><origin xyz="0 0 0.015"/><mass value="0.0388"/><inertia ixx="9.94573e-06" ixy="0" ixz="0" iyy="9.94573e-06" iyz="0" izz="3.7248e-06"/></inertial>
    <visual><origin xyz="0 0 0.015" rpy="0 0 0"/><geometry><cylinder radius="0.012" length="0.03"/></geometry><material name="white"/></visual>
    <visual><origin xyz="0 0 0"/><geometry><sphere radius="0.012"/></geometry><material name="white"/></visual>
    <visual><origin xyz="0 0 0.03"/><geometry><sphere radius="0.012"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0 0 0.015" rpy="0 0 0"/><geometry><cylinder radius="0.012" length="0.03"/></geometry></collision>
    <collision><origin xyz="0 0 0"/><geometry><sphere radius="0.012"/></geometry></collision>
    <collision><origin xyz="0 0 0.03"/><geometry><sphere radius="0.012"/></geometry></collision>
  </link>
  <joint name="joint_12" type="revolute">
    <parent link="allegro_base_link"/>
    <child link="link_12"/>
    <origin xyz="-0.0182 0.019333 -0.045987" rpy="3.14159265 -1.4835644 1.57079633"/>
    <axis xyz="-1 0 0"/>
    <limit lower="0.263" upper="1.396" velocity="7" effort="15"/>
  </joint>
  <joint name="joint_13" type="revolute">
    <parent link="link_12"/>
    <child link="link_13"/>
    <origin xyz="-0.027 0.005 0.0399" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.105" upper="1.163" velocity="7" effort="15"/>
  </joint>
  <joint name="joint_14" type="revolute">
    <parent link="link_13"/>
    <child link="link_14"/>
    <origin xyz="0 0 0.0177" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.189" upper="1.644" velocity="7" effort="15"/>
  </joint>
  <joint name="joint_15" type="revolute">
    <parent link="link_14"/>
    <child link="link_15"/>
    <origin xyz="0 0 0.0514" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.162" upper="1.719" velocity="7" effort="15"/>
  </joint>
  <joint name="joint1" type="revolute">
    <parent link="link_base"/>
    <child link="link1"/>
    <origin xyz="0 0 0.267" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.28319" upper="6.28319" velocity="3.14" effort="50"/>
  </joint>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 0" rpy="-1.57079633 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.059" upper="2.0944" velocity="3.14" effort="50"/>
  </joint>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.0535 -0.2845 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.927" upper="0.192" velocity="3.14" effort="32"/>
  </joint>
  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0.0775 0.3425 0" rpy="-1.57079633 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.28319" upper="6.28319" velocity="3.14" effort="32"/>
  </joint>
  <joint name="joint5" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="0 0 0" rpy="1.57079633 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.693" upper="3.14159" velocity="3.14" effort="32"/>
  </joint>
  <joint name="joint6" type="revolute">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="0.076 0.097 0" rpy="-1.57079633 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.28319" upper="6.28319" velocity="3.14" effort="20"/>
  </joint>
  <joint name="allegro_mount" type="fixed">
    <parent link="link6"/>
    <child link="allegro_base_link"/>
    <origin xyz="0 0 0.095" rpy="0 0 0"/>
  </joint>
  <joint name="palm_joint" type="fixed">
    <parent link="allegro_base_link"/>
    <child link="palm"/>
    <origin xyz="0 0 -0.0475" rpy="0 0 0"/>
  </joint>
</robot>
