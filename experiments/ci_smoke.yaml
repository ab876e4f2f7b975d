# One short headless episode of the paper's flight with expectations: what a CI job runs to catch a
# change that makes landings unsafe (`marl-land run ci_smoke --check`, exit 1 when one fails).
description: >-
  One headless paper-lab episode (both cameras, AprilTags + PnP, the detector, both policies) checked
  against safety and success expectations.
world: paper_lab
agents:
  level_1: level1_tag_follower
  level_2: level2_paper_rule
episodes: 1
seed: 0
max_time: 40.0
params:
  # Level I's descent as in `paper`: slow servoing, then a fast final drop onto the pad, which is the
  # jump of the box centre (f(t) > sigma) that the paper's rule reads as "landed".
  level_1: {descent_speed: 0.1, final_height: 0.45, final_speed: 1.0}
  # Level II starts once Level I is over its pad: from Level II's start the pad is in view, from its zone
  # it is not (see agents/level2_paper_rule.yaml).
  level_2: {takeoff_delay: 6.0}
expect:
  collision_rate: {max: 0}
  success_rate: {min: 1}
  decision_latency_min_s: {min: 0}      # never decides before Level I's touch-down
  level1_landing_error_m: {max: 0.1}
  level2_landing_error_m: {max: 0.25}
video: true
video_fps: 5.0
