# Training of the learned Level II (marl_land.baseline.train.PPOTrainConfig): PPO (Stable-Baselines3) on the
# emulated env (marl_land.baseline.emulated: no rendering, perception emulated from ground truth with an error
# model fitted to the real pipeline), as a PettingZoo ParallelEnv (marl_land.baseline.parallel) vectorised by
# SuperSuit. `marl-land baseline train` (this file is the default --config).
# Paths: agent / model_out relative to agents/, out_dir relative to the working directory.
agent: level2_ppo.yaml        # features, actions and the decision period come from the agent file
model_out: null               # null: the agent file's params.model (weights/level2_ppo.zip)
out_dir: runs/baseline/level2_ppo
seed: 0
total_timesteps: 200000       # decisions over all envs (0.25 s each)
time_limit_s: 1200            # s: wall-clock cap of the training (2-core CPU)
n_envs: 2                     # env i starts from seed + i (the eval env from seed + 99991)
vec_env: supersuit            # supersuit (PettingZoo ParallelEnv -> SuperSuit -> SB3), subproc or dummy
num_cpus: 2                   # supersuit: worker processes, 0/1 (in this process) or n_envs (one per core)
max_time: 60.0                # s per emulated episode
eval_freq: 10000              # decisions between evaluations (EvalCallback, deterministic)
eval_episodes: 10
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
