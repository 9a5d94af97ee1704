<?xml version="1.0"?>
<!--
  Seednoid (SEED-Noid, aero-ros-pkg configuration typeFCESy):
  typeF_upperbody + hand_yaw + seed_hand + typeC_lifter + typeE_wheel.
  Written for ikseed from the numbers in KINEMATICS.md (joint tables 3.1-3.5, frames 2,
  collision boxes 5); numbers KINEMATICS.md lacks (mecanum wheel and base laser positions,
  finger tip frames, finger and hand box origins) are taken from the BSD seed_r7_ros_pkg
  expansion seed_r7_typeF_handyaw_seedhand.urdf. Link and joint names are upstream's.
  Differences from upstream: a virtual mobile base (world -> base_link), no meshes,
  primitive collision shapes for the meshed links, no visual-only lifter dummy links,
  no base camera frames, efforts are placeholders. See README.md beside this file.
  Units: m, rad. Capsule length is the distance between the two cap centres.
-->
<robot name="seednoid">

  <!-- === Virtual mobile base (NOT upstream). The real base is omnidirectional (mecanum); === -->
  <!-- === these four joints model its planar motion plus a z offset for IK and seed generation. === -->
  <link name="world"/>
  <!-- virtual: base translation along world x -->
  <joint name="base_x_joint" type="prismatic">
    <parent link="world"/>
    <child link="base_x_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-10" upper="10" effort="100" velocity="1.0"/>
  </joint>
  <link name="base_x_link"/>
  <!-- virtual: base translation along world y -->
  <joint name="base_y_joint" type="prismatic">
    <parent link="base_x_link"/>
    <child link="base_y_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-10" upper="10" effort="100" velocity="1.0"/>
  </joint>
  <link name="base_y_link"/>
  <!-- virtual: base height offset (the paper moves the base in z in its pouring scenario) -->
  <joint name="base_z_joint" type="prismatic">
    <parent link="base_y_link"/>
    <child link="base_z_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="100" velocity="1.0"/>
  </joint>
  <link name="base_z_link"/>
  <!-- virtual: base heading about world z -->
  <joint name="base_theta_joint" type="continuous">
    <parent link="base_z_link"/>
    <child link="base_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="100" velocity="1.0"/>
  </joint>

  <!-- === Wheeled base (typeE_wheel). Boxes as upstream (KINEMATICS.md 5). === -->
  <!-- robot root, on the floor between the wheels -->
  <link name="base_link"/>
  <joint name="base_link_to_wheel_base_link_connector" type="fixed">
    <parent link="base_link"/>
    <child link="wheel_base_link"/>
    <origin xyz="0.0 0.0 0.075" rpy="0 0 0"/>
  </joint>
  <link name="wheel_base_link">
    <collision>
      <origin xyz="0.018 0.0 0.0375" rpy="0 0 0"/>
      <geometry><box size="0.72 0.52 0.149"/></geometry>
    </collision>
  </link>
  <joint name="wheels_body_to_top_connector" type="fixed">
    <parent link="wheel_base_link"/>
    <child link="wheels_top_link"/>
    <origin xyz="0.0 0.0 0.115" rpy="0 0 0"/>
  </joint>
  <!-- visual only upstream: no collision -->
  <link name="wheels_top_link"/>
  <!-- front left mecanum wheel, fixed (not driven in this model) -->
  <joint name="wheels_body_to_front_left_mecanum_connector" type="fixed">
    <parent link="wheel_base_link"/>
    <child link="wheels_front_left_mecanum"/>
    <origin xyz="0.2265 0.19485 0" rpy="0 0 0"/>
  </joint>
  <link name="wheels_front_left_mecanum">
    <collision>
      <origin xyz="0.0 0.0 0.0" rpy="-1.57079632679 0 0"/>
      <geometry><box size="0.152 0.152 0.046"/></geometry>
    </collision>
  </link>
  <!-- front right mecanum wheel, fixed (not driven in this model) -->
  <joint name="wheels_body_to_front_right_mecanum_connector" type="fixed">
    <parent link="wheel_base_link"/>
    <child link="wheels_front_right_mecanum"/>
    <origin xyz="0.2265 -0.19485 0" rpy="0 0 0"/>
  </joint>
  <link name="wheels_front_right_mecanum">
    <collision>
      <origin xyz="0.0 0.0 0.0" rpy="-1.57079632679 0 0"/>
      <geometry><box size="0.152 0.152 0.046"/></geometry>
    </collision>
  </link>
  <!-- rear left mecanum wheel, fixed (not driven in this model) -->
  <joint name="wheels_body_to_rear_left_mecanum_connector" type="fixed">
    <parent link="wheel_base_link"/>
    <child link="wheels_rear_left_mecanum"/>
    <origin xyz="-0.2265 0.19485 0" rpy="0 0 0"/>
  </joint>
  <link name="wheels_rear_left_mecanum">
    <collision>
      <origin xyz="0.0 0.0 0.0" rpy="-1.57079632679 0 0"/>
      <geometry><box size="0.152 0.152 0.046"/></geometry>
    </collision>
  </link>
  <!-- rear right mecanum wheel, fixed (not driven in this model) -->
  <joint name="wheels_body_to_rear_right_mecanum_connector" type="fixed">
    <parent link="wheel_base_link"/>
    <child link="wheels_rear_right_mecanum"/>
    <origin xyz="-0.2265 -0.19485 0" rpy="0 0 0"/>
  </joint>
  <link name="wheels_rear_right_mecanum">
    <collision>
      <origin xyz="0.0 0.0 0.0" rpy="-1.57079632679 0 0"/>
      <geometry><box size="0.152 0.152 0.046"/></geometry>
    </collision>
  </link>
  <joint name="wheels_body_to_base_laser_connector" type="fixed">
    <parent link="wheel_base_link"/>
    <child link="wheels_base_laser_link"/>
    <origin xyz="0.29 0 0.1324" rpy="0 0 0"/>
  </joint>
  <link name="wheels_base_laser_link">
    <collision>
      <origin xyz="0.0 0.0 -0.0124" rpy="0 0 0"/>
      <geometry><box size="0.08 0.1 0.07"/></geometry>
    </collision>
  </link>

  <!-- === Lifter (typeC_lifter), KINEMATICS.md 3.1. A parallelogram: the mimics keep lifter_top_link === -->
  <!-- === parallel to lifter_base_link. Shapes are our primitives (the upstream ones are meshes). === -->
  <joint name="wheel_lifter_connector" type="fixed">
    <parent link="wheels_top_link"/>
    <child link="lifter_base_link"/>
    <origin xyz="0.0 0.0 0.005" rpy="0 0 0"/>
  </joint>
  <link name="lifter_base_link">
    <!-- lifter foot, up to the ankle axis -->
    <collision>
      <origin xyz="0 0 0.035" rpy="0 0 0"/>
      <geometry><box size="0.08 0.16 0.07"/></geometry>
    </collision>
  </link>
  <!-- actuated -->
  <joint name="ankle_joint" type="revolute">
    <parent link="lifter_base_link"/>
    <child link="leg_shank_link"/>
    <origin xyz="0 0 0.05" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="1.5707" effort="200" velocity="0.5"/>
  </joint>
  <link name="leg_shank_link">
    <!-- shank bone, ankle to knee (0.25) -->
    <collision>
      <origin xyz="0 0 0.125" rpy="0 0 0"/>
      <geometry><box size="0.05 0.10 0.25"/></geometry>
    </collision>
  </link>
  <!-- = -1 * ankle_joint -->
  <joint name="ankle_joint_mimic" type="revolute">
    <parent link="leg_shank_link"/>
    <child link="leg_knee_link"/>
    <origin xyz="0 0 0.25" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.5707" upper="0" effort="200" velocity="0.5"/>
    <mimic joint="ankle_joint" multiplier="-1" offset="0"/>
  </joint>
  <link name="leg_knee_link">
    <!-- knee block between the two bones (0.12) -->
    <collision>
      <origin xyz="0 0 0.06" rpy="0 0 0"/>
      <geometry><box size="0.07 0.10 0.15"/></geometry>
    </collision>
  </link>
  <!-- actuated -->
  <joint name="knee_joint" type="revolute">
    <parent link="leg_knee_link"/>
    <child link="leg_thigh_link"/>
    <origin xyz="0 0 0.12" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.5707" upper="0" effort="200" velocity="0.5"/>
  </joint>
  <link name="leg_thigh_link">
    <!-- thigh bone, knee to lifter head (0.25) -->
    <collision>
      <origin xyz="0 0 0.125" rpy="0 0 0"/>
      <geometry><box size="0.05 0.10 0.25"/></geometry>
    </collision>
  </link>
  <!-- = -1 * knee_joint -->
  <joint name="knee_joint_mimic" type="revolute">
    <parent link="leg_thigh_link"/>
    <child link="leg_base_link"/>
    <origin xyz="0 0 0.25" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="1.5707" effort="200" velocity="0.5"/>
    <mimic joint="knee_joint" multiplier="-1" offset="0"/>
  </joint>
  <link name="leg_base_link">
    <!-- lifter head, around the top axis, below the top plate -->
    <collision>
      <origin xyz="0 0 0.015" rpy="0 0 0"/>
      <geometry><box size="0.08 0.16 0.06"/></geometry>
    </collision>
  </link>
  <joint name="lifter_top_connector" type="fixed">
    <parent link="leg_base_link"/>
    <child link="lifter_top_link"/>
    <origin xyz="0 0 0.055" rpy="0 0 0"/>
  </joint>
  <link name="lifter_top_link">
    <!-- top plate -->
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.16 0.24 0.01"/></geometry>
    </collision>
  </link>

  <!-- === Waist, 3 DOF (KINEMATICS.md 3.1 rows 9-12). === -->
  <joint name="upper_lower_connector" type="fixed">
    <parent link="lifter_top_link"/>
    <child link="waist_link"/>
    <origin xyz="0.0 0.0 0.0" rpy="0 0 0"/>
  </joint>
  <link name="waist_link">
    <!-- waist yaw bearing plate -->
    <collision>
      <origin xyz="0 0 0.005" rpy="0 0 0"/>
      <geometry><cylinder radius="0.08" length="0.01"/></geometry>
    </collision>
  </link>
  <joint name="waist_y_joint" type="revolute">
    <parent link="waist_link"/>
    <child link="hip_sphere_link"/>
    <origin xyz="0 0 0.010" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.09" upper="2.09" effort="10" velocity="0.6"/>
  </joint>
  <link name="hip_sphere_link">
    <!-- waist column -->
    <collision>
      <origin xyz="0 0 0.0425" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.075"/></geometry>
    </collision>
    <!-- hip ball, centred on the waist pitch/roll axes (rotation-invariant) -->
    <collision>
      <origin xyz="0 0 0.1355" rpy="0 0 0"/>
      <geometry><sphere radius="0.075"/></geometry>
    </collision>
  </link>
  <joint name="waist_p_joint" type="revolute">
    <parent link="hip_sphere_link"/>
    <child link="hip_center"/>
    <origin xyz="0 0 0.1355" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.087" upper="0.61" effort="10" velocity="0.5"/>
  </joint>
  <!-- no geometry -->
  <link name="hip_center"/>
  <joint name="waist_r_joint" type="revolute">
    <parent link="hip_center"/>
    <child link="body_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.017" upper="0.017" effort="10" velocity="0.4"/>
  </joint>
  <!-- trunk: the arm base of both arms -->
  <link name="body_link">
    <!-- torso, 0.09 above the hip centre up to the shoulders; 0.20 deep x 0.22 wide -->
    <collision>
      <origin xyz="0 0 0.215" rpy="0 0 0"/>
      <geometry><box size="0.20 0.22 0.25"/></geometry>
    </collision>
  </link>

  <!-- === Neck, 3 DOF (KINEMATICS.md 3.4), and the head camera frame (KINEMATICS.md 2). === -->
  <joint name="neck_y_joint" type="revolute">
    <parent link="body_link"/>
    <child link="neck_link"/>
    <origin xyz="0 0 0.3535" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.09" upper="2.09" effort="10" velocity="1.6"/>
  </joint>
  <link name="neck_link">
    <!-- neck column -->
    <collision>
      <origin xyz="0 0 0.0275" rpy="0 0 0"/>
      <geometry><cylinder radius="0.035" length="0.055"/></geometry>
    </collision>
  </link>
  <joint name="neck_p_joint" type="revolute">
    <parent link="neck_link"/>
    <child link="head_base_link"/>
    <origin xyz="0 0 0.1045" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.262" upper="0.96" effort="10" velocity="2.1"/>
  </joint>
  <link name="head_base_link">
    <!-- neck pitch housing, along y -->
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.03" length="0.08"/></geometry>
    </collision>
  </link>
  <joint name="neck_r_joint" type="revolute">
    <parent link="head_base_link"/>
    <child link="head_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.087" upper="0.087" effort="10" velocity="0.9"/>
  </joint>
  <link name="head_link">
    <!-- head -->
    <collision>
      <origin xyz="0.01 0 0.09" rpy="0 0 0"/>
      <geometry><box size="0.16 0.18 0.16"/></geometry>
    </collision>
  </link>
  <!-- head camera (aero-ros-pkg typeFCESy; absent from the seed_r7 expansion) -->
  <joint name="camera_setting" type="fixed">
    <parent link="head_link"/>
    <child link="camera_frame"/>
    <origin xyz="0 0.035 0.09" rpy="0 0.15 0"/>
  </joint>
  <link name="camera_frame"/>

  <!-- === Right arm, 8 DOF (KINEMATICS.md 3.2). === -->
  <!-- shoulder pitch; the axis is tilted 10 deg about x -->
  <joint name="r_shoulder_p_joint" type="revolute">
    <parent link="body_link"/>
    <child link="r_shoulder_link"/>
    <origin xyz="-0.01815 -0.1342 0.3049" rpy="0 0 0"/>
    <axis xyz="0 0.984808 0.173648"/>
    <limit lower="-1.535" upper="0.261" effort="10" velocity="0.4"/>
  </joint>
  <link name="r_shoulder_link">
    <!-- shoulder pitch actuator and bracket -->
    <collision>
      <origin xyz="0 -0.03 0.014" rpy="0 0 0"/>
      <geometry><sphere radius="0.045"/></geometry>
    </collision>
  </link>
  <!-- shoulder roll; upstream y is -0.059778 (right) / 0.05978 (left): a 2 um asymmetry, kept -->
  <joint name="r_shoulder_r_joint" type="revolute">
    <parent link="r_shoulder_link"/>
    <child link="r_shoulder_center"/>
    <origin xyz="0 -0.059778 0.028046" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.5707" upper="0" effort="10" velocity="0.6"/>
  </joint>
  <link name="r_shoulder_center">
    <!-- upper arm, top part: shoulder roll housing -->
    <collision>
      <origin xyz="0 0.005 -0.04" rpy="0 0 0"/>
      <geometry><capsule radius="0.045" length="0.06"/></geometry>
    </collision>
  </link>
  <joint name="r_shoulder_y_joint" type="revolute">
    <parent link="r_shoulder_center"/>
    <child link="r_upperarm_link"/>
    <origin xyz="0 0.010 -0.127" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.785398" upper="1.5707" effort="10" velocity="1.2"/>
  </joint>
  <link name="r_upperarm_link">
    <!-- upper arm, lower part: down to the elbow axis -->
    <collision>
      <origin xyz="0 0 -0.075" rpy="0 0 0"/>
      <geometry><capsule radius="0.045" length="0.09"/></geometry>
    </collision>
  </link>
  <!-- elbow; its axis is 0.035 in front of the arm line -->
  <joint name="r_elbow_joint" type="revolute">
    <parent link="r_upperarm_link"/>
    <child link="r_elbow_link"/>
    <origin xyz="0.035 0 -0.1625" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.0" upper="0" effort="10" velocity="1.2"/>
  </joint>
  <!-- lower-arm link: the last link before the spherical wrist -->
  <link name="r_elbow_link">
    <!-- elbow block, elbow axis to forearm origin -->
    <collision>
      <origin xyz="-0.02 0 -0.035" rpy="0 0 0"/>
      <geometry><box size="0.09 0.07 0.09"/></geometry>
    </collision>
  </link>
  <joint name="r_wrist_y_joint" type="revolute">
    <parent link="r_elbow_link"/>
    <child link="r_forearm_link"/>
    <origin xyz="-0.035 0 -0.070" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5707" upper="1.5707" effort="10" velocity="1.3"/>
  </joint>
  <link name="r_forearm_link">
    <!-- forearm; its cap ends 0.027 above the wrist centre so that the wrist can roll -->
    <collision>
      <origin xyz="0 0 -0.08025" rpy="0 0 0"/>
      <geometry><capsule radius="0.038" length="0.1005"/></geometry>
    </collision>
  </link>
  <!-- wrist pitch, +-5 deg: held at 0 by the seed generator -->
  <joint name="r_wrist_p_joint" type="revolute">
    <parent link="r_forearm_link"/>
    <child link="r_wrist_center"/>
    <origin xyz="0 0 -0.1955" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.087" upper="0.087" effort="10" velocity="0.9"/>
  </joint>
  <!-- spherical-wrist centre (wrist_y, wrist_r, hand_y axes meet here when wrist_p = 0); no geometry -->
  <link name="r_wrist_center"/>
  <joint name="r_wrist_r_joint" type="revolute">
    <parent link="r_wrist_center"/>
    <child link="r_hand_yaw_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.436" upper="1.484" effort="10" velocity="2.1"/>
  </joint>
  <link name="r_hand_yaw_link">
    <!-- hand yaw actuator, 0.01 to 0.04 below the wrist centre -->
    <collision>
      <origin xyz="0 0 -0.025" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.03"/></geometry>
    </collision>
  </link>
  <!-- hand yaw (hand_yaw part) -->
  <joint name="r_hand_y_joint" type="revolute">
    <parent link="r_hand_yaw_link"/>
    <child link="r_hand_link"/>
    <origin xyz="0 0 -0.04" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.0" upper="2.0" effort="100" velocity="3.1"/>
  </joint>
  <!-- hand flange (hand_link); palm boxes as upstream -->
  <link name="r_hand_link">
    <collision>
      <origin xyz="0 0 -0.025" rpy="3.141592653589793 0 1.5707963267948966"/>
      <geometry><box size="0.060 0.030 0.050"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 -0.063" rpy="3.141592653589793 0.9 1.5707963267948966"/>
      <geometry><box size="0.020 0.030 0.075"/></geometry>
    </collision>
  </link>
  <!-- grasp TCP; its x axis points along the hand's -z -->
  <joint name="r_eef_grasp_joint" type="fixed">
    <parent link="r_hand_link"/>
    <child link="r_eef_grasp_link"/>
    <origin xyz="0.0 0.03 -0.08" rpy="0 1.5708 0"/>
  </joint>
  <link name="r_eef_grasp_link"/>
  <joint name="r_eef_pick_joint" type="fixed">
    <parent link="r_hand_link"/>
    <child link="r_eef_pick_link"/>
    <origin xyz="0.0 0.05 -0.12" rpy="0 1.5708 0"/>
  </joint>
  <link name="r_eef_pick_link"/>
  <!-- seed_hand fingers (KINEMATICS.md 3.5); boxes and tip frames as upstream -->
  <joint name="r_thumb_joint" type="revolute">
    <parent link="r_hand_link"/>
    <child link="r_thumb_link"/>
    <origin xyz="0 0.02 -0.030" rpy="0.698 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="25" velocity="0.5"/>
  </joint>
  <link name="r_thumb_link">
    <collision>
      <origin xyz="0.0 -0.003 -0.0375" rpy="-3.141592653589793 0 1.5707963267948966"/>
      <geometry><box size="0.032 0.054 0.105"/></geometry>
    </collision>
  </link>
  <joint name="r_thumb_tip_joint" type="fixed">
    <parent link="r_thumb_link"/>
    <child link="r_thumb_tip_link"/>
    <origin xyz="0.0 0.02 -0.085" rpy="0 0 0"/>
  </joint>
  <link name="r_thumb_tip_link"/>
  <joint name="r_indexbase_joint" type="revolute">
    <parent link="r_hand_link"/>
    <child link="r_indexbase_link"/>
    <origin xyz="0 -0.02 -0.08" rpy="1.0472 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="25" velocity="0.5"/>
  </joint>
  <link name="r_indexbase_link">
    <collision>
      <origin xyz="0 -0.004 -0.0123" rpy="3.141592653589793 0 1.5707963267948966"/>
      <geometry><box size="0.020 0.0615 0.054"/></geometry>
    </collision>
  </link>
  <!-- no geometry upstream -->
  <joint name="r_indexmid_joint" type="revolute">
    <parent link="r_hand_link"/>
    <child link="r_indexmid_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="25" velocity="0.5"/>
  </joint>
  <link name="r_indexmid_link"/>
  <joint name="r_indexend_joint" type="revolute">
    <parent link="r_indexbase_link"/>
    <child link="r_indexend_link"/>
    <origin xyz="0 -0.004 -0.049840" rpy="0.17 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="25" velocity="0.5"/>
  </joint>
  <link name="r_indexend_link">
    <collision>
      <origin xyz="0 0 -0.0225" rpy="3.141592653589793 0 1.5707963267948966"/>
      <geometry><box size="0.020 0.0596 0.065"/></geometry>
    </collision>
  </link>
  <joint name="r_index_tip_joint" type="fixed">
    <parent link="r_indexend_link"/>
    <child link="r_index_tip_link"/>
    <origin xyz="0.0 0.0 -0.045" rpy="0 0 0"/>
  </joint>
  <link name="r_index_tip_link"/>

  <!-- === Left arm, 8 DOF (KINEMATICS.md 3.2 mirrored as in 3.3). === -->
  <!-- shoulder pitch; the axis is tilted 10 deg about x -->
  <joint name="l_shoulder_p_joint" type="revolute">
    <parent link="body_link"/>
    <child link="l_shoulder_link"/>
    <origin xyz="-0.01815 0.1342 0.3049" rpy="0 0 0"/>
    <axis xyz="0 0.984808 -0.173648"/>
    <limit lower="-1.535" upper="0.261" effort="10" velocity="0.4"/>
  </joint>
  <link name="l_shoulder_link">
    <!-- shoulder pitch actuator and bracket -->
    <collision>
      <origin xyz="0 0.03 0.014" rpy="0 0 0"/>
      <geometry><sphere radius="0.045"/></geometry>
    </collision>
  </link>
  <!-- shoulder roll; upstream y is -0.059778 (right) / 0.05978 (left): a 2 um asymmetry, kept -->
  <joint name="l_shoulder_r_joint" type="revolute">
    <parent link="l_shoulder_link"/>
    <child link="l_shoulder_center"/>
    <origin xyz="0 0.05978 0.028046" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="1.5707" effort="10" velocity="0.6"/>
  </joint>
  <link name="l_shoulder_center">
    <!-- upper arm, top part: shoulder roll housing -->
    <collision>
      <origin xyz="0 -0.005 -0.04" rpy="0 0 0"/>
      <geometry><capsule radius="0.045" length="0.06"/></geometry>
    </collision>
  </link>
  <joint name="l_shoulder_y_joint" type="revolute">
    <parent link="l_shoulder_center"/>
    <child link="l_upperarm_link"/>
    <origin xyz="0 -0.010 -0.127" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5707" upper="0.785398" effort="10" velocity="1.2"/>
  </joint>
  <link name="l_upperarm_link">
    <!-- upper arm, lower part: down to the elbow axis -->
    <collision>
      <origin xyz="0 0 -0.075" rpy="0 0 0"/>
      <geometry><capsule radius="0.045" length="0.09"/></geometry>
    </collision>
  </link>
  <!-- elbow; its axis is 0.035 in front of the arm line -->
  <joint name="l_elbow_joint" type="revolute">
    <parent link="l_upperarm_link"/>
    <child link="l_elbow_link"/>
    <origin xyz="0.035 0 -0.1625" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.0" upper="0" effort="10" velocity="1.2"/>
  </joint>
  <!-- lower-arm link: the last link before the spherical wrist -->
  <link name="l_elbow_link">
    <!-- elbow block, elbow axis to forearm origin -->
    <collision>
      <origin xyz="-0.02 0 -0.035" rpy="0 0 0"/>
      <geometry><box size="0.09 0.07 0.09"/></geometry>
    </collision>
  </link>
  <joint name="l_wrist_y_joint" type="revolute">
    <parent link="l_elbow_link"/>
    <child link="l_forearm_link"/>
    <origin xyz="-0.035 0 -0.070" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5707" upper="1.5707" effort="10" velocity="1.3"/>
  </joint>
  <link name="l_forearm_link">
    <!-- forearm; its cap ends 0.027 above the wrist centre so that the wrist can roll -->
    <collision>
      <origin xyz="0 0 -0.08025" rpy="0 0 0"/>
      <geometry><capsule radius="0.038" length="0.1005"/></geometry>
    </collision>
  </link>
  <!-- wrist pitch, +-5 deg: held at 0 by the seed generator -->
  <joint name="l_wrist_p_joint" type="revolute">
    <parent link="l_forearm_link"/>
    <child link="l_wrist_center"/>
    <origin xyz="0 0 -0.1955" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.087" upper="0.087" effort="10" velocity="0.9"/>
  </joint>
  <!-- spherical-wrist centre (wrist_y, wrist_r, hand_y axes meet here when wrist_p = 0); no geometry -->
  <link name="l_wrist_center"/>
  <joint name="l_wrist_r_joint" type="revolute">
    <parent link="l_wrist_center"/>
    <child link="l_hand_yaw_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.484" upper="0.436" effort="10" velocity="2.1"/>
  </joint>
  <link name="l_hand_yaw_link">
    <!-- hand yaw actuator, 0.01 to 0.04 below the wrist centre -->
    <collision>
      <origin xyz="0 0 -0.025" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.03"/></geometry>
    </collision>
  </link>
  <!-- hand yaw (hand_yaw part) -->
  <joint name="l_hand_y_joint" type="revolute">
    <parent link="l_hand_yaw_link"/>
    <child link="l_hand_link"/>
    <origin xyz="0 0 -0.04" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.0" upper="2.0" effort="100" velocity="3.1"/>
  </joint>
  <!-- hand flange (hand_link); palm boxes as upstream -->
  <link name="l_hand_link">
    <collision>
      <origin xyz="0 0 -0.025" rpy="3.141592653589793 0 -1.5707963267948966"/>
      <geometry><box size="0.060 0.030 0.050"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 -0.063" rpy="3.141592653589793 0.9 -1.5707963267948966"/>
      <geometry><box size="0.020 0.030 0.075"/></geometry>
    </collision>
  </link>
  <!-- grasp TCP; its x axis points along the hand's -z -->
  <joint name="l_eef_grasp_joint" type="fixed">
    <parent link="l_hand_link"/>
    <child link="l_eef_grasp_link"/>
    <origin xyz="0.0 -0.03 -0.08" rpy="0 1.5708 0"/>
  </joint>
  <link name="l_eef_grasp_link"/>
  <joint name="l_eef_pick_joint" type="fixed">
    <parent link="l_hand_link"/>
    <child link="l_eef_pick_link"/>
    <origin xyz="0.0 -0.05 -0.12" rpy="0 1.5708 0"/>
  </joint>
  <link name="l_eef_pick_link"/>
  <!-- seed_hand fingers (KINEMATICS.md 3.5); boxes and tip frames as upstream -->
  <joint name="l_thumb_joint" type="revolute">
    <parent link="l_hand_link"/>
    <child link="l_thumb_link"/>
    <origin xyz="0 -0.02 -0.030" rpy="-0.698 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="25" velocity="0.5"/>
  </joint>
  <link name="l_thumb_link">
    <collision>
      <origin xyz="0.0 0.003 -0.0375" rpy="-3.141592653589793 0 -1.5707963267948966"/>
      <geometry><box size="0.032 0.054 0.105"/></geometry>
    </collision>
  </link>
  <joint name="l_thumb_tip_joint" type="fixed">
    <parent link="l_thumb_link"/>
    <child link="l_thumb_tip_link"/>
    <origin xyz="0.0 -0.02 -0.085" rpy="0 0 0"/>
  </joint>
  <link name="l_thumb_tip_link"/>
  <joint name="l_indexbase_joint" type="revolute">
    <parent link="l_hand_link"/>
    <child link="l_indexbase_link"/>
    <origin xyz="0 0.02 -0.08" rpy="-1.0472 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="25" velocity="0.5"/>
  </joint>
  <link name="l_indexbase_link">
    <collision>
      <origin xyz="0 0.004 -0.0123" rpy="3.141592653589793 0 -1.5707963267948966"/>
      <geometry><box size="0.020 0.0615 0.054"/></geometry>
    </collision>
  </link>
  <!-- no geometry upstream -->
  <joint name="l_indexmid_joint" type="revolute">
    <parent link="l_hand_link"/>
    <child link="l_indexmid_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="25" velocity="0.5"/>
  </joint>
  <link name="l_indexmid_link"/>
  <joint name="l_indexend_joint" type="revolute">
    <parent link="l_indexbase_link"/>
    <child link="l_indexend_link"/>
    <origin xyz="0 0.004 -0.049840" rpy="-0.17 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="25" velocity="0.5"/>
  </joint>
  <link name="l_indexend_link">
    <collision>
      <origin xyz="0 0 -0.0225" rpy="3.141592653589793 0 -1.5707963267948966"/>
      <geometry><box size="0.020 0.0596 0.065"/></geometry>
    </collision>
  </link>
  <joint name="l_index_tip_joint" type="fixed">
    <parent link="l_indexend_link"/>
    <child link="l_index_tip_link"/>
    <origin xyz="0.0 0.0 -0.045" rpy="0 0 0"/>
  </joint>
  <link name="l_index_tip_link"/>

</robot>
