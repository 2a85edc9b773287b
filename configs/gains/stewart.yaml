# Nominal gains of TargetTrack-Stewart-v0. The environment's nominal gains are the constants
# tt_envs.envs.stewart.NOMINAL_GAINS; tests/test_stewart_env.py keeps this file and them equal.
# Units: the outputs are leg forces (N), so kp is N per metre of (virtual) leg-length error, kd N s/m,
# ki N/(m s); c_f is m/N (TT's virtual displacement per N of force error); c1, c2 are dimensionless
# (HC's force loop adds kp c1 J^T F_e and ki c2 J^T ∫F_e, leg forces per J^T of task force).
#
# target_tracking (appendix / Eq. 6): the paper's Kp = 100, Kd = 10, Ki = 1, c_F = -0.05. The paper
#   writes forces as the reaction (F_z^a = -100 (z^a - 1)); ours is the wrench the tool exerts on the
#   surface, F_ours = -F_paper for the desired and the actual force alike, so F_e flips sign and the
#   same law has c_f = +0.05.
# hybrid (Eq. 4, J = (J^-1)^-1): the paper gives no HC gains for the platform; chosen here. kp, kd, ki
#   equal TT's, so both laws have the same position loop (J^-1 S X_e, J^-1 S V_e) and differ only in
#   the force loop; c1 = c2 = c_f * sum_i w_iz^2 at home = 0.05 * 4.696 = 0.235, so that HC's force-loop
#   gains (wrench per N of F_e through J^T) equal at the home pose those of TT's virtual displacement
#   c_f F_e through kp J^-T J^-1.
# position: HC with S = I (z held at the plane, no force); the hybrid gains.
robot: stewart
env_id: TargetTrack-Stewart-v0
source: "target_tracking: paper appendix (c_F sign converted); hybrid, position: chosen here (above)"
target_tracking:
  kp: 100.0
  ki: 1.0
  kd: 10.0
  c_f: 0.05
hybrid:
  kp: 100.0
  ki: 1.0
  kd: 10.0
  c1: 0.235
  c2: 0.235
position:
  kp: 100.0
  ki: 1.0
  kd: 10.0
  c1: 0.235
  c2: 0.235
