# the training config as run: marl-land baseline train --config training/level2_ppo_watch_train.yaml --seed 3
agent: level2_ppo_watch.yaml
model_out: null
out_dir: runs/baseline/level2_ppo_watch
seed: 3
total_timesteps: 400000
time_limit_s: 2400.0
n_envs: 2
vec_env: supersuit
num_cpus: 1
max_time: 180.0
agent_params: {}
scenario:
  sensors: documented
  level1_takeoff_delay:
  - 0.0
  - 60.0
  wind_speed:
  - 0.0
  - 0.5
  gust_std:
  - 0.0
  - 0.4
  image_latency:
  - 0.0
  - 0.1
level1_stress:
  hold_before_descent:
  - 0.0
  - 45.0
  abort_probability: 0.3
  abort_height: 0.3
  detour:
  - - 1.8
    - 2.6
  - - -1.2
    - 2.6
  detour_probability: 0.3
eval_freq: 16384
eval_episodes: 8
checkpoint_freq: 20000
ppo:
  learning_rate: 0.0003
  n_steps: 1024
  batch_size: 256
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  net_arch:
  - 64
  - 64
  log_std_init: -0.5
init_model: weights/level2_ppo_watch_stage1.zip
init_zero_inputs:
- detector
