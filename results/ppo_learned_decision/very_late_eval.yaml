# A scenario config for `marl-land baseline eval --scenario-config`: a training config's format, of which
# eval reads only max_time, scenario and level1_stress, so only those are here. They are the learned
# decision's training episodes (training/level2_ppo_decide_train.yaml) with Level I taking off 60-90 s in,
# after the latest Level I of that training (60 s), and 200 s episodes. The emulated counterpart of
# experiments/compare_late.yaml (where Level I leaves 60-90 s after the rendered Level II's 6 s take-off;
# the emulated Level II leaves at 3 s).
#   marl-land baseline eval --config training/level2_ppo_decide_train.yaml \
#       --scenario-config results/ppo_v7/very_late_eval.yaml --episodes 40 --per-episode --json
max_time: 200.0                       # s per emulated episode (training: 180)
scenario:
  sensors: documented                 # every sensor-error model at its documented values (IMU, range, baro,
                                      # Tello flow positioning, video link: frame loss and latency)
  level1_takeoff_delay: [60.0, 90.0]  # s: training's was [0, 60]
  wind_speed: [0.0, 0.5]              # m/s, random direction
  gust_std: [0.0, 0.4]                # m/s, Ornstein-Uhlenbeck gusts
  image_latency: [0.0, 0.1]           # s, on top of the video link's
level1_stress:                        # as in training
  hold_before_descent: [0.0, 45.0]    # s hovering over its pad before the descent
  abort_probability: 0.3              # one go-around: down to abort_height, back up to cruise, land again
  abort_height: 0.3                   # m
  detour: [[1.8, 2.6], [-1.2, 2.6]]   # m, world: across Level II's view and back, at cruise height
  detour_probability: 0.3
