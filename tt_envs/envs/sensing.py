"""The physics step's sensing for Python callers, mixed into :class:`~tt_envs.envs.base.TargetTrackEnv`:
reset and scripted torque policies sense through the step's own sensing half (``engine/template.py``'s
``sense_now``, the same parts the physics loop runs, in the same buffers); the robot's hooks run as
plain Python for tests and analysis; ``control_inputs`` copies what the law reads."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from tt_envs.engine.parts import SENSE_CONTACT
from tt_envs.jit import as_python


@dataclass(frozen=True)
class ControlInputs:
    """What the inner loop's law reads at the current physics step, as copies (DESIGN's names): for
    benchmarks and analysis that run a law outside the step (``baselines.bench``)."""

    #: Task pose ``X^a`` and velocity.
    x: np.ndarray
    v: np.ndarray
    #: ``J`` (serial arms) or, legs x task, ``J^-1`` (the parallel robot).
    J: np.ndarray
    #: Pose and velocity errors, masked by the selection ``S``.
    X_e: np.ndarray
    V_e: np.ndarray
    #: Force error ``F^d - F``, masked by ``I - S`` (the true force, not the sensor's).
    F_e: np.ndarray
    #: Desired force ``F^d``.
    desired_force: np.ndarray
    #: Gravity torques ``g(q)``.
    g: np.ndarray
    #: Physics step (s).
    dt: float


class Sensing:
    """The current state sensed from Python, and the scripted-torque helpers built on it."""

    # The robot's compiled hooks, run as plain Python from Python (reset, scripted torques, tests): the
    # same source as the step's, and no compilation in this process.
    def _sense(self) -> None:
        r = self._records
        as_python(self._hooks[0])(r.robot, r.mj, r.state, self._k)

    def control_inputs(self) -> ControlInputs:
        """The law's inputs the last sensing left (``reset``'s or the last physics step's), copied."""
        return ControlInputs(x=self._x.copy(), v=self._v.copy(), J=self._J.copy(), X_e=self._X_e.copy(),
                             V_e=self._V_e.copy(), F_e=self._F_e.copy(), desired_force=self.desired_force.copy(),
                             g=self._g.copy(), dt=float(self.dt_physics))

    def _pose_error(self, x_d: np.ndarray, x: np.ndarray, out: np.ndarray) -> None:
        as_python(self._hooks[1])(self._records.robot, x_d, x, out)

    def _task_wrench(self, f_world: np.ndarray, out: np.ndarray) -> None:
        as_python(self._hooks[2])(self._records.robot, f_world, out)

    def _sense_now(self, mode: int) -> float:
        """The step's own sensing half at the current state and physics step (``engine/template.py``,
        ``sense_now``: compiled, or as plain Python in the reference loop); returns the normal force."""
        return self._step_fns.sense_now(self._rec, self._k, mode)

    def scripted_torque(self) -> np.ndarray:
        """The torques the env's own law (``controller``, current gains) would apply now.

        For scripted policies in ``"torque"`` mode (:class:`baselines.policies.ScriptedPolicy`):
        senses the current state exactly as the next physics step will (``mj_forward``, then the same
        hooks and the same force-sensor sample) and advances the law's integrator by one physics step,
        so a policy acting every physics step reproduces the inner controller. A copy is returned.
        """
        if self.action_mode != "torque":
            raise RuntimeError("scripted_torque() is for action_mode='torque', where the env runs no law itself")
        if self._out.ended[0]:  # truncated, stopped, or not started
            raise RuntimeError("scripted_torque() needs a running episode: call reset() first")
        mujoco.mj_forward(self.model, self.data)
        self._sense_now(SENSE_CONTACT)
        self.law.compute_into(self._tau_script, self._J, self._X_e, self._V_e, self._F_e_meas, self.desired_force,
                              self._g, self.dt_physics)
        return self._tau_script.copy()

    def torque_action(self, tau: np.ndarray) -> np.ndarray:
        """The ``"torque"``-mode action that makes the motors apply ``tau`` now: ``(tau - g(q)) /
        torque_scale`` with gravity compensation (``g`` as sensed by the last :meth:`scripted_torque`
        or physics step), ``tau / torque_scale`` without; clipped to [-1, 1]."""
        if self.action_mode != "torque":
            raise RuntimeError("torque_action() is for action_mode='torque'")
        tau = np.asarray(tau, dtype=float)
        if self.gravity_compensation:
            tau = tau - self._g
        return np.clip(tau / self.torque_scale, -1.0, 1.0)
