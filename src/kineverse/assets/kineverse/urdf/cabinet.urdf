<?xml version="1.0"?>
<!-- A small cabinet (0.45 x 0.5 x 0.7 m, front towards +x): a drawer on top, a door
     below hinged at its right edge. Made for Kineverse's demos (MIT). -->
<robot name="cabinet">
  <link name="body">
    <visual>
      <origin xyz="0 0 0.35"/>
      <geometry><box size="0.45 0.5 0.7"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0.35"/>
      <geometry><box size="0.45 0.5 0.7"/></geometry>
    </collision>
  </link>
  <link name="drawer">
    <visual>
      <origin xyz="0.01 0 0"/>
      <geometry><box size="0.02 0.46 0.18"/></geometry>
    </visual>
    <visual>
      <origin xyz="-0.2 0 -0.01"/>
      <geometry><box size="0.38 0.44 0.14"/></geometry>
    </visual>
    <collision>
      <origin xyz="0.01 0 0"/>
      <geometry><box size="0.02 0.46 0.18"/></geometry>
    </collision>
    <collision>
      <origin xyz="-0.2 0 -0.01"/>
      <geometry><box size="0.38 0.44 0.14"/></geometry>
    </collision>
  </link>
  <link name="door">
    <visual>
      <origin xyz="0.01 0.24 0"/>
      <geometry><box size="0.02 0.48 0.4"/></geometry>
    </visual>
    <collision>
      <origin xyz="0.01 0.24 0"/>
      <geometry><box size="0.02 0.48 0.4"/></geometry>
    </collision>
  </link>
  <joint name="drawer_joint" type="prismatic">
    <origin xyz="0.225 0 0.58"/>
    <parent link="body"/>
    <child link="drawer"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0.36" velocity="1.0" effort="100"/>
  </joint>
  <joint name="door_joint" type="revolute">
    <origin xyz="0.225 -0.245 0.26"/>
    <parent link="body"/>
    <child link="door"/>
    <axis xyz="0 0 -1"/>
    <limit lower="0" upper="1.5708" velocity="1.0" effort="100"/>
  </joint>
</robot>
