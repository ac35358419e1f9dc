<?xml version="1.0"?>
<!-- Pushing finger for `sgdor push`: a capsule tip (r 8 mm, 20 mm between its sphere centres)
     on a short 12 mm-diameter link, carried by a kinematic 6-DoF mount (`mount`, no geometry).
     The tip link's +z is the pointing axis: the push controller aligns it with the approach
     direction. Only the tip's first collision element defines the tool centre point. -->
<robot name="finger">
  <link name="mount"/>
  <link name="finger_link">
    <inertial><mass value="0.05"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-6"/></inertial>
    <visual><origin xyz="0 0 0.03" rpy="0 0 0"/><geometry><cylinder radius="0.006" length="0.06"/></geometry></visual>
    <collision><origin xyz="0 0 0.03" rpy="0 0 0"/><geometry><cylinder radius="0.006" length="0.06"/></geometry></collision>
  </link>
  <link name="tip">
    <inertial><mass value="0.01"/><inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-7"/></inertial>
    <visual><origin xyz="0 0 0.018" rpy="0 0 0"/><geometry><capsule radius="0.008" length="0.02"/></geometry></visual>
    <collision><origin xyz="0 0 0.018" rpy="0 0 0"/><geometry><capsule radius="0.008" length="0.02"/></geometry></collision>
  </link>
  <joint name="mount_to_finger" type="fixed">
    <parent link="mount"/><child link="finger_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <joint name="finger_to_tip" type="fixed">
    <parent link="finger_link"/><child link="tip"/>
    <origin xyz="0 0 0.06" rpy="0 0 0"/>
  </joint>
</robot>
