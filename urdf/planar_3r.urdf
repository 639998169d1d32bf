<?xml version="1.0"?>
<!-- The planar 3R robot of Sadati and Elhamifar (2005), Section V, as the TRUE plant (0.7 x nominal).
     l1 = l2 = 1 m, link 3 of zero length. Point masses: 1.4 kg at the tip of link 1, 2.1 kg at the
     tip of link 2 (the joint-3 axis); link 3 massless with Izz = 0.035 kg m^2 (docs/theory.md §4.1).
     Joint axes along z; the robot moves in the world x-y plane with y up. -->
<robot name="planar_3r">
  <material name="steel"><color rgba="0.55 0.6 0.68 1"/></material>
  <material name="orange"><color rgba="0.95 0.55 0.15 1"/></material>
  <material name="dark"><color rgba="0.2 0.2 0.25 1"/></material>

  <link name="base_link">
    <visual>
      <geometry><box size="0.16 0.16 0.06"/></geometry>
      <material name="dark"/>
    </visual>
  </link>

  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.2832" upper="6.2832" effort="500" velocity="10"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="1 0 0" rpy="0 0 0"/>
      <mass value="1.4"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual>
      <origin xyz="0.5 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.03" length="1.0"/></geometry>
      <material name="steel"/>
    </visual>
    <visual>
      <origin xyz="1 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.06"/></geometry>
      <material name="orange"/>
    </visual>
  </link>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.2832" upper="6.2832" effort="500" velocity="10"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="1 0 0" rpy="0 0 0"/>
      <mass value="2.1"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual>
      <origin xyz="0.5 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.03" length="1.0"/></geometry>
      <material name="steel"/>
    </visual>
    <visual>
      <origin xyz="1 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
      <material name="orange"/>
    </visual>
  </link>

  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.2832" upper="6.2832" effort="500" velocity="10"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0.035"/>
    </inertial>
    <visual>
      <origin xyz="0.06 0 0.05" rpy="0 0 0"/>
      <geometry><box size="0.12 0.03 0.02"/></geometry>
      <material name="dark"/>
    </visual>
  </link>

  <!-- The grasp (wrist force sensor) frame: on the joint-3 axis, where the robot pins the object. -->
  <joint name="tool_joint" type="fixed">
    <parent link="link3"/>
    <child link="tool"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tool"/>
</robot>
