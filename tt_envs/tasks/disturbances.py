"""Disturbances: external forces on a body that the controller does not know about."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tt_envs.tasks import kernels


@dataclass(frozen=True)
class SinusoidalForce:
    """``f(t) = amplitude * sin(2 pi frequency t) * direction`` (N), applied at a body's centre of mass.

    The paper's "force disturbance (a time varying force is applied to the last link)".
    """

    amplitude: float = 5.0
    frequency: float = 1.0
    direction: tuple[float, float, float] = (1.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.amplitude) and self.amplitude >= 0):
            raise ValueError(f"disturbance_amplitude={self.amplitude!r} must be finite and >= 0 (N)")
        if not (math.isfinite(self.frequency) and self.frequency >= 0):
            raise ValueError(f"disturbance_frequency={self.frequency!r} must be finite and >= 0 (Hz)")
        d = np.asarray(self.direction, dtype=float)
        if d.shape != (3,) or not np.isfinite(d).all() or np.linalg.norm(d) == 0:
            raise ValueError(f"disturbance direction {self.direction!r} must be a nonzero 3-vector")
        object.__setattr__(self, "params", np.concatenate(([self.amplitude, self.frequency], d / np.linalg.norm(d))))

    def __call__(self, t: float, out: np.ndarray) -> None:
        kernels.sinusoidal_force(self.params, float(t), out)
