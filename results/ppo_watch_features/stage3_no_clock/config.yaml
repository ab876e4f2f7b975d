# Stage 3 as run (measured, not shipped; the model card): marl-land baseline train --config results/ppo_v6/stage3_no_clock/config.yaml
# --seed 4, stopped by hand at 65 536 decisions (17 min on 2 cores): it never landed in its evaluations. It ran with
# an agent file equal to agents/level2_ppo_watch.yaml with clock_feature: false, written here as agent_params.
agent: level2_ppo_watch.yaml
agent_params: {clock_feature: false}
model_out: /tmp/level2_ppo_watch_no_clock.zip  # scratch: not shipped
out_dir: runs/baseline/level2_ppo_watch_no_clock
seed: 4
total_timesteps: 400000       # decisions over all envs (0.25 s each); the wall-clock cap ends it first
time_limit_s: 2400            # s: wall-clock cap, two cores
init_model: weights/level2_ppo_watch.zip
n_envs: 2                     # env i starts from seed + i (the eval env from seed + 99991)
vec_env: supersuit            # supersuit (PettingZoo ParallelEnv -> SuperSuit -> SB3), subproc or dummy
num_cpus: 2                   # supersuit: worker processes, 0/1 (in this process) or n_envs (one per core)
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
watch_reward: 0.05            # per s while Level I flies in Level II's image: pays back waiting's time cost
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
