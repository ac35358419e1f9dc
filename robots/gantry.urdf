<?xml version="1.0"?>
<!-- A 3-axis Cartesian gantry over the row carrying the same finger as finger.urdf, pointing
     straight down. The root (`base_link`) sits at the world origin; the bridge runs at 2.6 m.
     Only the links fixed to the tip (z column, finger link, tip) enter the physics world; the
     beams and carriages are above the canopy. The push controller solves the three prismatic
     joints for every tool-centre-point target and flags targets outside their limits. -->
<robot name="gantry">
  <link name="base_link">
    <collision><origin xyz="0 0 2.75" rpy="0 0 0"/><geometry><box size="3.2 0.1 0.1"/></geometry></collision>
  </link>
  <link name="x_carriage">
    <collision><origin xyz="0 0 0.1" rpy="0 0 0"/><geometry><box size="0.15 3.2 0.06"/></geometry></collision>
  </link>
  <link name="y_carriage">
    <collision><origin xyz="0 0 0.05" rpy="0 0 0"/><geometry><box size="0.12 0.12 0.06"/></geometry></collision>
  </link>
  <link name="z_column">
    <collision><origin xyz="0 0 0.15" rpy="0 0 0"/><geometry><box size="0.03 0.03 0.3"/></geometry></collision>
  </link>
  <link name="finger_link">
    <collision><origin xyz="0 0 0.03" rpy="0 0 0"/><geometry><cylinder radius="0.006" length="0.06"/></geometry></collision>
  </link>
  <link name="tip">
    <collision><origin xyz="0 0 0.018" rpy="0 0 0"/><geometry><capsule radius="0.008" length="0.02"/></geometry></collision>
  </link>
  <joint name="x" type="prismatic">
    <parent link="base_link"/><child link="x_carriage"/>
    <origin xyz="0 0 2.6" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-1.5" upper="1.5" effort="100" velocity="1"/>
  </joint>
  <joint name="y" type="prismatic">
    <parent link="x_carriage"/><child link="y_carriage"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="100" velocity="1"/>
  </joint>
  <joint name="z" type="prismatic">
    <parent link="y_carriage"/><child link="z_column"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.55" upper="0" effort="100" velocity="1"/>
  </joint>
  <joint name="column_to_finger" type="fixed">
    <parent link="z_column"/><child link="finger_link"/>
    <origin xyz="0 0 0" rpy="3.141592653589793 0 0"/>
  </joint>
  <joint name="finger_to_tip" type="fixed">
    <parent link="finger_link"/><child link="tip"/>
    <origin xyz="0 0 0.06" rpy="0 0 0"/>
  </joint>
</robot>
