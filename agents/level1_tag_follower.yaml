# Level I (QDrone-like): take off, fly to the approach point, find AprilTag 6 and land on it by visual
# servoing. Parameters: marl_land.policies.tag_follower.TagFollowerParams (SI units: m, m/s, s).
policy: tag_follower
role: level_1
# Intrinsics as calibrated (Zhang's method on rendered checkerboard views; `marl-land calibrate`).
calibration: calibration/paper_lab_level_1.yaml
params:
  cruise_height: 1.2        # m above the surface below (height sensor)
  approach_tolerance: 0.15  # m: start searching this close to the approach point
  transit_gain: 1.0         # 1/s
  transit_speed: 0.6        # m/s
  search_leg: 0.35          # m between the square spiral's legs
  search_max_radius: 1.75   # m
  servo_gain: 0.9           # 1/s: horizontal velocity per metre of offset from the tag
  servo_speed: 0.4          # m/s
  descent_speed: 0.35       # m/s while inside the descent cone
  cone_slope: 0.3           # descend only while |offset| < 0.3 * height
  final_height: 0.3         # m: commit to touch-down below this ...
  final_tolerance: 0.04     # m: ... when centred within this
  final_speed: 0.3          # m/s
  lost_timeout: 0.6         # s without a sighting before climbing to reacquire
  reacquire_height: 1.2     # m
  climb_speed: 0.5          # m/s
  detector_backend: pupil   # pupil (AprilTag 3) or opencv (aruco)
  quad_decimate: 1.0
