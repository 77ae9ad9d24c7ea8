<?xml version="1.0"?>
<robot name="r">
  <link name="base"/>
  <link name="pad"><collision><origin xyz="0 0 0.1" rpy="0 0 0"/><geometry><box size="0.01 0.02 0.03"/></geometry></collision><inertial><mass value="0.1"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial></link>
  <joint name="finger_joint" type="revolute"><parent link="base"/><child link="pad"/><axis xyz="1 0 0"/><limit lower="0" upper="0.8" effort="1" velocity="1"/></joint>
</robot>
