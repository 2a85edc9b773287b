# Constant gains found by tt-tune (agents/tune.py); gains are absolute, passed as the env's gains=.
# objective: mean cost (-return) of the best trial on its training scenarios, not the held-out set.
robot: planar
env_id: TargetTrack-Planar-v0
controller: target_tracking
gains: {kp: 3.7789611779476866, ki: 199.75005876008407, kd: 0.002108857219054847,
  c1: 19999.896285213326, c2: 246.53564305347763}
env_kwargs: {controller: target_tracking, action_mode: gains, episode_length: 15.0,
  agent_dt: 15.0}
source: tt-tune (cmaes, 1024 trials x 8 training episodes, fixed scenarios, seed 0)
  on configs/train/planar_gains.yaml
budget_episodes: 8192
objective: 0.4526258762927834
sampler: cmaes
seed: 0
sampler_requested: cmaes
log10_multipliers: {kp: -0.12159757399341542, ki: 0.9994569200776249, kd: -0.6759528233310321,
  c1: 0.9999977478561832, c2: 0.39187971656417875}
gain_decades: 1.0
episodes_per_trial: 8
n_trials: 1024
scenarios: fixed
config: configs/train/planar_gains.yaml
best_trial: 854
wall_time_s: 248.98954654299996
