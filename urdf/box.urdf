<?xml version="1.0"?>
<!-- A 1 kg box, 0.3 x 0.2 x 0.2 m, held by two arms with weld grasps near both ends of its top face.
     Grasp frames: origin on the top face, z axis pointing down INTO the box (the approach direction
     of a gripper's tool frame), x axis along +x for grasp_1 and
     along -x for grasp_2 (each arm's own forward direction); the scene adds the free root joint. -->
<robot name="box">
  <material name="blue"><color rgba="0.2 0.45 0.85 1"/></material>
  <material name="red"><color rgba="0.85 0.15 0.15 1"/></material>
  <link name="box">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.0066667" ixy="0" ixz="0" iyy="0.0108333" iyz="0" izz="0.0108333"/>
    </inertial>
    <visual>
      <geometry><box size="0.3 0.2 0.2"/></geometry>
      <material name="blue"/>
    </visual>
    <collision>
      <geometry><box size="0.3 0.2 0.2"/></geometry>
    </collision>
  </link>
  <joint name="grasp_1_joint" type="fixed">
    <parent link="box"/>
    <child link="grasp_1"/>
    <origin xyz="-0.12 0 0.1" rpy="3.141592653589793 0 0"/>
  </joint>
  <link name="grasp_1">
    <visual><geometry><sphere radius="0.02"/></geometry><material name="red"/></visual>
  </link>
  <joint name="grasp_2_joint" type="fixed">
    <parent link="box"/>
    <child link="grasp_2"/>
    <origin xyz="0.12 0 0.1" rpy="3.141592653589793 0 3.141592653589793"/>
  </joint>
  <link name="grasp_2">
    <visual><geometry><sphere radius="0.02"/></geometry><material name="red"/></visual>
  </link>
</robot>
