<?xml version="1.0"?>
<!--
  Level I: a QDrone-like 1 kg, 0.4 m class X quadrotor (marl_land).

  Quanser publishes no mass or geometry for the QDrone (see shared/REFERENCE.md), so this is a
  representative airframe of that class, every number derived below.

  Geometry (body frame FLU, origin at the centre of mass):
    arm (centre to motor axis)  0.14 m; motors at (+-0.099, +-0.099, +0.03) m, i.e. a 0.28 m wheelbase.
    rotors                      7 in (0.1778 m) props, radius 0.0889 m; adjacent discs 0.198 m apart
                                (0.020 m tip clearance); overall span 0.376 m.
    landing gear                four 0.10 m legs, lowest point 0.14 m below the centre of mass.
  Mass and inertia: 1.000 kg = central body 0.62 kg (0.16 x 0.16 x 0.08 m box: battery, Intel Aero board,
    cameras) + 4 x 0.055 kg motor+prop at the motor axes + 4 x 0.03 kg arms + 4 x 0.01 kg legs; summing
    box and point-mass inertias gives Ixx = Iyy = 4.9e-3, Izz = 8.0e-3 kg m^2.
  Rotor model (SI units, rotor speed w in rad/s):
    thrust  F = kf w^2, kf = C_T rho D^4 / (2 pi)^2 = 0.10 * 1.225 * 0.1778^4 / 39.48 = 3.10e-6 N s^2
            (C_T = 0.10, a typical static thrust coefficient of 7-inch props in the UIUC propeller data).
    torque  Q = km w^2, km = C_P rho D^5 / (2 pi)^3 = 0.040 * 1.225 * 0.1778^5 / 248.05 = 3.51e-8 N m s^2
            (C_P = 0.040), so km / kf = 0.0113 m.
    hover   w_hover = sqrt(m g / (4 kf)) = 889 rad/s (8490 rpm).
    limits  thrust-to-weight 2.0 -> w_max = sqrt(2) w_hover = 1258 rad/s (12010 rpm); idle 0 rad/s.
    motor   first-order lag, time constant 0.04 s (typical of 2212-class brushless motors with 7-in props).
  Drag: rotor (blade-flapping / induced) drag D = -kappa * kf / r * sum(w) * v_body_xy with kappa = 7.0,
    the value that reproduces Forster's (2015) identified Crazyflie coefficient K_D,xy = 9.18e-7 N/(rpm m/s)
    with the Crazyflie's kf and r: the form scales with thrust/(tip speed), so it transfers across sizes.
    Parasitic drag 0.5 rho Cd A |v| v with Cd A = 0.020 m^2 horizontal (0.16 x 0.08 m body plus arms, Cd 1.1)
    and 0.035 m^2 vertical.
-->
<robot name="level1_quad">
  <airframe
      kf="3.101e-6" km="3.510e-8" arm="0.14" rotor_height="0.03" rotor_radius="0.0889"
      max_rotor_speed="1257.7" min_rotor_speed="0.0" motor_tau="0.04"
      rotor_drag_kappa="7.0" cd_area_xy="0.020" cd_area_z="0.035"
      max_tilt_deg="30" max_speed_xy="1.0" max_speed_z="1.0" max_yaw_rate_deg="100"
      crash_speed="2.5"/>
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="4.9e-3" ixy="0" ixz="0" iyy="4.9e-3" iyz="0" izz="8.0e-3"/>
    </inertial>
    <!-- Central body -->
    <visual><origin xyz="0 0 0"/><geometry><box size="0.16 0.16 0.08"/></geometry>
      <material name="l1_body"><color rgba="0.15 0.15 0.17 1"/></material></visual>
    <collision><origin xyz="0 0 0"/><geometry><box size="0.16 0.16 0.08"/></geometry></collision>
    <!-- Arms (visual only: their volume is inside the rotor-disc colliders' reach) -->
    <visual><origin xyz="0 0 0.01" rpy="0 0 0.7853981634"/><geometry><box size="0.30 0.02 0.015"/></geometry>
      <material name="l1_arm"><color rgba="0.8 0.1 0.1 1"/></material></visual>
    <visual><origin xyz="0 0 0.01" rpy="0 0 -0.7853981634"/><geometry><box size="0.30 0.02 0.015"/></geometry>
      <material name="l1_arm"/></visual>
    <!-- Rotor discs: thin cylinders, so that touching the other drone's rotors is a contact -->
    <visual><origin xyz="0.099 0.099 0.03"/><geometry><cylinder radius="0.0889" length="0.004"/></geometry>
      <material name="l1_prop"><color rgba="0.7 0.7 0.75 0.6"/></material></visual>
    <visual><origin xyz="-0.099 0.099 0.03"/><geometry><cylinder radius="0.0889" length="0.004"/></geometry>
      <material name="l1_prop"/></visual>
    <visual><origin xyz="-0.099 -0.099 0.03"/><geometry><cylinder radius="0.0889" length="0.004"/></geometry>
      <material name="l1_prop"/></visual>
    <visual><origin xyz="0.099 -0.099 0.03"/><geometry><cylinder radius="0.0889" length="0.004"/></geometry>
      <material name="l1_prop"/></visual>
    <collision><origin xyz="0.099 0.099 0.03"/><geometry><cylinder radius="0.0889" length="0.01"/></geometry></collision>
    <collision><origin xyz="-0.099 0.099 0.03"/><geometry><cylinder radius="0.0889" length="0.01"/></geometry></collision>
    <collision><origin xyz="-0.099 -0.099 0.03"/><geometry><cylinder radius="0.0889" length="0.01"/></geometry></collision>
    <collision><origin xyz="0.099 -0.099 0.03"/><geometry><cylinder radius="0.0889" length="0.01"/></geometry></collision>
    <!-- Landing gear: four legs, feet 0.14 m below the centre of mass -->
    <visual><origin xyz="0.07 0.07 -0.09"/><geometry><box size="0.012 0.012 0.10"/></geometry><material name="l1_body"/></visual>
    <visual><origin xyz="-0.07 0.07 -0.09"/><geometry><box size="0.012 0.012 0.10"/></geometry><material name="l1_body"/></visual>
    <visual><origin xyz="-0.07 -0.07 -0.09"/><geometry><box size="0.012 0.012 0.10"/></geometry><material name="l1_body"/></visual>
    <visual><origin xyz="0.07 -0.07 -0.09"/><geometry><box size="0.012 0.012 0.10"/></geometry><material name="l1_body"/></visual>
    <collision><origin xyz="0.07 0.07 -0.09"/><geometry><box size="0.012 0.012 0.10"/></geometry></collision>
    <collision><origin xyz="-0.07 0.07 -0.09"/><geometry><box size="0.012 0.012 0.10"/></geometry></collision>
    <collision><origin xyz="-0.07 -0.07 -0.09"/><geometry><box size="0.012 0.012 0.10"/></geometry></collision>
    <collision><origin xyz="0.07 -0.07 -0.09"/><geometry><box size="0.012 0.012 0.10"/></geometry></collision>
    <!-- Front marker so that heading is visible in images -->
    <visual><origin xyz="0.085 0 0"/><geometry><box size="0.01 0.06 0.04"/></geometry>
      <material name="l1_front"><color rgba="0.95 0.85 0.1 1"/></material></visual>
  </link>
</robot>
