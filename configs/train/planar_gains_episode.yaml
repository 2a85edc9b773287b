# planar, action-space study, mode gains_episode: the five TT gains K = K0 * 10**a, set once per episode from the start observation (a contextual bandit); a = 0 is the paper's TT.
# Written by scripts/make_action_space_configs.py (see its docstring); trained by `tt-curves train`,
# 3 seeds on the PUMA, 1 on the planar arm, into models/action-spaces/planar_gains_episode/seedS.
# Budget: 1000 episodes of 15 s simulated time for every mode (1000 agent steps of
# 15 s): the same simulated experience, the measure of what a robot would spend. 1000 lets the 16
# per-step runs (4 modes x 3 PUMA seeds + 4 planar) finish in about 90 min on the 2-core machine, two at a
# time (7-13 min each, well under the 30-min limit). Held-out cost is logged every
# 50 episodes and before training (eval.at_start): a learning curve only, never a model choice.
# Why these settings: the observation of the per-step modes, one decision per episode;
# learning_rate 0.001 and log_std_init -1 were chosen by
# `tt-curves search` on 16 validation scenarios of the training distribution (results/action-spaces/search.md;
# the planar arm reuses the PUMA's choice); gamma 0 (one decision per episode); VecNormalize on
# observations and rewards. No reward_floor: an early end is charged the rest of the episode at the
# worst-case cost rate, and a floor on the training reward would make ending early cheap again.
name: planar_gains_episode
env_id: TargetTrack-Planar-v0
env_kwargs:
  controller: target_tracking
  action_mode: gains
  episode_length: 15.0
  agent_dt: 15.0
  randomize: true
algorithm: PPO
policy: MlpPolicy
hyperparameters: {learning_rate: 0.001, n_steps: 10, batch_size: 20, n_epochs: 10, gamma: 0.0, gae_lambda: 1.0, clip_range: 0.2, ent_coef: 0.0}
policy_kwargs:
  net_arch: [64, 64]
  log_std_init: -1.0
total_timesteps: 1000
n_envs: 2
vec_env: batched
seed: 0
normalize: {norm_obs: true, norm_reward: true}
eval: {heldout: planar, eval_freq: 50, at_start: true}
checkpoint_freq: 50
