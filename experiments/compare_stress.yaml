# Scenarios built to test the waiting: every Level II agent on the same seeds while Level I
# (agents/level1_stress.yaml) hovers 0-30 s over its pad before descending, aborts one landing in three
# (down to 0.3 m, back up, a second approach), crosses Level II's view on a detour in three, and takes off
# up to 20 s after Level II (which leaves at 6 s); gusts, and in half the episodes a pillar in front of the
# tag board hides part of it. A rule that times its arrival, or reads a box moving across the view or a
# descent that turns back as a landing, touches down while Level I flies (`pairs`' lower_first). Every drone
# flies with the documented sensor errors. level2_ppo_no_box is the learned agent trained without the box
# (the same training and compute): what the box is worth to the learned policy.
# `marl-land compare compare_stress --workers 2` (issue 16: 100 episodes per agent).
description: >-
  Level II agents against a Level I that hovers, aborts a landing, crosses the view and takes off late,
  with gusts and a partly hidden tag board.
world: paper_lab
agents:
  level_1: level1_stress
  level_2: [level2_paper_rule, level2_tracking, level2_no_avoidance, level2_paper_oracle, level2_ppo,
            level2_ppo_no_box, level2_ppo_watch, level2_ppo_watch_no_box, level2_ppo_decide,
            level2_ppo_decide_no_box]
episodes: 100
seed: 9000
max_time: 120.0
params:
  # Level I's descent and Level II's start as in compare_level2 (see experiments/paper.yaml).
  level_1: {descent_speed: 0.1, final_height: 0.45, final_speed: 1.0}
  level_2: {takeoff_delay: 6.0}
scenario:
  sensors: documented                     # every sensor-error model at its documented values (as the
                                          # learned agents trained): IMU, ToF, baro, flow drift, H.264 link
  level1_takeoff_delay: [0.0, 26.0]       # s: Level I leaves up to 20 s after Level II's 6 s
  start_jitter:
    level_1: {radius: [0.0, 0.3], yaw: [0.0, 0.3]}
    level_2: {radius: [0.0, 0.2], yaw: [0.0, 0.1]}
  wind_speed: [0.0, 0.5]
  gust_std: [0.0, 0.4]                    # m/s, Ornstein-Uhlenbeck gusts (world physics.wind)
  image_latency: [0.0, 0.1]
  occluder: {probability: 0.5, width: [0.1, 0.3], distance: [0.2, 0.4], offset: [-0.7, 0.7]}
video: true
