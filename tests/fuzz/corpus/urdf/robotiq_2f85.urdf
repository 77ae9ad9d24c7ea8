<?xml version="1.0"?>
<!-- Robotiq 2F-85, authored for AffordBench from published numbers (docs/design.md section 3;
     README.md in this folder gives the source of every number). The root link frame IS the AffordBench gripper frame G: origin at the mounting
     face, +z = approach, +-x = closing (left finger at -x, right finger at +x). The ros-industrial
     model closes along y; we rotate its two base-attached joint pairs by Rz(-90 deg) and keep all
     child-frame numbers unchanged (in every finger link frame +y points outward, z along the
     approach, x is the pivot axis). Collision geometry is boxes only. -->
<robot name="robotiq_2f85">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <mass value="0.6632"/>
      <inertia ixx="0.000509835" ixy="0" ixz="0" iyy="0.000598262" iyz="0" izz="0.000710177"/>
    </inertial>
    <!-- body envelope 85 (x) x 75 (y) x 60 (z) mm, then the palm up to z = 0.090 -->
    <collision>
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <geometry><box size="0.085 0.075 0.06"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0.075" rpy="0 0 0"/>
      <geometry><box size="0.03 0.02 0.03"/></geometry>
    </collision>
  </link>
  <link name="left_outer_knuckle">
    <inertial>
      <origin xyz="0 0.0158 -0.002" rpy="0 0 0"/>
      <mass value="0.0138"/>
      <inertia ixx="3.04175e-06" ixy="0" ixz="0" iyy="1.27075e-06" iyz="0" izz="3.0958e-06"/>
    </inertial>
    <collision>
      <origin xyz="0 0.0158 -0.002" rpy="0 0 0"/>
      <geometry><box size="0.024 0.04 0.012"/></geometry>
    </collision>
  </link>
  <link name="left_outer_finger">
    <inertial>
      <origin xyz="0 0.003 0.0235" rpy="0 0 0"/>
      <mass value="0.0426"/>
      <inertia ixx="1.35077e-05" ixy="0" ixz="0" iyy="1.49455e-05" iyz="0" izz="3.73815e-06"/>
    </inertial>
    <collision>
      <origin xyz="0 0.003 0.0235" rpy="0 0 0"/>
      <geometry><box size="0.027 0.012 0.055"/></geometry>
    </collision>
  </link>
  <link name="left_inner_knuckle">
    <inertial>
      <origin xyz="0 0.0188 0.0215" rpy="0 0 0"/>
      <mass value="0.0297"/>
      <inertia ixx="1.34294e-05" ixy="0" ixz="0" iyy="1.12514e-05" iyz="0" izz="9.70695e-06"/>
    </inertial>
    <collision>
      <origin xyz="0 0.0188 0.0215" rpy="-0.7185 0 0"/>
      <geometry><box size="0.03 0.008 0.05"/></geometry>
    </collision>
  </link>
  <link name="left_inner_finger">
    <inertial>
      <origin xyz="0 -0.0128 0.0295" rpy="0 0 0"/>
      <mass value="0.0427"/>
      <inertia ixx="1.24577e-05" ixy="0" ixz="0" iyy="1.00558e-05" iyz="0" izz="4.00312e-06"/>
    </inertial>
    <collision>
      <origin xyz="0 -0.0128 0.0295" rpy="0 0 0"/>
      <geometry><box size="0.022 0.012 0.043"/></geometry>
    </collision>
  </link>
  <!-- pad: 22 (width) x 6.35 (thickness, along the closing axis) x 37.5 (along the approach) mm; its mass is part of the inner finger -->
  <link name="left_inner_finger_pad">
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.022 0.00635 0.0375"/></geometry>
    </collision>
  </link>
  <link name="right_outer_knuckle">
    <inertial>
      <origin xyz="0 0.0158 -0.002" rpy="0 0 0"/>
      <mass value="0.0138"/>
      <inertia ixx="3.04175e-06" ixy="0" ixz="0" iyy="1.27075e-06" iyz="0" izz="3.0958e-06"/>
    </inertial>
    <collision>
      <origin xyz="0 0.0158 -0.002" rpy="0 0 0"/>
      <geometry><box size="0.024 0.04 0.012"/></geometry>
    </collision>
  </link>
  <link name="right_outer_finger">
    <inertial>
      <origin xyz="0 0.003 0.0235" rpy="0 0 0"/>
      <mass value="0.0426"/>
      <inertia ixx="1.35077e-05" ixy="0" ixz="0" iyy="1.49455e-05" iyz="0" izz="3.73815e-06"/>
    </inertial>
    <collision>
      <origin xyz="0 0.003 0.0235" rpy="0 0 0"/>
      <geometry><box size="0.027 0.012 0.055"/></geometry>
    </collision>
  </link>
  <link name="right_inner_knuckle">
    <inertial>
      <origin xyz="0 0.0188 0.0215" rpy="0 0 0"/>
      <mass value="0.0297"/>
      <inertia ixx="1.34294e-05" ixy="0" ixz="0" iyy="1.12514e-05" iyz="0" izz="9.70695e-06"/>
    </inertial>
    <collision>
      <origin xyz="0 0.0188 0.0215" rpy="-0.7185 0 0"/>
      <geometry><box size="0.03 0.008 0.05"/></geometry>
    </collision>
  </link>
  <link name="right_inner_finger">
    <inertial>
      <origin xyz="0 -0.0128 0.0295" rpy="0 0 0"/>
      <mass value="0.0427"/>
      <inertia ixx="1.24577e-05" ixy="0" ixz="0" iyy="1.00558e-05" iyz="0" izz="4.00312e-06"/>
    </inertial>
    <collision>
      <origin xyz="0 -0.0128 0.0295" rpy="0 0 0"/>
      <geometry><box size="0.022 0.012 0.043"/></geometry>
    </collision>
  </link>
  <!-- pad: 22 (width) x 6.35 (thickness, along the closing axis) x 37.5 (along the approach) mm; its mass is part of the inner finger -->
  <link name="right_inner_finger_pad">
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.022 0.00635 0.0375"/></geometry>
    </collision>
  </link>
  <joint name="finger_joint" type="revolute">
    <parent link="base_link"/>
    <child link="left_outer_knuckle"/>
    <origin xyz="-0.0306011 0 0.054904" rpy="0 0 1.5707963"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0.8" effort="1000" velocity="2.0"/>
  </joint>
  <joint name="left_outer_finger_joint" type="fixed">
    <parent link="left_outer_knuckle"/>
    <child link="left_outer_finger"/>
    <origin xyz="0 0.0315 -0.0041" rpy="0 0 0"/>
  </joint>
  <joint name="left_inner_knuckle_joint" type="revolute">
    <parent link="base_link"/>
    <child link="left_inner_knuckle"/>
    <origin xyz="-0.0127 0 0.06142" rpy="0 0 1.5707963"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0.8757" effort="1000" velocity="2.0"/>
    <mimic joint="finger_joint" multiplier="1" offset="0"/>
  </joint>
  <joint name="left_inner_finger_joint" type="revolute">
    <parent link="left_outer_finger"/>
    <child link="left_inner_finger"/>
    <origin xyz="0 0.0061 0.0471" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.8757" upper="0" effort="1000" velocity="2.0"/>
    <mimic joint="finger_joint" multiplier="-1" offset="0"/>
  </joint>
  <joint name="left_inner_finger_pad_joint" type="fixed">
    <parent link="left_inner_finger"/>
    <child link="left_inner_finger_pad"/>
    <origin xyz="0 -0.0220203 0.03242" rpy="0 0 0"/>
  </joint>
  <joint name="right_outer_knuckle_joint" type="revolute">
    <parent link="base_link"/>
    <child link="right_outer_knuckle"/>
    <origin xyz="0.0306011 0 0.054904" rpy="0 0 -1.5707963"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0.81" effort="1000" velocity="2.0"/>
    <mimic joint="finger_joint" multiplier="1" offset="0"/>
  </joint>
  <joint name="right_outer_finger_joint" type="fixed">
    <parent link="right_outer_knuckle"/>
    <child link="right_outer_finger"/>
    <origin xyz="0 0.0315 -0.0041" rpy="0 0 0"/>
  </joint>
  <joint name="right_inner_knuckle_joint" type="revolute">
    <parent link="base_link"/>
    <child link="right_inner_knuckle"/>
    <origin xyz="0.0127 0 0.06142" rpy="0 0 -1.5707963"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0.8757" effort="1000" velocity="2.0"/>
    <mimic joint="finger_joint" multiplier="1" offset="0"/>
  </joint>
  <joint name="right_inner_finger_joint" type="revolute">
    <parent link="right_outer_finger"/>
    <child link="right_inner_finger"/>
    <origin xyz="0 0.0061 0.0471" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.8757" upper="0" effort="1000" velocity="2.0"/>
    <mimic joint="finger_joint" multiplier="-1" offset="0"/>
  </joint>
  <joint name="right_inner_finger_pad_joint" type="fixed">
    <parent link="right_inner_finger"/>
    <child link="right_inner_finger_pad"/>
    <origin xyz="0 -0.0220203 0.03242" rpy="0 0 0"/>
  </joint>
</robot>
