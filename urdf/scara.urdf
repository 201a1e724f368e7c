<?xml version="1.0"?>
<!--
  4-DOF SCARA robot of the paper "Tracking and force control of a Scara robot under a
  constraint using sliding mode control", Table I:
    m1 = 0.38 kg, m2 = 0.34 kg, m3 = 0.25 kg, l1 = l2 = 0.297 m,
    I1 = 0.243e-3, I2 = 0.068e-3, I3 = 0.015e-3 kg m^2 (about each COM's z axis).
  g = 9.80665 m/s^2 is not a URDF quantity: scara_pin.RobotModel sets it.
  k = 500 N/m and d0 = 0.5 m belong to the environment (scara_pin.UnilateralSpring).

  Modelling choices (see README, "Modelling choices"):
  * q1, q2, q3 revolute about +z, d1 prismatic along -z (downwards); all axes parallel.
  * Link COMs at mid-length (l/2 along the link's x axis).
  * Table I's link 3 is the tool shaft, which both turns (q3) and slides (d1) on the axis
    at the end of link 2.  It is split over two bodies: `link3_rot` (behind q3, massless)
    and `link3` (behind d1, mass m3, Izz = I3, COM on the tool axis).  Hence the mass that
    moves with d1 is exactly m3 and the inertia about the tool axis exactly I3, and M(q)
    is block diagonal (the prismatic axis is decoupled, as the paper assumes).
  * x/y inertias are not in Table I and do not enter the planar dynamics; they are chosen
    physically valid: Ixx = Iyy = Izz for every link (positive definite, triangle
    inequality with room to spare, so that an override may double Izz alone).
  * Visual geometry is primitive (boxes, cylinders) so that no mesh files are needed.
  The tool tip (origin of `link3`) is 0.05 m below link 2's plane at d1 = 0; the contact
  surface of the paper lies d0 = 0.5 m below it.
-->
<robot name="scara">
  <material name="grey"><color rgba="0.55 0.57 0.60 1"/></material>
  <material name="blue"><color rgba="0.20 0.40 0.80 1"/></material>
  <material name="orange"><color rgba="0.95 0.55 0.15 1"/></material>
  <material name="dark"><color rgba="0.15 0.15 0.18 1"/></material>

  <link name="base_link">
    <visual>
      <origin xyz="0 0 0.35" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.70"/></geometry>
      <material name="grey"/>
    </visual>
  </link>

  <joint name="q1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0.70" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159265358979" upper="3.14159265358979" effort="20" velocity="10"/>
  </joint>

  <link name="link1">
    <inertial>
      <origin xyz="0.1485 0 0" rpy="0 0 0"/>
      <mass value="0.38"/>
      <inertia ixx="0.243e-3" ixy="0" ixz="0" iyy="0.243e-3" iyz="0" izz="0.243e-3"/>
    </inertial>
    <visual>
      <origin xyz="0.1485 0 0.02" rpy="0 0 0"/>
      <geometry><box size="0.357 0.06 0.04"/></geometry>
      <material name="blue"/>
    </visual>
  </link>

  <joint name="q2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.297 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159265358979" upper="3.14159265358979" effort="20" velocity="10"/>
  </joint>

  <link name="link2">
    <inertial>
      <origin xyz="0.1485 0 0" rpy="0 0 0"/>
      <mass value="0.34"/>
      <inertia ixx="0.068e-3" ixy="0" ixz="0" iyy="0.068e-3" iyz="0" izz="0.068e-3"/>
    </inertial>
    <visual>
      <origin xyz="0.1485 0 -0.02" rpy="0 0 0"/>
      <geometry><box size="0.357 0.05 0.04"/></geometry>
      <material name="orange"/>
    </visual>
  </link>

  <joint name="q3" type="revolute">
    <parent link="link2"/>
    <child link="link3_rot"/>
    <origin xyz="0.297 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159265358979" upper="3.14159265358979" effort="10" velocity="20"/>
  </joint>

  <!-- massless: the whole of link 3 moves with d1 (see the header) -->
  <link name="link3_rot">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.06" rpy="0 0 0"/>
      <geometry><cylinder radius="0.03" length="0.04"/></geometry>
      <material name="dark"/>
    </visual>
  </link>

  <joint name="d1" type="prismatic">
    <parent link="link3_rot"/>
    <child link="link3"/>
    <origin xyz="0 0 -0.05" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-0.05" upper="0.60" effort="50" velocity="2"/>
  </joint>

  <link name="link3">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.25"/>
      <inertia ixx="0.015e-3" ixy="0" ixz="0" iyy="0.015e-3" iyz="0" izz="0.015e-3"/>
    </inertial>
    <visual>
      <!-- the shaft reaches from the tip up through link 2's bearing -->
      <origin xyz="0 0 0.30" rpy="0 0 0"/>
      <geometry><cylinder radius="0.012" length="0.60"/></geometry>
      <material name="grey"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.01" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.02"/></geometry>
      <material name="dark"/>
    </visual>
  </link>
</robot>
