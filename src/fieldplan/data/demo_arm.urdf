<?xml version="1.0"?>
<!--
  fieldplan demo arm: a 7-DOF revolute manipulator of Panda/iiwa size.
  Written for fieldplan (MIT). All lengths in metres, angles in radians.
  Shoulder at z = 0.34 m above the base frame; reach shoulder->tcp 0.95 m.
  Joint axes alternate z (twist) and y (pitch); q = 0 points the arm straight up.
  Several links carry two collision elements (joint housings + link tubes) so
  that per-link hull merging is exercised; link7 uses a mesh (relative path).
-->
<robot name="fieldplan_demo_arm">

  <material name="grey"><color rgba="0.55 0.57 0.60 1"/></material>
  <material name="white"><color rgba="0.92 0.92 0.92 1"/></material>
  <material name="orange"><color rgba="0.95 0.55 0.15 1"/></material>
  <material name="dark"><color rgba="0.20 0.20 0.22 1"/></material>

  <!-- base: mounting plate + pedestal; the arm stands on it -->
  <link name="base">
    <visual name="base_plate">
      <origin xyz="0 0 0.02" rpy="0 0 0"/>
      <geometry><box size="0.30 0.30 0.04"/></geometry>
      <material name="dark"/>
    </visual>
    <visual name="base_pedestal">
      <origin xyz="0 0 0.09" rpy="0 0 0"/>
      <geometry><cylinder radius="0.09" length="0.10"/></geometry>
      <material name="grey"/>
    </visual>
    <collision name="base_plate">
      <origin xyz="0 0 0.02" rpy="0 0 0"/>
      <geometry><box size="0.30 0.30 0.04"/></geometry>
    </collision>
    <collision name="base_pedestal">
      <origin xyz="0 0 0.09" rpy="0 0 0"/>
      <geometry><cylinder radius="0.09" length="0.10"/></geometry>
    </collision>
  </link>

  <!-- link1: vertical column + shoulder housing along the joint2 (y) axis -->
  <link name="link1">
    <visual name="link1_column">
      <origin xyz="0 0 0.07" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.14"/></geometry>
      <material name="white"/>
    </visual>
    <visual name="link1_shoulder">
      <origin xyz="0 0 0.20" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.07" length="0.16"/></geometry>
      <material name="white"/>
    </visual>
    <collision name="link1_column">
      <origin xyz="0 0 0.07" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.14"/></geometry>
    </collision>
    <collision name="link1_shoulder">
      <origin xyz="0 0 0.20" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.07" length="0.16"/></geometry>
    </collision>
  </link>

  <!-- link2: lower half of the upper arm -->
  <link name="link2">
    <visual>
      <origin xyz="0 0 0.095" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.19"/></geometry>
      <material name="orange"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.095" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.19"/></geometry>
    </collision>
  </link>

  <!-- link3: upper half of the upper arm -->
  <link name="link3">
    <visual>
      <origin xyz="0 0 0.095" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.19"/></geometry>
      <material name="white"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.095" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.19"/></geometry>
    </collision>
  </link>

  <!-- link4: elbow housing along the joint4 (y) axis + forearm tube -->
  <link name="link4">
    <visual name="link4_elbow">
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.06" length="0.14"/></geometry>
      <material name="orange"/>
    </visual>
    <visual name="link4_tube">
      <origin xyz="0 0 0.09" rpy="0 0 0"/>
      <geometry><cylinder radius="0.055" length="0.18"/></geometry>
      <material name="white"/>
    </visual>
    <collision name="link4_elbow">
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.06" length="0.14"/></geometry>
    </collision>
    <collision name="link4_tube">
      <origin xyz="0 0 0.09" rpy="0 0 0"/>
      <geometry><cylinder radius="0.055" length="0.18"/></geometry>
    </collision>
  </link>

  <!-- link5: forearm -->
  <link name="link5">
    <visual>
      <origin xyz="0 0 0.09" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.18"/></geometry>
      <material name="white"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.09" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.18"/></geometry>
    </collision>
  </link>

  <!-- link6: wrist housing along the joint6 (y) axis + short neck, and a status light -->
  <link name="link6">
    <visual name="link6_housing">
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.05" length="0.12"/></geometry>
      <material name="orange"/>
    </visual>
    <visual name="link6_neck">
      <origin xyz="0 0 0.04" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.08"/></geometry>
      <material name="white"/>
    </visual>
    <visual name="link6_light">
      <origin xyz="0.045 0 0.035" rpy="0 0 0"/>
      <geometry><sphere radius="0.012"/></geometry>
      <material name="dark"/>
    </visual>
    <collision name="link6_housing">
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.05" length="0.12"/></geometry>
    </collision>
    <collision name="link6_neck">
      <origin xyz="0 0 0.04" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.08"/></geometry>
    </collision>
    <collision name="link6_light">
      <origin xyz="0.045 0 0.035" rpy="0 0 0"/>
      <geometry><sphere radius="0.012"/></geometry>
    </collision>
  </link>

  <!-- link7: flange + gripper housing + fingers (mesh generated by scripts/make_demo_mesh.py) -->
  <link name="link7">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/wrist.stl" scale="1 1 1"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/wrist.stl" scale="1 1 1"/></geometry>
    </collision>
  </link>

  <!-- tool centre point between the fingertips; no geometry -->
  <link name="tcp"/>

  <joint name="joint1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0.14" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.175"/>
  </joint>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 0.20" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.7628" upper="1.7628" effort="87" velocity="2.175"/>
  </joint>

  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0 0 0.19" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.175"/>
  </joint>

  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0 0 0.19" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="87" velocity="2.175"/>
  </joint>

  <joint name="joint5" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="0 0 0.18" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="12" velocity="2.61"/>
  </joint>

  <joint name="joint6" type="revolute">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="0 0 0.18" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="12" velocity="2.61"/>
  </joint>

  <joint name="joint7" type="revolute">
    <parent link="link6"/>
    <child link="link7"/>
    <origin xyz="0 0 0.08" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="12" velocity="2.61"/>
  </joint>

  <joint name="tcp_joint" type="fixed">
    <parent link="link7"/>
    <child link="tcp"/>
    <origin xyz="0 0 0.13" rpy="0 0 0"/>
  </joint>

</robot>
