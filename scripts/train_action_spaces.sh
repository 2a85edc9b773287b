#!/usr/bin/env bash
# The action-space study's runs (configs/train/{puma,planar}_{torque,residual_tt,residual_hc,gains_step,
# gains_episode}.yaml): 3 seeds on the PUMA, 1 on the planar arm, into models/action-spaces/NAME/seedS,
# as two streams at once (one per core of the 2-core machine; each run's two envs share its core with
# PPO). Resumable: run it again after an interruption and `tt-curves train` skips finished seeds and
# continues the others from their last checkpoint. Then:
#   tt-curves baselines --robot puma planar && tt-curves report      # results/action-spaces/
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${BIN:-.venv/bin}
ROOT=${ROOT:-models/action-spaces}
stream() {
  for job in "$@"; do
    cfg=${job%%:*}; seeds=${job#*:}
    # shellcheck disable=SC2086
    "$BIN/tt-curves" train --config "configs/train/$cfg.yaml" --seeds $seeds --root "$ROOT" --quiet
  done
}
stream puma_torque:"0 1 2" puma_residual_tt:"0 1 2" planar_torque:0 planar_residual_tt:0 puma_gains_episode:"0 1" &
a=$!
stream puma_residual_hc:"0 1 2" puma_gains_step:"0 1 2" planar_residual_hc:0 planar_gains_step:0 \
  puma_gains_episode:2 planar_gains_episode:0 &
b=$!
wait $a
wait $b
