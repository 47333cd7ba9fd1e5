<?xml version="1.0"?>
<!--
  Planar three-link biped of Grizzle, Abba and Plestan (2001), as used in Section V-B of
  "Continuous Feedback Control Using Needle Variations for Nonlinear and Hybrid Systems".

  Kinematic tree (all motion in the world x-z plane, rotations about +y):
    world -> hip_x (prismatic, x) -> hip_z (prismatic, z; 15 kg hip point mass on link "hip")
          -> leg1 (revolute y), leg2 (revolute y), torso (revolute y), all three from the hip.
  With the hip on two prismatic joints the three revolute angles are absolute (from the
  vertical). A positive angle q rotates +z towards +x: a leg at angle q has its toe at
  hip + (-sin q, 0, -cos q) [m]; the torso mass sits at hip + 0.5 (sin q, 0, cos q) [m].

  Legs: 1 m, 5 kg at 0.5 m from the hip, 1.25 kg m^2 about their COM (the paper's source
  model adds this rotational inertia to the point-mass model). Torso: 10 kg at 0.5 m above
  the hip, 2.5 kg m^2 about its COM. Toe frames "toe1", "toe2" at (0, 0, -1) in the legs.
  Two motors, each between the torso and one leg (30 N m): the actuation matrix is built in
  nvc_pin/systems/biped/model.py, the effort limits here describe the motors.
-->
<robot name="biped3link">
  <link name="world"/>
  <link name="hip_x_link">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <link name="hip">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="15"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0"/>
      <geometry><sphere radius="0.08"/></geometry>
      <material name="hip_grey"><color rgba="0.35 0.35 0.4 1"/></material>
    </visual>
  </link>
  <link name="leg1">
    <inertial>
      <origin xyz="0 0 -0.5"/>
      <mass value="5"/>
      <inertia ixx="1.25" ixy="0" ixz="0" iyy="1.25" iyz="0" izz="0.01"/>
    </inertial>
    <visual>
      <origin xyz="0 0.05 -0.5"/>
      <geometry><cylinder radius="0.025" length="1.0"/></geometry>
      <material name="leg1_blue"><color rgba="0.15 0.35 0.8 1"/></material>
    </visual>
    <visual>
      <origin xyz="0 0.05 -1.0"/>
      <geometry><sphere radius="0.035"/></geometry>
      <material name="leg1_blue"><color rgba="0.15 0.35 0.8 1"/></material>
    </visual>
  </link>
  <link name="leg2">
    <inertial>
      <origin xyz="0 0 -0.5"/>
      <mass value="5"/>
      <inertia ixx="1.25" ixy="0" ixz="0" iyy="1.25" iyz="0" izz="0.01"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.05 -0.5"/>
      <geometry><cylinder radius="0.025" length="1.0"/></geometry>
      <material name="leg2_red"><color rgba="0.85 0.25 0.2 1"/></material>
    </visual>
    <visual>
      <origin xyz="0 -0.05 -1.0"/>
      <geometry><sphere radius="0.035"/></geometry>
      <material name="leg2_red"><color rgba="0.85 0.25 0.2 1"/></material>
    </visual>
  </link>
  <link name="torso">
    <inertial>
      <origin xyz="0 0 0.5"/>
      <mass value="10"/>
      <inertia ixx="2.5" ixy="0" ixz="0" iyy="2.5" iyz="0" izz="0.01"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.25"/>
      <geometry><cylinder radius="0.03" length="0.5"/></geometry>
      <material name="torso_grey"><color rgba="0.6 0.6 0.6 1"/></material>
    </visual>
    <visual>
      <origin xyz="0 0 0.5"/>
      <geometry><sphere radius="0.1"/></geometry>
      <material name="torso_grey"><color rgba="0.6 0.6 0.6 1"/></material>
    </visual>
  </link>
  <link name="toe1"/>
  <link name="toe2"/>

  <joint name="hip_x" type="prismatic">
    <parent link="world"/>
    <child link="hip_x_link"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1000" upper="1000" effort="0" velocity="100"/>
  </joint>
  <joint name="hip_z" type="prismatic">
    <parent link="hip_x_link"/>
    <child link="hip"/>
    <axis xyz="0 0 1"/>
    <limit lower="-10" upper="10" effort="0" velocity="100"/>
  </joint>
  <joint name="leg1" type="revolute">
    <parent link="hip"/>
    <child link="leg1"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.3" upper="6.3" effort="30" velocity="100"/>
  </joint>
  <joint name="leg2" type="revolute">
    <parent link="hip"/>
    <child link="leg2"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.3" upper="6.3" effort="30" velocity="100"/>
  </joint>
  <joint name="torso" type="revolute">
    <parent link="hip"/>
    <child link="torso"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.3" upper="6.3" effort="0" velocity="100"/>
  </joint>
  <joint name="toe1_fixed" type="fixed">
    <parent link="leg1"/>
    <child link="toe1"/>
    <origin xyz="0 0 -1"/>
  </joint>
  <joint name="toe2_fixed" type="fixed">
    <parent link="leg2"/>
    <child link="toe2"/>
    <origin xyz="0 0 -1"/>
  </joint>
</robot>
