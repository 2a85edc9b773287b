# Planar paper cases (Tables 1-3, Fig. 4). `tt-eval --suite planar` runs every case below.
#
# source: paper         - the paper's text gives the set-up (the Table 3 run).
#         reconstructed - the case is in Table 2 but Table 1, which defined it, is lost; the set-up is
#                         our reading of the text, stated in `description`.
#         defined       - the text says nothing of the set-up (cases 7, 8): ours.
# Common to cases 1-8 (reconstructed from "a constant hand velocity of 0.4 m/s is defined"): the hand
# strokes back and forth along the wall (y) over 0.4 m at 0.4 m/s for 12 s. Position-only cases hold
# x at the wall face (so they press nothing on a flat wall); force-only cases command 10 N along x
# and zero force/moment in y and theta. The Table 3 run is the paper's own: the sinusoid
# y = y0 + 0.2 (1 + sin(pi t / 4 - pi / 2)) for 12 s, then hold for 3 s (our choice of 3 s).
# paper: the paper's error functions, keyed by our metric names (tt_envs.metrics.error_summary):
# force_sum = E_F, position_sum = E_X. Their sample rate is unknown, so compare ratios and orderings.
suite: planar
env_id: TargetTrack-Planar-v0
defaults:
  trajectory: constant_velocity
  episode_length: 12.0
pairs:   # (HC case, TT case) whose error ratios HC/TT the report compares with the paper's
  - [ "3", "4" ]
  - [ "3pd", "4pd" ]
  - [ "3fd", "4fd" ]
  - [ "5", "6" ]
  - [ "7", "8" ]
  - [ "table3-hc", "table3-tt" ]
cases:
  - {case: "1", source: reconstructed, controller: position, kwargs: {},
     description: "position control (S = I) along a flat wall", paper: {force_sum: 0, position_sum: 156.4}}
  - {case: "1pd", source: reconstructed, controller: position, kwargs: {surface: ramp},
     description: "position control over the ramp (position disturbance)", paper: {force_sum: 0, position_sum: 612.5}}
  - {case: "2", source: reconstructed, controller: force, kwargs: {},
     description: "force control (S = 0), 10 N on a flat wall", paper: {force_sum: 656.8, position_sum: 0}}
  - {case: "2fd", source: reconstructed, controller: force, kwargs: {disturbance: force},
     description: "force control with 5 N, 1 Hz force on link 3", paper: {force_sum: 2638, position_sum: 0}}
  - {case: "3", source: reconstructed, controller: hybrid, kwargs: {},
     description: "HC, flat wall, hand angle 0", paper: {force_sum: 2409, position_sum: 124.7}}
  - {case: "4", source: reconstructed, controller: target_tracking, kwargs: {},
     description: "TT, flat wall, hand angle 0", paper: {force_sum: 873.5, position_sum: 0.3463}}
  - {case: "3pd", source: reconstructed, controller: hybrid, kwargs: {surface: ramp},
     description: "HC over the ramp (1 cm, 5 cm slopes, 5 cm top)", paper: {force_sum: 6009, position_sum: 151.6}}
  - {case: "4pd", source: reconstructed, controller: target_tracking, kwargs: {surface: ramp},
     description: "TT over the ramp", paper: {force_sum: 3856, position_sum: 0.9487}}
  - {case: "3fd", source: reconstructed, controller: hybrid, kwargs: {disturbance: force},
     description: "HC with 5 N, 1 Hz force on link 3", paper: {force_sum: 5157, position_sum: 200.2}}
  - {case: "4fd", source: reconstructed, controller: target_tracking, kwargs: {disturbance: force},
     description: "TT with 5 N, 1 Hz force on link 3", paper: {force_sum: 3453, position_sum: 0.4684}}
  - {case: "5", source: reconstructed, controller: hybrid, kwargs: {hand_angle: 1.0471975511965976},
     description: "HC, hand at pi/3 to the wall normal", paper: {force_sum: 3665, position_sum: 274.0}}
  - {case: "6", source: reconstructed, controller: target_tracking, kwargs: {hand_angle: 1.0471975511965976},
     description: "TT, hand at pi/3 to the wall normal", paper: {force_sum: 2771, position_sum: 0.3489}}
  - {case: "7", source: defined, controller: hybrid,
     kwargs: {hand_angle: 1.0471975511965976, surface: ramp, disturbance: force},
     description: "HC, hand at pi/3, ramp and force disturbance together (not in the text; our definition)",
     paper: {force_sum: 17740, position_sum: 4795}}
  - {case: "8", source: defined, controller: target_tracking,
     kwargs: {hand_angle: 1.0471975511965976, surface: ramp, disturbance: force},
     description: "TT, hand at pi/3, ramp and force disturbance together (not in the text; our definition)",
     paper: {force_sum: 2539, position_sum: 3.301}}
  - {case: "table3-hc", source: paper, controller: hybrid,
     kwargs: {trajectory: sinusoid, episode_length: 15.0},
     description: "Table 3 / Fig. 4: HC, sinusoid 12 s then hold, flat wall", paper: {force_sum: 2198, position_sum: 58.22}}
  - {case: "table3-tt", source: paper, controller: target_tracking,
     kwargs: {trajectory: sinusoid, episode_length: 15.0},
     description: "Table 3 / Fig. 4: TT, sinusoid 12 s then hold, flat wall", paper: {force_sum: 970.0, position_sum: 0.4402}}
