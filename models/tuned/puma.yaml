# Constant gains found by tt-tune (agents/tune.py); gains are absolute, passed as the env's gains=.
# objective: mean cost (-return) of the best trial on its training scenarios, not the held-out set.
robot: puma
env_id: TargetTrack-PUMA-v0
controller: target_tracking
gains: {kp: 28.382062290947957, ki: 0.10022744013621931, kd: 0.047118352176495196,
  c1: 19999.104043006155, c2: 99.77211190142759}
env_kwargs: {controller: target_tracking, action_mode: gains, episode_length: 15.0,
  agent_dt: 15.0}
source: tt-tune (cmaes, 1024 trials x 8 training episodes, fixed scenarios, seed 0)
  on configs/train/puma_gains.yaml
budget_episodes: 8192
objective: 0.5119720884299804
sampler: cmaes
seed: 0
sampler_requested: cmaes
log10_multipliers: {kp: -0.5469560511252489, ki: -0.999013361619772, kd: -0.6278399017705225,
  c1: 0.9999805441052831, c2: 0.9990091651363227}
gain_decades: 1.0
episodes_per_trial: 8
n_trials: 1024
scenarios: fixed
config: configs/train/puma_gains.yaml
best_trial: 1005
wall_time_s: 267.08508026799973
