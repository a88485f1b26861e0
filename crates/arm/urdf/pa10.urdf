<?xml version="1.0"?>
<!--
  A Mitsubishi PA-10-class 7-DoF arm (PA-10-7C) with a simple two-finger hand, written for
  barkeep from the arm's published dimensions (no mesh or file of any other project is used).

  Dimensions (metres): base to the shoulder axis S2 0.317, shoulder to elbow E1 0.450, elbow to
  wrist W1 0.480, wrist to the tool flange 0.070, as published by Mitsubishi Heavy Industries for
  the PA10-7C and used in the PA-10 models of the literature (e.g. Kennedy and Desai, IEEE/ASME
  Trans. Mechatronics 10(3), 2005). Joint ranges and rated speeds are the published ones:
  S1 ±177°, S2 ±94°, S3 ±174°, E1 ±137°, E2 ±255°, W1 ±165°, W2 ±255°; S1 and S2 at 1 rad/s,
  S3 and E1 at 2 rad/s, E2, W1 and W2 at 2π rad/s. The PA-10's acceleration limits are not
  published: the ones below (each joint reaches its rated speed in 0.5 s) are barkeep's choice.

  Joint order and axes: S1 yaw (z), S2 pitch (y), S3 roll along the upper arm (z), E1 pitch (y),
  E2 roll along the forearm (z), W1 pitch (y), W2 roll of the flange (z). At zero the arm stands
  straight up and the flange's z axis points up.

  The hand: a palm and two fingers on the flange. Its tool frame `hand_tcp` lies 0.10 m beyond
  the flange on the flange's z axis (the approach direction), on the plane where the fingers
  meet a held object; the object's side touches that plane.
-->
<robot name="pa10_7c" version="1.2">
  <link name="base_link">
    <visual>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><cylinder radius="0.10" length="0.20"/></geometry>
    </visual>
  </link>
  <link name="s1_link">
    <visual>
      <origin xyz="0 0 0.26" rpy="0 0 0"/>
      <geometry><cylinder radius="0.08" length="0.12"/></geometry>
    </visual>
  </link>
  <link name="s2_link">
    <visual>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.20"/></geometry>
    </visual>
  </link>
  <link name="s3_link">
    <visual>
      <origin xyz="0 0 0.125" rpy="0 0 0"/>
      <geometry><cylinder radius="0.065" length="0.25"/></geometry>
    </visual>
  </link>
  <link name="e1_link">
    <visual>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.20"/></geometry>
    </visual>
  </link>
  <link name="e2_link">
    <visual>
      <origin xyz="0 0 0.14" rpy="0 0 0"/>
      <geometry><cylinder radius="0.055" length="0.28"/></geometry>
    </visual>
  </link>
  <link name="w1_link">
    <visual>
      <origin xyz="0 0 0.035" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.07"/></geometry>
    </visual>
  </link>
  <link name="flange">
    <visual>
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <geometry><box size="0.10 0.06 0.06"/></geometry>
    </visual>
  </link>
  <link name="hand_tcp">
    <visual>
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <geometry><box size="0.09 0.02 0.04"/></geometry>
    </visual>
  </link>

  <joint name="S1" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="s1_link"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.08923" upper="3.08923" effort="232" velocity="1.0" acceleration="2.0"/>
  </joint>
  <joint name="S2" type="revolute">
    <origin xyz="0 0 0.317" rpy="0 0 0"/>
    <parent link="s1_link"/>
    <child link="s2_link"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.64061" upper="1.64061" effort="232" velocity="1.0" acceleration="2.0"/>
  </joint>
  <joint name="S3" type="revolute">
    <origin xyz="0 0 0.2" rpy="0 0 0"/>
    <parent link="s2_link"/>
    <child link="s3_link"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.03687" upper="3.03687" effort="100" velocity="2.0" acceleration="4.0"/>
  </joint>
  <joint name="E1" type="revolute">
    <origin xyz="0 0 0.25" rpy="0 0 0"/>
    <parent link="s3_link"/>
    <child link="e1_link"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.39110" upper="2.39110" effort="100" velocity="2.0" acceleration="4.0"/>
  </joint>
  <joint name="E2" type="revolute">
    <origin xyz="0 0 0.2" rpy="0 0 0"/>
    <parent link="e1_link"/>
    <child link="e2_link"/>
    <axis xyz="0 0 1"/>
    <limit lower="-4.45059" upper="4.45059" effort="15" velocity="6.28319" acceleration="12.56637"/>
  </joint>
  <joint name="W1" type="revolute">
    <origin xyz="0 0 0.28" rpy="0 0 0"/>
    <parent link="e2_link"/>
    <child link="w1_link"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.87979" upper="2.87979" effort="15" velocity="6.28319" acceleration="12.56637"/>
  </joint>
  <joint name="W2" type="revolute">
    <origin xyz="0 0 0.07" rpy="0 0 0"/>
    <parent link="w1_link"/>
    <child link="flange"/>
    <axis xyz="0 0 1"/>
    <limit lower="-4.45059" upper="4.45059" effort="15" velocity="6.28319" acceleration="12.56637"/>
  </joint>
  <joint name="hand" type="fixed">
    <origin xyz="0 0 0.10" rpy="0 0 0"/>
    <parent link="flange"/>
    <child link="hand_tcp"/>
  </joint>
</robot>
