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


class ScriptedPolicy:
    """The paper's HC or TT as a policy in every action mode, with SB3's ``predict`` interface.

    The law is the env's own (``controller`` keyword) at its nominal gains:

    * ``"gains"`` and ``"residual"`` modes: the zero action (nominal gains; no residual torque);
    * ``"torque"`` mode: the law's torques computed from the env's current state
      (:meth:`TargetTrackEnv.scripted_torque`) as the action that applies them
      (:meth:`TargetTrackEnv.torque_action`: less the env's gravity compensation, divided by
      ``torque_scale``; the law's torque is reproduced while it lies within ``g(q) +- torque_scale``).
      Make the env with ``torque_scale`` at the motors' range (``env.unwrapped.torque_limit``): the
      default scale is sized for exploration and clips the law's peaks. Acting every physics
      step (``agent_dt = physics_dt``) this reproduces the inner controller of the other modes; with a
      longer agent step the torque is held (zero-order hold), as any torque policy's is.

    ``controller``, if given, must match the env's: it documents which baseline this is and catches an
    evaluation wired to the wrong env.
    """

    def __init__(self, env: Any, controller: str | None = None):
        self.env = env.unwrapped
        if controller is not None and controller != self.env.controller:
            raise ValueError(f"ScriptedPolicy(controller={controller!r}) needs an env made with that controller; "
                             f"this one runs {self.env.controller!r}")
        self.controller = self.env.controller
        self.action_space = self.env.action_space
        u = self.env
        if u.action_mode == "torque" and (u.torque_scale < u.torque_limit).any():
            raise ValueError(f"ScriptedPolicy in torque mode needs the env made with torque_scale at the motors' "
                             f"range ({u.torque_limit.tolist()}); its torque_scale {u.torque_scale.tolist()} clips "
                             "the law's torques")

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        if np.asarray(observation).ndim > 1:
            raise ValueError("ScriptedPolicy reads its env's state: call it with that env's single observation")
        if self.env.action_mode != "torque":
            return np.zeros(self.action_space.shape, dtype=self.action_space.dtype), state
        tau = self.env.scripted_torque()
        return self.env.torque_action(tau).astype(self.action_space.dtype), state
