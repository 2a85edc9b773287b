"""Scripted policies with SB3's ``predict`` interface, so scripted and learned policies share one path."""

from __future__ import annotations

from typing import Any

import numpy as np


class NominalPolicy:
    """The paper's controller with its nominal gains: in ``"gains"`` mode that is the zero action.

    ``env.unwrapped.controller`` decides which law (HC or TT) runs; this policy only holds the
    gains at their nominal values, which is what the paper's experiments do.
    """

    def __init__(self, action_space: Any):
        self.action_space = action_space

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        obs = np.asarray(observation)
        shape = self.action_space.shape
        if obs.ndim > 1:  # vectorised call: one action per environment
            shape = (obs.shape[0], *shape)
        return np.zeros(shape, dtype=self.action_space.dtype), state
