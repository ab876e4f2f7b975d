# A scenario config for `marl-land baseline eval --scenario-config` (a training config's format; only its
# scenario, level1_stress and max_time are read there): the learned decision's training scenario
# (training/level2_ppo_decide_train.yaml) with Level I taking off 60-90 s in, after the latest Level I of that
# training (60 s), and 200 s episodes. The emulated counterpart of experiments/compare_late.yaml (where
# Level I leaves 60-90 s after the rendered Level II's 6 s take-off; the emulated Level II leaves at 3 s).
#   marl-land baseline eval --config training/level2_ppo_decide_train.yaml \
#       --scenario-config results/ppo_v7/very_late_eval.yaml --episodes 40 --per-episode --json
agent: level2_ppo_decide.yaml
model_out: null               # null: the agent file's params.model (agents/weights/level2_ppo_decide.zip)
out_dir: runs/baseline/level2_ppo_decide
seed: 0
total_timesteps: 400000       # decisions over all envs (1 s each, until it commits); the wall-clock cap ends it first
time_limit_s: 3000            # s: wall-clock cap, one core
n_envs: 2                     # env i starts from seed + i (the eval env from seed + 99991)
vec_env: supersuit            # supersuit (PettingZoo ParallelEnv -> SuperSuit -> SB3), subproc or dummy
num_cpus: 1                   # supersuit: worker processes, 0/1 (in this process) or n_envs (one per core)
max_time: 200.0
scenario:
  sensors: documented                 # every sensor-error model at its documented values (IMU, range, baro,
                                      # Tello flow positioning, video link: frame loss and latency)
  level1_takeoff_delay: [60.0, 90.0]
  wind_speed: [0.0, 0.5]              # m/s, random direction
  gust_std: [0.0, 0.4]                # m/s, Ornstein-Uhlenbeck gusts
  image_latency: [0.0, 0.1]           # s, on top of the video link's
level1_stress:
  hold_before_descent: [0.0, 45.0]    # s hovering over its pad before the descent (compare_stress: 30)
  abort_probability: 0.3              # one go-around: down to abort_height, back up to cruise, land again
  abort_height: 0.3                   # m
  detour: [[1.8, 2.6], [-1.2, 2.6]]   # m, world: across Level II's view and back, at cruise height
  detour_probability: 0.3
eval_freq: 8192               # decisions between evaluations (EvalCallback, deterministic)
eval_episodes: 8              # each evaluation costs up to 8 x 180 decisions (about a minute on one core)
checkpoint_freq: 8192
ppo:
  learning_rate: 0.0003
  n_steps: 512                # per env: 1024 decisions (6-10 episodes) per update
  batch_size: 128
  n_epochs: 10
  gamma: 0.99                 # 1 s decisions: a ~100 s horizon (a wait is long)
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  net_arch: [64, 64]
  log_std_init: -0.5          # std 0.61
  action_mean_init: -1.25     # start waiting: a commit on about 2 % of the decisions (a positive action commits)
