<?xml version="1.0"?>
<!--
  The paper's "2.5D" robot: a 54 kg humanoid whose pelvis, legs and torso are
  fixed to the ground, with two planar 4-DOF arms that swing in the horizontal
  plane at glovebox working height (Onol, Long, Padir, "Using Contact to Increase
  Robot Performance for Glovebox D&D Tasks").

  Frame: x to the robot's right, y forward (into the glovebox), z up, origin on
  the ground at the centre of the stance. Every arm joint turns about +z, and at
  q = 0 each arm points straight forward along +y; each link runs along its own
  +y axis, so a link's axis segment is [its joint origin, its child joint origin].

  Masses: Valkyrie is ~135 kg; the paper's robot is 54 kg, so the segment masses
  below are Valkyrie's arm proportions scaled to that total (pelvis block 45 kg,
  each arm 4.5 kg). The CoM therefore moves with the arms, as Pinocchio computes.

  Joint mapping onto Valkyrie (val_description) in the reach-through posture,
  where these are the joints whose axes point up; effort limits and range widths
  are Valkyrie's (shared/notes/anchors.md), zero is "arm forward":
    shoulder  <- ShoulderRoll   190 N.m
    elbow     <- ElbowPitch      65 N.m
    wrist_yaw <- ForearmYaw      26 N.m
    wrist     <- WristRoll       14 N.m
  Ranges are mirrored between the arms, as on Valkyrie.

  Collision: each arm link carries one <cylinder>; its radius is the link radius
  used by the planner's signed distances (the link is treated as a capsule
  around its axis segment).
-->
<robot name="valkyrie_planar">
  <link name="pelvis">
    <!-- Legs, pelvis and torso as one block. Its CoM sits 4 mm ahead of the stance
         centre; with it the free-standing FZMP starts at 0.148 m, just inside the
         safe circle (r_s = 0.15), and leaves it at the second step, as in the paper. -->
    <inertial>
      <origin xyz="0 0.004 0.95" rpy="0 0 0"/>
      <mass value="45.0"/>
      <inertia ixx="4.0" ixy="0" ixz="0" iyy="4.0" iyz="0" izz="0.6"/>
    </inertial>
    <!-- For display only (the planner's contacts are the arm links'): legs and
         torso as one box from the ground to just under the arm plane. -->
    <collision>
      <origin xyz="0 -0.05 0.52" rpy="0 0 0"/>
      <geometry><box size="0.42 0.22 1.04"/></geometry>
    </collision>
  </link>

  <!-- ================= left arm (arm 1 in the paper) ================= -->
  <joint name="left_shoulder" type="revolute">
    <!-- Valkyrie's shoulders are ~0.5 m apart; working height 1.10 m is a
         glovebox port centreline. -->
    <origin xyz="-0.25 0.05 1.10" rpy="0 0 0"/>
    <parent link="pelvis"/>
    <child link="left_upper_arm"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.52" upper="1.27" effort="190" velocity="5.89"/>
  </joint>
  <link name="left_upper_arm">
    <inertial>
      <origin xyz="0 0.14 0" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.016" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.016"/>
    </inertial>
    <collision>
      <origin xyz="0 0.14 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.05" length="0.28"/></geometry>
    </collision>
  </link>
  <joint name="left_elbow" type="revolute">
    <origin xyz="0 0.28 0" rpy="0 0 0"/>
    <parent link="left_upper_arm"/>
    <child link="left_forearm"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.12" upper="2.17" effort="65" velocity="11.5"/>
  </joint>
  <link name="left_forearm">
    <inertial>
      <origin xyz="0 0.21 0" rpy="0 0 0"/>
      <mass value="1.6"/>
      <inertia ixx="0.013" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.013"/>
    </inertial>
    <collision>
      <origin xyz="0 0.21 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.045" length="0.42"/></geometry>
    </collision>
  </link>
  <joint name="left_wrist_yaw" type="revolute">
    <origin xyz="0 0.42 0" rpy="0 0 0"/>
    <parent link="left_forearm"/>
    <child link="left_wrist"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14" upper="2.02" effort="26" velocity="5.0"/>
  </joint>
  <link name="left_wrist">
    <inertial>
      <origin xyz="0 0.05 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.0006" ixy="0" ixz="0" iyy="0.0002" iyz="0" izz="0.0006"/>
    </inertial>
    <collision>
      <origin xyz="0 0.05 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.04" length="0.1"/></geometry>
    </collision>
  </link>
  <joint name="left_wrist_roll" type="revolute">
    <origin xyz="0 0.1 0" rpy="0 0 0"/>
    <parent link="left_wrist"/>
    <child link="left_hand"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.62" upper="0.62" effort="14" velocity="5.0"/>
  </joint>
  <link name="left_hand">
    <inertial>
      <origin xyz="0 0.07 0" rpy="0 0 0"/>
      <mass value="0.4"/>
      <inertia ixx="0.0004" ixy="0" ixz="0" iyy="0.0002" iyz="0" izz="0.0004"/>
    </inertial>
    <collision>
      <origin xyz="0 0.07 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.04" length="0.14"/></geometry>
    </collision>
  </link>
  <joint name="left_palm_joint" type="fixed">
    <!-- The grasp point: where the hand holds the bar. -->
    <origin xyz="0 0.14 0" rpy="0 0 0"/>
    <parent link="left_hand"/>
    <child link="left_palm"/>
  </joint>
  <link name="left_palm"/>

  <!-- ================= right arm (arm 2 in the paper) ================= -->
  <joint name="right_shoulder" type="revolute">
    <origin xyz="0.25 0.05 1.10" rpy="0 0 0"/>
    <parent link="pelvis"/>
    <child link="right_upper_arm"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.27" upper="1.52" effort="190" velocity="5.89"/>
  </joint>
  <link name="right_upper_arm">
    <inertial>
      <origin xyz="0 0.14 0" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.016" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.016"/>
    </inertial>
    <collision>
      <origin xyz="0 0.14 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.05" length="0.28"/></geometry>
    </collision>
  </link>
  <joint name="right_elbow" type="revolute">
    <origin xyz="0 0.28 0" rpy="0 0 0"/>
    <parent link="right_upper_arm"/>
    <child link="right_forearm"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.17" upper="0.12" effort="65" velocity="11.5"/>
  </joint>
  <link name="right_forearm">
    <inertial>
      <origin xyz="0 0.21 0" rpy="0 0 0"/>
      <mass value="1.6"/>
      <inertia ixx="0.013" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.013"/>
    </inertial>
    <collision>
      <origin xyz="0 0.21 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.045" length="0.42"/></geometry>
    </collision>
  </link>
  <joint name="right_wrist_yaw" type="revolute">
    <origin xyz="0 0.42 0" rpy="0 0 0"/>
    <parent link="right_forearm"/>
    <child link="right_wrist"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.02" upper="3.14" effort="26" velocity="5.0"/>
  </joint>
  <link name="right_wrist">
    <inertial>
      <origin xyz="0 0.05 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.0006" ixy="0" ixz="0" iyy="0.0002" iyz="0" izz="0.0006"/>
    </inertial>
    <collision>
      <origin xyz="0 0.05 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.04" length="0.1"/></geometry>
    </collision>
  </link>
  <joint name="right_wrist_roll" type="revolute">
    <origin xyz="0 0.1 0" rpy="0 0 0"/>
    <parent link="right_wrist"/>
    <child link="right_hand"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.62" upper="0.62" effort="14" velocity="5.0"/>
  </joint>
  <link name="right_hand">
    <inertial>
      <origin xyz="0 0.07 0" rpy="0 0 0"/>
      <mass value="0.4"/>
      <inertia ixx="0.0004" ixy="0" ixz="0" iyy="0.0002" iyz="0" izz="0.0004"/>
    </inertial>
    <collision>
      <origin xyz="0 0.07 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.04" length="0.14"/></geometry>
    </collision>
  </link>
  <joint name="right_palm_joint" type="fixed">
    <origin xyz="0 0.14 0" rpy="0 0 0"/>
    <parent link="right_hand"/>
    <child link="right_palm"/>
  </joint>
  <link name="right_palm"/>
</robot>
