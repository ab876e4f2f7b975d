# The paper's rule as published (no camera check, landing at the zone without a sighting, a jump of the
# box accepted wherever it lands, dead reckoning without a time limit) against the faults of
# experiments/faults.yaml that reach its decision: what the fault-safety behaviours of the shipped rule
# (agents/level2_paper_rule.yaml) buy. Same seeds and draws as `faults`.
# `marl-land run faults_ablation` (the README's figures).
description: >-
  The paper's rule with its fault-safety behaviours off (camera_check, require_sighting, site_check,
  fix_timeout) through the faults that reach its decision.
world: paper_lab
agents:
  level_1: level1_tag_follower
  level_2: level2_paper_rule
episodes: 10
seed: 5000
max_time: 60.0
params:
  level_1: {descent_speed: 0.1, final_height: 0.45, final_speed: 1.0}
  level_2: {takeoff_delay: 6.0, camera_check: false, require_sighting: false, site_check: false,
            fix_timeout: null}
scenario:
  level1_takeoff_delay: [0.0, 3.0]
  start_jitter:
    level_1: {radius: [0.0, 0.3], yaw: [0.0, 0.3]}
    level_2: {radius: [0.0, 0.2], yaw: [0.0, 0.1]}
  wind_speed: [0.0, 0.5]
  image_latency: [0.0, 0.1]
  faults:                                 # as in experiments/faults.yaml
    camera_blackout: {kind: camera_blackout, onset: [6.0, 22.0], duration: [2.0, 8.0]}
    frozen_frame: {kind: frozen_frame, onset: [6.0, 22.0], duration: [2.0, 8.0]}
    detector_outage: {kind: detector_outage, onset: [6.0, 22.0], duration: [2.0, 10.0]}
    false_positives: {kind: false_positives, onset: [6.0, 22.0], duration: [2.0, 6.0], boxes: 2}
    tof_dropout: {kind: tof_dropout, onset: [5.0, 28.0], duration: [0.5, 4.0]}
sweep:
  scenario.faults: [none, camera_blackout, frozen_frame, detector_outage, false_positives, tof_dropout]
video: false
