# resolved by tt-train; see agents/config.py
name: planar_impedance_sac
env_id: TargetTrack-Planar-v0
env_kwargs: {controller: target_tracking, action_mode: impedance, episode_length: 15.0,
  agent_dt: 0.02, randomize: true}
algorithm: SAC
total_timesteps: 150000
policy: MlpPolicy
hyperparameters: {learning_rate: 0.0003, buffer_size: 200000, batch_size: 256, tau: 0.005,
  gamma: 0.98, train_freq: 8, gradient_steps: 8, learning_starts: 0, ent_coef: auto_0.1}
policy_kwargs:
  net_arch: [64, 64]
  log_std_init: -3.0
n_envs: 2
vec_env: batched
seed: 0
normalize: {norm_obs: true, norm_reward: true}
eval: {heldout: planar, eval_freq: 15000, at_start: true}
checkpoint_freq: 15000
reward_floor: null
reward_cap: 100.0
tune: {}
