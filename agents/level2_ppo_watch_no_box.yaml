# Level II, learned, WITHOUT THE BOX: the ablation of level2_ppo_watch.yaml (issue 16). The same feature set,
# the same initial network and the same compute in training (training/level2_ppo_watch_no_box_train.yaml), with
# every detector-derived feature zeroed (box_features: false): it keeps its pose estimate and the clock, so
# it can time its landing but cannot watch Level I. The detector still runs (its boxes label the waiting /
# moving states in the metrics). Parameters: marl_land.policies.learned.LearnedLanderParams (SI units).
policy: learned_lander
role: level_2
calibration: calibration/paper_lab_level_2.yaml
params:
  # -- the learned part
  model: weights/level2_ppo_watch_no_box.zip   # SB3 PPO zip relative to agents/ (model card: weights/MODEL_CARD_level2_ppo.md)
  feature_set: watch        # the observation with the watch features (as in its training)
  box_features: false       # every detector-derived feature is 0 (as in its training); the clock stays
  max_speed: 0.4            # m/s horizontal at a full action
  sample_dt: 0.5            # s between the box-centre samples of the feature history
  command_hold: 0.25        # s: the decision period (each action is held this long)
  deterministic: true       # act with the network's mean action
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
  # -- flight (as the paper's rule)
  cruise_height: 0.7        # m: take-off height (the network commands the height after it)
  takeoff_delay: 3.0        # s on the ground first (as the rule: Level I, airborne first, is in view)
  climb_speed: 0.5          # m/s
  land_speed: 0.2           # m/s: vertical speed of a full action (below the 0.25 m/s touch-down limit)
  heading_gain: 1.0         # 1/s: yaw rate per radian off facing the tag board
