# puma, surface_edges: a gain-scheduling agent (PPO) that sets the target_tracking gains every 0.05 s.
# Written by scripts/make_schedule_configs.py from results/headroom/cells/puma-surface_edges.json (see its
# docstring). The env's `gains` are the cell's best constant (tuned by tt-headroom on training
# scenarios, 768 episodes per law; never on the held-out set), so the action a = 0 is that
# constant and K = K_best * 10**(a * gain_decades): the agent can only add a schedule around it.
# Why these settings: gain_decades 1 (the schedule oracle's slopes stayed within it);
# gain_rate_limit 4 decades/s (0.2 decade per agent step) so that the gains cannot chatter
# at the agent rate; agent_dt 0.05 s (300 decisions per episode): fast enough for a patch
# crossing or a burst (a few hundred ms), slow enough that one decision's effect shows in its reward;
# adaptation_obs with obs_history 4 (a frame stack of the adapt block, 4 x 0.05 s of
# memory); gamma 0.95 (a ~1 s horizon: the force loop's settling time); log_std_init
# -1.5 (std 0.22 in action units = 0.22 decades of exploration: larger noise alone
# costs more than a schedule can win); VecNormalize on observations (SI quantities of very different
# scales) and rewards; reward_cap 20 (training only, per simulated second) bounds a stop's charge at 20 per
# second it cut off: a rare stop does not swamp the reward statistics, and stopping stays dearer than
# finishing (the models in models/ were trained with 0.4's reward_floor -20). Settings were chosen
# before training, from the oracle's time scales, not on
# the held-out set, which is only evaluated (a learning curve; model.zip is the final model).
# Budget: 450000 agent steps = 1500 episodes (the limit is 30 min here).
name: puma_surface_edges_schedule
env_id: TargetTrack-PUMA-v0
env_kwargs:
  controller: target_tracking
  gains: {kp: 34.4561, ki: 0.0517363, kd: 0.114942, c1: 37501.7, c2: 288.935}
  action_mode: gains
  gain_decades: 1.0
  agent_dt: 0.05
  gain_rate_limit: 4.0
  adaptation_obs: true
  obs_history: 4
  episode_length: 15.0
  randomize: surface_edges
algorithm: PPO
policy: MlpPolicy
hyperparameters: {learning_rate: 0.0003, n_steps: 1024, batch_size: 256, n_epochs: 10, gamma: 0.95, gae_lambda: 0.9,
  clip_range: 0.2, ent_coef: 0.0}
policy_kwargs:
  net_arch: [64, 64]
  log_std_init: -1.5
total_timesteps: 450000
n_envs: 2
seed: 0
normalize: {norm_obs: true, norm_reward: true}
eval: {heldout: puma-surface_edges, eval_freq: 112500}
checkpoint_freq: 75000
reward_cap: 20.0
