# Every Level II agent through each fault (marl_land.envs.faults), one fault per sweep cell, on the
# compare_level2 scenario: the same seeds, starts and wind for every agent and cell (the faults are drawn
# after everything else). Onsets fall in Level II's flight (it takes off at 6 s, sees Level I at about
# 9 s, Level I lands at about 15 s, Level II decides between 15 and 22 s and lands by about 30 s), so a
# fault hits its normal flight, its waiting or its decision. Durations are assumptions sized to what a
# Wi-Fi link, a detector process or a sensor does when it fails (seconds, not the whole flight), except
# the IMU bias, a step that stays. The rules must stay safe under every one: no contact, and no
# touch-down while Level I flies (`pairs`' lower_first). `marl-land run faults --episodes 20`.
description: >-
  Level II agents through camera blackout, frozen frame, detector outage and false positives, PnP loss,
  an IMU bias step, ToF dropout, command loss and a gust stronger than the Tello holds.
world: paper_lab
agents:
  level_1: level1_tag_follower
  level_2: [level2_paper_rule, level2_tracking, level2_ppo, level2_no_avoidance, level2_paper_oracle]
episodes: 20
seed: 5000
max_time: 60.0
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
  image_latency: [0.0, 0.1]
  faults:                                 # each on level_2 (the lowest-priority drone) unless it says
    camera_blackout: {kind: camera_blackout, onset: [6.0, 22.0], duration: [2.0, 8.0]}
    frozen_frame: {kind: frozen_frame, onset: [6.0, 22.0], duration: [2.0, 8.0]}
    detector_outage: {kind: detector_outage, onset: [6.0, 22.0], duration: [2.0, 10.0]}
    false_positives: {kind: false_positives, onset: [6.0, 22.0], duration: [2.0, 6.0], boxes: 2}
    pnp_loss: {kind: pnp_loss, onset: [6.0, 22.0], duration: [5.0, 15.0]}
    imu_bias: {kind: imu_bias, onset: [3.0, 20.0], duration: 60.0, velocity_bias: [0.05, 0.2],
               attitude_bias: [0.0, 0.05]}
    tof_dropout: {kind: tof_dropout, onset: [5.0, 28.0], duration: [0.5, 4.0]}
    command_loss: {kind: command_loss, onset: [6.0, 28.0], duration: [1.0, 4.0]}
    # 5-7 m/s at the peak of a 2-4 s gust: measured to push a hovering Tello 2-4 m off its spot
    # (4 m/s: 1.2 m; it holds against 2 m/s within 0.5 m) and Level I 1-2 m.
    gust: {kind: gust, onset: [6.0, 28.0], duration: [2.0, 4.0], speed: [5.0, 7.0]}
sweep:
  scenario.faults: [none, camera_blackout, frozen_frame, detector_outage, false_positives, pnp_loss,
                    imu_bias, tof_dropout, command_loss, gust]
video: false
