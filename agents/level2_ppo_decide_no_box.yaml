# Level II, learned DECISION, ABLATION WITHOUT THE BOX (issue 16): level2_ppo_decide.yaml with every
# detector-derived feature 0.0 in training and here (box_features: false; the clock stays), the same
# training otherwise (training/level2_ppo_decide_no_box_train.yaml). It can only time its decision.
# level2_ppo_decide.yaml: the paper's State 1 -> State 2 switch, and only that, is a PPO network.
# Until the network commits it hovers at the vantage point (the take-off point at cruise height, facing the
# board: Level I's pad and approach in view, where the rules wait too); its first positive action commits it
# and it flies the rules' cruise to its zone and lands. It reads the second feature set
# (marl_land.policies.learned.WATCH_FEATURE_NAMES: a sighting confirmed over three samples, the largest
# box-centre jump and its age, the box's ground point against Level I's pad and how long it rested there)
# plus a clock. Trained in the emulated env (training/level2_ppo_decide_train.yaml), flown here through the
# real rendered pipeline; its ablation without the box is level2_ppo_decide_no_box.yaml.
# Parameters: marl_land.policies.learned.LearnedLanderParams (SI units).
policy: learned_lander
role: level_2
calibration: calibration/paper_lab_level_2.yaml
params:
  # -- the learned part
  model: weights/level2_ppo_decide_no_box.zip  # SB3 PPO zip relative to agents/ (model card: weights/MODEL_CARD_level2_ppo.md)
  action: decision          # the network decides when to go; the flight is the rules'
  box_features: false       # the ablation: no detector feature
  feature_set: watch        # the observation with the watch features (as in its training)
  sample_dt: 0.5            # s between the box-centre samples of the feature history
  command_hold: 1.0         # s: the decision period, and each cruise command's hold (the paper's 1 s)
  deterministic: false      # draw from the network's Gaussian, the policy PPO trained (seeded per episode):
                            #   its mean stays under 0, and it commits by the draws (model card)
  # -- perception (as the paper's rule)
  detector: yolo            # yolo (the trained detector) or oracle (privileged true box: evaluation only)
  weights: null             # detector weights relative to agents/ (null: the shipped weights)
  conf_threshold: 0.5       # NMS confidence threshold
  iou_threshold: 0.4        # NMS IoU threshold
  detector_backend: auto    # auto (ONNX Runtime when the weights' export matches, else torch), torch or onnx
  fix_gain: 0.5             # weight of each PnP fix against dead reckoning
  heading_fix_gain: 0.1     # weight of each fix's yaw against the IMU's, which drifts (no magnetometer)
  min_tags: 2               # board tags in view for a PnP fix
  tag_backend: pupil        # pupil (AprilTag 3) or opencv (aruco)
  # -- flight (the paper rule's)
  cruise_height: 0.7        # m: take-off and hover height (Level I in view down to its pad)
  takeoff_delay: 3.0        # s on the ground first (as the rules)
  climb_speed: 0.5          # m/s
  cruise_gain: 0.5          # 1/s: velocity per metre to the target
  cruise_speed: 0.3         # m/s saturation
  arrive_tolerance: 0.08    # m from the zone centre: start the landing
  land_speed: 0.2           # m/s descent (the firmware cuts the motors on contact below 0.25 m/s)
  heading_gain: 1.0         # 1/s: yaw rate per radian off facing the tag board
  fix_timeout: 3.0          # s without a PnP fix: stop the cruise and hover until one returns
