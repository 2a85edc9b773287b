# resolved by tt-train; see agents/config.py
name: planar_impedance_variable
env_id: TargetTrack-Planar-v0
env_kwargs: {controller: target_tracking, action_mode: impedance_variable, episode_length: 15.0,
  agent_dt: 0.02, randomize: true}
algorithm: PPO
total_timesteps: 750000
policy: MlpPolicy
hyperparameters: {learning_rate: 0.0003, n_steps: 512, batch_size: 256, n_epochs: 10,
  gamma: 0.98, gae_lambda: 0.95, clip_range: 0.2, ent_coef: 0.0}
policy_kwargs:
  net_arch: [64, 64]
  log_std_init: -3.0
n_envs: 2
vec_env: batched
seed: 0
normalize: {norm_obs: true, norm_reward: true}
eval: {heldout: planar, eval_freq: 37500, at_start: true}
checkpoint_freq: 37500
reward_floor: null
reward_cap: 100.0
tune: {}
