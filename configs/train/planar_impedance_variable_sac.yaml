# planar, action-space study, mode impedance_variable, SAC: task-space impedance with variable stiffness: target moves and a per-axis stiffness kp * 10**a (robosuite's variable_kp); a = 0 holds the start pose.
# Written by scripts/make_action_space_configs.py (see its docstring); trained by `tt-curves train`,
# 3 seeds on the PUMA, 1 on the planar arm, into models/action-spaces/planar_impedance_variable_sac/seedS.
# Budget: 200 episodes of 15 s simulated time (150000 agent steps of 0.02 s), every mode
# alike for SAC: the same simulated experience, the measure of what a robot would spend. Held-out
# cost is logged every 20 episodes and before training (eval.at_start): a
# learning curve only, never a model choice.
# Algorithm: SAC with the agent library's safe start (agents/safe_start.py: the untrained policy acts near zero with std
# exp(log_std_init), as PPO's does) and no uniform warm-up (learning_starts 0).
# Why these settings: one agent step (0.02 s) and observation for all per-step modes so that only the action differs;
# learning_rate 0.001 and log_std_init -3 were chosen by
# `tt-curves search` on 16 validation scenarios of the training distribution (results/action-spaces/search.md;
# the planar arm reuses the PUMA's choice); gamma 0.98 (a ~1 s horizon: the time scale of the tracking errors); VecNormalize on
# observations and rewards; reward_cap 100 (the bounded training reward: a step costs at most
# 100 per simulated second, a stop that for every second it cut off; see the script).
name: planar_impedance_variable_sac
env_id: TargetTrack-Planar-v0
env_kwargs:
  controller: target_tracking
  action_mode: impedance_variable
  episode_length: 15.0
  agent_dt: 0.02
  randomize: true
algorithm: SAC
policy: MlpPolicy
hyperparameters: {learning_rate: 0.001, buffer_size: 200000, batch_size: 256, tau: 0.005, gamma: 0.98, train_freq: 8, gradient_steps: 8, learning_starts: 0, ent_coef: auto_0.1}
policy_kwargs:
  net_arch: [64, 64]
  log_std_init: -3.0
total_timesteps: 150000
n_envs: 2
vec_env: batched
seed: 0
normalize: {norm_obs: true, norm_reward: true}
eval: {heldout: planar, eval_freq: 15000, at_start: true}
checkpoint_freq: 15000
reward_cap: 100.0
