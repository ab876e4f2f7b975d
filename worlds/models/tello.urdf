<?xml version="1.0"?>
<!--
  Level II: DJI Tello (marl_land).

  Published (Ryze spec, see shared/REFERENCE.md): 80 g with propellers and battery, 98 x 92.5 x 41 mm,
  3-inch propellers, max speed 8 m/s.
  Geometry (body frame FLU, origin at the centre of mass):
    body collider  the published 98 x 92.5 x 41 mm outline; its bottom, 0.0205 m below the centre of
                   mass, is what rests on the ground.
    rotors         3 in (0.0762 m) props, radius 0.0381 m. Four 3-inch discs cannot fit side by side in a
                   98 mm outline, so the motor axes are placed where the discs just clear each other:
                   (+-0.039, +-0.039, +0.012) m (arm 0.0552 m, 0.078 m between adjacent axes); the
                   rotor-disc colliders then reach 0.077 m from the centre.
  Mass and inertia: 0.080 kg = 0.056 kg core (0.07 x 0.05 x 0.035 m box: battery, board, camera) +
    4 x 0.006 kg motor+prop at the motor axes -> Ixx = 5.7e-5, Iyy = 6.9e-5, Izz = 1.08e-4 kg m^2.
  Rotor model (SI units, rotor speed w in rad/s):
    thrust  F = kf w^2, kf = C_T rho D^4 / (2 pi)^2 = 0.10 * 1.225 * 0.0762^4 / 39.48 = 1.046e-7 N s^2.
    torque  Q = km w^2, km = C_P rho D^5 / (2 pi)^3 = 0.040 * 1.225 * 0.0762^5 / 248.05 = 5.07e-10 N m s^2.
    hover   w_hover = sqrt(m g / (4 kf)) = 1369 rad/s (13080 rpm).
    limits  thrust-to-weight 2.2 (DJI does not publish it; 2.2 sits between the Crazyflie's 2.25 and what
            the Tello's climb rate needs) -> w_max = sqrt(2.2) w_hover = 2031 rad/s (19400 rpm).
    motor   first-order lag, time constant 0.02 s (8520 coreless brushed motors spin up fast).
  Drag: rotor drag D = -kappa * kf / r * sum(w) * v_body_xy, kappa = 7.0 (see level1_quad.urdf), which gives
    0.105 N/(m/s) in hover; parasitic Cd A = 0.0045 m^2 horizontal (0.098 x 0.041 m, Cd 1.1), 0.010 m^2
    vertical.
  Controller limits are the Tello SDK's: rc 100 = 1.0 m/s (the SDK's cm/s scale), yaw 100 deg/s.
-->
<robot name="tello">
  <airframe
      kf="1.046e-7" km="5.075e-10" arm="0.0552" rotor_height="0.012" rotor_radius="0.0381"
      max_rotor_speed="2031.2" min_rotor_speed="0.0" motor_tau="0.02"
      rotor_drag_kappa="7.0" cd_area_xy="0.0045" cd_area_z="0.010"
      max_tilt_deg="25" max_speed_xy="1.0" max_speed_z="1.0" max_yaw_rate_deg="100"
      crash_speed="2.0"/>
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.080"/>
      <inertia ixx="5.7e-5" ixy="0" ixz="0" iyy="6.9e-5" iyz="0" izz="1.08e-4"/>
    </inertial>
    <visual><origin xyz="0 0 0"/><geometry><box size="0.098 0.0925 0.041"/></geometry>
      <material name="tello_body"><color rgba="0.92 0.92 0.92 1"/></material></visual>
    <collision><origin xyz="0 0 0"/><geometry><box size="0.098 0.0925 0.041"/></geometry></collision>
    <visual><origin xyz="0.039 0.039 0.012"/><geometry><cylinder radius="0.0381" length="0.003"/></geometry>
      <material name="tello_prop"><color rgba="0.3 0.3 0.3 0.7"/></material></visual>
    <visual><origin xyz="-0.039 0.039 0.012"/><geometry><cylinder radius="0.0381" length="0.003"/></geometry>
      <material name="tello_prop"/></visual>
    <visual><origin xyz="-0.039 -0.039 0.012"/><geometry><cylinder radius="0.0381" length="0.003"/></geometry>
      <material name="tello_prop"/></visual>
    <visual><origin xyz="0.039 -0.039 0.012"/><geometry><cylinder radius="0.0381" length="0.003"/></geometry>
      <material name="tello_prop"/></visual>
    <collision><origin xyz="0.039 0.039 0.012"/><geometry><cylinder radius="0.0381" length="0.006"/></geometry></collision>
    <collision><origin xyz="-0.039 0.039 0.012"/><geometry><cylinder radius="0.0381" length="0.006"/></geometry></collision>
    <collision><origin xyz="-0.039 -0.039 0.012"/><geometry><cylinder radius="0.0381" length="0.006"/></geometry></collision>
    <collision><origin xyz="0.039 -0.039 0.012"/><geometry><cylinder radius="0.0381" length="0.006"/></geometry></collision>
    <!-- Camera bezel on the nose -->
    <visual><origin xyz="0.049 0 0"/><geometry><box size="0.004 0.02 0.015"/></geometry>
      <material name="tello_cam"><color rgba="0.05 0.05 0.05 1"/></material></visual>
  </link>
</robot>
