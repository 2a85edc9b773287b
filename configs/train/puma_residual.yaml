# PUMA, residual torques on top of the paper's TT controller, with PPO. Every agent step (20 ms) the
# policy adds a * residual_scale (default 0.1 x each motor's torque limit: 30 N m on joints 1-3,
# 6 N m on 4-6) to the nominal law's torques; a = 0 is exactly the paper's TT. Training scenarios
# are drawn with randomize: true, worker i seeded seed + i; the held-out set is only evaluated.
# Why these settings: 750 agent steps per 15 s episode, so rollouts of 512 steps per worker (1024
# per update) and gamma 0.98 (a ~1 s horizon, the time scale of the tracking errors it can fix);
# log_std_init -2 (std 0.14: ~4 N m of exploration noise on the big joints) because the nominal
# controller already holds errors at the millimetre level and larger noise alone costs more than any
# residual can gain; a small learning rate for the same reason; VecNormalize on observations (raw SI
# quantities of very different scales) and rewards.
name: puma_residual
env_id: TargetTrack-PUMA-v0
env_kwargs:
  controller: target_tracking
  action_mode: residual
  episode_length: 15.0
  agent_dt: 0.02
  randomize: true
algorithm: PPO
policy: MlpPolicy
hyperparameters:
  learning_rate: 1.0e-4
  n_steps: 512
  batch_size: 256
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
policy_kwargs:
  net_arch: [64, 64]
  log_std_init: -2.0
total_timesteps: 1000000
n_envs: 2
seed: 0
normalize:
  norm_obs: true
  norm_reward: true
eval:
  heldout: puma
  eval_freq: 200000
checkpoint_freq: 100000
