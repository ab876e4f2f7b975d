# Level II (Tello) WITHOUT collision avoidance: take off, fly straight to the landing zone and land,
# ignoring Level I (no detector runs) -- the baseline risk the paper addresses. Same flight as the paper
# rule's agent (level2_paper_rule.yaml), so that comparisons differ only in the avoidance.
# Parameters: marl_land.policies.no_avoidance.NoAvoidanceParams (SI units: m, m/s, s).
policy: no_avoidance
role: level_2
calibration: calibration/paper_lab_level_2.yaml
params:
  command_hold: 1.0         # s each velocity command is held (as the paper's Level II)
  # -- flight
  cruise_height: 0.7        # m (height sensor): low enough to keep Level I in view down to its pad
  takeoff_delay: 3.0        # s on the ground first: Level I, airborne first, is in view when Level II
                            #   starts its transit (the zone lies 90 deg to the right of the pad seen
                            #   from near it, so a late sighting would never come)
  climb_speed: 0.5          # m/s
  cruise_gain: 0.5          # 1/s: velocity per metre to the zone (0.5 x 1 s hold: halves the error per command)
  cruise_speed: 0.3         # m/s saturation
  arrive_tolerance: 0.08    # m from the zone centre: start the landing
  land_speed: 0.2           # m/s descent (the firmware cuts the motors on contact below 0.25 m/s)
  heading_gain: 1.0         # 1/s: yaw rate per radian off facing the tag board
  fix_gain: 0.5             # weight of each PnP fix against dead reckoning
  heading_fix_gain: 0.1     # weight of each fix's yaw against the IMU's, which drifts (no magnetometer)
  min_tags: 2               # board tags in view for a PnP fix
  tag_backend: pupil        # pupil (AprilTag 3) or opencv (aruco)
