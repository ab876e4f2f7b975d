# Every Level II agent with ideal sensors and with the documented sensor errors (scenario.sensors:
# marl_land.config.SensorsSpec.documented) on the compare_level2 scenario, the same seeds in both cells:
# IMU noise and bias, attitude estimator error, the Tello's drifting optical-flow position hold and
# velocity, ToF noise, range limit and edge dropouts, barometer, the Wi-Fi H.264 stream (latency, jitter,
# burst losses) and motion blur; Level I (a QDrone) gets its IMU, range sensor, barometer and motion blur.
# The figures and their sources (or that they are assumptions) are in marl_land/config.py's sensor
# models. `marl-land run sensors --episodes 20`.
description: >-
  Level II agents with ideal sensors and with the documented sensor errors of a Tello and a QDrone, on
  the same randomised paper-lab scenarios.
world: paper_lab
agents:
  level_1: level1_tag_follower
  level_2: [level2_paper_rule, level2_tracking, level2_ppo, level2_no_avoidance, level2_paper_oracle]
episodes: 20
seed: 7000
max_time: 90.0
params:
  # Level I's descent and Level II's start as in `paper` (see experiments/paper.yaml).
  level_1: {descent_speed: 0.1, final_height: 0.45, final_speed: 1.0}
  level_2: {takeoff_delay: 6.0}
scenario:
  level1_takeoff_delay: [0.0, 3.0]
  start_jitter:
    level_1: {radius: [0.0, 0.3], yaw: [0.0, 0.3]}
    level_2: {radius: [0.0, 0.2], yaw: [0.0, 0.1]}
  wind_speed: [0.0, 0.5]
  image_latency: [0.0, 0.1]               # s, on top of the video link's own delay when it has one
sweep:
  scenario.sensors: [ideal, documented]
video: false
