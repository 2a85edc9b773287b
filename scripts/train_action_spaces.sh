#!/usr/bin/env bash
# The action-space study's runs (configs/train/{puma,planar}_MODE[_sac].yaml, written by
# scripts/make_action_space_configs.py: seven modes, PPO and SAC): 3 seeds on the PUMA, 1 on the planar
# arm, into ROOT/NAME/seedS (default models/action-spaces: the 0.5 re-run, committed run by run as its legs
# finish), as two streams at once (one per core of the 2-core machine; each run's two envs share its core
# with the learner). The PUMA's runs come first (the issue's acceptance is on them).
#
# Resumable, in legs: run it again after an interruption (or in the next session) and `tt-curves train`
# skips finished seeds and continues the others from their last checkpoint (ROOT/NAME/seedS/checkpoints).
# Checkpoints are not committed, so a leg that must survive a fresh clone commits each finished run
# (git add -f ROOT/NAME/seedS without its checkpoints/ and tb/, which .gitignore leaves out): a fresh clone
# then skips those and starts the rest. STREAMS=a or b runs one stream only (to leave a core free). Then:
#   tt-curves baselines --robot puma planar && tt-curves report --runs ROOT     # results/action-spaces/
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${BIN:-.venv/bin}
ROOT=${ROOT:-models/action-spaces}
STREAMS=${STREAMS:-ab}
stream() {
  for job in "$@"; do
    cfg=${job%%:*}; seeds=${job#*:}
    # shellcheck disable=SC2086
    "$BIN/tt-curves" train --config "configs/train/$cfg.yaml" --seeds $seeds --root "$ROOT" --quiet
  done
}
# The bounded reward's ablation: gains per episode without it (the issue asks for both).
ablation() {
  "$BIN/tt-curves" train --config configs/train/puma_gains_episode.yaml --seeds 0 1 2 --root "$ROOT" --quiet \
    --set name=puma_gains_episode_uncapped reward_cap=null
}
# Gains per episode at the best constant's budget: tuned TT's search spent 1536 simulated episodes
# (results/action-spaces/baselines.json), so both algorithms also train that long (same settings, held-out
# curve every 64 episodes): the comparison the constant deserves, beside the study's per-algorithm budget.
budget_matched() {
  for cfg in puma_gains_episode_sac puma_gains_episode; do
    "$BIN/tt-curves" train --config "configs/train/$cfg.yaml" --seeds 0 1 2 --root "$ROOT" --quiet \
      --set name="${cfg/gains_episode/gains_episode_1536}" total_timesteps=1536 eval.eval_freq=64 checkpoint_freq=64
  done
}
pids=()
if [[ $STREAMS == *a* ]]; then
  { stream puma_gains_episode:"0 1 2"; ablation; stream puma_gains_step:"0 1 2" \
    puma_residual_hc:"0 1 2" puma_residual_tt:"0 1 2" puma_torque:"0 1 2" puma_impedance:"0 1 2" \
    puma_impedance_variable:"0 1 2" puma_gains_episode_sac:"0 1 2"; budget_matched; stream planar_gains_episode:0 \
    planar_gains_step:0 planar_residual_hc:0 planar_residual_tt:0 planar_torque:0 planar_impedance:0 planar_impedance_variable:0; } &
  pids+=($!)
fi
if [[ $STREAMS == *b* ]]; then
  stream puma_gains_step_sac:"0 1 2" puma_residual_hc_sac:"0 1 2" puma_residual_tt_sac:"0 1 2" \
    puma_torque_sac:"0 1 2" puma_impedance_sac:"0 1 2" puma_impedance_variable_sac:"0 1 2" \
    planar_gains_episode_sac:0 planar_gains_step_sac:0 planar_residual_hc_sac:0 planar_residual_tt_sac:0 \
    planar_torque_sac:0 planar_impedance_sac:0 planar_impedance_variable_sac:0 &
  pids+=($!)
fi
for pid in "${pids[@]}"; do wait "$pid"; done
