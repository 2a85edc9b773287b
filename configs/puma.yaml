# PUMA paper experiment (Table 4 arm; Table 5, Figs. 6-7). `tt-eval --suite puma` runs both cases.
#
# The paper's set-up: the hand presses a wall normal to x with 10 N while z follows 12 s of a
# sinusoid, then holds for 3 s; the other directions are held. The paper gives neither the amplitude
# nor the period: ours (env defaults) are z0 + 0.1 (1 + sin(pi t / 4 - pi / 2)) m, i.e. a 0.2 m
# stroke with the planar experiment's pi t / 4, ending at rest at t = 12 s. Wall: penalty contact
# 1e4 N/m, 30 N s/m (env defaults; the paper's "PISE" wall model is not given). Gains: the paper's,
# the env's nominal gains (tt_envs.robots.puma.env.GAINS, which the nominal policy uses).
# paper: Table 5, keyed by our metric names (tt_envs.metrics.error_summary): position_sum_z = "sum of
# X_e in z-direction", force_sum_x = "sum of F_e in x-direction". Their sample rate is unknown, so
# compare ratios and orderings.
suite: puma
env_id: TargetTrack-PUMA-v0
defaults:
  episode_length: 15.0
pairs:   # (HC case, TT case) whose error ratios HC/TT the report compares with the paper's
  - [ hc, tt ]
cases:
  - {case: hc, source: paper, controller: hybrid, kwargs: {},
     description: "Table 5 / Fig. 6: HC (Kp 6e3, Ki 3e2, Kd 4e2, c1 1.67e-2, c2 3.33e-3), 10 N along x, z sinusoid 12 s then hold 3 s",
     paper: {position_sum_z: 8.4, force_sum_x: 2.4e3}}
  - {case: tt, source: paper, controller: target_tracking, kwargs: {},
     description: "Table 5 / Fig. 7: TT (Kp 1e2, Ki 1, Kd 2e-1, c1 2e3, c2 1e1), 10 N along x, z sinusoid 12 s then hold 3 s",
     paper: {position_sum_z: 1.6e-4, force_sum_x: 7.2e2}}
