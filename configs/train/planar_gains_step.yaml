# planar, action-space study, mode gains_step, PPO: the five TT gains K = K0 * 10**a (kp, ki, kd, c1, c2; K0 the paper's), set every agent step; a = 0 is the paper's TT.
# Written by scripts/make_action_space_configs.py (see its docstring); trained by `tt-curves train`,
# 3 seeds on the PUMA, 1 on the planar arm, into models/action-spaces/planar_gains_step/seedS.
# Budget: 1000 episodes of 15 s simulated time (750000 agent steps of 0.02 s), every mode
# alike for PPO: the same simulated experience, the measure of what a robot would spend. Held-out
# cost is logged every 50 episodes and before training (eval.at_start): a
# learning curve only, never a model choice.
# Algorithm: PPO.
# Why these settings: one agent step (0.02 s) and observation for all per-step modes so that only the action differs;
# learning_rate 0.0003 and log_std_init -2 were chosen by
# `tt-curves search` on 16 validation scenarios of the training distribution (results/action-spaces/search.md;
# the planar arm reuses the PUMA's choice); gamma 0.98 (a ~1 s horizon: the time scale of the tracking errors); VecNormalize on
# observations and rewards; reward_cap 10 (the bounded training reward: a step costs at most
# 10 per simulated second, a stop that for every second it cut off; see the script).
name: planar_gains_step
env_id: TargetTrack-Planar-v0
env_kwargs:
  controller: target_tracking
  action_mode: gains
  episode_length: 15.0
  agent_dt: 0.02
  randomize: true
algorithm: PPO
policy: MlpPolicy
hyperparameters: {learning_rate: 0.0003, n_steps: 512, batch_size: 256, n_epochs: 10, gamma: 0.98, gae_lambda: 0.95, clip_range: 0.2, ent_coef: 0.0}
policy_kwargs:
  net_arch: [64, 64]
  log_std_init: -2.0
total_timesteps: 750000
n_envs: 2
vec_env: batched
seed: 0
normalize: {norm_obs: true, norm_reward: true}
eval: {heldout: planar, eval_freq: 37500, at_start: true}
checkpoint_freq: 37500
reward_cap: 10.0
