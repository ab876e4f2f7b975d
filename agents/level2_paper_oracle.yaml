# Level II (Tello), the paper's rule with an ORACLE detector: Level I's TRUE box in Level II's image,
# read from the PRIVILEGED observation key `oracle_bbox` instead of running YOLO. For evaluation only (a
# real drone has no such thing): comparing it with level2_paper_rule separates the detector's errors from
# the rule's. The env must be built with oracle_bbox=True. Everything else as in level2_paper_rule.yaml.
# Parameters: marl_land.policies.paper_lander.PaperLanderParams (SI units: m, m/s, s; pixels where said).
policy: paper_lander
role: level_2
calibration: calibration/paper_lab_level_2.yaml
params:
  # -- the rule (the paper's values)
  detector: oracle          # the privileged true box (visible or not) instead of the detector
  sigma: 150.0              # px at 720p (the Tello's video): f(t) > sigma means Level I has landed
  dt: 1.5                   # s between box-centre samples (the paper's Delta t; as level2_paper_rule)
  # -- fault safety (deviations from the paper: it assumes healthy sensors and a detector that sees
  #    only Level I; see marl_land.policies.paper_lander and .lander)
  camera_check: true        # a blank (black) or frozen frame gives no fix and no boxes; undecided, hover
  require_sighting: true    # zone reached without ever seeing Level I: back to the take-off point (the
                            #   pad in view) and look, instead of landing beside an unseen pad (false:
                            #   the paper, which lands)
  site_check: true          # a jump > sigma counts only once the box's bottom centre, back-projected
                            #   onto the ground through the own pose, lies on Level I's pad (a false
                            #   positive or a box swap also jumps; false: the paper's rule as published)
  site_radius: 0.3          # m from the pad centre (half the 0.6 m pad): nominal touch-downs give
                            #   0.04-0.11 m; a box caught mid-drop (gear ~0.15 m up) lies ~0.37 m out
                            #   and is confirmed at the next sample
  command_hold: 1.0         # s each velocity command is held (the paper's latency compensation)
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
  fix_timeout: 3.0         # s without a PnP fix: stop the cruise and hover until one returns (dead
                            #   reckoning on a biased IMU drifts without bound; null: the paper's)
  tag_backend: pupil        # pupil (AprilTag 3) or opencv (aruco)
