# The learned DECISION of issue 16 (agents/level2_ppo_decide.yaml, action: decision): the network only says when
# to go (the paper's State 1 -> State 2); until then the lander hovers at the vantage point, where Level I's pad
# and approach are in view, and once it commits it flies the rules' cruise to its zone and lands. Trained from
# scratch, beside its ablation without the box (training/level2_ppo_decide_no_box_train.yaml: the same config
# but the agent), with the same compute, side by side on a 2-core CPU, one core each. Level I is the late one
# of level2_ppo_watch_train.yaml (take-off up to 60 s, a hold over its pad up to 45 s, an aborted landing or a
# detour in 3 of 10 episodes; 180 s episodes): Level I lands anywhere from about 15 s to 150 s, so no decision
# time is both safe and quick, and the box is what can tell the network when Level I is down.
# `marl-land baseline train --config training/level2_ppo_decide_train.yaml --seed 5` made the shipped weights.
# Paths: agent / model_out relative to agents/, out_dir relative to the working directory.
agent: level2_ppo_decide.yaml
model_out: null               # null: the agent file's params.model (agents/weights/level2_ppo_decide.zip)
out_dir: runs/baseline/level2_ppo_decide
seed: 0
total_timesteps: 400000       # decisions over all envs (1 s each, until it commits); the wall-clock cap ends it first
time_limit_s: 3000            # s: wall-clock cap, one core
n_envs: 2                     # env i starts from seed + i (the eval env from seed + 99991)
vec_env: supersuit            # supersuit (PettingZoo ParallelEnv -> SuperSuit -> SB3), subproc or dummy
num_cpus: 1                   # supersuit: worker processes, 0/1 (in this process) or n_envs (one per core)
max_time: 180.0               # s per emulated episode: time for the late Level I below
# The stress scenario (experiments/compare_stress.yaml), keys over compare_level2's randomisation (start
# jitter kept); the emulated env models no occluder (its boxes and tag fixes ignore occlusion), so none here.
scenario:
  sensors: documented                 # every sensor-error model at its documented values (IMU, range, baro,
                                      # Tello flow positioning, video link: frame loss and latency)
  level1_takeoff_delay: [0.0, 60.0]   # s: LATER than compare_stress's 26 s, so that no clock is safe
  wind_speed: [0.0, 0.5]              # m/s, random direction
  gust_std: [0.0, 0.4]                # m/s, Ornstein-Uhlenbeck gusts
  image_latency: [0.0, 0.1]           # s, on top of the video link's
# The scripted Level I's stress behaviours (marl_land.baseline.emulated.Level1Stress), the values of
# agents/level1_stress.yaml, each drawn per episode:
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
