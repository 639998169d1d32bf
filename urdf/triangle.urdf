<?xml version="1.0"?>
<!-- An equilateral triangular plate (side 1 m, 0.7 kg; drawn as its three edges) held by three robots at its corners.
     Inertia of three 0.7/3 kg point masses at the corners (circumradius 1/sqrt(3) m):
     Izz = 0.7 / 3 = 0.2333 kg m^2; Ixx = Iyy = Izz / 2. Grasp frames at the corners; the scene
     adds the root joint. -->
<robot name="triangle">
  <material name="teal"><color rgba="0.1 0.6 0.6 1"/></material>
  <material name="red"><color rgba="0.85 0.15 0.15 1"/></material>
  <link name="plate">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.7"/>
      <inertia ixx="0.11667" ixy="0" ixz="0" iyy="0.11667" iyz="0" izz="0.23333"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.288675 0" rpy="0 0 0"/>
      <geometry><box size="1.0 0.05 0.03"/></geometry>
      <material name="teal"/>
    </visual>
    <visual>
      <origin xyz="0.25 0.144338 0" rpy="0 0 2.0943951"/>
      <geometry><box size="1.0 0.05 0.03"/></geometry>
      <material name="teal"/>
    </visual>
    <visual>
      <origin xyz="-0.25 0.144338 0" rpy="0 0 1.0471976"/>
      <geometry><box size="1.0 0.05 0.03"/></geometry>
      <material name="teal"/>
    </visual>
  </link>
  <joint name="corner_1_joint" type="fixed">
    <parent link="plate"/><child link="corner_1"/>
    <origin xyz="0 0.57735 0" rpy="0 0 0"/>
  </joint>
  <link name="corner_1">
    <visual><geometry><sphere radius="0.035"/></geometry><material name="red"/></visual>
  </link>
  <joint name="corner_2_joint" type="fixed">
    <parent link="plate"/><child link="corner_2"/>
    <origin xyz="-0.5 -0.288675 0" rpy="0 0 0"/>
  </joint>
  <link name="corner_2">
    <visual><geometry><sphere radius="0.035"/></geometry><material name="red"/></visual>
  </link>
  <joint name="corner_3_joint" type="fixed">
    <parent link="plate"/><child link="corner_3"/>
    <origin xyz="0.5 -0.288675 0" rpy="0 0 0"/>
  </joint>
  <link name="corner_3">
    <visual><geometry><sphere radius="0.035"/></geometry><material name="red"/></visual>
  </link>
</robot>
