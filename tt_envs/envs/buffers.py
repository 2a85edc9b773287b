"""The step's state on the env's side, mixed into :class:`~tt_envs.envs.base.TargetTrackEnv`: the
buffers every quantity of the step lives in (rows of a :class:`~tt_envs.engine.records.Batch`), the
records that bundle them (:class:`~tt_envs.engine.records.StepRecord`, or :class:`PythonStepRecord` for
the reference loop) and the step made over those records (``engine/build.py``)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple, get_type_hints

import numpy as np
from gymnasium import spaces

from tt_envs import families
from tt_envs.engine import mjc
from tt_envs.engine.records import (
    OUT_FLAGS,
    ActionState,
    AdaptState,
    Batch,
    EpisodeLog,
    MjState,
    SensorState,
    StepConfig,
    StepOutput,
    StepRecord,
    TaskState,
    TaskStep,
    out_float_slices,
    out_float_width,
    step_record,
    take_batch_slot,
)
from tt_envs.envs import adapt

#: ``StepConfig``'s fields and their types (float, int), and the env attributes of another name.
_STEP_CONFIG_TYPES: dict[str, type] = dict(get_type_hints(StepConfig))
_STEP_CONFIG_SOURCES = {"dt": "dt_physics"}


class PythonStepRecord(NamedTuple):
    """The :class:`StepRecord`'s records as a plain named tuple: what the step run as Python reads."""

    mj: MjState
    robot: tuple
    task: TaskState
    law: tuple
    act: ActionState
    sensor: SensorState
    state: TaskStep
    log: EpisodeLog
    cfg: StepConfig
    out: StepOutput
    adapt: AdaptState


def _quiet(step: Callable) -> Callable:
    """``step`` with numpy's floating-point warnings off: a diverging state is flagged, not warned about."""
    def run(rec: PythonStepRecord, action: np.ndarray) -> bool:
        with np.errstate(all="ignore"):
            return step(rec, action)
    return run


class StepBuffers:
    """The env's buffers and its step (the model, law, task objects and keywords are set by the env)."""

    def _init_step_state(self, batch: Batch | None, hooks: tuple[Any, Any, Any] | None) -> None:
        """Make every buffer (with the action and observation spaces, which size some of them); the
        step itself is made at the first reset (:meth:`_build_step`)."""
        model, surface = self.model, self.surface
        n, nu, N = self.n_task, self.n_u, self.n_physics
        # Every per-env buffer is a row of a batch buffer (a single env is a batch of one; records.py).
        # A vector env hands its row through records.batch_slot (taken once, by this env).
        self._batch = batch = batch or take_batch_slot() or Batch(1, 0)
        z = batch.zeros
        # Task-space state of the current physics step (the hot path's buffers).
        self._x, self._v, self._x_d, self._v_d = (z(f"st.{k}", n) for k in ("x", "v", "x_d", "v_d"))
        self._X_e, self._V_e, self._F, self._F_e = (z(f"st.{k}", n) for k in ("X_e", "V_e", "F", "F_e"))
        self._F_meas, self._F_e_meas = z("st.F_meas", n), z("st.F_e_meas", n)
        self._J = z("st.J", (n, nu))  # J (serial arms) or, as legs x task, J^-1 (the parallel robot)
        self._g = z("st.g", nu)
        self._tau = z("st.tau", nu)
        limited = model.actuator_ctrllimited.astype(bool)
        self._ctrl_lo = np.where(limited, model.actuator_ctrlrange[:, 0], -np.inf)
        self._ctrl_hi = np.where(limited, model.actuator_ctrlrange[:, 1], np.inf)
        self._tool_pos, self._tool_vel, self._normal = z("st.tool_pos", 3), z("st.tool_vel", 3), z("st.normal", 3)
        self._v_t, self._f_world, self._f_on_tool, self._f_dist = (
            z(f"st.{k}", 3) for k in ("v_t", "f_world", "f_on_tool", "f_dist"))
        self._zero3 = np.zeros(3)
        # Per-physics-step episode log (also the data behind metrics and plots).
        self._log = {
            "t": z("log.t", N), "x": z("log.x", (N, n)), "x_des": z("log.x_des", (N, n)), "f": z("log.f", (N, n)),
            "f_des": z("log.f_des", (N, n)), "X_e": z("log.X_e", (N, n)), "F_e": z("log.F_e", (N, n)),
            "tau": z("log.tau", (N, nu)), "normal_force": z("log.normal_force", N), "depth": z("log.depth", N),
        }
        # Force-sensor model (scenario): the controller sees F + mask (bias + noise[k]).
        self._noise = z("sensor.noise", (N, n))
        self._bias = z("sensor.bias", n)
        # What the action adds to (residual) or replaces (torque, impedance) the law's output: the law runs
        # in the gains and residual modes only.
        self._law_on = self.action_mode in ("gains", "residual")
        self._tau_offset = z("act.tau_offset", nu)
        self._tau_script = np.zeros(nu)
        self._gain_log10 = z("act.log10", len(self.action_gains))
        # The impedance modes' state (tt_envs.control.impedance): target pose, its error, stiffness, damping.
        self._imp_target, self._imp_err = z("act.target", n), z("act.target_err", n)
        self._imp_kp, self._imp_kd = z("act.kp", n), z("act.kd", n)
        self._imp_w, self._imp_work = z("act.w", n), z("act.imp_work", (2 * n, n))
        self._imp_MinvJT = z("act.MinvJT", (n, model.nv))
        if self.action_mode == "gains":
            k_act = len(self.action_gains)
        elif self.action_mode.startswith("impedance"):
            k_act = n if self.action_mode == "impedance" else 2 * n
        else:
            k_act = nu
        self._last_action = z("act.a", k_act)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(k_act,), dtype=np.float32)
        self._obs_layout = self._observation_layout()
        n_obs = sum(size for _, size, _ in self._obs_layout)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(n_obs,), dtype=np.float32)
        self._obs = np.zeros(n_obs)
        # What one agent step returns, and the episode's counters (both loops write these).
        # The float and the flag fields each lie in one row of their own batch buffer ("out.float",
        # "out.flags"; layouts OUT_FLOATS, OUT_FLAGS), so that a vector env reads every env's step output
        # in one pass (tt_envs.vector) instead of one array per field.
        floats, flags = z("out.float", out_float_width(n)), z("out.flags", len(OUT_FLAGS), np.bool_)
        fields = {name: floats[lo:hi] for name, (lo, hi) in out_float_slices(n).items()}
        fields.update({name: flags[i:i + 1] for i, name in enumerate(OUT_FLAGS)})
        self._out = StepOutput(obs=z("out.obs", n_obs, np.float32), k=z("out.k", 1, np.int64), **fields)
        # The gains the step reads: a batch row too, for the same reason.
        self.law.gain_vector = _into(z, "law.gains", self.law.gain_vector)
        self._out.k[0] = self.n_physics  # step() refuses to run until reset()
        self._out.ended[0] = True
        self._command = z("task.command", 3)   # desired force, trajectory amplitude, period (observation)
        # Scenario families (tt_envs/families.py): a terrain table over the path coordinate and series over
        # the physics steps, filled at reset; flags say whether either is in use this episode.
        self._terrain = z("task.terrain", (families.TERRAIN_POINTS, len(families.TERRAIN_COLUMNS)))
        self._terrain_geom = z("task.terrain_geom", 8)
        self._series = z("task.series", (N, 2))
        self._family_on = z("task.family_on", 2, np.bool_)
        self._contact_now = z("task.contact_now", 4)
        self._dist_dir = np.array(self.disturbance.params[2:5], dtype=float)
        self._surface_normal0 = np.array(surface.normal, dtype=float)
        # The adapt observation block (envs/adapt.py).
        self._adapt_state = z("adapt.state", adapt.STATE_SIZE)
        self._adapt_hist = z("adapt.hist", (self.obs_history, adapt.SIZE))
        self._adapt_coef = adapt.coefficients(self.dt_physics, float(self.contact.params[0]))

        # The step (engine/template.py): the robot's njit hooks (sense, pose_error, task_wrench; a robot whose
        # hooks need buffers made after this sets self._hooks itself) over its record (_robot_record),
        # compiled or, with inner_loop="python", the same source run as plain Python.
        law_state = self.law.prepare(self.law.state_size(self._J), max(self._J.shape))
        # The law's per-physics-step state in this env's batch rows: in a vector env, arrays of
        # neighbouring envs written by two threads must not share a cache line.
        self.law.state = law_state._replace(**{name: _into(z, f"law.{name}", getattr(law_state, name))
                                               for name in ("integral", "prev", "has_prev", "work")})
        self._hooks = hooks
        self._step_fns = None
        self._rec: StepRecord | PythonStepRecord | None = None

    def _robot_record(self) -> tuple:
        """The robot's own record for its compiled hooks (``engine/build.py``); robots with hooks
        override this."""
        raise NotImplementedError

    def _build_step(self) -> None:
        """Bundle the owners' records into one StepRecord and compile (or fetch) the step; with
        ``inner_loop="python"``, the same records in a plain named tuple and the step as plain Python."""
        from tt_envs.engine.build import make_step
        from tt_envs.engine.parts import ACTION_MODE_IDS

        sense, pose_error, task_wrench = self._hooks
        law = self.law
        python = self.options.inner_loop == "python"
        self._step_fns = make_step(sense, pose_error, task_wrench, type(law).kernel, python=python)
        m, d = self.model, self.data
        traj, surf, dist = self.trajectory, self.surface, self.disturbance
        s_kind, s_params = surf.kernel_spec()
        mode = ACTION_MODE_IDS[self.action_mode]
        gains_mode = self.action_mode == "gains"
        mj = MjState(m=m._address, d=d._address, fn=mjc.addresses(), qpos=d.qpos, qvel=d.qvel, ctrl=d.ctrl,
                    qfrc_applied=d.qfrc_applied, xipos=d.xipos, warnings=d.warning.number,
                    ctrl_lo=self._ctrl_lo, ctrl_hi=self._ctrl_hi, tool_body=int(self.tool_body),
                    dist_body=int(self.disturbance_body))
        task = TaskState(traj_kind=int(traj.kernel_kind), traj_params=traj.params, traj_base=traj.base,
                      traj_axis=int(traj.axis), delta=self.delta, force_mask=self.force_mask, F_d=self.desired_force,
                      surf_kind=int(s_kind), surf_params=s_params, contact_params=self.contact.params,
                      dist_params=dist.params, command=self._command, terrain=self._terrain,
                      terrain_geom=self._terrain_geom, series=self._series, family_on=self._family_on,
                      contact_now=self._contact_now, force_dir=self.force_direction, dist_dir=self._dist_dir)
        act = ActionState(mode=mode, law_on=bool(self._law_on),
                     gravity_compensation=bool(self.gravity_compensation), a=self._last_action,
                     log10=self._gain_log10,
                     gain_index=np.array([law.gain_names.index(g) for g in self.action_gains], dtype=np.int64),
                     nominal=np.array([self.nominal_gains[g] for g in law.gain_names]),
                     decades=float(self.impedance.kp_decades if self.action_mode == "impedance_variable" else
                                   self.gain_decades),
                     rate_step=-1.0 if self.gain_rate_limit is None else float(self.gain_rate_limit * self.agent_dt),
                     scale=(np.zeros(self.n_u) if gains_mode else
                            self.residual_scale if self.action_mode == "residual" else
                            self.impedance_step if self.action_mode.startswith("impedance") else self.torque_scale),
                     tau_offset=self._tau_offset, impedance_kind=int(self.impedance_kind_id),
                     target=self._imp_target, target_err=self._imp_err, kp=self._imp_kp, kd=self._imp_kd,
                     kp0=np.full(self.n_task, self.impedance.kp), damping_ratio=float(self.impedance.damping_ratio),
                     inertia=self.task_inertia, MinvJT=self._imp_MinvJT, w=self._imp_w, imp_work=self._imp_work)
        st = TaskStep(x=self._x, v=self._v, J=self._J, g=self._g, tool_pos=self._tool_pos,
                    tool_vel=self._tool_vel, x_d=self._x_d, v_d=self._v_d, X_e=self._X_e, V_e=self._V_e, F=self._F,
                    F_e=self._F_e, F_meas=self._F_meas, F_e_meas=self._F_e_meas, normal=self._normal, v_t=self._v_t,
                    f_world=self._f_world, f_on_tool=self._f_on_tool, f_dist=self._f_dist, zero3=self._zero3,
                    tau=self._tau)
        cfg = self._step_config()
        records = PythonStepRecord(mj, self._robot_record(), task, law.state, act,
                                   SensorState(noise=self._noise, bias=self._bias), st, EpisodeLog(**self._log), cfg,
                                   self._out, AdaptState(on=bool(self.adaptation_obs), size=adapt.SIZE,
                                                         state=self._adapt_state, hist=self._adapt_hist,
                                                         coef=self._adapt_coef, normal0=self._surface_normal0))
        self._records = records  # what Python-side calls of the hooks read (the same arrays)
        self._rec = records if python else step_record(*records)
        self._action_shape = self.action_space.shape
        self._gain_names, self._gain_vector = law.gain_names, law.gain_vector
        self._agent_step = (_quiet(self._step_fns.agent_step) if python else
                            self._compiled_entry(self._step_fns.agent_step, self._rec))

    def _step_config(self) -> StepConfig:
        """The episode constants, filled by field name: the env's value of that name (the one it resolved,
        e.g. a ``None`` default made concrete; ``dt`` is ``dt_physics``) or else the keyword's own
        (``env.options``). So a keyword the step reads needs only its ``StepConfig`` field here."""
        values = {}
        for name, kind in _STEP_CONFIG_TYPES.items():
            attr = _STEP_CONFIG_SOURCES.get(name, name)
            value = self.__dict__[attr] if attr in self.__dict__ else getattr(self.options, name)
            # Every scalar as the one type its field has: a user's int force_limit would otherwise type
            # (and compile, and cache) a second step.
            values[name] = kind(value)
        return StepConfig(**values)

    @staticmethod
    def _compiled_entry(dispatcher: Any, rec: StepRecord) -> Any:
        """The compiled ``agent_step(rec, float64[::1])`` itself, called without numba's dispatcher:
        the type lookup it skips costs about 1 µs per ``env.step``. ``step`` passes exactly these
        types (a C-contiguous float64 action), so the signature always matches."""
        from numba import typeof, types

        sig = (typeof(rec), types.float64[::1])
        dispatcher.compile(sig)
        try:
            return dispatcher.overloads[sig].entry_point
        except (AttributeError, KeyError):  # a numba without this API: the dispatcher is just slower
            return dispatcher


def _into(zeros: Callable, name: str, value: np.ndarray) -> np.ndarray:
    """``value``'s copy in the batch buffer ``name`` (``Batch.zeros``)."""
    out = zeros(name, value.shape, value.dtype)
    out[...] = value
    return out
