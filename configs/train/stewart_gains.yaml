# Stewart platform, episode-level gain tuning with PPO: one decision per episode (agent_dt =
# episode_length, 12 s), so each episode is one PPO sample of a contextual bandit: the policy maps
# the start observation (desired force, a noisy force reading) to the four TT-parallel gains kp,
# ki, kd, c_f for the whole episode, K = K0 * 10**(a * gain_decades), a = 0 being the paper's gains.
# Training scenarios are drawn with randomize: true (tt_envs.scenarios.DEFAULT_RANGES), worker i
# seeded seed + i. The held-out set (configs/heldout/stewart.yaml) is evaluated every eval_freq
# steps as a learning curve only: it never trains the agent, never picks the model (model.zip is
# the final one) and was not used to choose these settings (compared on validation scenarios
# drawn from the training distribution).
# Why these settings: one step per episode, so gamma and gae_lambda do not matter (gamma 0 makes the
# value target the reward itself); small rollouts (64 per worker, 128 per update) give 64 updates in
# the budget; log_std_init -0.5 (std 0.6 in action units = 0.6 decades of gain) explores widely at
# first; VecNormalize scales observations and rewards (costs differ 10x between scenarios);
# reward_floor -20 (training only) keeps the rare diverged or over-force episodes (-100 or worse)
# from swamping the reward statistics (without it the planar run ended 20 % worse on validation).
# Budget: 8192 episodes, about 18 min on the shared 2-core machine (limit: 30 min;
# a Stewart episode costs about 3x a PUMA one).
name: stewart_gains
env_id: TargetTrack-Stewart-v0
env_kwargs:
  controller: target_tracking
  action_mode: gains
  episode_length: 12.0
  agent_dt: 12.0
  randomize: true
algorithm: PPO
policy: MlpPolicy
hyperparameters:
  learning_rate: 1.0e-3
  n_steps: 64
  batch_size: 64
  n_epochs: 10
  gamma: 0.0
  gae_lambda: 1.0
  clip_range: 0.2
  ent_coef: 0.0
policy_kwargs:
  net_arch: [64, 64]
  log_std_init: -0.5
total_timesteps: 8192
n_envs: 2
seed: 0
normalize:
  norm_obs: true
  norm_reward: true
eval:
  heldout: stewart
  eval_freq: 2048
checkpoint_freq: 2048
reward_floor: -20.0
tune:
  episodes_per_trial: 8
  sampler: cmaes
