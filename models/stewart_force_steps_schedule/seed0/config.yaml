# resolved by tt-train; see agents/config.py
name: stewart_force_steps_schedule
env_id: TargetTrack-Stewart-v0
env_kwargs:
  controller: hybrid
  gains: {kp: 13363.8, ki: 3.25898, kd: 327.192, c1: 0.0130013, c2: 0.196929}
  action_mode: gains
  gain_decades: 1.0
  agent_dt: 0.05
  gain_rate_limit: 4.0
  adaptation_obs: true
  obs_history: 4
  episode_length: 12.0
  randomize: force_steps
algorithm: PPO
total_timesteps: 300000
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
eval: {heldout: stewart-force_steps, eval_freq: 75000}
checkpoint_freq: 50000
reward_floor: -20.0
tune: {}
