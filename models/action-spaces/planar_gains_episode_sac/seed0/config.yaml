# resolved by tt-train; see agents/config.py
name: planar_gains_episode_sac
env_id: TargetTrack-Planar-v0
env_kwargs: {controller: target_tracking, action_mode: gains, episode_length: 15.0,
  agent_dt: 15.0, randomize: true}
algorithm: SAC
total_timesteps: 200
policy: MlpPolicy
hyperparameters: {learning_rate: 0.001, buffer_size: 100000, batch_size: 64, tau: 0.02,
  gamma: 0.0, train_freq: 1, gradient_steps: 1, learning_starts: 0, ent_coef: auto_0.1}
policy_kwargs:
  net_arch: [64, 64]
  log_std_init: -2.0
n_envs: 2
vec_env: batched
seed: 0
normalize: {norm_obs: true, norm_reward: true}
eval: {heldout: planar, eval_freq: 20, at_start: true}
checkpoint_freq: 20
reward_floor: null
reward_cap: 10.0
tune: {}
