<?xml version="1.0"?>
<!-- The bar held by the two robots of Section V, TRUE plant values (0.7 x nominal): length 1 m,
     mass 0.7 kg, Izz = 0.175 kg m^2 = 0.7 * 0.5^2 (two 0.35 kg masses at the grasp points,
     docs/theory.md §4.2). Grasp frames at both ends; the root joint (planar) is added
     by the scene. -->
<robot name="bar">
  <material name="wood"><color rgba="0.75 0.6 0.35 1"/></material>
  <material name="red"><color rgba="0.85 0.15 0.15 1"/></material>
  <link name="bar">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.7"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0.175" iyz="0" izz="0.175"/>
    </inertial>
    <visual>
      <geometry><box size="1.0 0.05 0.05"/></geometry>
      <material name="wood"/>
    </visual>
  </link>
  <joint name="grasp_1_joint" type="fixed">
    <parent link="bar"/>
    <child link="grasp_1"/>
    <origin xyz="-0.5 0 0" rpy="0 0 0"/>
  </joint>
  <link name="grasp_1">
    <visual><geometry><sphere radius="0.035"/></geometry><material name="red"/></visual>
  </link>
  <joint name="grasp_2_joint" type="fixed">
    <parent link="bar"/>
    <child link="grasp_2"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
  </joint>
  <link name="grasp_2">
    <visual><geometry><sphere radius="0.035"/></geometry><material name="red"/></visual>
  </link>
</robot>
