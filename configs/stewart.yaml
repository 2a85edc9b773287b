# Stewart platform paper experiment (Table 8, Figs. 9-10, appendix). `tt-eval --suite stewart`.
#
# The set-up is the paper's: H starts at (0, 0, 1) on the plane z = 1 (F_z = 100 (z - 1), our sign),
# x = 0.2 (1 + sin(pi t / 4)), y = 0, orientation 0, F_z = 10 N, 12 s, S = diag(1, 1, 0, 1, 1, 1).
# hc/tt read the pose from numerical forward kinematics on the simulated leg lengths (what a real
# platform has; it also puts the FK cost into the report's "Controller cost" section); hc-sim/tt-sim
# are the same experiment with the pose read from the simulator (a perfect pose sensor), to show that
# the FK changes nothing but the cost.
#
# paper: Table 8's per-axis sums, keyed by our metric names (tt_envs.metrics.error_summary):
#   Sum of x_e -> position_sum_x, y_e -> position_sum_y, F_e -> force_sum_z,
#   phi_e -> position_sum_rx, theta_e -> position_sum_ry, psi_e -> position_sum_rz.
# Angle mapping: Table 8 lists phi, theta, psi in the x, y, z row order with the aerospace names
# (roll phi about x, pitch theta about y, yaw psi about z). The geometry of Tables 6-7 is symmetric
# under the mirror y -> -y, and so is this task (motion along x, force along z), so the only rotation
# it can excite is about y: the one nonzero angle sum (theta_e: HC 0.0012, TT 11.0496) must be the
# rotation about y (our ry). The appendix's B matrix names its angles the other way (theta about x,
# phi about y); under that reading Table 8's nonzero entry would be a rotation the task cannot cause.
# Our angles are the appendix's XYZ Euler angles, errors mapped through B (ry is the pitch).
# The paper's sample rate is unknown: compare ratios (HC/TT) and orderings, not absolute sums.
suite: stewart
env_id: TargetTrack-Stewart-v0
defaults:
  episode_length: 12.0
pairs:   # (HC case, TT case) whose error ratios HC/TT the report compares with the paper's
  - [ hc, tt ]
  - [ hc-sim, tt-sim ]
cases:
  - {case: hc, source: paper, controller: hybrid, kwargs: {pose_source: fk},
     description: "Table 8 / Fig. 10: HC (Eq. 4, J = (J^-1)^-1), pose from numerical FK on the leg lengths",
     paper: {position_sum_x: 5.0984, position_sum_y: 0, force_sum_z: 2.3428,
             position_sum_rx: 0, position_sum_ry: 0.0012, position_sum_rz: 0}}
  - {case: tt, source: paper, controller: target_tracking, kwargs: {pose_source: fk},
     description: "Table 8 / Fig. 9: TT (appendix, paper gains), pose from numerical FK on the leg lengths",
     paper: {position_sum_x: 44.6526, position_sum_y: 0, force_sum_z: 174.4670,
             position_sum_rx: 0, position_sum_ry: 11.0496, position_sum_rz: 0}}
  - {case: hc-sim, source: defined, controller: hybrid, kwargs: {pose_source: simulator},
     description: "as hc, pose read from the simulator (perfect pose sensor; our addition)",
     paper: {position_sum_x: 5.0984, position_sum_y: 0, force_sum_z: 2.3428,
             position_sum_rx: 0, position_sum_ry: 0.0012, position_sum_rz: 0}}
  - {case: tt-sim, source: defined, controller: target_tracking, kwargs: {pose_source: simulator},
     description: "as tt, pose read from the simulator (perfect pose sensor; our addition)",
     paper: {position_sum_x: 44.6526, position_sum_y: 0, force_sum_z: 174.4670,
             position_sum_rx: 0, position_sum_ry: 11.0496, position_sum_rz: 0}}
