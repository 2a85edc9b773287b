# resolved by tt-train; see agents/config.py
name: puma_force_steps_schedule
env_id: TargetTrack-PUMA-v0
env_kwargs:
  controller: target_tracking
  gains: {kp: 27.6973, ki: 0.053618, kd: 0.118354, c1: 147771.0, c2: 279.501}
  action_mode: gains
  gain_decades: 1.0
  agent_dt: 0.05
  gain_rate_limit: 4.0
  adaptation_obs: true
  obs_history: 4
  episode_length: 15.0
  randomize: force_steps
algorithm: PPO
total_timesteps: 450000
policy: MlpPolicy
hyperparameters: {learning_rate: 0.0003, n_steps: 1024, batch_size: 256, n_epochs: 10,
  gamma: 0.95, gae_lambda: 0.9, clip_range: 0.2, ent_coef: 0.0}
policy_kwargs:
  net_arch: [64, 64]
  log_std_init: -1.5
n_envs: 2
vec_env: batched
seed: 0
normalize: {norm_obs: true, norm_reward: true}
eval: {heldout: puma-force_steps, eval_freq: 112500}
checkpoint_freq: 75000
reward_floor: -20.0
tune: {}
