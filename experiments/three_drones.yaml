# Roles as data: Level I and two Tellos (worlds/three_drones.yaml), each Tello waiting for every drone
# above it, without communication. The rules compared side by side on the same randomised episodes:
# both Tellos fly the same rule in each policy (the lists below are read side by side). Pairwise metrics:
# minimum separation and contacts per pair, and how often a lower-priority drone touches down while a
# higher-priority one flies (`lower_first`). `marl-land compare three_drones --workers 2`.
description: >-
  Level I and two Tellos in the paper lab: paper rule vs tracking rule vs no avoidance vs the paper rule
  with a perfect detector, each flown by both Tellos, on the same randomised scenarios.
world: three_drones
agents:
  level_1: level1_tag_follower
  level_2: [level2_paper_rule, level2_tracking, level2_no_avoidance, level2_paper_oracle]
  level_3: [level2_paper_rule, level2_tracking, level2_no_avoidance, level2_paper_oracle]
episodes: 50
seed: 3000
max_time: 90.0
params:
  # Level I's descent as in `paper` and `compare_level2`; the Tellos start when compare_level2's Level II
  # does, Level III a little later (it queues behind Level II).
  level_1: {descent_speed: 0.1, final_height: 0.45, final_speed: 1.0}
  level_2: {takeoff_delay: 6.0}
  level_3: {takeoff_delay: 7.0}
scenario:
  level1_takeoff_delay: [0.0, 3.0]
  start_jitter:
    level_1: {radius: [0.0, 0.3], yaw: [0.0, 0.3]}
    level_2: {radius: [0.0, 0.15], yaw: [0.0, 0.1]}
    level_3: {radius: [0.0, 0.15], yaw: [0.0, 0.1]}
  wind_speed: [0.0, 0.5]
  image_latency: [0.0, 0.1]
video: true
