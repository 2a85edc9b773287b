# resolved by tt-train; see agents/config.py
name: planar_gains_episode
env_id: TargetTrack-Planar-v0
env_kwargs: {controller: target_tracking, action_mode: gains, episode_length: 15.0,
  agent_dt: 15.0, randomize: true}
algorithm: PPO
total_timesteps: 1000
policy: MlpPolicy
hyperparameters: {learning_rate: 0.001, n_steps: 10, batch_size: 20, n_epochs: 10,
  gamma: 0.0, gae_lambda: 1.0, clip_range: 0.2, ent_coef: 0.0}
policy_kwargs:
  net_arch: [64, 64]
  log_std_init: -2.0
n_envs: 2
vec_env: batched
seed: 0
normalize: {norm_obs: true, norm_reward: true}
eval: {heldout: planar, eval_freq: 50, at_start: true}
checkpoint_freq: 50
reward_floor: null
reward_cap: 10.0
tune: {}
