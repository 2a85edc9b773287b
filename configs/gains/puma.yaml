# The paper's PUMA gains (the captions of Figs. 6 and 7; docs/design.md, Control laws). The environment's
# nominal gains are the constants tt_envs.envs.puma.NOMINAL_GAINS; tests/test_puma_env.py keeps this
# file and them equal. Names are the control laws' (tt_envs.control.laws):
#   hybrid (Eq. 4): kp, kd, ki act on the joint-space position loop J^-1 S X_e (N m/rad, N m s/rad,
#                   N m/(rad s)); the force loop's gains are kp c1 = 100 and ki c2 = 1.
#   target_tracking (Eq. 5): kp, ki, kd act on the force error (N/N, 1/s, s); c1 is the virtual
#                   spring (N/m; N m/rad on the orientation axes), c2 the virtual damper (N s/m).
# As the paper notes, the force loops are the same in both: kp_TT = kp_HC c1_HC, ki_TT = ki_HC c2_HC.
# The paper's force sign is ours (+10 N pushes into the wall); no conversion is needed for these gains.
robot: puma
env_id: TargetTrack-PUMA-v0
source: "paper, Fig. 6 caption (HC) and Fig. 7 caption (TT)"
hybrid:
  kp: 6.0e+3
  ki: 3.0e+2
  kd: 4.0e+2
  c1: 1.67e-2
  c2: 3.33e-3
target_tracking:
  kp: 1.0e+2
  ki: 1.0
  kd: 2.0e-1
  c1: 2.0e+3
  c2: 1.0e+1
