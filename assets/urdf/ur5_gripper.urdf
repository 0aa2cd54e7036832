<?xml version="1.0"?>
<!-- UR5 with an eye-in-hand camera and a two-finger gripper: the grasp arm G. -->
<robot name="ur5_gripper">
  <!-- UR5 kinematics from the published parameters (d1 0.089159, a2 0.425, a3 0.39225, d4 0.10915,
       d5 0.09465, d6 0.0823), in the ur_description link frames: base_link is the DH base frame turned
       by pi about Z, so at all joints zero the flange is at (+0.81725, +0.19145, -0.005491) here and at
       (-0.81725, -0.19145, -0.005491) in the DH base frame. Geometry: primitive cylinders sized like
       the real links. Limits: +-2 pi on every joint, pi rad/s, as the UR5 datasheet. -->
  <link name="base_link">
    <visual><origin xyz="0 0 0.043" rpy="0 0 0"/><geometry><cylinder radius="0.076" length="0.086"/></geometry></visual>
    <collision><origin xyz="0 0 0.043" rpy="0 0 0"/><geometry><cylinder radius="0.076" length="0.086"/></geometry></collision>
    <inertial><mass value="4.0"/><inertia ixx="0.0044" ixy="0" ixz="0" iyy="0.0044" iyz="0" izz="0.0072"/></inertial>
  </link>
  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link"/><child link="shoulder_link"/>
    <origin xyz="0 0 0.089159" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150" velocity="3.141592653589793"/>
  </joint>
  <link name="shoulder_link">
    <visual><origin xyz="0 0.07 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.06" length="0.14"/></geometry></visual>
    <collision><origin xyz="0 0.07 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.06" length="0.14"/></geometry></collision>
    <inertial><mass value="3.7"/><inertia ixx="0.0103" ixy="0" ixz="0" iyy="0.0103" iyz="0" izz="0.0067"/></inertial>
  </link>
  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/><child link="upper_arm_link"/>
    <origin xyz="0 0.13585 0" rpy="0 1.5707963267948966 0"/><axis xyz="0 1 0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150" velocity="3.141592653589793"/>
  </joint>
  <link name="upper_arm_link">
    <visual><origin xyz="0 0 0.2125" rpy="0 0 0"/><geometry><cylinder radius="0.054" length="0.425"/></geometry></visual>
    <collision><origin xyz="0 0 0.2125" rpy="0 0 0"/><geometry><cylinder radius="0.054" length="0.425"/></geometry></collision>
    <inertial><mass value="8.393"/><inertia ixx="0.2269" ixy="0" ixz="0" iyy="0.2269" iyz="0" izz="0.0151"/></inertial>
  </link>
  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/><child link="forearm_link"/>
    <origin xyz="0 -0.1197 0.425" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="150" velocity="3.141592653589793"/>
  </joint>
  <link name="forearm_link">
    <visual><origin xyz="0 0 0.196125" rpy="0 0 0"/><geometry><cylinder radius="0.04" length="0.39225"/></geometry></visual>
    <collision><origin xyz="0 0 0.196125" rpy="0 0 0"/><geometry><cylinder radius="0.04" length="0.39225"/></geometry></collision>
    <inertial><mass value="2.275"/><inertia ixx="0.0312" ixy="0" ixz="0" iyy="0.0312" iyz="0" izz="0.0041"/></inertial>
  </link>
  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/><child link="wrist_1_link"/>
    <origin xyz="0 0 0.39225" rpy="0 1.5707963267948966 0"/><axis xyz="0 1 0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28" velocity="3.141592653589793"/>
  </joint>
  <link name="wrist_1_link">
    <visual><origin xyz="0 0.0465 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.0375" length="0.093"/></geometry></visual>
    <collision><origin xyz="0 0.0465 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.0375" length="0.093"/></geometry></collision>
    <inertial><mass value="1.219"/><inertia ixx="0.0026" ixy="0" ixz="0" iyy="0.0026" iyz="0" izz="0.0022"/></inertial>
  </link>
  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/><child link="wrist_2_link"/>
    <origin xyz="0 0.093 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28" velocity="3.141592653589793"/>
  </joint>
  <link name="wrist_2_link">
    <visual><origin xyz="0 0 0.047325" rpy="0 0 0"/><geometry><cylinder radius="0.0375" length="0.09465"/></geometry></visual>
    <collision><origin xyz="0 0 0.047325" rpy="0 0 0"/><geometry><cylinder radius="0.0375" length="0.09465"/></geometry></collision>
    <inertial><mass value="1.219"/><inertia ixx="0.0026" ixy="0" ixz="0" iyy="0.0026" iyz="0" izz="0.0022"/></inertial>
  </link>
  <joint name="wrist_3_joint" type="revolute">
    <parent link="wrist_2_link"/><child link="wrist_3_link"/>
    <origin xyz="0 0 0.09465" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28" velocity="3.141592653589793"/>
  </joint>
  <link name="wrist_3_link">
    <visual><origin xyz="0 0.04115 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.0375" length="0.0823"/></geometry></visual>
    <collision><origin xyz="0 0.04115 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.0375" length="0.0823"/></geometry></collision>
    <inertial><mass value="0.1879"/><inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0001" iyz="0" izz="0.0001"/></inertial>
  </link>
  <!-- tool0: the flange, Z out of the tool plate (ROS-Industrial convention). -->
  <joint name="flange_joint" type="fixed">
    <parent link="wrist_3_link"/><child link="tool0"/>
    <origin xyz="0 0.0823 0" rpy="-1.5707963267948966 0 0"/>
  </joint>
  <link name="tool0"/>
  <!-- Eye-in-hand RGB-D camera beside the flange. camera_link is the optical frame
       (OpenCV: x right, y down, z forward), looking along the tool axis. -->
  <joint name="camera_joint" type="fixed">
    <parent link="tool0"/><child link="camera_link"/>
    <origin xyz="0 -0.075 0.02" rpy="0 0 0"/>
  </joint>
  <link name="camera_link">
    <visual><origin xyz="0 0 -0.0125" rpy="0 0 0"/><geometry><box size="0.09 0.025 0.025"/></geometry></visual>
    <collision><origin xyz="0 0 -0.0125" rpy="0 0 0"/><geometry><box size="0.09 0.025 0.025"/></geometry></collision>
    <inertial><mass value="0.072"/><inertia ixx="0.00001" ixy="0" ixz="0" iyy="0.00005" iyz="0" izz="0.00005"/></inertial>
  </link>
  <!-- A simple two-finger gripper, fingers held open; tcp is the point between the fingertips
       where an apple's centre sits when grasped. -->
  <joint name="gripper_joint" type="fixed">
    <parent link="tool0"/><child link="gripper_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="gripper_link">
    <visual><origin xyz="0 0 0.025" rpy="0 0 0"/><geometry><cylinder radius="0.04" length="0.05"/></geometry></visual>
    <collision><origin xyz="0 0 0.025" rpy="0 0 0"/><geometry><cylinder radius="0.04" length="0.05"/></geometry></collision>
    <inertial><mass value="0.5"/><inertia ixx="0.0003" ixy="0" ixz="0" iyy="0.0003" iyz="0" izz="0.0004"/></inertial>
  </link>
  <joint name="left_finger_joint" type="fixed">
    <parent link="gripper_link"/><child link="left_finger"/>
    <origin xyz="0.055 0 0.1" rpy="0 0 0"/>
  </joint>
  <link name="left_finger">
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><box size="0.01 0.02 0.1"/></geometry></visual>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><box size="0.01 0.02 0.1"/></geometry></collision>
    <inertial><mass value="0.05"/><inertia ixx="0.00004" ixy="0" ixz="0" iyy="0.00004" iyz="0" izz="0.000002"/></inertial>
  </link>
  <joint name="right_finger_joint" type="fixed">
    <parent link="gripper_link"/><child link="right_finger"/>
    <origin xyz="-0.055 0 0.1" rpy="0 0 0"/>
  </joint>
  <link name="right_finger">
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><box size="0.01 0.02 0.1"/></geometry></visual>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><box size="0.01 0.02 0.1"/></geometry></collision>
    <inertial><mass value="0.05"/><inertia ixx="0.00004" ixy="0" ixz="0" iyy="0.00004" iyz="0" izz="0.000002"/></inertial>
  </link>
  <joint name="tcp_joint" type="fixed">
    <parent link="gripper_link"/><child link="tcp"/>
    <origin xyz="0 0 0.12" rpy="0 0 0"/>
  </joint>
  <link name="tcp"/>
</robot>
