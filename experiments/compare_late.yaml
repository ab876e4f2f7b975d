# A scenario built to break a clock: compare_stress with a Level I that takes off 60-90 s after Level II
# (which leaves at 6 s), later than any Level I the learned decision and its ablation trained on
# (training/level2_ppo_decide_train.yaml: up to 60 s). Level I then lands about 90-160 s in, after the time
# at which a policy that cannot see Level I has learned to go (the ablation decides a median 89 s into
# compare_stress's episodes, whatever Level I does). A Level II that watches Level I waits for it; one that
# times its decision touches down while Level I flies (`pairs`' lower_first). Everything else is
# compare_stress's: the stressed Level I (hold, abort, detour), the documented sensors, gusts, the occluder.
# `marl-land compare compare_late --workers 2` (issue 16: does the learned decision use the box).
description: >-
  compare_stress with a Level I that takes off 60-90 s after Level II: later than the learned agents
  trained on, so that only watching Level I, not timing, avoids touching down while it flies.
world: paper_lab
agents:
  level_1: level1_stress
  level_2: [level2_ppo_decide, level2_ppo_decide_no_box, level2_tracking]
episodes: 40
seed: 9500
max_time: 220.0                           # s: Level I's latest touch-down (about 160 s) and Level II's after it
params:
  # Level I's descent and Level II's start as in compare_stress (see experiments/paper.yaml).
  level_1: {descent_speed: 0.1, final_height: 0.45, final_speed: 1.0}
  level_2: {takeoff_delay: 6.0}
scenario:
  sensors: documented
  level1_takeoff_delay: [66.0, 96.0]      # s: Level I leaves 60-90 s after Level II's 6 s
  start_jitter:
    level_1: {radius: [0.0, 0.3], yaw: [0.0, 0.3]}
    level_2: {radius: [0.0, 0.2], yaw: [0.0, 0.1]}
  wind_speed: [0.0, 0.5]
  gust_std: [0.0, 0.4]
  image_latency: [0.0, 0.1]
  occluder: {probability: 0.5, width: [0.1, 0.3], distance: [0.2, 0.4], offset: [-0.7, 0.7]}
video: true
