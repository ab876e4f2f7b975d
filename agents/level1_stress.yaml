# Level I under stress (experiments/compare_stress.yaml): the tag follower of level1_tag_follower.yaml,
# plus behaviours that test a lower-priority drone's waiting, each drawn per episode from its seed:
# a hover over the pad before descending, one aborted landing, a detour across Level II's view.
# Parameters: marl_land.policies.tag_follower.TagFollowerParams (SI units: m, m/s, s).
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
  # Stress behaviours (off in level1_tag_follower.yaml):
  hold_before_descent: [0.0, 30.0]  # s hovering centred over the pad before the descent
  abort_probability: 0.3    # one go-around: down to abort_height, back up to reacquire_height
  abort_height: 0.3         # m
  detour: [[1.8, 2.6], [-1.2, 2.6]]  # m, world: right across Level II's view, then back, at cruise height
  detour_probability: 0.3
