<?xml version="1.0"?>
<!--
  A human hand for SKIL-H's human demonstrations in the simulator, written for SKIL. Proportions
  of an adult hand: palm 9.5 × 8.5 × 3 cm, index finger 1.6 cm and thumb 2 cm thick, a forearm
  of 6 cm diameter in a sleeve. Primitive collision geometry; the simulator draws each link in
  its first visual's material colour (skin and sleeve).
  Frames: the hand floats. Six virtual joints (x, y, z translation, then yaw, pitch, roll about
  the base's z, y and x axes) carry `hand`, whose frame is the pinch point between the finger
  pads: z points from the palm to the fingertips, y is the closing axis, x points away from the
  forearm. At zero joint values the hand hangs fingertips-down over the base origin. The thumb
  and the index finger are prismatic along ∓y / ±y (0 to 0.045 m each, a 9 cm opening) with
  20 N of pinch force each, so a pinched object is carried by contact and friction alone.
-->
<robot name="human_hand">
  <material name="skin"><color rgba="0.86 0.67 0.55 1"/></material>
  <material name="sleeve"><color rgba="0.22 0.32 0.52 1"/></material>
  <link name="world_base"/>
  <link name="hand_x"/>
  <link name="hand_y"/>
  <link name="hand_z"/>
  <link name="hand_yaw"/>
  <link name="hand_pitch"/>
  <link name="wrist"/>
  <link name="hand">
    <inertial><origin xyz="0 0 -0.09"/><mass value="0.4"/><inertia ixx="0.0003" ixy="0" ixz="0" iyy="0.0003" iyz="0" izz="0.0005"/></inertial>
    <!-- palm, 9.5 cm above the pinch point -->
    <visual><origin xyz="-0.01 0 -0.095"/><geometry><box size="0.095 0.085 0.03"/></geometry><material name="skin"/></visual>
    <collision><origin xyz="-0.01 0 -0.095"/><geometry><box size="0.095 0.085 0.03"/></geometry></collision>
    <!-- middle, ring and little fingers, curled under the palm's front edge -->
    <visual><origin xyz="0.03 0.005 -0.068" rpy="1.5707963 0 0"/><geometry><capsule radius="0.011" length="0.045"/></geometry><material name="skin"/></visual>
    <collision><origin xyz="0.03 0.005 -0.068" rpy="1.5707963 0 0"/><geometry><capsule radius="0.011" length="0.045"/></geometry></collision>
  </link>
  <link name="forearm">
    <inertial><origin xyz="-0.15 0 -0.19"/><mass value="1.2"/><inertia ixx="0.004" ixy="0" ixz="0" iyy="0.004" iyz="0" izz="0.0006"/></inertial>
    <visual><origin xyz="-0.152 0 -0.192" rpy="0 -2.3561945 0"/><geometry><capsule radius="0.03" length="0.2"/></geometry><material name="sleeve"/></visual>
    <collision><origin xyz="-0.152 0 -0.192" rpy="0 -2.3561945 0"/><geometry><capsule radius="0.03" length="0.2"/></geometry></collision>
  </link>
  <link name="index_finger">
    <inertial><origin xyz="0 0.007 -0.03"/><mass value="0.05"/><inertia ixx="1e-05" ixy="0" ixz="0" iyy="1e-05" iyz="0" izz="2e-06"/></inertial>
    <!-- the pad: its inner face at the link origin, its tip 5 mm above the pinch point (so a
         pinch at the height the robot grasps keeps the fingertips off the table) -->
    <visual><origin xyz="0 0.007 -0.0225"/><geometry><box size="0.016 0.014 0.035"/></geometry><material name="skin"/></visual>
    <collision><origin xyz="0 0.007 -0.0225"/><geometry><box size="0.016 0.014 0.035"/></geometry></collision>
    <visual><origin xyz="0 0.008 -0.067"/><geometry><capsule radius="0.008" length="0.03"/></geometry><material name="skin"/></visual>
    <collision><origin xyz="0 0.008 -0.067"/><geometry><capsule radius="0.008" length="0.03"/></geometry></collision>
  </link>
  <link name="thumb">
    <inertial><origin xyz="0 -0.008 -0.03"/><mass value="0.06"/><inertia ixx="1e-05" ixy="0" ixz="0" iyy="1e-05" iyz="0" izz="2e-06"/></inertial>
    <visual><origin xyz="0 -0.008 -0.02"/><geometry><box size="0.02 0.016 0.03"/></geometry><material name="skin"/></visual>
    <collision><origin xyz="0 -0.008 -0.02"/><geometry><box size="0.02 0.016 0.03"/></geometry></collision>
    <visual><origin xyz="-0.01 -0.012 -0.063"/><geometry><capsule radius="0.01" length="0.03"/></geometry><material name="skin"/></visual>
    <collision><origin xyz="-0.01 -0.012 -0.063"/><geometry><capsule radius="0.01" length="0.03"/></geometry></collision>
  </link>
  <joint name="hand_x_joint" type="prismatic">
    <parent link="world_base"/>
    <child link="hand_x"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.5" upper="1.5" velocity="1.5" effort="100"/>
  </joint>
  <joint name="hand_y_joint" type="prismatic">
    <parent link="hand_x"/>
    <child link="hand_y"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" velocity="1.5" effort="100"/>
  </joint>
  <joint name="hand_z_joint" type="prismatic">
    <parent link="hand_y"/>
    <child link="hand_z"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.5" upper="1.5" velocity="1.5" effort="100"/>
  </joint>
  <joint name="hand_yaw_joint" type="revolute">
    <parent link="hand_z"/>
    <child link="hand_yaw"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.3" upper="6.3" velocity="4" effort="10"/>
  </joint>
  <joint name="hand_pitch_joint" type="revolute">
    <parent link="hand_yaw"/>
    <child link="hand_pitch"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.4" upper="1.4" velocity="4" effort="10"/>
  </joint>
  <joint name="hand_roll_joint" type="revolute">
    <parent link="hand_pitch"/>
    <child link="wrist"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.4" upper="1.4" velocity="4" effort="10"/>
  </joint>
  <!-- fingertips down: a half turn about x -->
  <joint name="hand_joint" type="fixed">
    <parent link="wrist"/>
    <child link="hand"/>
    <origin xyz="0 0 0" rpy="3.141592653589793 0 0"/>
  </joint>
  <joint name="forearm_joint" type="fixed">
    <parent link="hand"/>
    <child link="forearm"/>
  </joint>
  <joint name="index_joint" type="prismatic">
    <parent link="hand"/>
    <child link="index_finger"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="0.045" velocity="0.3" effort="20"/>
  </joint>
  <joint name="thumb_joint" type="prismatic">
    <parent link="hand"/>
    <child link="thumb"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="0.045" velocity="0.3" effort="20"/>
  </joint>
</robot>
