"""Control laws (MuJoCo-free): the law catalogue (hybrid control, target tracking serial and parallel,
one file each in :mod:`tt_envs.control.laws`), selection masks, and the robots' controller tables."""

from tt_envs.control.laws import (
    HybridControl,
    Law,
    TargetTrackingParallel,
    TargetTrackingSerial,
    catalogue,
    selection_matrix,
    validate_delta,
)

__all__ = [
    "HybridControl",
    "Law",
    "TargetTrackingParallel",
    "TargetTrackingSerial",
    "catalogue",
    "selection_matrix",
    "validate_delta",
]
