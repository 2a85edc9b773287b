"""The step loop shared by every robot: controller + penalty contact + MuJoCo at 1 kHz.

A robot module subclasses :class:`TargetTrackEnv`, builds its model, surface and trajectory, gets its
law from its controller table (:meth:`TargetTrackEnv._build_controller`), and implements three small
hooks that the inner loop calls every physics step:

* :meth:`_sense` fills the task pose ``_x``, task velocity ``_v``, Jacobian ``_J`` (or inverse
  Jacobian for parallel robots), gravity torques ``_g`` and the tool point's world position and
  velocity ``_tool_pos`` / ``_tool_vel``;
* :meth:`_pose_error` writes ``X^d - X^a`` (angles wrapped, rotations as rotation vectors);
* :meth:`_task_wrench` maps the world contact force at the tool point to the task wrench ``F``.

The inner loop (``envs/step.py``) allocates nothing: every quantity lives in a buffer made once.
"""

from __future__ import annotations

import math
import textwrap
from collections.abc import Callable, Mapping, Sequence
from types import MappingProxyType
from typing import Any, NamedTuple

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from tt_envs import families, scenarios
from tt_envs.control.table import Controller, ControllerSpec, JacobianKind
from tt_envs.envs import adapt, mjc
from tt_envs.envs.options import ACTION_MODES, SharedOptions, argument_rows, positive
from tt_envs.envs.records import (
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
    step_record,
    take_batch_slot,
)
from tt_envs.jit import as_python
from tt_envs.metrics import error_summary
from tt_envs.tasks.disturbances import SinusoidalForce
from tt_envs.tasks.kernels import contact_force, terrain_at, terrain_contact
from tt_envs.tasks.surfaces import PenaltyContact, Plane
from tt_envs.tasks.trajectories import AxisTrajectory
from tt_envs.validation import is_real

__all__ = ["ACTION_MODES", "TargetTrackEnv", "check_choice", "check_positive"]


#: The ``info`` entries read from the step-output record (:class:`~tt_envs.envs.records.StepOutput`):
#: (info key, record field, whether it is a task vector). ``TargetTrackEnv._info`` and the vector env's
#: batched info are both built from it, with ``time``, ``selection`` and ``gains``.
OUT_INFO: tuple[tuple[str, str, bool], ...] = (
    ("x", "x", True), ("x_des", "x_des", True), ("f", "f", True), ("f_des", "f_des", True),
    ("reward_position", "reward_position", False), ("reward_force", "reward_force", False),
    ("in_contact", "in_contact", False), ("contact_fraction", "contact_fraction", False),
    ("max_normal_force", "max_normal_force", False), ("diverged", "diverged", False),
    ("force_limit_exceeded", "force_exceeded", False), ("penalty", "penalty", False),
    ("remaining_cost", "remaining_cost", False),
)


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
#: Largest ``gain_decades``: the action range is 10^(+-gain_decades) times each nominal gain.
MAX_GAIN_DECADES = 6.0
#: Default ``residual_scale`` as a fraction of each actuator's torque limit.
RESIDUAL_FRACTION = 0.1
#: Default ``force_limit`` as a multiple of the (keyword) desired force.
FORCE_LIMIT_FACTOR = 5.0
#: The ``## Episode End`` section every robot shares (its docstring keeps the heading; the text goes in
#: at class creation, as the shared keywords' rows do).
EPISODE_END = """\
Truncated at ``episode_length``. Terminated if the simulation diverges (MuJoCo's bad-qacc
warning, a non-finite state, a joint faster than ``max_joint_speed`` or a pose error beyond
``env.unwrapped.max_pose_error``): ``info["diverged"]`` is True, the step's errors are not counted
and its reward is minus ``divergence_penalty`` minus the remaining charge. Also terminated when
the contact normal force exceeds ``force_limit`` (default 5 x ``desired_force``): the step's
reward minus ``safety_penalty`` and the remaining charge, ``info["force_limit_exceeded"]``.

Ending early never pays. The remaining charge is ``termination_cost_rate`` (default
``env.unwrapped.worst_cost_rate``) times the episode time the end cut off (from the diverged
step's start; after the over-force step). ``worst_cost_rate`` is the cost per second of the worst
state a running episode can be in: ``position_weight * max_pose_error / position_scale +
force_weight * 2 force_limit / force_scale``, where ``max_pose_error`` combines the workspace's
diameter (``env.unwrapped.workspace_diameter``) with pi rad of rotation. Both penalties default
to ``worst_cost_rate * episode_length`` (``env.unwrapped.worst_episode_cost``), the most a
finished episode can cost, so every early end costs at least as much as any finished episode, and one
that comes later costs less than one that comes sooner. ``termination_cost_rate=0,
safety_penalty=100, divergence_penalty=100`` restores the charge before version 0.2 (the pose
bound's divergence stays).
"""


def check_choice(name: str, value: Any, allowed: Sequence[Any]) -> None:
    """Raise a ValueError naming the keyword, the bad value and the allowed ones."""
    if not isinstance(value, type(allowed[0])) or value not in allowed:
        raise ValueError(f"{name}={value!r} is not allowed; choose one of {list(allowed)}")


def check_positive(name: str, value: Any, *, allow_zero: bool = False) -> float:
    """Return ``value`` as float if a real number, finite and > 0 (or >= 0); otherwise raise naming it."""
    return positive(name, value, allow_zero=allow_zero)


def reject_unknown(cls_name: str, unknown: Mapping[str, Any], allowed: Sequence[str]) -> None:
    if unknown:
        raise TypeError(f"{cls_name} got unknown keyword(s) {sorted(unknown)}; allowed keywords: {sorted(allowed)}")


class TargetTrackEnv(gym.Env):
    """Base class; see the robot modules for the user-facing documentation."""

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 50}

    #: Task axis names, e.g. ``("x", "y", "theta")``; set by the subclass.
    axis_names: tuple[str, ...] = ()
    #: The robot's controller table, keyword -> row (:mod:`tt_envs.control.table`); set by the subclass.
    controllers: Mapping[str, ControllerSpec] = MappingProxyType({})
    #: Controller keywords the robot refuses on purpose, with the reason (``{allowed}`` is filled in).
    refused_controllers: Mapping[str, str] = MappingProxyType({})
    #: What the robot's ``_sense`` can hand a law as ``J`` (``ControllerSpec.jacobian``).
    jacobians: tuple[JacobianKind, ...] = ("J",)

    def __init__(
        self,
        *,
        model: mujoco.MjModel,
        controller: Controller,
        trajectory: AxisTrajectory,
        desired_force: np.ndarray,
        surface: Plane,
        contact: PenaltyContact,
        tool_body: int,
        disturbance: SinusoidalForce | None,
        disturbance_body: int,
        q_start: np.ndarray,
        options: SharedOptions,
        camera: Mapping[str, Any] | None = None,
        hooks: tuple[Any, Any, Any] | None = None,
        batch: Batch | None = None,
        offset_range: tuple[float, float] = (0.0, 0.0),
        max_amplitude: float = math.inf,
    ):
        """The robot builds the model, controller (:meth:`_build_controller`), task pieces and hooks;
        ``options`` are the shared keywords (:class:`~tt_envs.envs.options.SharedOptions`, already checked)."""
        self.options = opts = options
        self.model = model
        self.data = mujoco.MjData(model)
        self.dt_physics = float(model.opt.timestep)
        self.delta = np.asarray(controller.delta, dtype=float)
        self.force_mask = 1.0 - self.delta
        self.n_task = self.delta.size
        self.n_u = model.nu
        self.law = law = controller.law
        self.nominal_gains = {k: float(controller.nominal_gains[k]) for k in law.gain_names}
        self.action_gains = controller.action_gains
        self.trajectory = trajectory
        self.desired_force = np.asarray(desired_force, dtype=float)
        self.surface = surface
        self.contact = contact
        self.tool_body = tool_body
        self.force_direction = self.desired_force / np.linalg.norm(self.desired_force)
        if disturbance is None:
            # A zero-amplitude disturbance along the surface normal, so that a scenario can switch one on
            # (adding a zero force changes no result).
            disturbance = SinusoidalForce(amplitude=0.0, frequency=1.0, direction=tuple(surface.normal))
        self.disturbance = disturbance
        self.disturbance_body = disturbance_body
        self._q_start = np.array(q_start, dtype=float)  # a copy: init_qpos is never edited in place

        self.episode_length = opts.episode_length
        agent_dt = opts.agent_dt
        self.frame_skip = int(round(agent_dt / self.dt_physics))
        if self.frame_skip < 1 or abs(self.frame_skip * self.dt_physics - agent_dt) > 1e-9:
            raise ValueError(f"agent_dt={agent_dt!r} must be a whole multiple of the physics step {self.dt_physics}")
        self.n_physics = int(round(self.episode_length / self.dt_physics))
        if self.n_physics < 1:
            raise ValueError(f"episode_length={opts.episode_length!r} is shorter than one physics step "
                             f"({self.dt_physics} s)")
        self.frame_skip = min(self.frame_skip, self.n_physics)
        self.agent_dt = self.frame_skip * self.dt_physics
        self.metadata = {**self.metadata, "render_fps": max(1, int(round(1.0 / self.agent_dt)))}
        self.gain_decades = opts.gain_decades
        if self.gain_decades > MAX_GAIN_DECADES:
            raise ValueError(f"gain_decades={opts.gain_decades!r} must be <= {MAX_GAIN_DECADES}: a gain "
                             f"10^{MAX_GAIN_DECADES} times its nominal value is already far past any stable loop, "
                             "and larger ones overflow to inf")
        self.position_weight, self.force_weight = opts.position_weight, opts.force_weight
        self.position_scale = opts.position_scale
        f0 = float(np.linalg.norm(self.desired_force))
        if f0 > self.max_desired_force:
            raise ValueError(f"desired_force={opts.desired_force!r} N must be <= {self.max_desired_force:g} N: about "
                             "what the motors can push along the surface normal at the start pose")
        self.force_scale = f0 if opts.force_scale is None else opts.force_scale
        self.max_joint_speed = opts.max_joint_speed
        self.action_mode = opts.action_mode
        self.adaptation_obs, self.obs_history = opts.adaptation_obs, opts.obs_history
        self.gain_rate_limit = opts.gain_rate_limit
        self.force_limit = FORCE_LIMIT_FACTOR * f0 if opts.force_limit is None else opts.force_limit
        if self.force_limit <= f0:
            raise ValueError(f"force_limit={opts.force_limit!r} N must exceed the desired force {f0} N")
        self.gravity_compensation = bool(opts.gravity_compensation)
        # What an early end (force limit, divergence) costs: its penalty plus the time it cut off at a
        # rate (Episode End). The defaults make every early end cost more than any finished episode.
        #: The largest cost per second a running episode can accrue (see :meth:`_worst_cost_rate`).
        self.worst_cost_rate = self._worst_cost_rate()
        #: The largest pose error ``||S X_e||`` a running episode may show (m and rad); beyond it the
        #: simulation counts as diverged (the platform's legs have no stroke limit, so only this bounds it).
        self.max_pose_error = self._pose_bound()
        #: The most a finished episode can cost (``worst_cost_rate * episode_length``).
        self.worst_episode_cost = self.worst_cost_rate * self.episode_length
        self.termination_cost_rate = (self.worst_cost_rate if opts.termination_cost_rate is None
                                      else float(opts.termination_cost_rate))
        self.safety_penalty = self.worst_episode_cost if opts.safety_penalty is None else float(opts.safety_penalty)
        self.divergence_penalty = (self.worst_episode_cost if opts.divergence_penalty is None
                                   else float(opts.divergence_penalty))
        if not (model.actuator_ctrllimited.all() and model.nu > 0):
            raise RuntimeError("every actuator needs a ctrlrange: torque and residual actions scale with it")
        self.torque_limit = np.abs(model.actuator_ctrlrange).max(axis=1)
        checked = self._check_residual_scale(opts.residual_scale, model.nu, self.torque_limit)
        self.residual_scale = RESIDUAL_FRACTION * self.torque_limit if checked is None else checked
        self.max_amplitude = float(max_amplitude)
        self.nominal_scenario = self._scenario_of_objects()
        # The keywords behind the nominal scenario get the scenario checks (physical ranges, the force
        # limit, the workspace, the Nyquist rate), named as the keyword that set each value.
        limits = scenarios.ScenarioLimits.of_env(self)
        for name, value in self.nominal_scenario.items():
            try:
                scenarios.check_value(name, value, limits, where=self.scenario_keywords.get(name, name))
            except scenarios.ScenarioError as exc:
                raise ValueError(str(exc)) from None
        #: The scenario family ``randomize`` selects (``tt_envs.families``; None: no family features).
        self.family = families.family_of(opts.randomize)
        if self.family is not None:
            families.check_family_robot(self.family, self.robot_name)
        try:
            self.randomization = scenarios.resolve_ranges(True if self.family else opts.randomize,
                                                          self.nominal_scenario, offset_range,
                                                          scenarios.ScenarioLimits.of_env(self))
        except scenarios.ScenarioError as exc:
            raise ValueError(str(exc)) from None
        self.scenario = dict(self.nominal_scenario)
        self._surface_point0 = surface.params[0:3].copy()
        self.render_mode = opts.render_mode
        self._camera = dict(camera or {})
        self._renderer = None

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
        self._depth = 0.0
        # Per-physics-step episode log (also the data behind metrics and plots).
        self._log = {
            "t": z("log.t", N), "x": z("log.x", (N, n)), "x_des": z("log.x_des", (N, n)), "f": z("log.f", (N, n)),
            "f_des": z("log.f_des", (N, n)), "X_e": z("log.X_e", (N, n)), "F_e": z("log.F_e", (N, n)),
            "tau": z("log.tau", (N, nu)), "normal_force": z("log.normal_force", N), "depth": z("log.depth", N),
        }
        # Force-sensor model (scenario): the controller sees F + mask (bias + noise[k]).
        self._noise = z("sensor.noise", (N, n))
        self._bias = z("sensor.bias", n)
        # What the action adds to (residual) or replaces (torque) the law's output.
        self._law_on = self.action_mode != "torque"
        self._tau_offset = z("act.tau_offset", nu)
        self._tau_script = np.zeros(nu)
        self._gain_log10 = z("act.log10", len(self.action_gains))
        k_act = len(self.action_gains) if self.action_mode == "gains" else nu
        self._last_action = z("act.a", k_act)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(k_act,), dtype=np.float32)
        self._obs_layout = self._observation_layout()
        n_obs = sum(size for _, size, _ in self._obs_layout)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(n_obs,), dtype=np.float32)
        self._obs = np.zeros(n_obs)
        # What one agent step returns, and the episode's counters (both loops write these).
        self._out = StepOutput(
            obs=z("out.obs", n_obs, np.float32), k=z("out.k", 1, np.int64), t=z("out.t", 1),
            reward=z("out.reward", 1), reward_position=z("out.reward_position", 1),
            reward_force=z("out.reward_force", 1), penalty=z("out.penalty", 1),
            remaining_cost=z("out.remaining_cost", 1), total_remaining=z("out.total_remaining", 1),
            max_normal_force=z("out.max_normal_force", 1), contact_fraction=z("out.contact_fraction", 1),
            in_contact=z("out.in_contact", 1, np.bool_), diverged=z("out.diverged", 1, np.bool_),
            force_exceeded=z("out.force_exceeded", 1, np.bool_), ended=z("out.ended", 1, np.bool_),
            total_position=z("out.total_position", 1), total_force=z("out.total_force", 1),
            total_penalty=z("out.total_penalty", 1),
            x=z("out.x", n), x_des=z("out.x_des", n), f=z("out.f", n), f_des=z("out.f_des", n))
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

        # The step (envs/step.py): the robot's njit hooks (sense, pose_error, task_wrench; a robot whose
        # hooks need buffers made after this sets self._hooks itself) over its record (_robot_record),
        # compiled or, with inner_loop="python", the same source run as plain Python.
        self.law.prepare(self.law.state_size(self._J), max(self._J.shape))
        self._hooks = hooks
        self._step_fns = None
        self._rec: StepRecord | PythonStepRecord | None = None

    #: Largest distance (m) between two points the tool can reach: bounds the translation error
    #: (set by each robot; see :meth:`_worst_cost_rate`).
    workspace_diameter: float = math.nan

    def _pose_bound(self) -> float:
        """``hypot(workspace_diameter, pi)`` over the position-controlled axes (m and rad): the largest
        ``||S X_e||`` the tool can show inside its workspace (a translation at most the workspace's
        diameter, a rotation at most pi rad)."""
        if not math.isfinite(self.workspace_diameter) or self.workspace_diameter <= 0:
            raise NotImplementedError(f"{type(self).__name__} must set workspace_diameter (m)")
        pairs = [(d > 0, name not in ("x", "y", "z")) for d, name in zip(self.delta, self.axis_names, strict=True)]
        translation = self.workspace_diameter if any(on and not rot for on, rot in pairs) else 0.0
        rotation = math.pi if any(on and rot for on, rot in pairs) else 0.0
        return math.hypot(translation, rotation)

    def _worst_cost_rate(self) -> float:
        """The cost per second of the worst state a running episode can be in: the pose error at its
        bound and the force error at twice the force limit.

        * Pose: the tool and the desired point both lie in the workspace, so a translation error is at
          most ``workspace_diameter``; a rotation error (wrapped angle or rotation vector) is at most
          pi rad. Only position-controlled axes count (``S X_e``).
        * Force: while the episode runs the normal force stays below ``force_limit`` (a step above it
          ends the episode) and the desired force is below it too; twice the limit also covers
          friction and a tilted normal (a surface edge) feeding the force axis.

        With this rate, an early end at time ``t`` costs its errors so far, plus ``worst_cost_rate * (T -
        t)`` for the time it cut off, plus its penalty (default ``worst_cost_rate * T``, the most a
        finished episode can cost). So ending early is never cheaper than any finished episode, and
        surviving longer still pays (tests/test_termination.py holds both against policies that end
        early, and checks that running episodes stay within the rate)."""
        pose = self._pose_bound()
        force = 2.0 * self.force_limit if (self.delta < 1).any() else 0.0
        return self.position_weight * pose / self.position_scale + self.force_weight * force / self.force_scale

    # The episode's counters live in the step-output record, which both loops write.
    @property
    def _k(self) -> int:
        """Physics steps done in this episode (``n_physics`` before the first reset)."""
        return int(self._out.k[0])

    @_k.setter
    def _k(self, value: int) -> None:
        self._out.k[0] = value

    @property
    def _diverged(self) -> bool:
        return bool(self._out.diverged[0])

    @property
    def _force_exceeded(self) -> bool:
        return bool(self._out.force_exceeded[0])

    @property
    def robot_name(self) -> str:
        """The robot's name in the registry (``"planar"``, ``"puma"``, ``"stewart"``)."""
        from tt_envs.registry import robot_of_class

        return robot_of_class(type(self))

    @property
    def dt(self) -> float:
        """The agent step (s): ``frame_skip`` physics steps, as Gymnasium's ``MujocoEnv.dt``."""
        return self.agent_dt

    # ------------------------------------------------------------- keywords
    #: Largest desired force (N): about what the motors can push along the normal at the start pose.
    max_desired_force: float = math.inf
    #: The keyword that sets each scenario parameter where its name differs (e.g. stiffness: wall_stiffness).
    scenario_keywords: dict[str, str] = {}
    #: The robot's defaults for shared keywords that differ from SharedOptions' (e.g. episode_length).
    shared_defaults: dict[str, Any] = {}
    #: Coarsest physics step the robot's contact and constraints stay stable with (s), and why.
    max_physics_dt: tuple[float, str] = (0.005, "too coarse for the 1 kHz inner loop")

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        # The shared keywords' rows close the robot's ``## Arguments`` table (the docstring's last section).
        doc = cls.__doc__ or ""
        if "## Arguments" in doc and "| inner_loop |" not in doc:
            doc = doc.rstrip() + "\n" + argument_rows(cls.shared_defaults) + "    "
        # The shared episode-end rules fill the robot's (empty) ``## Episode End`` section.
        heading = "    ## Episode End\n"
        if heading in doc and "Ending early never pays" not in doc:
            doc = doc.replace(heading, heading + textwrap.indent(EPISODE_END, "    "), 1)
        cls.__doc__ = doc

    @classmethod
    def _keywords(cls) -> tuple[str, ...]:
        """The robot's own keyword names (its ``__init__``'s named parameters)."""
        code = cls.__init__.__code__
        return code.co_varnames[1:code.co_argcount + code.co_kwonlyargcount]

    @classmethod
    def keywords(cls) -> dict[str, Any]:
        """Every keyword the env takes with its default: the robot's own, then the shared ones."""
        import inspect

        own = {k: p.default for k, p in inspect.signature(cls.__init__).parameters.items()
               if p.kind is p.POSITIONAL_OR_KEYWORD and k != "self"}
        shared = SharedOptions.resolve({}, cls.shared_defaults)
        defaults = {f: getattr(shared, f) for f in SharedOptions.names()}
        return {**own, **defaults}

    def _accept_keywords(self, local_vars: Mapping[str, Any], options: Mapping[str, Any]) -> SharedOptions:
        """Refuse unknown keywords (naming them and the allowed ones), resolve and check the shared
        ones, and record every given keyword for pickling (``EzPickle``). Call first thing in a
        robot's ``__init__`` with ``locals()`` and its ``**options``."""
        from gymnasium.utils import EzPickle

        names = self._keywords()
        shared = SharedOptions.names()
        reject_unknown(type(self).__name__, {k: v for k, v in options.items() if k not in shared},
                       [*names, *shared])
        EzPickle.__init__(self, **{k: local_vars[k] for k in names}, **options)
        opts = SharedOptions.resolve(options, self.shared_defaults)
        limit, why = self.max_physics_dt
        if opts.physics_dt > limit:
            raise ValueError(f"physics_dt={opts.physics_dt!r} is {why}; use <= {limit} s")
        return opts

    def _build_controller(self, controller: Any, opts: SharedOptions) -> Controller:
        """The controller the ``controller`` keyword names, from the robot's table (``controllers``):
        a name outside it is refused naming the allowed ones (or with the robot's reason, for one it
        refuses on purpose); the nominal gains take the ``gains`` keyword's overrides. Sets
        ``self.controller``. Call right after :meth:`_accept_keywords`."""
        table = self.controllers
        reason = self.refused_controllers.get(controller) if isinstance(controller, str) else None
        if reason is not None:
            raise ValueError(reason.format(allowed=list(table)))
        check_choice("controller", controller, list(table))
        spec = table[controller]
        if spec.jacobian not in self.jacobians:
            raise ValueError(f"controller={controller!r}: its law takes {spec.jacobian}, which "
                             f"{type(self).__name__} does not compute (it gives {list(self.jacobians)})")
        delta = np.array(spec.selection)
        nominal = self._merged_gains(spec.nominal_gains, opts.gains)
        self.controller = controller
        return Controller(name=controller, spec=spec, law=spec.make_law(delta, nominal, opts.desired_force),
                          delta=delta, nominal_gains=nominal, action_gains=spec.action_gains,
                          jacobian=spec.jacobian)

    def _merged_gains(self, nominal: Mapping[str, float], gains: Mapping[str, Any] | None) -> dict[str, float]:
        """The controller's nominal gains with the ``gains`` keyword's overrides (names checked)."""
        out = dict(nominal)
        if gains:
            bad = set(gains) - set(out)
            if bad:
                raise ValueError(f"gains: unknown gain(s) {sorted(bad)}; allowed: {sorted(out)}")
            for k, v in gains.items():
                out[k] = positive(f"gains: {k}", v, allow_zero=True)
        return out

    # ------------------------------------------------------------------ hooks
    # The robot's compiled hooks, run as plain Python from Python (reset, scripted torques, tests): the
    # same source as the step's, and no compilation in this process.
    def _sense(self) -> None:
        r = self._records
        as_python(self._hooks[0])(r.robot, r.mj, r.state, self._k)

    def _pose_error(self, x_d: np.ndarray, x: np.ndarray, out: np.ndarray) -> None:
        as_python(self._hooks[1])(self._records.robot, x_d, x, out)

    def _task_wrench(self, f_world: np.ndarray, out: np.ndarray) -> None:
        as_python(self._hooks[2])(self._records.robot, f_world, out)

    # ------------------------------------------------------------ observation
    def _observation_layout(self) -> list[tuple[str, int, str]]:
        """(name, size, meaning) of each observation block, in order; the docstrings' table."""
        n, nq = self.n_task, self.model.nq
        return [
            ("X_e", n, "pose error S (X^d - X^a), zero in force directions"),
            ("V_e", n, "velocity error S (V^d - V^a)"),
            ("F_e", n, "force error (I - S)(F^d - F^a), zero in position directions (N)"),
            ("x", n, "actual task pose X^a"),
            ("x_des", n, "desired task pose X^d (equals X^a in force directions)"),
            ("f", n, "measured wrench the tool exerts on the surface (N)"),
            ("f_des", n, "desired wrench F^d (equals F^a in position directions)"),
            ("qpos", nq, "joint positions"),
            ("qvel", self.model.nv, "joint velocities"),
            ("phase", 3, "sin, cos of the trajectory phase; elapsed fraction t / episode_length"),
            ("task", 3, "the commanded task: desired force (N), trajectory amplitude (m), period (s)"),
            ("action", len(self._last_action), "gains mode: log10(K / K0) of each action gain (= action * "
             "gain_decades); residual and torque modes: the last action"),
        ] + ([("adapt", adapt.SIZE, "filtered force error (N) and rate (N/s), tracking error, log10 stiffness "
                                    "estimate / nominal, contact fraction (envs/adapt.py)")]
             if self.adaptation_obs else []) + \
            ([("adapt_history", adapt.SIZE * self.obs_history, "the adapt block at the ends of the last "
                                                                 "obs_history agent steps, newest first")]
             if self.obs_history else [])

    # --------------------------------------------------------------- the loop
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

    def _robot_record(self) -> tuple:
        """The robot's own record for its compiled hooks (``envs/compiled.py``); robots with hooks
        override this."""
        raise NotImplementedError

    def _build_step(self) -> None:
        """Bundle the owners' records into one StepRecord and compile (or fetch) the step; with
        ``inner_loop="python"``, the same records in a plain named tuple and the step as plain Python."""
        from tt_envs.envs.compiled import ACTION_MODE_IDS, make_step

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
                     decades=float(self.gain_decades),
                     rate_step=-1.0 if self.gain_rate_limit is None else float(self.gain_rate_limit * self.agent_dt),
                     scale=(np.zeros(self.n_u) if gains_mode else
                            self.residual_scale if self.action_mode == "residual" else self.torque_limit),
                     tau_offset=self._tau_offset)
        st = TaskStep(x=self._x, v=self._v, J=self._J, g=self._g, tool_pos=self._tool_pos,
                    tool_vel=self._tool_vel, x_d=self._x_d, v_d=self._v_d, X_e=self._X_e, V_e=self._V_e, F=self._F,
                    F_e=self._F_e, F_meas=self._F_meas, F_e_meas=self._F_e_meas, normal=self._normal, v_t=self._v_t,
                    f_world=self._f_world, f_on_tool=self._f_on_tool, f_dist=self._f_dist, zero3=self._zero3,
                    tau=self._tau)
        # Every scalar as the one type its field has: a user's int force_limit would otherwise type (and
        # compile, and cache) a second step.
        cfg = StepConfig(dt=float(self.dt_physics), n_physics=int(self.n_physics), frame_skip=int(self.frame_skip),
                         episode_length=float(self.episode_length), position_weight=float(self.position_weight),
                         force_weight=float(self.force_weight), position_scale=float(self.position_scale),
                         force_scale=float(self.force_scale), divergence_penalty=float(self.divergence_penalty),
                         force_limit=float(self.force_limit), safety_penalty=float(self.safety_penalty),
                         termination_cost_rate=float(self.termination_cost_rate),
                         max_joint_speed=float(self.max_joint_speed), max_pose_error=float(self.max_pose_error))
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

    @staticmethod
    def _check_residual_scale(value: Any, nu: int, torque_limit: np.ndarray) -> np.ndarray | None:
        if value is None:
            return None  # resolved against torque_limit by the caller
        items = np.atleast_1d(np.asarray(value, dtype=object))
        if items.ndim != 1 or items.size not in (1, nu) or not all(is_real(v) for v in items):
            raise ValueError(f"residual_scale={value!r} must be None, a number > 0 or {nu} numbers > 0 (N m or N)")
        arr = np.broadcast_to(items.astype(float), (nu,)).copy()
        if not np.isfinite(arr).all() or (arr <= 0).any() or (arr > torque_limit).any():
            raise ValueError(f"residual_scale={value!r} must be > 0 and at most each motor's torque limit "
                             f"{torque_limit.tolist()} (a larger residual only saturates the motor)")
        return arr

    def _scenario_of_objects(self) -> dict[str, float]:
        """The scenario the env's keywords built (no noise, no bias, surface where the keywords put it)."""
        amp, period = self.trajectory.amplitude_period()
        k, b, mu, _ = self.contact.params
        return {"stiffness": float(k), "damping": float(b), "friction": float(mu), "sensor_noise": 0.0,
                "sensor_bias": 0.0, "disturbance_amplitude": float(self.disturbance.params[0]),
                "disturbance_frequency": float(self.disturbance.params[1]), "trajectory_amplitude": amp,
                "trajectory_period": period, "desired_force": float(np.linalg.norm(self.desired_force)),
                "surface_offset": 0.0}

    def _apply_scenario(self, sc: Mapping[str, float]) -> None:
        """Write a full scenario into the arrays the inner loops read (in place: the compiled loop holds them)."""
        if self.trajectory.kernel_kind != 0 and sc["trajectory_amplitude"] <= 0.0:
            raise ValueError("scenario trajectory_amplitude must be > 0 for the constant-speed stroke (its travel)")
        cp = self.contact.params
        cp[0], cp[1], cp[2] = sc["stiffness"], sc["damping"], sc["friction"]
        self._bias[:] = sc["sensor_bias"]
        dp = self.disturbance.params
        dp[0], dp[1] = sc["disturbance_amplitude"], sc["disturbance_frequency"]
        self.trajectory.set_amplitude_period(sc["trajectory_amplitude"], sc["trajectory_period"])
        np.multiply(self.force_direction, sc["desired_force"], out=self.desired_force)
        sp, n = self.surface.params, self.surface.normal
        sp[0:3] = self._surface_point0 + sc["surface_offset"] * n
        sp[6] = float(n @ sp[0:3])
        self.surface.point, self.surface.offset = sp[0:3].copy(), float(sp[6])
        self._command[:] = (sc["desired_force"], sc["trajectory_amplitude"], sc["trajectory_period"])
        # Family features: the terrain over the path coordinate (0 where the task starts, along the
        # trajectory's axis) and the series over physics steps.
        s0, ds = families.terrain_grid(self.stroke_length(sc["trajectory_amplitude"]))
        g = self._terrain_geom
        axis = int(self.trajectory.axis)
        g[:] = 0.0
        g[axis] = self.trajectory.base[axis]
        g[3 + axis] = 1.0
        g[6], g[7] = s0, ds
        self._family_on[0] = families.terrain_table(sc, s0, ds, self._terrain)
        self._family_on[1] = families.time_series(sc, self.dt_physics, self._series)
        self.scenario = dict(sc)
        if hasattr(self, "_path_cache"):
            del self._path_cache

    def stroke_length(self, amplitude: float) -> float:
        """Path length (m) the trajectory covers: ``2 A`` for the sinusoids, the travel of the stroke."""
        return float(amplitude) if self.trajectory.kernel_kind != 0 else 2.0 * float(amplitude)

    def family_context(self, sc: Mapping[str, float]) -> families.FamilyContext:
        return families.FamilyContext(
            robot=self.robot_name, stroke=self.stroke_length(sc["trajectory_amplitude"]),
            episode_length=self.episode_length, desired_force=float(sc["desired_force"]),
            stiffness=float(self.nominal_scenario["stiffness"]), force_limit=self.force_limit,
            max_desired_force=self.max_desired_force)

    def feature_limits(self) -> families.FeatureLimits:
        return families.FeatureLimits(force_limit=self.force_limit, max_desired_force=self.max_desired_force,
                                      episode_length=self.episode_length)

    def privileged_state(self) -> dict[str, float]:
        """The scenario's state at the tool now, for privileged oracles (never an agent's input):
        ``stiffness`` (N/m) and ``friction`` under the tool, ``surface_height`` (m, < 0 in a groove),
        ``burst_force`` (N), ``desired_force`` (N), ``path`` (m along the trajectory from its start),
        ``phase`` (t / episode_length) and ``in_contact`` (0/1) of the last physics step."""
        k = max(self._k - 1, 0)
        s, stiff, mu, h, _ = terrain_at(self._terrain_geom, self._terrain, self._tool_pos)
        if not self._family_on[0]:
            stiff, mu, h = float(self.contact.params[0]), float(self.contact.params[2]), 0.0
        return {"stiffness": float(stiff), "friction": float(mu), "surface_height": float(h),
                "burst_force": float(self._series[k, 0]) if self._family_on[1] else 0.0,
                "desired_force": float(np.linalg.norm(self.desired_force)), "path": float(s),
                "phase": float(self.data.time / self.episode_length),
                "in_contact": float(self._log["normal_force"][k] > 0.0)}

    def _new_scenario(self, options: Mapping[str, Any] | None) -> dict[str, float]:
        if options is not None and not isinstance(options, Mapping):
            raise ValueError(f"reset options={options!r:.80} must be None or a dict, e.g. "
                             "{'scenario': {'stiffness': 2e4}}")
        options = dict(options or {})
        unknown = set(options) - {"scenario"}
        if unknown:
            raise ValueError(f"reset options {sorted(unknown)} are not supported; allowed: ['scenario']")
        try:
            pinned = scenarios.check_scenario(options.get("scenario"), scenarios.ScenarioLimits.of_env(self))
        except scenarios.ScenarioError as exc:
            raise ValueError(str(exc)) from None
        sc = scenarios.draw(self.np_random, self.randomization, self.nominal_scenario)
        sc.update(pinned)
        if self.family is not None:
            # The family's features are drawn after the stationary parameters (whose draws therefore
            # match the stationary family's for the same seed), around the pinned values.
            drawn = families.FAMILIES[self.family].draw(self.np_random, self.family_context(sc))
            sc.update({k: v for k, v in drawn.items() if k not in pinned})
        return sc

    # ------------------------------------------------------------- gym API
    def scripted_torque(self) -> np.ndarray:
        """The torques the env's own law (``controller``, current gains) would apply now.

        For scripted policies in ``"torque"`` mode (:class:`baselines.policies.ScriptedPolicy`):
        senses the current state exactly as the next physics step will (``mj_forward``, then the same
        hooks and the same force-sensor sample) and advances the law's integrator by one physics step,
        so a policy acting every physics step reproduces the inner controller. A copy is returned.
        """
        if self._law_on:
            raise RuntimeError("scripted_torque() is for action_mode='torque', where the env runs no law itself")
        if self._k >= self.n_physics:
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
        torque_limit`` with gravity compensation (``g`` as sensed by the last :meth:`scripted_torque`
        or physics step), ``tau / torque_limit`` without; clipped to [-1, 1]."""
        if self._law_on:
            raise RuntimeError("torque_action() is for action_mode='torque'")
        tau = np.asarray(tau, dtype=float)
        if self.gravity_compensation:
            tau = tau - self._g
        return np.clip(tau / self.torque_limit, -1.0, 1.0)

    def _expected_action(self) -> str:
        """What an action is, for error messages: its shape and what each entry drives."""
        if self.action_mode == "gains":
            entries = f"one entry per gain {list(self.action_gains)}"
        else:
            motors = [mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_ACTUATOR, i) or str(i) for i in range(self.n_u)]
            entries = f"one entry per motor {motors} ({self.action_mode} mode)"
        return f"expected shape {self.action_space.shape}: {entries}, real numbers in [-1, 1]"

    def _validate_action(self, action: Any) -> np.ndarray:
        try:
            raw = np.asarray(action) if not isinstance(action, (str, bytes)) else None
        except (TypeError, ValueError):  # ragged nesting: numpy cannot make an array of it
            raw = None
        # Booleans, strings, complex numbers and objects are refused rather than cast.
        if raw is None or raw.dtype.kind not in "iuf":
            kind = type(action).__name__ if raw is None else f"dtype {raw.dtype}"
            raise ValueError(f"action={action!r:.80} is not allowed ({kind}); {self._expected_action()}")
        a = raw.astype(np.float64)
        if a.shape != self.action_space.shape:
            raise ValueError(f"action has shape {a.shape}; {self._expected_action()}")
        if not np.isfinite(a).all():
            raise ValueError(f"action contains non-finite values: {a!r}; {self._expected_action()}")
        # Values outside [-1, 1] are clipped, as SB3 does for Box actions.
        return np.clip(a, -1.0, 1.0)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        sc = self._new_scenario(options)
        self._apply_scenario(sc)
        if sc["sensor_noise"] > 0.0:
            self._noise[:] = self.np_random.standard_normal(self._noise.shape)
            self._noise *= sc["sensor_noise"] * self.force_mask
        else:
            self._noise[:] = 0.0
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        d.qpos[:] = self._q_start
        mujoco.mj_forward(m, d)
        self.law.set_gains(self.nominal_gains)
        self.law.reset()
        self._gain_log10[:] = 0.0
        self._last_action[:] = 0.0
        self._tau_offset[:] = 0.0
        o = self._out
        o.k[0] = 0
        o.t[0] = d.time
        o.diverged[0] = o.force_exceeded[0] = False
        o.total_position[0] = o.total_force[0] = o.total_penalty[0] = o.total_remaining[0] = 0.0
        if self._rec is None:
            self._build_step()
        self._refresh_task_state()
        adapt.adapt_reset(self._adapt_state, self._adapt_hist, self._adapt_coef, self._tool_pos,
                          self._surface_normal0)
        self._F[:] = 0.0
        np.subtract(self.desired_force, self._F, out=self._F_e)
        self._F_e *= self.force_mask
        np.multiply(self._bias + self._noise[0], self.force_mask, out=self._F_meas)
        np.subtract(self.desired_force, self._F_meas, out=self._F_e_meas)
        self._F_e_meas *= self.force_mask
        for arr in self._log.values():
            arr[:] = 0.0
        self._log["x"][0] = self._x
        self._log["x_des"][0] = self.delta * self._x_d + self.force_mask * self._x
        self._log["f_des"][0] = self.force_mask * self.desired_force
        if self.render_mode == "human":
            self.render()
        o.ended[0] = False
        # The reset's info has the step's keys: nothing happened yet, at the log's first row.
        for name in ("reward_position", "reward_force", "max_normal_force", "penalty", "remaining_cost",
                     "contact_fraction"):
            getattr(o, name)[0] = 0.0
        o.in_contact[0] = False
        log = self._log
        o.x[:], o.x_des[:], o.f[:], o.f_des[:] = log["x"][0], log["x_des"][0], log["f"][0], log["f_des"][0]
        info = self._info(0)
        info["scenario"] = dict(self.scenario)
        self._step_fns.observe(self._rec)
        return self._out.obs.copy(), info

    def step(self, action):
        rec, o = self._rec, self._out
        if rec is None:  # before the first reset: the action's own error first, then the order's
            self._validate_action(action)
            raise RuntimeError("step() needs reset() first: the episode has not started or has ended")
        # The fast path: a float array of the right shape (what SB3 and Gymnasium's samplers give); the
        # step refuses non-finite entries and clips. Anything else gets every check first.
        if type(action) is np.ndarray and action.dtype.kind == "f" and action.shape == self._action_shape:
            a = action if action.dtype == np.float64 and action.flags.c_contiguous else \
                np.ascontiguousarray(action, dtype=np.float64)
        else:
            a = np.ascontiguousarray(self._validate_action(action))
        if o.ended[0]:
            raise RuntimeError("step() needs reset() first: the episode has not started or has ended")
        k0 = o.k.item()
        if not self._agent_step(rec, a):
            raise ValueError(f"action contains non-finite values: {a!r}; {self._expected_action()}")
        info = self._info(k0)
        if o.ended[0] or self.render_mode == "human":  # the episode's end (or a window): the general path
            return self._end_step(o.obs.copy(), o.reward.item(), info)
        return o.obs.copy(), o.reward.item(), False, False, info

    def _info(self, k0: int) -> dict[str, Any]:
        """``info`` of the agent step that began at physics step ``k0`` (the reset's: nothing done yet),
        read from the step-output record that both loops write. The one place ``info`` is built: the
        vector env calls it too."""
        o = self._out
        info: dict[str, Any] = {"time": self.data.time, "selection": self.delta.copy(),
                                "gains": dict(zip(self._gain_names, self._gain_vector.tolist(), strict=True))}
        for key, field, vector in OUT_INFO:
            value = getattr(o, field)
            info[key] = value.copy() if vector else value.item()
        if self._extra_info:
            info.update(self._step_info(k0))
        return info

    def _end_step(self, obs: np.ndarray, reward: float, info: dict[str, Any]):
        o = self._out
        terminated = o.diverged.item() or o.force_exceeded.item()
        truncated = (not terminated) and o.k.item() >= self.n_physics
        if terminated or truncated:
            info["episode_metrics"] = self.episode_metrics()
            info["scenario"] = dict(self.scenario)
        if self.render_mode == "human":
            self.render()
        return obs, reward, terminated, truncated, info

    #: Whether the robot adds entries to every step's ``info`` (:meth:`_step_info`).
    _extra_info = False

    def _step_info(self, k0: int) -> dict[str, Any]:
        """Robot-specific ``info`` entries of the agent step that began at physics step ``k0``."""
        return {}

    # --------------------------------------------------------- episode data
    def episode_log(self) -> dict[str, np.ndarray]:
        """Copies of the per-physics-step log so far: ``t, x, x_des, f, f_des, X_e, F_e, tau, ...``."""
        return {k: v[: self._k].copy() for k, v in self._log.items()}

    def episode_metrics(self, t_from: float = 0.0, t_to: float = math.inf) -> dict[str, float]:
        """Paper error functions (:func:`tt_envs.metrics.error_summary`) over ``[t_from, t_to]``."""
        t = self._log["t"][: self._k]
        sel = (t >= t_from - 1e-12) & (t <= t_to + 1e-12)
        out = error_summary(self._log["X_e"][: self._k][sel], self._log["F_e"][: self._k][sel],
                            self.delta, self.dt_physics, self.axis_names)
        fn = self._log["normal_force"][: self._k][sel]
        out["contact_fraction"] = float((fn > 0).mean()) if fn.size else 0.0
        out["max_normal_force"] = float(fn.max(initial=0.0))
        out["diverged"] = float(self._diverged)
        out["force_limit_exceeded"] = float(self._force_exceeded)
        # The reward's terms over the whole episode (not windowed): cost == -return exactly.
        o = self._out
        out["combined_error"] = -(float(o.total_position[0]) + float(o.total_force[0]))
        out["penalty"] = float(o.total_penalty[0])
        out["remaining_cost"] = float(o.total_remaining[0])
        out["cost"] = out["combined_error"] + out["penalty"] + out["remaining_cost"]
        return out

    # -------------------------------------------------------------- render
    #: Scale of the drawn contact-force arrow (m per N): 10 N is drawn 20 cm long.
    FORCE_ARROW_SCALE = 0.02

    #: World offset of every marker from the point it marks, so that the surface or the robot does
    #: not hide it from the env's camera (e.g. lifted above a planar arm seen from the top).
    marker_offset = np.zeros(3)
    #: -1 draws the contact force as the surface's push on the tool (pointing out of the surface,
    #: toward the robot: visible from a camera on the robot's side); +1 as the tool's push on the
    #: surface (for a camera on the surface's far side).
    force_arrow_sign = -1.0

    def _task_point(self, x: np.ndarray) -> np.ndarray:
        """World position (plus ``marker_offset``) of the tool point for task pose ``x``."""
        p = np.zeros(3)
        p[: min(3, self.n_task) if self.n_task >= 6 else 2] = x[: 3 if self.n_task >= 6 else 2]
        return p + self.marker_offset

    def _path_points(self, n: int = 60) -> np.ndarray:
        x_d, v_d = np.zeros(self.n_task), np.zeros(self.n_task)
        pts = []
        for t in np.linspace(0.0, self.episode_length, n):
            self.trajectory(float(t), x_d, v_d)
            pts.append(self._task_point(x_d))
        return np.array(pts)

    def _render_markers(self) -> list[dict[str, Any]]:
        """Desired path (small green spheres), the desired point now (large green sphere) and the
        contact force (red arrow from the tool point, ``FORCE_ARROW_SCALE`` m per N, drawn as
        ``force_arrow_sign * F`` so that it points toward the camera's side of the surface)."""
        if not hasattr(self, "_path_cache"):
            self._path_cache = self._path_points()
        sphere, arrow = mujoco.mjtGeom.mjGEOM_SPHERE, mujoco.mjtGeom.mjGEOM_ARROW
        markers = [{"type": sphere, "size": np.full(3, 0.007), "pos": p, "rgba": np.array([0.1, 0.8, 0.2, 0.8])}
                   for p in self._path_cache]
        k = max(self._k - 1, 0)
        markers.append({"type": sphere, "size": np.full(3, 0.016), "pos": self._task_point(self._log["x_des"][k]),
                        "rgba": np.array([0.1, 0.9, 0.2, 1.0])})
        markers += self._feature_markers()
        f = self.force_arrow_sign * self._f_world
        norm = float(np.linalg.norm(f))
        if norm > 1e-9:
            z = f / norm
            helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
            xa = np.cross(helper, z)
            xa /= np.linalg.norm(xa)
            mat = np.column_stack([xa, np.cross(z, xa), z])
            pos = self._tool_pos + self.marker_offset
            markers.append({"type": arrow, "size": np.array([0.02, 0.02, self.FORCE_ARROW_SCALE * norm]),
                            "pos": pos, "mat": mat.ravel(), "rgba": np.array([0.9, 0.1, 0.1, 1.0])})
        return markers

    #: Marker colours of the family features along the path (stiffness, friction, groove) and of a burst.
    FEATURE_RGBA = {"stiffness_patches": (0.55, 0.2, 0.8, 0.9), "friction_patches": (0.6, 0.35, 0.1, 0.9),
                    "grooves": (0.3, 0.3, 0.3, 0.9), "force_bursts": (1.0, 0.55, 0.0, 1.0)}

    def _feature_markers(self) -> list[dict[str, Any]]:
        """The scenario's patches and grooves as coloured spheres along the desired path (where the
        tool passes over them), and an acting force burst as an orange arrow at the tool."""
        sc, axis = self.scenario, int(self.trajectory.axis)
        base = np.array(self.trajectory.base, dtype=float)
        out = []
        for key in families.PATH_KEYS:
            rgba = np.array(self.FEATURE_RGBA[key])
            for r in sc.get(key) or ():
                for s in np.linspace(r["start"], r["end"], max(2, min(20, int((r["end"] - r["start"]) / 0.005)))):
                    x = base.copy()
                    x[axis] += s
                    out.append({"type": mujoco.mjtGeom.mjGEOM_SPHERE, "size": np.full(3, 0.011),
                                "pos": self._task_point(x), "rgba": rgba})
        burst = float(self._series[max(self._k - 1, 0), 0]) if self._family_on[1] else 0.0
        if burst != 0.0:
            z = np.sign(burst) * self._dist_dir * self.force_arrow_sign * -1.0
            helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
            xa = np.cross(helper, z)
            xa /= np.linalg.norm(xa)
            mat = np.column_stack([xa, np.cross(z, xa), z])
            out.append({"type": mujoco.mjtGeom.mjGEOM_ARROW,
                        "size": np.array([0.015, 0.015, self.FORCE_ARROW_SCALE * abs(burst)]),
                        "pos": self._tool_pos + self.marker_offset, "mat": mat.ravel(),
                        "rgba": np.array(self.FEATURE_RGBA["force_bursts"])})
        return out

    def render(self):
        """``rgb_array``: an (H, W, 3) uint8 frame; ``human``: a window. Both draw the robot, the
        surface, the desired path and the contact force. Headless machines need ``MUJOCO_GL=egl``."""
        if self.render_mode is None:
            gym.logger.warn("render() called without render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        if self._renderer is None:
            from gymnasium.envs.mujoco.mujoco_rendering import MujocoRenderer

            self._renderer = MujocoRenderer(self.model, self.data, default_cam_config=self._camera,
                                            width=640, height=480)
        viewer = self._renderer._get_viewer(self.render_mode)
        for marker in self._render_markers():
            viewer.add_marker(**marker)
        return self._renderer.render(self.render_mode)

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
