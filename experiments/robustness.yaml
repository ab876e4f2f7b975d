# How the Level II rules degrade with sensor noise, wind and gusts, image latency and detector misses
# (a degraded detector: a higher NMS confidence threshold drops boxes, as a poorer model would).
description: >-
  Paper rule vs tracking rule under image noise, wind with gusts, image latency and a stricter detector.
world: paper_lab
agents:
  level_1: level1_tag_follower
  level_2: [level2_paper_rule, level2_tracking]
episodes: 20
seed: 2000
max_time: 100.0
params:
  # Level I's descent and Level II's start as in `paper` (see experiments/paper.yaml).
  level_1: {descent_speed: 0.1, final_height: 0.45, final_speed: 1.0}
  level_2: {takeoff_delay: 6.0}
scenario:
  level1_takeoff_delay: [0.0, 3.0]
  start_jitter:
    level_1: {radius: [0.0, 0.3], yaw: [0.0, 0.3]}
    level_2: {radius: [0.0, 0.2], yaw: [0.0, 0.1]}
  wind_speed: [0.0, 1.0]
  gust_std: [0.0, 0.4]
  image_noise_std: [0.0, 10.0]            # grey levels
  image_latency: [0.0, 0.25]              # s
sweep:
  level_2.conf_threshold: [0.5, 0.8]      # 0.8: the detector misses more (robustness to misses)
video: false
