# stewart, friction_patches: a gain-scheduling agent (PPO) that sets the hybrid gains every 0.05 s.
# Written by scripts/make_schedule_configs.py from results/headroom/cells/stewart-friction_patches.json (see its
# docstring). The env's `gains` are the cell's best constant (tuned by tt-headroom on training
# scenarios, 768 episodes per law; never on the held-out set), so the action a = 0 is that
# constant and K = K_best * 10**(a * gain_decades): the agent can only add a schedule around it.
# Why these settings: gain_decades 1 (the schedule oracle's slopes stayed within it);
# gain_rate_limit 4 decades/s (0.2 decade per agent step) so that the gains cannot chatter
# at the agent rate; agent_dt 0.05 s (240 decisions per episode): fast enough for a patch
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
# Budget: 300000 agent steps = 1250 episodes (the limit is 30 min here).
name: stewart_friction_patches_schedule
env_id: TargetTrack-Stewart-v0
env_kwargs:
  controller: hybrid
  gains: {kp: 28886.9, ki: 1.21434, kd: 460.861, c1: 0.00817584, c2: 0.0415048}
  action_mode: gains
  gain_decades: 1.0
  agent_dt: 0.05
  gain_rate_limit: 4.0
  adaptation_obs: true
  obs_history: 4
  episode_length: 12.0
  randomize: friction_patches
algorithm: PPO
policy: MlpPolicy
hyperparameters: {learning_rate: 0.0003, n_steps: 1024, batch_size: 256, n_epochs: 10, gamma: 0.95, gae_lambda: 0.9,
  clip_range: 0.2, ent_coef: 0.0}
policy_kwargs:
  net_arch: [64, 64]
  log_std_init: -1.5
total_timesteps: 300000
n_envs: 2
seed: 0
normalize: {norm_obs: true, norm_reward: true}
eval: {heldout: stewart-friction_patches, eval_freq: 75000}
checkpoint_freq: 50000
reward_cap: 20.0
