<?xml version="1.0"?>
<!-- Quadrotor in + configuration built from FireFly components (REFERENCES.md): the quadrotor_x body
     with rotors at 0, 90, 180, 270 deg (rotor 1 front), spins ccw, cw, ccw, cw. Constants given with
     flatrate:rotor elements (docs/urdf.md), the alternative for URDFs without RotorS plugin blocks. -->
<robot name="quadrotor_plus" xmlns:flatrate="https://github.com/flatrate/flatrate/urdf">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.025" ixy="0" ixz="0" iyy="0.025" iyz="0" izz="0.045"/>
    </inertial>
  </link>
  <joint name="rotor_0_joint" type="continuous">
    <origin xyz="0.215 0 0.037" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <parent link="base_link"/>
    <child link="rotor_0"/>
  </joint>
  <link name="rotor_0">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.005"/>
      <inertia ixx="9.75e-08" ixy="0" ixz="0" iyy="4.170416667e-06" iyz="0" izz="4.260416667e-06"/>
    </inertial>
  </link>
  <joint name="rotor_1_joint" type="continuous">
    <origin xyz="0 0.215 0.037" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <parent link="base_link"/>
    <child link="rotor_1"/>
  </joint>
  <link name="rotor_1">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.005"/>
      <inertia ixx="9.75e-08" ixy="0" ixz="0" iyy="4.170416667e-06" iyz="0" izz="4.260416667e-06"/>
    </inertial>
  </link>
  <joint name="rotor_2_joint" type="continuous">
    <origin xyz="-0.215 0 0.037" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <parent link="base_link"/>
    <child link="rotor_2"/>
  </joint>
  <link name="rotor_2">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.005"/>
      <inertia ixx="9.75e-08" ixy="0" ixz="0" iyy="4.170416667e-06" iyz="0" izz="4.260416667e-06"/>
    </inertial>
  </link>
  <joint name="rotor_3_joint" type="continuous">
    <origin xyz="0 -0.215 0.037" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <parent link="base_link"/>
    <child link="rotor_3"/>
  </joint>
  <link name="rotor_3">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.005"/>
      <inertia ixx="9.75e-08" ixy="0" ixz="0" iyy="4.170416667e-06" iyz="0" izz="4.260416667e-06"/>
    </inertial>
  </link>
  <flatrate:rotor joint="rotor_0_joint" index="0" spin="ccw" k_n="8.54858e-06" k_m="0.016" n_min="0" n_max="838.0" tau_up="0.0125" tau_down="0.025"/>
  <flatrate:rotor joint="rotor_1_joint" index="1" spin="cw" k_n="8.54858e-06" k_m="0.016" n_min="0" n_max="838.0" tau_up="0.0125" tau_down="0.025"/>
  <flatrate:rotor joint="rotor_2_joint" index="2" spin="ccw" k_n="8.54858e-06" k_m="0.016" n_min="0" n_max="838.0" tau_up="0.0125" tau_down="0.025"/>
  <flatrate:rotor joint="rotor_3_joint" index="3" spin="cw" k_n="8.54858e-06" k_m="0.016" n_min="0" n_max="838.0" tau_up="0.0125" tau_down="0.025"/>
</robot>
