"""Control laws (MuJoCo-free): hybrid control, target tracking (serial and parallel), selection masks."""

from tt_envs.control.laws import (
    HybridControl,
    TargetTrackingParallel,
    TargetTrackingSerial,
    selection_matrix,
    validate_delta,
)

__all__ = [
    "HybridControl",
    "TargetTrackingParallel",
    "TargetTrackingSerial",
    "selection_matrix",
    "validate_delta",
]
