# Level II policies side by side on identical randomised scenarios (same seeds for every policy):
# the paper's rule, the tracking rule (the paper's future work), no avoidance (the risk the paper
# addresses) and the paper's rule with a perfect detector (PRIVILEGED: isolates decision errors from
# detector errors), the learned PPO lander (agents/level2_ppo.yaml: a velocity network) and the learned
# decision (agents/level2_ppo_decide.yaml: when to leave the vantage point), both trained in the emulated
# env and flown here through the real rendered pipeline. `marl-land compare compare_level2 --workers 2`;
# `--sensors documented` flies the same episodes with every sensor error at its documented values.
description: >-
  Paper rule vs tracking rule vs no avoidance vs oracle-detector paper rule vs learned PPO vs learned
  decision, on the same randomised paper-lab scenarios.
world: paper_lab
agents:
  level_1: level1_tag_follower
  level_2: [level2_paper_rule, level2_tracking, level2_no_avoidance, level2_paper_oracle, level2_ppo,
            level2_ppo_decide]
episodes: 100
seed: 1000
max_time: 90.0
params:
  # Level I's descent and Level II's start as in `paper` (see experiments/paper.yaml).
  level_1: {descent_speed: 0.1, final_height: 0.45, final_speed: 1.0}
  level_2: {takeoff_delay: 6.0}
scenario:
  level1_takeoff_delay: [0.0, 3.0]       # s: when Level I starts relative to Level II
  start_jitter:
    level_1: {radius: [0.0, 0.3], yaw: [0.0, 0.3]}
    level_2: {radius: [0.0, 0.2], yaw: [0.0, 0.1]}
  wind_speed: [0.0, 0.5]                  # m/s, random direction
  image_latency: [0.0, 0.1]               # s
video: true
