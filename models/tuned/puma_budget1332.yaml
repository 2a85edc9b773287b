# Constant gains found by tt-tune (agents/tune.py); gains are absolute, passed as the env's gains=.
# objective: mean cost (-return) of the best trial on its training scenarios, not the held-out set.
robot: puma
env_id: TargetTrack-PUMA-v0
controller: target_tracking
gains: {kp: 19.346129815415463, ki: 0.1995974078145594, kd: 0.06741649841959041, c1: 18547.239670203922,
  c2: 94.45680886236309}
env_kwargs: {controller: target_tracking, action_mode: gains, episode_length: 15.0,
  agent_dt: 15.0}
source: tt-tune (cmaes, 166 trials x 8 training episodes, fixed scenarios, seed 0)
  on configs/train/puma_gains.yaml
budget_episodes: 1328
objective: 0.5249684965017829
sampler: cmaes
seed: 0
sampler_requested: cmaes
log10_multipliers: {kp: -0.7134059023721719, ki: -0.6998451032247155, kd: -0.47226380393915557,
  c1: 0.9672492883571189, c2: 0.9752332692432535}
gain_decades: 1.0
episodes_per_trial: 8
n_trials: 166
scenarios: fixed
config: configs/train/puma_gains.yaml
best_trial: 114
wall_time_s: 96.71353037299923
