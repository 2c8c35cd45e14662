<?xml version="1.0"?>
<!-- Hexacopter with tilted rotors: the FireFly body and rotors (REFERENCES.md), each rotor tilted by
     20 deg about its arm, alternating +20 (ccw rotors) and -20 deg (cw rotors), so that the thrust
     axes are not parallel (6-D force/moment authority). Joint origin rpy = (tilt, 0, arm angle), rotor
     axis 0 0 1 in the joint frame. Constants given with flatrate:rotor elements (docs/urdf.md). -->
<robot name="hexacopter_tilted" xmlns:flatrate="https://github.com/flatrate/flatrate/urdf">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.0347563" ixy="0" ixz="0" iyy="0.0458929" iyz="0" izz="0.0977"/>
    </inertial>
  </link>
  <joint name="rotor_0_joint" type="continuous">
    <origin xyz="0.186195461813654 0.1075 0.037" rpy="0.349065850398866 0 0.523598775598299"/>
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
    <origin xyz="0 0.215 0.037" rpy="-0.349065850398866 0 1.570796326794897"/>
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
    <origin xyz="-0.186195461813654 0.1075 0.037" rpy="0.349065850398866 0 2.617993877991494"/>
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
    <origin xyz="-0.186195461813654 -0.1075 0.037" rpy="-0.349065850398866 0 3.665191429188092"/>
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
  <joint name="rotor_4_joint" type="continuous">
    <origin xyz="0 -0.215 0.037" rpy="0.349065850398866 0 4.71238898038469"/>
    <axis xyz="0 0 1"/>
    <parent link="base_link"/>
    <child link="rotor_4"/>
  </joint>
  <link name="rotor_4">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.005"/>
      <inertia ixx="9.75e-08" ixy="0" ixz="0" iyy="4.170416667e-06" iyz="0" izz="4.260416667e-06"/>
    </inertial>
  </link>
  <joint name="rotor_5_joint" type="continuous">
    <origin xyz="0.186195461813654 -0.1075 0.037" rpy="-0.349065850398866 0 5.759586531581287"/>
    <axis xyz="0 0 1"/>
    <parent link="base_link"/>
    <child link="rotor_5"/>
  </joint>
  <link name="rotor_5">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.005"/>
      <inertia ixx="9.75e-08" ixy="0" ixz="0" iyy="4.170416667e-06" iyz="0" izz="4.260416667e-06"/>
    </inertial>
  </link>
  <flatrate:rotor joint="rotor_0_joint" index="0" spin="ccw" k_n="8.54858e-06" k_m="0.016" n_min="0" n_max="838.0" tau_up="0.025" tau_down="0.025"/>
  <flatrate:rotor joint="rotor_1_joint" index="1" spin="cw" k_n="8.54858e-06" k_m="0.016" n_min="0" n_max="838.0" tau_up="0.025" tau_down="0.025"/>
  <flatrate:rotor joint="rotor_2_joint" index="2" spin="ccw" k_n="8.54858e-06" k_m="0.016" n_min="0" n_max="838.0" tau_up="0.025" tau_down="0.025"/>
  <flatrate:rotor joint="rotor_3_joint" index="3" spin="cw" k_n="8.54858e-06" k_m="0.016" n_min="0" n_max="838.0" tau_up="0.025" tau_down="0.025"/>
  <flatrate:rotor joint="rotor_4_joint" index="4" spin="ccw" k_n="8.54858e-06" k_m="0.016" n_min="0" n_max="838.0" tau_up="0.025" tau_down="0.025"/>
  <flatrate:rotor joint="rotor_5_joint" index="5" spin="cw" k_n="8.54858e-06" k_m="0.016" n_min="0" n_max="838.0" tau_up="0.025" tau_down="0.025"/>
</robot>
