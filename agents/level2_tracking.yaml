# Level II (Tello) with a 3D track of Level I (the paper's future work): hover on the first detection
# as the paper does, but move on only when a Kalman-filtered estimate of Level I -- from the box's
# bottom centre back-projected through Level II's own PnP pose (ground plane when low, box size when
# high) -- rests on its pad: within pad_radius, still and down for rest_time. A lost track keeps it waiting.
# Parameters: marl_land.policies.tracking_lander.TrackingLanderParams (SI units: m, m/s, s; pixel values
# at 720 px image height, scaled to the rendered height).
policy: tracking_lander
role: level_2
calibration: calibration/paper_lab_level_2.yaml
params:
  # -- detection (the paper's detector and NMS)
  detector: yolo            # yolo or oracle (privileged true box: evaluation only)
  weights: null             # detector weights relative to agents/ (null: the shipped weights)
  conf_threshold: 0.5       # NMS confidence threshold
  iou_threshold: 0.4        # NMS IoU threshold
  detector_backend: auto    # auto (ONNX Runtime when the weights' export matches, else torch), torch or onnx
  # -- gating: boxes not measured (they still start the wait)
  min_confidence: 0.6       # below this confidence: no track started
  continue_confidence: 0.3  #   down to this: measured, only to continue a track (as ByteTrack does;
                            #   under conf_threshold the NMS runs at this, and those boxes start no wait)
  min_box_px: 16.0          # px at 720p: narrower than this
  min_box_height_px: 8.0    # px at 720p: lower than this (a landed Tello is flat: 42 x 14 px from 2.7 m)
  border_margin_px: 4.0     # px at 720p: this close to the left/right border: cut (see below);
                            #   to the bottom border: measured by its size only
  measure_cut_boxes: true   # a box cut by a side border continues a track by the ground cue of its
                            #   inner bottom corner (as if its drone were down); it starts none
  gate_chi2: 16.3           # squared Mahalanobis gate against the track (99.9 % in 3-D)
  restart_after: 3          # rejections in a row after which the track restarts from the last one
  # -- measurement model
  level1_width: 0.39        # m: Level I's width across the line of sight, as its boxes show it
  class_widths: {tello: 0.18}  # m: the same for a two-class detector's Tello boxes (other classes:
                            #   level1_width)
  footprint_offset: 0.0     # m: bottom-edge point to Level I's centre along the line of sight
  size_rel_std: 0.15        # relative depth error of the size cue
  ground_std: 0.05          # m: depth error of the ground-plane cue
  pixel_std: 6.0            # px at 720p: box-edge noise across the line of sight
  # -- filter and decision
  accel_std: 0.5            # m/s^2: white-acceleration process noise of the constant-velocity model
  coast_time: 0.2           # s without an accepted measurement: coasting, the rest timer pauses
  lost_timeout: 1.0         # s without an accepted measurement: track lost (keep waiting)
  pad_radius: 0.3           # m: Level I is on its pad within this of the pad centre (half the pad)
  rest_speed: 0.1           # m/s: still below this (estimate and its std)
  rest_height: 0.1          # m: gear height below which it is down
  rest_time: 1.5            # s: on the pad, still and down this long -> landed
  down_sigmas: 2.0          # down on a site also where the box's ground point lies, if its size admits
                            #   the drone is down at this many of its sigmas (a box that reads wide)
  every_site: true          # move on only once a drone was seen at rest on every site above (false:
                            #   once every track started is done; a drone never seen is not waited for)
  rebirth_on_site: true     # a track lost near a site starts again from a box of any score whose drone
                            #   is down on that site
  reacquire: true           # a track lost low near a site (it was landing): back away until the site
                            #   is reacquire_depression below the horizon, or come closer and lower
                            #   (reacquire_distance), and wait there (false: hover)
  reacquire_depression: 0.25  # rad (14 deg, half the Tello's vertical half-angle)
  reacquire_distance: null  # m: a lost site farther than this: come this close, descend to the same
                            #   view (off: in three_drones seed 7025 it flew within 0.24 m of a Tello)
  reacquire_max_closer: 1.2 # m: comes closer at most this far
  reacquire_clearance: 1.0  # m: coming closer, stays this far from the other sites above and the
                            #   drones it tracks in flight
  reacquire_min_height: 0.3 # m: descends no lower for the look (back at cruise_height to move on)
  reacquire_height: 0.3     # m: only tracks lost below this height are followed up
  reacquire_max_back: 0.6   # m: backs away at most this far (no rear view: a drone may wait behind)
  reacquire_descend: true   # capped back-off still too steep a view: descend there for the look
                            #   (not under reacquire_min_height)
  turn_to_cut: true         # a box cut by a side border, no drone tracked: turn towards it while
                            #   waiting, turn_step at a time, up to max_turn from facing the board
  turn_step: 0.15           # rad (9 deg)
  max_turn: 0.4             # rad (23 deg)
  # -- fault safety (deviations from the paper: see marl_land.policies.lander)
  camera_check: true        # a blank (black) or frozen frame gives no fix and no boxes; undecided, hover
  require_sighting: true    # zone reached without ever seeing Level I: back to the take-off point (the
                            #   pad in view) and look, instead of landing beside an unseen pad (false:
                            #   the paper, which lands)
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
  fix_timeout: 3.0         # s without a PnP fix: stop the cruise and hover until one returns (dead
                            #   reckoning on a biased IMU drifts without bound; null: the paper's)
  tag_backend: pupil        # pupil (AprilTag 3) or opencv (aruco)
