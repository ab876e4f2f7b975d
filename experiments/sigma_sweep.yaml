# The paper's decision rule over its two parameters and Level I's descent speed: which (sigma, dt)
# decide "landed" after Level I's touch-down (decision latency >= 0) and how long Level II waits.
# 3 x 3 x 3 cells x 5 episodes; `marl-land run sigma_sweep --workers 2`.
description: >-
  sigma x dt x Level I descent speed for the paper's rule.
world: paper_lab
agents:
  level_1: level1_tag_follower
  level_2: level2_paper_rule
episodes: 5
seed: 3000
max_time: 100.0
params:
  # Level I's descent and Level II's start as in `paper` (see experiments/paper.yaml).
  level_1: {final_height: 0.45, final_speed: 1.0}
  level_2: {takeoff_delay: 6.0}
scenario:
  level1_takeoff_delay: [0.0, 3.0]
  start_jitter:
    level_1: {radius: [0.0, 0.2], yaw: [0.0, 0.2]}
sweep:
  level_2.sigma: [75.0, 150.0, 300.0]     # px at 720p (the paper: 150)
  level_2.dt: [0.5, 1.0, 2.0]             # s (the paper's sampling time)
  level_1.descent_speed: [0.1, 0.2, 0.35] # m/s
video: false
