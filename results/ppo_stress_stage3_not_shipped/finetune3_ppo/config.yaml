# Training of the learned Level II (marl_land.baseline.train.PPOTrainConfig): PPO (Stable-Baselines3) on the
# emulated env (marl_land.baseline.emulated: no rendering, perception emulated from ground truth with an error
# model fitted to the real pipeline), as a PettingZoo ParallelEnv (marl_land.baseline.parallel) vectorised by
# SuperSuit. It trains under stress (issue 16), so that the policy watches Level I instead of timing its
# arrival: the documented sensor errors, compare_stress's late Level I take-off, gusts and image latency
# (`scenario:`), and a scripted Level I that hovers up to 30 s over its pad, aborts one landing in three and
# crosses Level II's view on a detour in three (`level1_stress:`). The evaluation env flies the same.
# `marl-land baseline train` (this file is the default --config).
# Paths: agent / model_out relative to agents/, out_dir relative to the working directory.
agent: level2_ppo.yaml        # features, actions and the decision period come from the agent file
model_out: /work/main/runs/ppo_v5/ft3_level2_ppo.zip
out_dir: runs/ppo_v5/ft3_level2_ppo
seed: 0
total_timesteps: 400000       # decisions over all envs (0.25 s each); the wall-clock cap ends it first
time_limit_s: 1800            # s: wall-clock cap; both shipped trainings ran side by side on a 2-core
                              # CPU, one core each: the same compute for the policy and its ablation
# A fine-tune: from scratch under stress, 65k decisions (55 min a core) learned to hover to the time limit
# (never landing is safe); the unstressed model (weights/level2_ppo_unstressed.zip, its model card) lands.
init_model: weights/level2_ppo.zip
# The shipped weights took two runs of this file (model card): as it is, then from that run's model
# (init_model: its zip) with --seed 1 --time-limit 5400.
n_envs: 2                     # env i starts from seed + i (the eval env from seed + 99991)
vec_env: supersuit            # supersuit (PettingZoo ParallelEnv -> SuperSuit -> SB3), subproc or dummy
num_cpus: 1                   # supersuit: worker processes, 0/1 (in this process) or n_envs (one per core)
max_time: 120.0               # s per emulated episode (compare_stress's: time for a late, stressed Level I)
# The stress scenario (experiments/compare_stress.yaml), keys over compare_level2's randomisation (start
# jitter kept); the emulated env models no occluder (its boxes and tag fixes ignore occlusion), so none here.
scenario:
  sensors: documented                 # every sensor-error model at its documented values (IMU, range, baro,
                                      # Tello flow positioning, video link: frame loss and latency)
  level1_takeoff_delay: [0.0, 26.0]   # s: Level I leaves up to 23 s after Level II's 3 s take-off delay
  wind_speed: [0.0, 0.5]              # m/s, random direction
  gust_std: [0.0, 0.4]                # m/s, Ornstein-Uhlenbeck gusts
  image_latency: [0.0, 0.1]           # s, on top of the video link's
# The scripted Level I's stress behaviours (marl_land.baseline.emulated.Level1Stress), the values of
# agents/level1_stress.yaml, each drawn per episode:
level1_stress:
  hold_before_descent: [0.0, 30.0]    # s hovering over its pad before the descent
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
