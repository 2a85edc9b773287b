"""Batched vector envs: N envs of one robot in one batch of buffers, stepped in one compiled call.

``gym.make_vec("TargetTrack-PUMA-v0", num_envs=8, vectorization_mode="vector_entry_point")`` (the
default mode for these ids) builds a :class:`TargetTrackVectorEnv`. Its N envs are ordinary
:class:`~tt_envs.envs.base.TargetTrackEnv` objects (own ``mjModel``/``mjData``, law, records) whose
per-env buffers are rows of one :class:`~tt_envs.envs.records.Batch` (env ``b`` holds row ``b``), so
the batched observations, rewards and flags are those arrays themselves. ``step`` runs one compiled loop
over the N envs' :class:`StepRecord` structs that calls the same compiled ``agent_step`` a single env
calls, on ``num_threads`` threads with the GIL released: the calling thread and ``num_threads - 1``
helper threads (:class:`StepTeam`) each run the loop, taking the next env from a shared atomic
counter until none is left.
MuJoCo is thread-safe across separate ``mjData`` (each env has its own model and data too). Each env
of a batch therefore computes exactly what it computes alone: same seed, scenario and actions give
the same bits (``tests/test_vector.py``).

Everything that is not the agent step runs in Python per env, as in a single env: ``reset`` (only for
the envs that ended), the end-of-episode metrics and the rare ``info`` entries.

Conventions (Gymnasium 1.x vector API, as ``SyncVectorEnv``):

* autoreset: ``autoreset_mode`` keyword, default ``AutoresetMode.NEXT_STEP`` (Gymnasium's default):
  the step after an env ended resets it (its action is ignored, reward 0, not terminated or
  truncated) and returns its first observation. ``SAME_STEP`` resets in the step that ended it and
  puts ``final_obs`` / ``final_info`` in ``info``; ``DISABLED`` leaves resets to the caller
  (``reset(options={"reset_mask": mask})``). ``metadata["autoreset_mode"]`` says which.
* ``reset(seed=s)``: env ``i`` is reset with ``s + i``; a list gives one seed per env; None leaves
  each env's generator as it is (fresh envs draw OS entropy).
* ``reset(options=...)``: a dict for every env (``{"scenario": {...}}``), or a list of N dicts (or
  None) for one each.
* ``info``: a dict of arrays with ``_key`` masks (``VectorEnv._add_info``): the single env's step
  entries for every stepped env, its reset entries for every env reset, ``episode_metrics`` and
  ``scenario`` for the envs whose episode ended.

``inner_loop="python"`` (the reference loop) has no compiled step to batch and is refused.

Threads: not numba's ``parallel=True``. Its ``workqueue`` layer leaves the calling thread waiting
while two pool threads run the two halves; Linux wakes both onto the one idle core (the caller still
holds the other) and does not move a task that ran less than 0.5 ms ago to the core the caller then
frees, so the halves of a short call (8 PUMA envs: 2 x 300 us) ran one after the other on one core
(traced: zero overlap, a 2-thread call 1.3x slower than 1 thread). Its OpenMP layer lets the caller
take part, but is not fork-safe (GNU OpenMP) and needs ``OMP_WAIT_POLICY`` set before it loads (its
spinning workers starved the loaded machine). Here the caller takes part and the helpers block on
locks; claiming envs one by one lets a thread that got its core late do less, so a loaded machine
costs the second thread nothing instead of slowing the call down.
"""

from __future__ import annotations

import os
import threading
import weakref
from collections.abc import Callable, Sequence
from typing import Any

import numba
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numba.typed import List as TypedList

from tt_envs.envs.base import OUT_INFO, TargetTrackEnv
from tt_envs.envs.records import Batch, batch_slot
from tt_envs.registry import robot as find_robot
from tt_envs.validation import is_integer

__all__ = ["PlanarVectorEnv", "PumaVectorEnv", "StewartVectorEnv", "TargetTrackVectorEnv", "max_threads"]

def max_threads() -> int:
    """The most threads a batched step can use: numba's thread count (``NUMBA_NUM_THREADS``, the
    cores unless the user caps it)."""
    return int(numba.config.NUMBA_NUM_THREADS)


class _Job:
    """What a :class:`StepTeam`'s helpers share: the call to run, its errors, the stop flag."""

    def __init__(self) -> None:
        self.fn: Callable | None = None
        self.args: tuple[Any, ...] = ()
        self.errors: list[BaseException] = []
        self.stop = False


def _serve(job: _Job, go: threading.Lock, done: threading.Lock) -> None:
    """A helper thread: wait for ``go``, run the job, release ``done``; until ``job.stop``."""
    while True:
        go.acquire()
        if job.stop:
            done.release()
            return
        try:
            assert job.fn is not None
            job.fn(*job.args)
        except BaseException as exc:  # re-raised by StepTeam.run: the caller must not wait forever
            job.errors.append(exc)
        done.release()


def _stop(job: _Job, gos: list[threading.Lock], dones: list[threading.Lock], pid: int) -> None:
    if os.getpid() != pid:
        return  # a forked child (its finalizer runs at exit): the helpers were the parent's
    job.stop = True
    for go in gos:
        go.release()
    for done in dones:
        done.acquire()


class StepTeam:
    """Runs ``fn(*args)`` (a ``nogil`` compiled function that shares out its own work, as
    ``batch_step``) on the calling thread and ``helpers`` daemon threads at once, and returns when
    all are done.

    Each helper blocks on its own lock between calls, so an idle team costs no CPU and a wake-up is
    one futex call. The helpers start on first use, and again in a forked child (threads do not
    survive a fork); they end with :meth:`close` or when the team is garbage-collected (they hold
    no reference to it)."""

    def __init__(self, helpers: int):
        self.helpers = helpers
        self._pid = -1
        self._job = _Job()
        self._go: list[threading.Lock] = []
        self._done: list[threading.Lock] = []
        self._finalizer: weakref.finalize | None = None

    def _start(self) -> None:
        if self._finalizer is not None:
            self._finalizer.detach()  # the parent's helpers, in a forked child
        self._pid = os.getpid()
        self._job = _Job()
        self._go = [threading.Lock() for _ in range(self.helpers)]
        self._done = [threading.Lock() for _ in range(self.helpers)]
        for go, done in zip(self._go, self._done, strict=True):
            go.acquire()
            done.acquire()
            threading.Thread(target=_serve, args=(self._job, go, done), daemon=True, name="tt-envs-step").start()
        self._finalizer = weakref.finalize(self, _stop, self._job, self._go, self._done, self._pid)

    def run(self, fn: Callable, *args: Any) -> None:
        """``fn(*args)`` on this thread and every helper at once; re-raises a helper's exception."""
        if self._pid != os.getpid():
            self._start()
        job = self._job
        job.fn, job.args = fn, args
        for go in self._go:
            go.release()
        try:
            fn(*args)
        finally:
            for done in self._done:
                done.acquire()
            job.fn, job.args = None, ()
        if job.errors:
            error = job.errors[0]
            job.errors.clear()
            raise error

    def close(self) -> None:
        """End the helper threads (a later :meth:`run` starts new ones)."""
        if self._finalizer is not None and self._pid == os.getpid():
            self._finalizer()
        self._finalizer = None
        self._pid = -1


def _check_count(name: str, value: Any, hi: int | None = None) -> int:
    if not is_integer(value) or value < 1 or (hi is not None and value > hi):
        allowed = "an integer >= 1" + ("" if hi is None else f" and <= {hi} (numba's threads, NUMBA_NUM_THREADS)")
        raise ValueError(f"{name}={value!r} is not allowed; use {allowed}")
    return int(value)


class TargetTrackVectorEnv(VectorEnv):
    """``num_envs`` envs of one robot, all built with ``env_kwargs``, stepped together in one compiled,
    threaded call (see the module docstring for the conventions).

    Args:
        num_envs: number of envs (>= 1).
        num_threads: threads of the compiled step, 1 to ``max_threads()``; default ``min(max_threads(),
            num_envs)`` (more threads than envs cannot help).
        autoreset_mode: ``AutoresetMode`` or its value; default ``NEXT_STEP``.
        **env_kwargs: the robot env's keywords, the same for every env.
    """

    #: Robot name (``tt_envs.registry``); set by the per-robot subclasses the registry names.
    robot: str = ""

    def __init__(self, num_envs: int = 1, *, num_threads: int | None = None,
                 autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP, robot: str | None = None,
                 **env_kwargs: Any):
        name = robot or self.robot
        if not name:
            raise TypeError("TargetTrackVectorEnv needs robot= (a name in tt_envs.registry.ROBOTS), or use a "
                            "per-robot subclass such as PumaVectorEnv")
        self.robot_spec = find_robot(name)
        self.num_envs = _check_count("num_envs", num_envs)
        self.num_threads = (min(max_threads(), self.num_envs) if num_threads is None
                            else _check_count("num_threads", num_threads, max_threads()))
        try:
            self.autoreset_mode = AutoresetMode(autoreset_mode)
        except ValueError:
            raise ValueError(f"autoreset_mode={autoreset_mode!r} is not allowed; choose one of "
                             f"{[m.value for m in AutoresetMode]} (or an AutoresetMode)") from None
        if env_kwargs.get("inner_loop", "compiled") != "compiled":
            raise ValueError(f"inner_loop={env_kwargs['inner_loop']!r}: a vector env batches the compiled step "
                             "only; use inner_loop='compiled' (the default), or gymnasium.vector.SyncVectorEnv for "
                             "the Python reference loop")
        env_class = self.robot_spec.env_class()
        self.batch = Batch(self.num_envs, 0)
        self.envs: list[TargetTrackEnv] = []
        for i in range(self.num_envs):
            with batch_slot(self.batch.row(i)):
                env = env_class(**env_kwargs)
            if env._batch.arrays is not self.batch.arrays or env._batch.index != i:
                raise RuntimeError(f"{env_class.__name__} did not take its batch row {i} (records.batch_slot)")
            if env._hooks is None:
                raise ValueError(f"{env_class.__name__} has no compiled step to batch")
            self.envs.append(env)
        self.env_kwargs = dict(env_kwargs)
        first = self.envs[0]
        self.metadata = {**first.metadata, "autoreset_mode": self.autoreset_mode}
        self.render_mode = first.render_mode
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.n_physics = first.n_physics
        self.frame_skip = first.frame_skip

        # The batch's own arrays (row b is env b's buffer): no stacking per step.
        a = self.batch.arrays
        self._obs = a["out.obs"]
        self._reward = a["out.reward"][:, 0]
        self._k = a["out.k"][:, 0]
        self._diverged = a["out.diverged"][:, 0]
        self._force_exceeded = a["out.force_exceeded"][:, 0]
        self._ended = a["out.ended"][:, 0]
        self._recs: TypedList | None = None
        self._batch_step: Callable | None = None
        self._counter = np.zeros(1, dtype=np.int64)  # batch_step's next env to claim
        # More threads than envs would only wake helpers that find nothing to claim.
        helpers = min(self.num_threads, self.num_envs) - 1
        self._team = StepTeam(helpers) if helpers > 0 else None
        self._ok = np.ones(self.num_envs, dtype=np.bool_)
        self._all = np.ones(self.num_envs, dtype=np.bool_)
        self._autoreset = np.zeros(self.num_envs, dtype=np.bool_)
        self._action_shape = (self.num_envs, *self.single_action_space.shape)
        self._selection = np.stack([env.delta for env in self.envs])  # constant: info["selection"]

    # ------------------------------------------------------------ the engine
    def _compile(self) -> None:
        """The typed list of the envs' records and the batched step (after every env's first reset,
        which builds its record)."""
        recs = TypedList()
        for env in self.envs:
            recs.append(env._rec)
        self._recs = recs
        self._batch_step = self.envs[0]._step_fns.batch_step

    def _check_actions(self, actions: Any) -> np.ndarray:
        """``actions`` as a C-contiguous float64 ``(num_envs, k)`` array; refuses other kinds, shapes and
        non-finite entries (naming the envs), before any env steps. Values outside [-1, 1] are clipped
        by the compiled step."""
        raw = np.asarray(actions) if not isinstance(actions, (str, bytes)) else None
        if raw is None or raw.dtype.kind not in "iuf":
            kind = type(actions).__name__ if raw is None else f"dtype {raw.dtype}"
            raise ValueError(f"actions={actions!r:.80} are not allowed ({kind}); expected real numbers of shape "
                             f"{self._action_shape} (num_envs, action size)")
        if raw.shape != self._action_shape:
            raise ValueError(f"actions have shape {raw.shape}; expected {self._action_shape} (num_envs, action size): "
                             f"{self.envs[0]._expected_action()}")
        a = np.ascontiguousarray(raw, dtype=np.float64)
        finite = np.isfinite(a).all(axis=1)
        if not finite.all():
            bad = np.flatnonzero(~finite).tolist()
            raise ValueError(f"actions of env(s) {bad} contain non-finite values: {a[bad]!r}")
        return a

    def _advance(self, actions: np.ndarray, active: np.ndarray) -> None:
        """One agent step of every env with ``active[b]`` (checked actions), in one compiled call."""
        if self._recs is None:
            raise RuntimeError("step() needs reset() first")
        over = active & self._ended
        if over.any():
            raise RuntimeError(f"env(s) {np.flatnonzero(over).tolist()} have ended and were not reset: "
                               f"reset them first (autoreset_mode={self.autoreset_mode.value})")
        self._ok[:] = True
        self._counter[0] = 0
        if self._team is None:
            self._batch_step(self._recs, actions, active, self._ok, self._counter)
        else:
            self._team.run(self._batch_step, self._recs, actions, active, self._ok, self._counter)
        if not self._ok.all():  # unreachable after _check_actions; the compiled step's own guard
            raise ValueError(f"env(s) {np.flatnonzero(~self._ok).tolist()} refused non-finite actions")

    def _flags(self) -> tuple[np.ndarray, np.ndarray]:
        """terminated, truncated of every env after its last step (as ``TargetTrackEnv._end_step``)."""
        terminated = self._diverged | self._force_exceeded
        truncated = ~terminated & (self._k >= self.n_physics)
        return terminated, truncated

    def _reset_env(self, i: int, seed: int | None = None, options: dict[str, Any] | None = None
                   ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset env ``i`` (Python, as a single env); its observation is also its row of the batch."""
        return self.envs[i].reset(seed=seed, options=options)

    def _env_info(self, i: int, k0: int) -> dict[str, Any]:
        """Env ``i``'s ``info`` of the step that began at physics step ``k0``, as the single env's
        ``step`` builds it (with ``episode_metrics`` and ``scenario`` if its episode ended)."""
        env = self.envs[i]
        o = env._out
        info = env._info(k0)
        if o.diverged.item() or o.force_exceeded.item() or o.k.item() >= env.n_physics:
            info["episode_metrics"] = env.episode_metrics()
            info["scenario"] = dict(env.scenario)
        return info

    def _batched_info(self, stepped: np.ndarray, k0: np.ndarray) -> dict[str, Any]:
        """The vector ``info`` of the envs in ``stepped``, built from the batch arrays (one copy per
        key, not one dict per env); the rare per-env entries through ``_add_info``."""
        if not stepped.any():
            return {}  # as Gymnasium: a key is absent when no env has it
        a = self.batch.arrays
        infos: dict[str, Any] = {"time": np.array([env.data.time for env in self.envs]),
                                 "selection": self._selection.copy()}
        for key, field, vector in OUT_INFO:  # the single env's entries (TargetTrackEnv._info), batched
            column = a[f"out.{field}"]
            infos[key] = column.copy() if vector else column[:, 0].copy()
        if not stepped.all():
            for value in infos.values():
                value[~stepped] = 0  # rows of envs that did not step hold no step info (masked out)
        for key in list(infos):
            infos[f"_{key}"] = stepped.copy()
        # The single env's info["gains"] is a dict by gain name: here a dict of arrays with its masks.
        vectors = np.stack([env.law.gain_vector for env in self.envs])
        gains: dict[str, np.ndarray] = {}
        for j, name in enumerate(self.envs[0].law.gain_names):
            gains[name] = np.where(stepped, vectors[:, j], 0.0)
            gains[f"_{name}"] = stepped.copy()
        infos["gains"], infos["_gains"] = gains, stepped.copy()
        extra = self.envs[0]._extra_info
        terminated, truncated = self._flags()
        ended = stepped & (terminated | truncated)
        for i in np.flatnonzero(stepped & (ended | extra)):
            env = self.envs[i]
            more = env._step_info(int(k0[i])) if extra else {}
            if ended[i]:
                more["episode_metrics"] = env.episode_metrics()
                more["scenario"] = dict(env.scenario)
            infos = self._add_info(infos, more, int(i))
        return infos

    # ------------------------------------------------------------- gym API
    def reset(self, *, seed: int | Sequence[int | None] | None = None,
              options: dict[str, Any] | Sequence[dict[str, Any] | None] | None = None):
        """Reset every env (or those of ``options["reset_mask"]``); see the module docstring for
        ``seed`` and ``options``. Returns the batched observations and the vector ``info``."""
        n = self.num_envs
        if seed is None:
            seeds: list[int | None] = [None] * n
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(n)]
        elif isinstance(seed, Sequence) and not isinstance(seed, str) and len(seed) == n:
            seeds = list(seed)
        else:
            raise ValueError(f"seed={seed!r} is not allowed; use None, an int (env i gets seed + i) or a list of "
                             f"num_envs={n} ints or None")
        mask = self._all
        if options is None or isinstance(options, dict):
            opts = dict(options or {})
            if "reset_mask" in opts:
                mask = opts.pop("reset_mask")
                if not (isinstance(mask, np.ndarray) and mask.dtype == np.bool_ and mask.shape == (n,)):
                    raise ValueError(f"options['reset_mask'] must be a bool numpy array of shape ({n},), "
                                     f"got {mask!r:.80}")
            per_env: list[dict[str, Any] | None] = [opts or None] * n
        elif isinstance(options, Sequence) and not isinstance(options, str) and len(options) == n:
            per_env = [None if o is None else dict(o) for o in options]
        else:
            raise ValueError(f"options={options!r:.80} is not allowed; use None, a dict for every env or a list of "
                             f"num_envs={n} dicts (or None)")
        infos: dict[str, Any] = {}
        for i in np.flatnonzero(mask):
            _, info = self._reset_env(int(i), seeds[i], per_env[i])
            infos = self._add_info(infos, info, int(i))
        self._autoreset[mask] = False
        if self._recs is None and all(env._rec is not None for env in self.envs):
            self._compile()
        return self._obs.copy(), infos

    def step(self, actions: Any):
        """One agent step of every env in one compiled call (see the module docstring for autoreset)."""
        a = self._check_actions(actions)
        k0 = self._k.copy()
        mode = self.autoreset_mode
        resetting = self._autoreset if mode == AutoresetMode.NEXT_STEP else ~self._all
        stepped = ~resetting
        self._advance(a, stepped)
        terminated, truncated = self._flags()
        terminated &= stepped
        truncated &= stepped
        rewards = np.where(stepped, self._reward, 0.0)
        done = terminated | truncated
        same_step = mode == AutoresetMode.SAME_STEP
        # SAME_STEP: an env that ended reports its step info in final_info only, its reset info on top.
        infos = self._batched_info(stepped & ~done if same_step else stepped, k0)
        if same_step and done.any():
            final_obs = self._obs.copy()
            for i in np.flatnonzero(done):
                i = int(i)
                infos = self._add_info(infos, {"final_obs": final_obs[i], "final_info": self._env_info(i, int(k0[i]))},
                                       i)
                _, info = self._reset_env(i)
                infos = self._add_info(infos, info, i)
        for i in np.flatnonzero(resetting):
            _, info = self._reset_env(int(i))
            infos = self._add_info(infos, info, int(i))
        self._autoreset = done.copy() if mode == AutoresetMode.NEXT_STEP else np.zeros_like(done)
        return self._obs.copy(), rewards, terminated, truncated, infos

    def render(self) -> tuple[Any, ...]:
        return tuple(env.render() for env in self.envs)

    def call(self, name: str, *args: Any, **kwargs: Any) -> tuple[Any, ...]:
        """Call (or read) attribute ``name`` of every env."""
        results = []
        for env in self.envs:
            attr = getattr(env, name)
            results.append(attr(*args, **kwargs) if callable(attr) else attr)
        return tuple(results)

    def get_attr(self, name: str) -> tuple[Any, ...]:
        return tuple(getattr(env, name) for env in self.envs)

    def set_attr(self, name: str, values: Any) -> None:
        """Set ``name`` on every env: one value for all, or a list/tuple of ``num_envs`` values."""
        if not isinstance(values, (list, tuple)):
            values = [values] * self.num_envs
        if len(values) != self.num_envs:
            raise ValueError(f"set_attr({name!r}): {len(values)} values for num_envs={self.num_envs} envs")
        for env, value in zip(self.envs, values, strict=True):
            setattr(env, name, value)

    @property
    def np_random_seed(self) -> tuple[int | None, ...]:
        return self.get_attr("np_random_seed")

    @property
    def np_random(self) -> tuple[np.random.Generator, ...]:
        return self.get_attr("np_random")

    def close_extras(self, **kwargs: Any) -> None:
        if getattr(self, "_team", None) is not None:
            self._team.close()
        for env in getattr(self, "envs", []):
            env.close()

    def __repr__(self) -> str:
        return (f"{type(self).__name__}({self.robot_spec.env_id}, num_envs={self.num_envs}, "
                f"num_threads={self.num_threads})")


class PlanarVectorEnv(TargetTrackVectorEnv):
    """Batched ``TargetTrack-Planar-v0``."""

    robot = "planar"


class PumaVectorEnv(TargetTrackVectorEnv):
    """Batched ``TargetTrack-PUMA-v0``."""

    robot = "puma"


class StewartVectorEnv(TargetTrackVectorEnv):
    """Batched ``TargetTrack-Stewart-v0``."""

    robot = "stewart"
