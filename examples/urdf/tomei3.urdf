<?xml version="1.0"?>
<!-- Tomei 1991, Section VI: the three-joint anthropomorphic arm of eq. (36) and Table I
     (0 kg column) as physical links. q1 base yaw about z, q2 shoulder elevation from the
     horizontal, q3 elbow; links 0.5 m long. Each link's principal axes: x along the link,
     y the joint axis, z normal to both. With g = 9.8016 m/s^2 (the value Table I implies,
     b slope / l = 4.9008 / 0.5) and the rotor inertias of examples/tomei3_urdf.toml:
       a1 = Izz1 + Ixx2 + Ixx3 + J1            = 1 + 0.2 + 0.1 + 22.08       = 23.380
       a2 = Izz2 - Ixx2 + m2 r2^2 + m3 l2^2    = 1.681302 + 2.124998 + 5.4   = 9.2063
       a3 = Izz3 - Ixx3 + m3 r3^2              = 1.1015 + 1.35               = 2.4515
       a4 = 2 m3 l2 r3 = 2 a7                  = 2 * 21.6 * 0.5 * 0.25       = 5.4000
       a5 = Iyy2 + m2 r2^2 + m3 l2^2 + a6 + J2 = 1.9 + 2.124998 + 5.4 + 2.6274 + 70.346602 = 82.399
       a6 = Iyy3 + m3 r3^2                     = 1.2774 + 1.35               = 2.6274
       a8 = a6 + J3                            = 2.6274 + 23.1516            = 25.779
       b1 = g (m2 r2 + m3 l2) = 9.8016 * 19.299992 = 189.1708   b2 = g m3 r3 = 9.8016 * 5.4 = 52.9286
     (m2 = 33.999967 kg, chosen so that b1 rounds to Table I, m2 r2 = 8.499992 kg m, r2 = 0.25 m, m3 = 21.6 kg, r3 = 0.25 m, l2 = 0.5 m). -->
<robot name="tomei3">
  <link name="base"/>
  <joint name="q1_base_yaw" type="revolute">
    <parent link="base"/>
    <child link="column"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159" upper="3.14159" effort="4000" velocity="5"/>
  </joint>
  <link name="column">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="10.0"/>
      <inertia ixx="1.0" ixy="0" ixz="0" iyy="1.0" iyz="0" izz="1.0"/>
    </inertial>
  </link>
  <joint name="q2_shoulder" type="revolute">
    <parent link="column"/>
    <child link="upper_arm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="4000" velocity="5"/>
  </joint>
  <link name="upper_arm">
    <inertial>
      <origin xyz="0.25 0 0" rpy="0 0 0"/>
      <mass value="33.999967"/>
      <inertia ixx="0.2" ixy="0" ixz="0" iyy="1.9" iyz="0" izz="1.881302"/>
    </inertial>
  </link>
  <joint name="q3_elbow" type="revolute">
    <parent link="upper_arm"/>
    <child link="forearm"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="4000" velocity="5"/>
  </joint>
  <link name="forearm">
    <inertial>
      <origin xyz="0.25 0 0" rpy="0 0 0"/>
      <mass value="21.6"/>
      <inertia ixx="0.1" ixy="0" ixz="0" iyy="1.2774" iyz="0" izz="1.2015"/>
    </inertial>
  </link>
  <joint name="tool_mount" type="fixed">
    <parent link="forearm"/>
    <child link="tool"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tool"/>
</robot>
