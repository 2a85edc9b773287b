# Constant gains found by tt-tune (agents/tune.py); gains are absolute, passed as the env's gains=.
# objective: mean cost (-return) of the best trial on its training scenarios, not the held-out set.
robot: stewart
env_id: TargetTrack-Stewart-v0
controller: target_tracking
gains: {kp: 999.9927750534131, ki: 9.9817383194076, kd: 90.06151348371515, c_f: 0.03342722474506113}
env_kwargs: {controller: target_tracking, action_mode: gains, episode_length: 12.0,
  agent_dt: 12.0}
source: tt-tune (cmaes, 1024 trials x 8 training episodes, fixed scenarios, seed 0)
  on configs/train/stewart_gains.yaml
budget_episodes: 8192
objective: 6.806773728288268
sampler: cmaes
seed: 0
sampler_requested: cmaes
log10_multipliers: {kp: 0.9999968622342301, ki: 0.9992061802438923, kd: 0.9545392410069158,
  c_f: -0.17486968302127892}
gain_decades: 1.0
episodes_per_trial: 8
n_trials: 1024
scenarios: fixed
config: configs/train/stewart_gains.yaml
best_trial: 848
wall_time_s: 1066.0174547589995
