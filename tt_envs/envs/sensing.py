"""The physics step's sensing run from Python, mixed into :class:`~tt_envs.envs.base.TargetTrackEnv`:
the robot's compiled hooks run as plain Python and the task state and contact force at the current
state, for what happens outside the step (reset, scripted torque policies, tests). The step itself
(``engine/template.py``) does the same in the same buffers."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from tt_envs.jit import as_python
from tt_envs.tasks.kernels import contact_force, terrain_contact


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

    def _refresh_task_state(self) -> None:
        """Sense and compute desired values and errors at the current state (no contact force yet)."""
        self._sense()
        self.trajectory(self.data.time, self._x_d, self._v_d)
        self._pose_error(self._x_d, self._x, self._X_e)
        self._X_e *= self.delta
        np.subtract(self._v_d, self._v, out=self._V_e)
        self._V_e *= self.delta

    def _sense_contact(self, k: int) -> float:
        """Contact force at the sensed tool state: world force, task wrench ``F``, true force error
        ``F_e`` and what the sensor reports (``F_meas``, ``F_e_meas``, with noise sample ``k``).
        Returns the normal force; the penetration depth is left in ``_depth``."""
        depth, rate = self.surface.query(self._tool_pos, self._tool_vel, self._normal)
        if self._family_on[0]:
            depth, rate = terrain_contact(self._terrain_geom, self._terrain, self._tool_pos, self._tool_vel, depth,
                                          self._normal, self.contact.params, self._contact_now)
        n = self._normal
        np.multiply(n, n @ self._tool_vel, out=self._v_t)
        np.subtract(self._tool_vel, self._v_t, out=self._v_t)
        # The terrain's local stiffness and friction when a family's path features are on.
        params = self._contact_now if self._family_on[0] else self.contact.params
        fn = contact_force(params, float(depth), float(rate), n, self._v_t, self._f_world)
        self._depth = depth
        self._task_wrench(self._f_world, self._F)
        np.subtract(self.desired_force, self._F, out=self._F_e)
        self._F_e *= self.force_mask
        noise = self._noise[min(k, self.n_physics - 1)]
        for i in range(self.n_task):
            self._F_meas[i] = self._F[i] + (self._bias[i] + noise[i]) * self.force_mask[i]
            self._F_e_meas[i] = (self.desired_force[i] - self._F_meas[i]) * self.force_mask[i]
        return fn

    def _apply_series(self, k: int) -> None:
        """The desired force of physics step ``k`` from the scenario's force steps (families)."""
        if self._family_on[1]:
            fd = self._series[min(k, self.n_physics - 1), 1]
            np.multiply(self.force_direction, fd, out=self.desired_force)
            self._command[0] = fd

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
        self._apply_series(self._k)
        self._refresh_task_state()
        self._sense_contact(self._k)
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
