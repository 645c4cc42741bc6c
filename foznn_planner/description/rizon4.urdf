<?xml version="1.0"?>
<!-- SPDX-License-Identifier: Apache-2.0 -->
<!--
  Flexiv Rizon 4 (7-DoF), written for foznn_planner from the numbers in the project's robot fact
  sheet (current kinematics; masses, CoMs and inertias as published in MuJoCo Menagerie).
  No vendor file or mesh is used.  Units: m, rad, rad/s, N*m, kg, kg*m^2.

  * Joint limits are the HARD limits (deg converted to rad).  The paper's planning limits lie
    inside them and are applied by foznn_planner.core.joint_bounds, not here.
  * Inertias: the published principal moments and principal-axis quaternion were converted to the
    full tensor in the link frame, I = R(quat) diag(I1, I2, I3) R(quat)^T (9 significant digits).
  * base_link: only its mass (about 3.8 kg) is known; CoM and inertia are those of a solid
    cylinder r = 0.075 m, h = 0.155 m (an approximation; the base is fixed to the world).
  * Geometry: primitive cylinders and spheres, identical for visual and collision.
  * The <mujoco> element is read by MuJoCo only (urdfdom/Pinocchio ignore it): keep the fixed
    flange and base bodies as separate bodies, and keep visual geoms.
-->
<robot name="rizon4">
  <mujoco>
    <compiler angle="radian" fusestatic="false" discardvisual="false" balanceinertia="false"/>
  </mujoco>

  <material name="rizon_white"><color rgba="0.92 0.92 0.92 1"/></material>
  <material name="rizon_dark"><color rgba="0.25 0.25 0.28 1"/></material>

  <!-- ============================== base ============================== -->
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.0775" rpy="0 0 0"/>
      <mass value="3.8"/>
      <inertia ixx="0.0129516" ixy="0" ixz="0" iyy="0.0129516" iyz="0" izz="0.0106875"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.0775" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.155"/></geometry>
      <material name="rizon_dark"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.0775" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.155"/></geometry>
    </collision>
  </link>

  <!-- ============================== J1 / link1 ============================== -->
  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0.155" rpy="0 0 -3.14159265358979"/>
    <axis xyz="0 0 1"/>
    <!-- +-165 deg -->
    <limit lower="-2.87979326579064" upper="2.87979326579064" velocity="2.0944" effort="123"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0.0001 0.0035 0.15" rpy="0 0 0"/>
      <mass value="3.596"/>
      <inertia ixx="0.0274" ixy="0" ixz="0" iyy="0.0272999757" iyz="0.00109999859"
               izz="0.00710000434"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.105" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.21"/></geometry>
      <material name="rizon_white"/>
    </visual>
    <visual>
      <origin xyz="0 0.03 0.21" rpy="0 0 0"/>
      <geometry><sphere radius="0.06"/></geometry>
      <material name="rizon_white"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.105" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.21"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0.03 0.21" rpy="0 0 0"/>
      <geometry><sphere radius="0.06"/></geometry>
    </collision>
  </link>

  <!-- ============================== J2 / link2 ============================== -->
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0.03 0.21" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <!-- +-135 deg -->
    <limit lower="-2.35619449019234" upper="2.35619449019234" velocity="2.0944" effort="123"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="-0.0003 0.0361 0.0998" rpy="0 0 0"/>
      <mass value="2.69"/>
      <inertia ixx="0.023" ixy="0" ixz="0" iyy="0.0239000074" iyz="-0.0000999997306"
               izz="0.0036000026"/>
    </inertial>
    <visual>
      <origin xyz="0 0.0175 0.1025" rpy="0 0 0"/>
      <geometry><cylinder radius="0.055" length="0.205"/></geometry>
      <material name="rizon_white"/>
    </visual>
    <visual>
      <origin xyz="0 0.035 0.205" rpy="0 0 0"/>
      <geometry><sphere radius="0.055"/></geometry>
      <material name="rizon_white"/>
    </visual>
    <collision>
      <origin xyz="0 0.0175 0.1025" rpy="0 0 0"/>
      <geometry><cylinder radius="0.055" length="0.205"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0.035 0.205" rpy="0 0 0"/>
      <geometry><sphere radius="0.055"/></geometry>
    </collision>
  </link>

  <!-- ============================== J3 / link3 ============================== -->
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0 0.035 0.205" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <!-- +-175 deg -->
    <limit lower="-3.05432619099008" upper="3.05432619099008" velocity="2.4435" effort="64"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="-0.0123 -0.0012 0.1366" rpy="0 0 0"/>
      <mass value="2.354"/>
      <inertia ixx="0.0143000226" ixy="0.000100004013" ixz="-0.00150000437" iyy="0.013700001"
               iyz="-0.000500001418" izz="0.0039999964"/>
    </inertial>
    <visual>
      <origin xyz="-0.01 -0.015 0.095" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.19"/></geometry>
      <material name="rizon_white"/>
    </visual>
    <visual>
      <origin xyz="-0.02 -0.03 0.19" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
      <material name="rizon_white"/>
    </visual>
    <collision>
      <origin xyz="-0.01 -0.015 0.095" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.19"/></geometry>
    </collision>
    <collision>
      <origin xyz="-0.02 -0.03 0.19" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
    </collision>
  </link>

  <!-- ============================== J4 / link4 ============================== -->
  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="-0.02 -0.03 0.19" rpy="0 0 -3.14159265358979"/>
    <axis xyz="0 1 0"/>
    <!-- -112 / +159 deg -->
    <limit lower="-1.95476876223365" upper="2.77507351067098" velocity="2.4435" effort="64"/>
  </joint>
  <link name="link4">
    <inertial>
      <origin xyz="-0.0129 0.0313 0.1034" rpy="0 0 0"/>
      <mass value="2.354"/>
      <inertia ixx="0.018000025" ixy="0.000100000013" ixz="-0.00160000445" iyy="0.0184000263"
               iyz="-0.00120000365" izz="0.00299999867"/>
    </inertial>
    <visual>
      <origin xyz="-0.01 0.0125 0.0975" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.195"/></geometry>
      <material name="rizon_white"/>
    </visual>
    <visual>
      <origin xyz="-0.02 0.025 0.195" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
      <material name="rizon_white"/>
    </visual>
    <collision>
      <origin xyz="-0.01 0.0125 0.0975" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.195"/></geometry>
    </collision>
    <collision>
      <origin xyz="-0.02 0.025 0.195" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
    </collision>
  </link>

  <!-- ============================== J5 / link5 ============================== -->
  <joint name="joint5" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="-0.02 0.025 0.195" rpy="0 0 -3.14159265358979"/>
    <axis xyz="0 0 1"/>
    <!-- +-175 deg -->
    <limit lower="-3.05432619099008" upper="3.05432619099008" velocity="4.8869" effort="39"/>
  </joint>
  <link name="link5">
    <inertial>
      <origin xyz="0.0003 0.0014 0.1363" rpy="0 0 0"/>
      <mass value="2.31"/>
      <inertia ixx="0.0142" ixy="0" ixz="0" iyy="0.0134999559" iyz="0.000499997982"
               izz="0.00370000406"/>
    </inertial>
    <visual>
      <origin xyz="0 0.015 0.095" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.19"/></geometry>
      <material name="rizon_white"/>
    </visual>
    <visual>
      <origin xyz="0 0.03 0.19" rpy="0 0 0"/>
      <geometry><sphere radius="0.045"/></geometry>
      <material name="rizon_white"/>
    </visual>
    <collision>
      <origin xyz="0 0.015 0.095" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.19"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0.03 0.19" rpy="0 0 0"/>
      <geometry><sphere radius="0.045"/></geometry>
    </collision>
  </link>

  <!-- ============================== J6 / link6 ============================== -->
  <joint name="joint6" type="revolute">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="0 0.03 0.19" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <!-- -85 / +265 deg -->
    <limit lower="-1.48352986419518" upper="4.62512251778497" velocity="4.8869" effort="39"/>
  </joint>
  <link name="link6">
    <inertial>
      <origin xyz="0.0202 0.0596 0.0724" rpy="0 0 0"/>
      <mass value="2.223"/>
      <inertia ixx="0.00850001083" ixy="0.000400017911" ixz="0.00120000445" iyy="0.00900002669"
               iyz="0.00180000895" izz="0.00420000248"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.055" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.11"/></geometry>
      <material name="rizon_white"/>
    </visual>
    <visual>
      <origin xyz="-0.0075 0.0365 0.11" rpy="1.5707963267949 0 0"/>
      <geometry><cylinder radius="0.045" length="0.075"/></geometry>
      <material name="rizon_white"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.055" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.11"/></geometry>
    </collision>
    <collision>
      <origin xyz="-0.0075 0.0365 0.11" rpy="1.5707963267949 0 0"/>
      <geometry><cylinder radius="0.045" length="0.075"/></geometry>
    </collision>
  </link>

  <!-- ============================== J7 / link7 ============================== -->
  <joint name="joint7" type="revolute">
    <parent link="link6"/>
    <child link="link7"/>
    <origin xyz="-0.015 0.073 0.11" rpy="0 -1.5707963267949 0"/>
    <axis xyz="0 0 1"/>
    <!-- +-175 deg -->
    <limit lower="-3.05432619099008" upper="3.05432619099008" velocity="4.8869" effort="39"/>
  </joint>
  <link name="link7">
    <inertial>
      <origin xyz="0.0003 0 0.0257" rpy="0 0 0"/>
      <mass value="0.768"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.0009" iyz="0" izz="0.0009"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.0455" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.071"/></geometry>
      <material name="rizon_dark"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.0455" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.071"/></geometry>
    </collision>
  </link>

  <!-- ============================== flange (tool mounting frame) ============================== -->
  <joint name="flange_joint" type="fixed">
    <parent link="link7"/>
    <child link="flange"/>
    <origin xyz="0 0 0.081" rpy="0 0 -3.14159265358979"/>
  </joint>
  <link name="flange"/>
</robot>
