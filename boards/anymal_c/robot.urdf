<?xml version="1.0"?>
<!--
  stride: ANYmal-class quadruped, simplified description (4 legs x HAA, HFE, KFE).

  Figures: masses, base inertia, hip offsets and segment lengths follow the public simplified
  ANYmal B description released by ANYbotics (BSD-3, "anymal_b_simple_description") and the
  ANYmal papers (Hutter et al. 2016; Bellicoso et al. 2016): base about 16.8 kg with inertia about
  diag(0.217, 0.640, 0.625) kg m^2, HAA axes at (+-0.277, +-0.116, 0) m from the base centre,
  HAA-HFE offset (+-0.0635, +-0.041, 0) m, HFE-KFE 0.25 m (0.109 m lateral), KFE-foot 0.32 m.
  Hip, thigh and shank inertias are our own: boxes and cylinders of the stated masses about their
  centres of mass. Total mass 30.229 kg. This file is written for stride, not copied.

  Conventions:
  - All HAA axes are +x and all HFE/KFE axes +y, for every leg (the ANYmal way): with zero joint
    angles every leg hangs straight down; a positive HFE angle swings the knee backwards.
  - Knees in the ANYmal "X" configuration: front knees point backwards (LF/RF_KFE <= 0), hind knees
    point forwards (LH/RH_KFE >= 0). Nominal stance (board.yaml): HFE +-0.6, KFE -+1.2 gives a base
    height of 0.500 m over flat ground.
  - <LEG>_FOOT is the centre of the 0.03 m foot sphere; the ground contact point is 0.03 m below.
  - Collision: box for the base, capsules (<capsule radius length/>, length = cylinder part along
    local z) for thighs and shanks, spheres for the feet. Damping and friction are zero.
  - Limits here are the mechanical ones; boards/anymal_c/board.yaml sets the (equal or tighter)
    limits the software enforces.
-->
<robot name="anymal_c">
  <link name="base">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="16.793"/>
      <inertia ixx="0.217391" ixy="0" ixz="0" iyy="0.639695" iyz="0" izz="0.625388"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.531 0.27 0.24"/></geometry>
    </collision>
  </link>

  <!-- LF leg -->
  <joint name="LF_HAA" type="revolute">
    <parent link="base"/>
    <child link="LF_HIP"/>
    <origin xyz="0.277 0.116 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.72" upper="0.72" effort="40" velocity="12"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="LF_HIP">
    <inertial>
      <origin xyz="0.05 0.02 0" rpy="0 0 0"/>
      <mass value="1.424"/>
      <inertia ixx="0.00151893" ixy="0" ixz="0" iyy="0.00194613" iyz="0" izz="0.00194613"/>
    </inertial>
  </link>
  <joint name="LF_HFE" type="revolute">
    <parent link="LF_HIP"/>
    <child link="LF_THIGH"/>
    <origin xyz="0.0635 0.041 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="40" velocity="12"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="LF_THIGH">
    <inertial>
      <origin xyz="0 0.06 -0.15" rpy="0 0 0"/>
      <mass value="1.635"/>
      <inertia ixx="0.009538" ixy="0" ixz="0" iyy="0.009538" iyz="0" izz="0.002044"/>
    </inertial>
    <collision>
      <origin xyz="0 0.06 -0.125" rpy="0 0 0"/>
      <geometry><capsule radius="0.04" length="0.17"/></geometry>
    </collision>
  </link>
  <joint name="LF_KFE" type="revolute">
    <parent link="LF_THIGH"/>
    <child link="LF_SHANK"/>
    <origin xyz="0 0.109 -0.25" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.8" upper="0.0" effort="40" velocity="12"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="LF_SHANK">
    <inertial>
      <origin xyz="0 0 -0.12" rpy="0 0 0"/>
      <mass value="0.21"/>
      <inertia ixx="0.001813" ixy="0" ixz="0" iyy="0.001813" iyz="0" izz="4.2e-05"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.16" rpy="0 0 0"/>
      <geometry><capsule radius="0.02" length="0.24"/></geometry>
    </collision>
  </link>
  <joint name="LF_shank_fixed_foot" type="fixed">
    <parent link="LF_SHANK"/>
    <child link="LF_FOOT"/>
    <origin xyz="0 0 -0.32" rpy="0 0 0"/>
  </joint>
  <link name="LF_FOOT">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.09"/>
      <inertia ixx="3.24e-05" ixy="0" ixz="0" iyy="3.24e-05" iyz="0" izz="3.24e-05"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.03"/></geometry>
    </collision>
  </link>

  <!-- RF leg -->
  <joint name="RF_HAA" type="revolute">
    <parent link="base"/>
    <child link="RF_HIP"/>
    <origin xyz="0.277 -0.116 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.72" upper="0.72" effort="40" velocity="12"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="RF_HIP">
    <inertial>
      <origin xyz="0.05 -0.02 0" rpy="0 0 0"/>
      <mass value="1.424"/>
      <inertia ixx="0.00151893" ixy="0" ixz="0" iyy="0.00194613" iyz="0" izz="0.00194613"/>
    </inertial>
  </link>
  <joint name="RF_HFE" type="revolute">
    <parent link="RF_HIP"/>
    <child link="RF_THIGH"/>
    <origin xyz="0.0635 -0.041 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="40" velocity="12"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="RF_THIGH">
    <inertial>
      <origin xyz="0 -0.06 -0.15" rpy="0 0 0"/>
      <mass value="1.635"/>
      <inertia ixx="0.009538" ixy="0" ixz="0" iyy="0.009538" iyz="0" izz="0.002044"/>
    </inertial>
    <collision>
      <origin xyz="0 -0.06 -0.125" rpy="0 0 0"/>
      <geometry><capsule radius="0.04" length="0.17"/></geometry>
    </collision>
  </link>
  <joint name="RF_KFE" type="revolute">
    <parent link="RF_THIGH"/>
    <child link="RF_SHANK"/>
    <origin xyz="0 -0.109 -0.25" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.8" upper="0.0" effort="40" velocity="12"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="RF_SHANK">
    <inertial>
      <origin xyz="0 0 -0.12" rpy="0 0 0"/>
      <mass value="0.21"/>
      <inertia ixx="0.001813" ixy="0" ixz="0" iyy="0.001813" iyz="0" izz="4.2e-05"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.16" rpy="0 0 0"/>
      <geometry><capsule radius="0.02" length="0.24"/></geometry>
    </collision>
  </link>
  <joint name="RF_shank_fixed_foot" type="fixed">
    <parent link="RF_SHANK"/>
    <child link="RF_FOOT"/>
    <origin xyz="0 0 -0.32" rpy="0 0 0"/>
  </joint>
  <link name="RF_FOOT">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.09"/>
      <inertia ixx="3.24e-05" ixy="0" ixz="0" iyy="3.24e-05" iyz="0" izz="3.24e-05"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.03"/></geometry>
    </collision>
  </link>

  <!-- LH leg -->
  <joint name="LH_HAA" type="revolute">
    <parent link="base"/>
    <child link="LH_HIP"/>
    <origin xyz="-0.277 0.116 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.72" upper="0.72" effort="40" velocity="12"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="LH_HIP">
    <inertial>
      <origin xyz="-0.05 0.02 0" rpy="0 0 0"/>
      <mass value="1.424"/>
      <inertia ixx="0.00151893" ixy="0" ixz="0" iyy="0.00194613" iyz="0" izz="0.00194613"/>
    </inertial>
  </link>
  <joint name="LH_HFE" type="revolute">
    <parent link="LH_HIP"/>
    <child link="LH_THIGH"/>
    <origin xyz="-0.0635 0.041 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="40" velocity="12"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="LH_THIGH">
    <inertial>
      <origin xyz="0 0.06 -0.15" rpy="0 0 0"/>
      <mass value="1.635"/>
      <inertia ixx="0.009538" ixy="0" ixz="0" iyy="0.009538" iyz="0" izz="0.002044"/>
    </inertial>
    <collision>
      <origin xyz="0 0.06 -0.125" rpy="0 0 0"/>
      <geometry><capsule radius="0.04" length="0.17"/></geometry>
    </collision>
  </link>
  <joint name="LH_KFE" type="revolute">
    <parent link="LH_THIGH"/>
    <child link="LH_SHANK"/>
    <origin xyz="0 0.109 -0.25" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.0" upper="2.8" effort="40" velocity="12"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="LH_SHANK">
    <inertial>
      <origin xyz="0 0 -0.12" rpy="0 0 0"/>
      <mass value="0.21"/>
      <inertia ixx="0.001813" ixy="0" ixz="0" iyy="0.001813" iyz="0" izz="4.2e-05"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.16" rpy="0 0 0"/>
      <geometry><capsule radius="0.02" length="0.24"/></geometry>
    </collision>
  </link>
  <joint name="LH_shank_fixed_foot" type="fixed">
    <parent link="LH_SHANK"/>
    <child link="LH_FOOT"/>
    <origin xyz="0 0 -0.32" rpy="0 0 0"/>
  </joint>
  <link name="LH_FOOT">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.09"/>
      <inertia ixx="3.24e-05" ixy="0" ixz="0" iyy="3.24e-05" iyz="0" izz="3.24e-05"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.03"/></geometry>
    </collision>
  </link>

  <!-- RH leg -->
  <joint name="RH_HAA" type="revolute">
    <parent link="base"/>
    <child link="RH_HIP"/>
    <origin xyz="-0.277 -0.116 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.72" upper="0.72" effort="40" velocity="12"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="RH_HIP">
    <inertial>
      <origin xyz="-0.05 -0.02 0" rpy="0 0 0"/>
      <mass value="1.424"/>
      <inertia ixx="0.00151893" ixy="0" ixz="0" iyy="0.00194613" iyz="0" izz="0.00194613"/>
    </inertial>
  </link>
  <joint name="RH_HFE" type="revolute">
    <parent link="RH_HIP"/>
    <child link="RH_THIGH"/>
    <origin xyz="-0.0635 -0.041 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="40" velocity="12"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="RH_THIGH">
    <inertial>
      <origin xyz="0 -0.06 -0.15" rpy="0 0 0"/>
      <mass value="1.635"/>
      <inertia ixx="0.009538" ixy="0" ixz="0" iyy="0.009538" iyz="0" izz="0.002044"/>
    </inertial>
    <collision>
      <origin xyz="0 -0.06 -0.125" rpy="0 0 0"/>
      <geometry><capsule radius="0.04" length="0.17"/></geometry>
    </collision>
  </link>
  <joint name="RH_KFE" type="revolute">
    <parent link="RH_THIGH"/>
    <child link="RH_SHANK"/>
    <origin xyz="0 -0.109 -0.25" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.0" upper="2.8" effort="40" velocity="12"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="RH_SHANK">
    <inertial>
      <origin xyz="0 0 -0.12" rpy="0 0 0"/>
      <mass value="0.21"/>
      <inertia ixx="0.001813" ixy="0" ixz="0" iyy="0.001813" iyz="0" izz="4.2e-05"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.16" rpy="0 0 0"/>
      <geometry><capsule radius="0.02" length="0.24"/></geometry>
    </collision>
  </link>
  <joint name="RH_shank_fixed_foot" type="fixed">
    <parent link="RH_SHANK"/>
    <child link="RH_FOOT"/>
    <origin xyz="0 0 -0.32" rpy="0 0 0"/>
  </joint>
  <link name="RH_FOOT">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.09"/>
      <inertia ixx="3.24e-05" ixy="0" ixz="0" iyy="3.24e-05" iyz="0" izz="3.24e-05"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.03"/></geometry>
    </collision>
  </link>
</robot>
