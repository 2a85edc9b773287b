# puma, action-space study, mode gains_episode, SAC: the five TT gains K = K0 * 10**a, set once per episode from the start observation (a contextual bandit); a = 0 is the paper's TT.
# Written by scripts/make_action_space_configs.py (see its docstring); trained by `tt-curves train`,
# 3 seeds on the PUMA, 1 on the planar arm, into models/action-spaces/puma_gains_episode_sac/seedS.
# Budget: 200 episodes of 15 s simulated time (200 agent steps of 15 s), every mode
# alike for SAC: the same simulated experience, the measure of what a robot would spend. Held-out
# cost is logged every 20 episodes and before training (eval.at_start): a
# learning curve only, never a model choice.
# Algorithm: SAC with the agent library's safe start (agents/safe_start.py: the untrained policy acts near zero with std
# exp(log_std_init), as PPO's does) and no uniform warm-up (learning_starts 0).
# Why these settings: the observation of the per-step modes, one decision per episode;
# learning_rate 0.001 and log_std_init -2 were chosen by
# `tt-curves search` on 16 validation scenarios of the training distribution (results/action-spaces/search.md;
# the planar arm reuses the PUMA's choice); gamma 0 (one decision per episode); VecNormalize on
# observations and rewards; reward_cap 10 (the bounded training reward: a step costs at most
# 10 per simulated second, a stop that for every second it cut off; see the script).
name: puma_gains_episode_sac
env_id: TargetTrack-PUMA-v0
env_kwargs:
  controller: target_tracking
  action_mode: gains
  episode_length: 15.0
  agent_dt: 15.0
  randomize: true
algorithm: SAC
policy: MlpPolicy
hyperparameters: {learning_rate: 0.001, buffer_size: 100000, batch_size: 64, tau: 0.02, gamma: 0.0, train_freq: 1, gradient_steps: 1, learning_starts: 0, ent_coef: auto_0.1}
policy_kwargs:
  net_arch: [64, 64]
  log_std_init: -2.0
total_timesteps: 200
n_envs: 2
vec_env: batched
seed: 0
normalize: {norm_obs: true, norm_reward: true}
eval: {heldout: puma, eval_freq: 20, at_start: true}
checkpoint_freq: 20
reward_cap: 10.0
