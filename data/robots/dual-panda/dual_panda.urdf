<?xml version="1.0"?>
<!--
  Dual-Panda mobile manipulator for ikseed: a box-shaped mobile base, a vertical lift, a waist
  yaw and a torso carrying two Franka Emika Panda arms on its shoulders, tilted outward by 45 deg.
  Written for ikseed from data/robots/panda/panda.urdf (joint origins, axes, limits, velocities,
  efforts and collision primitives of each arm copied numerically, names prefixed r_ / l_);
  the base, lift and torso are our own. No upstream file was copied, and there are no meshes,
  visuals or inertials. See README.md beside this file.
  Units: m, rad. Note: q = 0 is outside joint 4's range [-3.0718, -0.0698] of both arms.
-->
<robot name="dual_panda">

  <!-- === Virtual mobile base, as in seednoid.urdf: world -> base_link, all origins zero. === -->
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
  <!-- virtual: base height offset -->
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

  <!-- === Mobile base: origin on the floor at the base's centre. === -->
  <link name="base_link">
    <!-- base body, 0.05 above the floor (wheel clearance) up to its top at z 0.35 -->
    <collision>
      <origin xyz="0 0 0.2" rpy="0 0 0"/>
      <geometry><box size="0.6 0.5 0.3"/></geometry>
    </collision>
    <!-- outer sleeve of the lift column, from the top of the base up to z 0.55 -->
    <collision>
      <origin xyz="0 0 0.45" rpy="0 0 0"/>
      <geometry><box size="0.22 0.26 0.2"/></geometry>
    </collision>
  </link>

  <!-- === Lift: the inner column slides up out of the sleeve by up to 0.4 m. === -->
  <joint name="torso_lift_joint" type="prismatic">
    <parent link="base_link"/>
    <child link="lift_link"/>
    <origin xyz="0 0 0.55" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="0.4" effort="1000" velocity="0.1"/>
  </joint>
  <link name="lift_link">
    <!-- inner column, from 0.42 below the sleeve top (inside the base at lift 0) to the waist at +0.2 -->
    <collision>
      <origin xyz="0 0 -0.11" rpy="0 0 0"/>
      <geometry><box size="0.16 0.2 0.62"/></geometry>
    </collision>
  </link>

  <!-- === Waist yaw at the top of the column (z 0.75 above the floor at lift 0). === -->
  <joint name="waist_yaw_joint" type="revolute">
    <parent link="lift_link"/>
    <child link="torso_link"/>
    <origin xyz="0 0 0.2" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.0" upper="2.0" effort="100" velocity="1.0"/>
  </joint>
  <link name="torso_link">
    <!-- torso, 0.22 deep, 0.30 wide, from the waist up to 0.42 above it -->
    <collision>
      <origin xyz="0 0 0.21" rpy="0 0 0"/>
      <geometry><box size="0.22 0.3 0.42"/></geometry>
    </collision>
  </link>

  <!-- === Arm mounts: each arm base 0.2 to the side and 0.25 above the waist, rolled 45 deg about x
       so that its z axis points sideways and up; its x axis stays forward. === -->
  <joint name="r_panda_mount_joint" type="fixed">
    <parent link="torso_link"/>
    <child link="r_panda_link0"/>
    <origin xyz="0 -0.2 0.25" rpy="0.7853981633974483 0 0"/>
  </joint>
  <joint name="l_panda_mount_joint" type="fixed">
    <parent link="torso_link"/>
    <child link="l_panda_link0"/>
    <origin xyz="0 0.2 0.25" rpy="-0.7853981633974483 0 0"/>
  </joint>

  <!-- ================= Right arm (r_), as panda.urdf ================= -->
  <link name="r_panda_link0">
    <!-- base housing -->
    <collision>
      <origin xyz="-0.03 0 0.07" rpy="0 0 0"/>
      <geometry><cylinder radius="0.09" length="0.14"/></geometry>
    </collision>
  </link>

  <!-- DH row 1: a = 0, d = 0.333, alpha = 0 -->
  <joint name="r_panda_joint1" type="revolute">
    <parent link="r_panda_link0"/>
    <child link="r_panda_link1"/>
    <origin xyz="0 0 0.333" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.175"/>
  </joint>
  <link name="r_panda_link1">
    <!-- vertical column from the base up to joint 2 -->
    <collision>
      <origin xyz="0 0 -0.1" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.16"/></geometry>
    </collision>
    <!-- joint 2 housing -->
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
    </collision>
  </link>

  <!-- DH row 2: a = 0, d = 0, alpha = -pi/2 -->
  <joint name="r_panda_joint2" type="revolute">
    <parent link="r_panda_link1"/>
    <child link="r_panda_link2"/>
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.7628" upper="1.7628" effort="87" velocity="2.175"/>
  </joint>
  <link name="r_panda_link2">
    <!-- upper arm, from joint 2 towards joint 3 (along -y of this frame) -->
    <collision>
      <origin xyz="0 -0.13 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.06" length="0.14"/></geometry>
    </collision>
  </link>

  <!-- DH row 3: a = 0, d = 0.316, alpha = pi/2 -->
  <joint name="r_panda_joint3" type="revolute">
    <parent link="r_panda_link2"/>
    <child link="r_panda_link3"/>
    <origin xyz="0 -0.316 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.175"/>
  </joint>
  <link name="r_panda_link3">
    <!-- upper arm, top part around joint 3 -->
    <collision>
      <origin xyz="0 0 -0.06" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.12"/></geometry>
    </collision>
  </link>

  <!-- DH row 4: a = 0.0825, d = 0, alpha = pi/2 -->
  <joint name="r_panda_joint4" type="revolute">
    <parent link="r_panda_link3"/>
    <child link="r_panda_link4"/>
    <origin xyz="0.0825 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0718" upper="-0.0698" effort="87" velocity="2.175"/>
  </joint>
  <link name="r_panda_link4">
    <!-- elbow housing, along the joint 4 axis -->
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.065" length="0.13"/></geometry>
    </collision>
  </link>

  <!-- DH row 5: a = -0.0825, d = 0.384, alpha = -pi/2 -->
  <joint name="r_panda_joint5" type="revolute">
    <parent link="r_panda_link4"/>
    <child link="r_panda_link5"/>
    <origin xyz="-0.0825 0.384 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="12" velocity="2.61"/>
  </joint>
  <link name="r_panda_link5">
    <!-- forearm, lower part (along -z of this frame); the part next to the wrist is left free
         because the real forearm is recessed there for the folded hand (joint 6 near 0) -->
    <collision>
      <origin xyz="0 0 -0.26" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.14"/></geometry>
    </collision>
    <!-- joint 6 housing, along y -->
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.06" length="0.11"/></geometry>
    </collision>
  </link>

  <!-- DH row 6: a = 0, d = 0, alpha = pi/2 -->
  <joint name="r_panda_joint6" type="revolute">
    <parent link="r_panda_link5"/>
    <child link="r_panda_link6"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.0175" upper="3.7525" effort="12" velocity="2.61"/>
  </joint>
  <link name="r_panda_link6">
    <!-- wrist knuckle between joint 6 and joint 7 -->
    <collision>
      <origin xyz="0.088 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.06"/></geometry>
    </collision>
  </link>

  <!-- DH row 7: a = 0.088, d = 0, alpha = pi/2 -->
  <joint name="r_panda_joint7" type="revolute">
    <parent link="r_panda_link6"/>
    <child link="r_panda_link7"/>
    <origin xyz="0.088 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="12" velocity="2.61"/>
  </joint>
  <link name="r_panda_link7">
    <!-- flange disk below the knuckle, up to just short of the flange (joint 7's drive is in the link 6 knuckle) -->
    <collision>
      <origin xyz="0 0 0.08" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.04"/></geometry>
    </collision>
  </link>

  <!-- flange: d = 0.107 -->
  <joint name="r_panda_joint8" type="fixed">
    <parent link="r_panda_link7"/>
    <child link="r_panda_link8"/>
    <origin xyz="0 0 0.107" rpy="0 0 0"/>
  </joint>
  <link name="r_panda_link8"/>

  <!-- Franka Hand, without fingers -->
  <joint name="r_panda_hand_joint" type="fixed">
    <parent link="r_panda_link8"/>
    <child link="r_panda_hand"/>
    <origin xyz="0 0 0" rpy="0 0 -0.7853981633974483"/>
  </joint>
  <link name="r_panda_hand">
    <!-- hand body: about 0.20 wide along the finger (y) axis -->
    <collision>
      <origin xyz="0 0 0.04" rpy="0 0 0"/>
      <geometry><box size="0.06 0.2 0.07"/></geometry>
    </collision>
  </link>
  <joint name="r_panda_hand_tcp_joint" type="fixed">
    <parent link="r_panda_hand"/>
    <child link="r_panda_hand_tcp"/>
    <origin xyz="0 0 0.1034" rpy="0 0 0"/>
  </joint>
  <link name="r_panda_hand_tcp"/>

  <!-- ================= Left arm (l_), as panda.urdf ================= -->
  <link name="l_panda_link0">
    <!-- base housing -->
    <collision>
      <origin xyz="-0.03 0 0.07" rpy="0 0 0"/>
      <geometry><cylinder radius="0.09" length="0.14"/></geometry>
    </collision>
  </link>

  <!-- DH row 1: a = 0, d = 0.333, alpha = 0 -->
  <joint name="l_panda_joint1" type="revolute">
    <parent link="l_panda_link0"/>
    <child link="l_panda_link1"/>
    <origin xyz="0 0 0.333" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.175"/>
  </joint>
  <link name="l_panda_link1">
    <!-- vertical column from the base up to joint 2 -->
    <collision>
      <origin xyz="0 0 -0.1" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.16"/></geometry>
    </collision>
    <!-- joint 2 housing -->
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
    </collision>
  </link>

  <!-- DH row 2: a = 0, d = 0, alpha = -pi/2 -->
  <joint name="l_panda_joint2" type="revolute">
    <parent link="l_panda_link1"/>
    <child link="l_panda_link2"/>
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.7628" upper="1.7628" effort="87" velocity="2.175"/>
  </joint>
  <link name="l_panda_link2">
    <!-- upper arm, from joint 2 towards joint 3 (along -y of this frame) -->
    <collision>
      <origin xyz="0 -0.13 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.06" length="0.14"/></geometry>
    </collision>
  </link>

  <!-- DH row 3: a = 0, d = 0.316, alpha = pi/2 -->
  <joint name="l_panda_joint3" type="revolute">
    <parent link="l_panda_link2"/>
    <child link="l_panda_link3"/>
    <origin xyz="0 -0.316 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.175"/>
  </joint>
  <link name="l_panda_link3">
    <!-- upper arm, top part around joint 3 -->
    <collision>
      <origin xyz="0 0 -0.06" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.12"/></geometry>
    </collision>
  </link>

  <!-- DH row 4: a = 0.0825, d = 0, alpha = pi/2 -->
  <joint name="l_panda_joint4" type="revolute">
    <parent link="l_panda_link3"/>
    <child link="l_panda_link4"/>
    <origin xyz="0.0825 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0718" upper="-0.0698" effort="87" velocity="2.175"/>
  </joint>
  <link name="l_panda_link4">
    <!-- elbow housing, along the joint 4 axis -->
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.065" length="0.13"/></geometry>
    </collision>
  </link>

  <!-- DH row 5: a = -0.0825, d = 0.384, alpha = -pi/2 -->
  <joint name="l_panda_joint5" type="revolute">
    <parent link="l_panda_link4"/>
    <child link="l_panda_link5"/>
    <origin xyz="-0.0825 0.384 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="12" velocity="2.61"/>
  </joint>
  <link name="l_panda_link5">
    <!-- forearm, lower part (along -z of this frame); the part next to the wrist is left free
         because the real forearm is recessed there for the folded hand (joint 6 near 0) -->
    <collision>
      <origin xyz="0 0 -0.26" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.14"/></geometry>
    </collision>
    <!-- joint 6 housing, along y -->
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.06" length="0.11"/></geometry>
    </collision>
  </link>

  <!-- DH row 6: a = 0, d = 0, alpha = pi/2 -->
  <joint name="l_panda_joint6" type="revolute">
    <parent link="l_panda_link5"/>
    <child link="l_panda_link6"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.0175" upper="3.7525" effort="12" velocity="2.61"/>
  </joint>
  <link name="l_panda_link6">
    <!-- wrist knuckle between joint 6 and joint 7 -->
    <collision>
      <origin xyz="0.088 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.06"/></geometry>
    </collision>
  </link>

  <!-- DH row 7: a = 0.088, d = 0, alpha = pi/2 -->
  <joint name="l_panda_joint7" type="revolute">
    <parent link="l_panda_link6"/>
    <child link="l_panda_link7"/>
    <origin xyz="0.088 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="12" velocity="2.61"/>
  </joint>
  <link name="l_panda_link7">
    <!-- flange disk below the knuckle, up to just short of the flange (joint 7's drive is in the link 6 knuckle) -->
    <collision>
      <origin xyz="0 0 0.08" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.04"/></geometry>
    </collision>
  </link>

  <!-- flange: d = 0.107 -->
  <joint name="l_panda_joint8" type="fixed">
    <parent link="l_panda_link7"/>
    <child link="l_panda_link8"/>
    <origin xyz="0 0 0.107" rpy="0 0 0"/>
  </joint>
  <link name="l_panda_link8"/>

  <!-- Franka Hand, without fingers -->
  <joint name="l_panda_hand_joint" type="fixed">
    <parent link="l_panda_link8"/>
    <child link="l_panda_hand"/>
    <origin xyz="0 0 0" rpy="0 0 -0.7853981633974483"/>
  </joint>
  <link name="l_panda_hand">
    <!-- hand body: about 0.20 wide along the finger (y) axis -->
    <collision>
      <origin xyz="0 0 0.04" rpy="0 0 0"/>
      <geometry><box size="0.06 0.2 0.07"/></geometry>
    </collision>
  </link>
  <joint name="l_panda_hand_tcp_joint" type="fixed">
    <parent link="l_panda_hand"/>
    <child link="l_panda_hand_tcp"/>
    <origin xyz="0 0 0.1034" rpy="0 0 0"/>
  </joint>
  <link name="l_panda_hand_tcp"/>

</robot>
