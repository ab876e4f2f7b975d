# Stage 2 of the learned Level II that WATCHES Level I (issue 16), the watching policy: the box features on.
# Both stage-2 trainings start from the same network, stage 1's (training/level2_ppo_watch_stage1_train.yaml:
# trained without the box, it lands by its clock) with its weights for every detector feature set to zero
# (init_zero_inputs), so both start flying exactly as stage 1 did, and get the same compute, side by side on a
# 2-core CPU, one core each. The only difference is whether the network sees the box. Stage 2's Level I is
# LATER than compare_stress's (take-off up to 60 s, a hold over its pad up to 45 s; 180 s episodes): with
# Level I landing anywhere from about 10 s to 150 s no landing time is both safe and quick, so a policy
# earns more by watching Level I than by its clock. compare_stress (up to 26 s and 30 s) is then a scenario
# it was not trained on.
# `marl-land baseline train --config training/level2_ppo_watch_train.yaml --seed 3` made the shipped weights.
# Paths: agent / model_out relative to agents/, out_dir relative to the working directory.
agent: level2_ppo_watch.yaml
model_out: null               # null: the agent file's params.model (agents/weights/level2_ppo_watch.zip)
out_dir: runs/baseline/level2_ppo_watch
seed: 0
total_timesteps: 400000       # decisions over all envs (0.25 s each); the wall-clock cap ends it first
time_limit_s: 2400            # s: wall-clock cap, one core
init_model: weights/level2_ppo_watch_stage1.zip
init_zero_inputs: [detector]  # every detector-derived feature's input weights: stage 1 never saw them
n_envs: 2                     # env i starts from seed + i (the eval env from seed + 99991)
vec_env: supersuit            # supersuit (PettingZoo ParallelEnv -> SuperSuit -> SB3), subproc or dummy
num_cpus: 1                   # supersuit: worker processes, 0/1 (in this process) or n_envs (one per core)
max_time: 180.0               # s per emulated episode: time for the late Level I below
# The stress scenario (experiments/compare_stress.yaml), keys over compare_level2's randomisation (start
# jitter kept); the emulated env models no occluder (its boxes and tag fixes ignore occlusion), so none here.
scenario:
  sensors: documented                 # every sensor-error model at its documented values (IMU, range, baro,
                                      # Tello flow positioning, video link: frame loss and latency)
  level1_takeoff_delay: [0.0, 60.0]   # s: LATER than compare_stress's 26 s, so that no clock is safe (stage 2)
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
eval_freq: 16384              # decisions between evaluations (EvalCallback, deterministic)
eval_episodes: 8              # 120 s episodes: each evaluation costs ~3400 decisions
checkpoint_freq: 20000
ppo:
  learning_rate: 0.0003
  n_steps: 1024               # per env
  batch_size: 256
  n_epochs: 10
  gamma: 0.99                 # 0.25 s decisions: a ~25 s horizon
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  net_arch: [64, 64]
  log_std_init: -0.5
