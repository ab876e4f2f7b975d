# Level II (Tello), the paper's rule (Sections II-C, III): fly towards the landing zone; on detecting
# Level I (YOLOv4-tiny + NMS 0.5 / 0.4) hover (State 1, rc zeros); when the box centre moves by more than
# sigma between samples dt apart, take Level I as landed and fly to the zone and land (State 2).
# Parameters: marl_land.policies.paper_lander.PaperLanderParams (SI units: m, m/s, s; pixels where said).
policy: paper_lander
role: level_2
# Intrinsics as calibrated (Zhang's method on rendered checkerboard views; `marl-land calibrate`).
calibration: calibration/paper_lab_level_2.yaml
params:
  # -- the rule (the paper's values)
  detector: yolo            # yolo (the trained detector) or oracle (privileged true box: evaluation only)
  weights: null             # detector weights relative to agents/ (null: the shipped weights)
  conf_threshold: 0.5       # NMS: keep boxes with confidence > 0.5 ...
  iou_threshold: 0.4        # ... suppressing overlaps with IoU > 0.4
  detector_backend: auto    # auto (ONNX Runtime when the weights' export matches, else torch), torch or onnx
  sigma: 150.0              # px at 720p (the Tello's video): f(t) > sigma means Level I has landed
  dt: 1.5                   # s between box-centre samples (the paper's Delta t): one paper loop, its 1 s
                            #   hold plus detector and video latency; Level I descending at 0.33 m/s
                            #   1.5 m away moves ~75 px/s at 360p, so f ~ 1.5 sigma during its descent
  detect_between_samples: false  # waiting, detect only at the samples (true: every frame; same decisions)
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
