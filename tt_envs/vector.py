"""Batched vector envs: N envs of one robot in one batch of buffers, stepped in one compiled call.

``gym.make_vec("TargetTrack-PUMA-v0", num_envs=8, vectorization_mode="vector_entry_point")`` (the
default mode for these ids) builds a :class:`TargetTrackVectorEnv`. Its N envs are ordinary
:class:`~tt_envs.envs.base.TargetTrackEnv` objects (own ``mjModel``/``mjData``, law, records) whose
per-env buffers are rows of one :class:`~tt_envs.engine.records.Batch` (env ``b`` holds row ``b``), so
the batched observations, rewards and flags are those arrays themselves. ``step`` runs one compiled loop
over the N envs' :class:`StepRecord` structs that calls the same compiled ``agent_step`` a single env
calls, on ``num_threads`` threads with the GIL released: the calling thread and ``num_threads - 1``
helper threads (:class:`StepTeam`) each run the loop, claiming envs one by one from a shared atomic
counter until none is left (the protocol: ``engine/sync.py``). A helper that has finished polls for the
next step for ``spin_us`` before it blocks. Rewards, flags and the batched ``info`` come from one more
compiled pass over the batch's step-output rows (:func:`_gather_step`).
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
spinning workers starved the loaded machine). Here the caller takes part; claiming envs one by one
lets a thread that got its core late do less, so a loaded machine costs the second thread nothing
instead of slowing the call down. Helpers that blocked on a lock between steps (a futex wake, then the
GIL) started 10-45 us late on every step, a large share of a 300-600 us call: hence the short poll,
which yields the core between polls and ends in the same lock, so an idle vector env costs no CPU.
"""

from __future__ import annotations

import math
import os
import threading
import weakref
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import numba
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numba.typed import List as TypedList

from tt_envs.engine import sync
from tt_envs.engine.episode import episode_flags
from tt_envs.engine.records import OUT_FLAGS, OUT_FLOATS, Batch, batch_slot, out_float_slices, out_float_width
from tt_envs.envs.base import OUT_INFO, TargetTrackEnv
from tt_envs.jit import njit
from tt_envs.registry import ROBOTS, Robot
from tt_envs.registry import robot as find_robot
from tt_envs.validation import is_integer

# With the per-robot classes made at the end of the module from the registry (PlanarVectorEnv, ...).
__all__ = ["SPIN_US", "EnvSteps", "StepTeam", "TargetTrackVectorEnv", "max_threads",
           *(r.vector_class_name for r in ROBOTS)]

#: Default ``spin_us``: a helper polls this long for the next step before it blocks. It covers the
#: caller's work between two steps in a training loop (a policy's forward pass on a batch: a few hundred
#: microseconds), and bounds what an idle team burns.
SPIN_US = 1000.0


def max_threads() -> int:
    """The most threads a batched step can use: numba's thread count (``NUMBA_NUM_THREADS``, the
    cores unless the user caps it)."""
    return int(numba.config.NUMBA_NUM_THREADS)


def _serve(fn: Callable, args: tuple[Any, ...], ctl: np.ndarray, helper: int, go: threading.Lock, spin_ns: int,
           fns: np.ndarray, errors: list[BaseException]) -> None:
    """Helper thread ``helper``: block on ``go`` until woken, then run the compiled team function (which
    polls for calls and steps envs) until it falls asleep again; until the team stops."""
    seen = -1
    while True:
        go.acquire()
        while True:
            try:
                seen = fn(*args, ctl, helper, seen, spin_ns, fns)
            except BaseException as exc:  # re-raised by StepTeam.run on the calling thread
                errors.append(exc)
                seen = sync.helper_failed(ctl)
                continue  # awake (its SLEEP slot is clear): poll on
            break
        if seen < 0:
            return


def _stop(ctl: np.ndarray, gos: list[threading.Lock], pid: int) -> None:
    if os.getpid() != pid:
        return  # a forked child (its finalizer runs at exit): the helpers were the parent's
    asleep = np.zeros(len(gos), dtype=np.bool_)
    sync.stop(ctl, asleep)
    for h in np.flatnonzero(asleep):
        gos[h].release()


class StepTeam:
    """Runs a compiled team function ``fn(*args, ctl, helper, seen, spin_ns, fns)`` (the protocol of
    ``engine/sync.py``; ``batch_step`` of ``engine/template.py``) on the calling thread and ``helpers`` daemon
    threads at once, and returns when the work it shares out is done.

    A helper that finishes polls for the next call for ``spin_us`` microseconds (yielding its core to
    any other runnable thread between polls), then blocks on its own lock, so an idle team costs no
    CPU. The helpers start on first use, and again in a forked child (threads do not survive a fork);
    they end with :meth:`close`, at exit, or when the team is garbage-collected (they hold no
    reference to it). ``args`` are the same arrays on every call: write a call's inputs into them."""

    def __init__(self, fn: Callable, args: tuple[Any, ...], helpers: int, spin_us: float = 0.0):
        self.fn, self.args, self.helpers = fn, tuple(args), int(helpers)
        self.spin_ns = int(round(spin_us * 1000))
        self._fns = sync.os_functions()
        if self._fns[1] == 0:
            self.spin_ns = 0  # no clock to bound the polling with: helpers sleep at once
        self._pid = -1
        self._ctl = sync.control_array(self.helpers)
        self._go: list[threading.Lock] = []
        self._threads: list[threading.Thread] = []
        self._errors: list[BaseException] = []
        self._finalizer: weakref.finalize | None = None

    def _start(self) -> None:
        if self._finalizer is not None:
            self._finalizer.detach()  # the parent's helpers, in a forked child
        self._pid = os.getpid()
        self._ctl = ctl = sync.control_array(self.helpers)  # every helper asleep, its lock held
        self._errors = []
        self._go = [threading.Lock() for _ in range(self.helpers)]
        self._threads = []
        for h, go in enumerate(self._go):
            go.acquire()
            t = threading.Thread(target=_serve, args=(self.fn, self.args, ctl, h, go, self.spin_ns, self._fns,
                                                     self._errors), daemon=True, name=f"tt-envs-step-{h}")
            t.start()
            self._threads.append(t)
        self._finalizer = weakref.finalize(self, _stop, ctl, self._go, self._pid)

    def run(self) -> None:
        """One call: ``fn`` on this thread and every helper; re-raises a helper's exception."""
        if self._pid != os.getpid():
            self._start()
        ctl = self._ctl
        for h, go in enumerate(self._go):
            slot = sync.sleep_slot(h)
            if ctl[slot]:  # only this thread clears a slot, only its helper sets it: one release per sleep
                ctl[slot] = 0
                go.release()
        try:
            self.fn(*self.args, ctl, -1, 0, 0, self._fns)
        except BaseException:
            sync.abort(ctl, self._fns)  # no env steps once this raises
            raise
        if self._errors:
            error = self._errors[0]
            self._errors.clear()
            raise error

    def close(self) -> None:
        """End the helper threads (a later :meth:`run` starts new ones)."""
        if self._finalizer is not None and self._pid == os.getpid():
            self._finalizer()
            for t in self._threads:
                t.join(timeout=10)
        self._finalizer = None
        self._threads = []
        self._pid = -1


@njit(cache=True)
def _gather_step(out_float, out_flags, gains, k, n_physics, stepped, shown, rewards, terminated, truncated, floats,
                 flags, counts) -> None:
    """One pass over a batch's step outputs (rows: envs; ``out.float``, ``out.flags``, ``law.gains``,
    ``out.k``): ``rewards``, ``terminated``, ``truncated`` of the envs in ``stepped`` (0 / False
    elsewhere), and into ``floats`` (the float fields, then the gains) and ``flags`` (the flag fields),
    a column per env, those of the envs in ``shown`` (0 / False elsewhere). ``counts``: how many envs
    in ``stepped`` ended (``episode.episode_flags``), how many are in ``shown``."""
    n_float, n_gain, n_flag = out_float.shape[1], gains.shape[1], out_flags.shape[1]
    ended = n_shown = 0
    for b in range(stepped.size):
        term, trunc = episode_flags(out_flags[b, _DIVERGED], out_flags[b, _FORCE_EXCEEDED], k[b, 0], n_physics)
        term, trunc = stepped[b] and term, stepped[b] and trunc
        terminated[b], truncated[b] = term, trunc
        rewards[b] = out_float[b, _REWARD] if stepped[b] else 0.0
        ended += term or trunc
        on = shown[b]
        n_shown += on
        for j in range(n_float):
            floats[j, b] = out_float[b, j] if on else 0.0
        for j in range(n_gain):
            floats[n_float + j, b] = gains[b, j] if on else 0.0
        for j in range(n_flag):
            flags[j, b] = out_flags[b, j] and on
    counts[0], counts[1] = ended, n_shown


# The reward's column in an out.float row. _gather_step takes it as a constant, so it must not move with
# the task size: it lies before every field whose width is the task size (records.OUT_FLOATS).
_REWARD = out_float_slices(1)["reward"][0]
if any(width == "n" for _, width in OUT_FLOATS[:[name for name, _ in OUT_FLOATS].index("reward")]):
    raise RuntimeError("records.OUT_FLOATS: 'reward' must lie before the fields of task width")
_DIVERGED, _FORCE_EXCEEDED = OUT_FLAGS.index("diverged"), OUT_FLAGS.index("force_exceeded")


class EnvSteps(NamedTuple):
    """One agent step of every env of a vector env, as :meth:`TargetTrackVectorEnv.step_envs` gives it."""

    #: ``(num_envs, obs size)``, a copy.
    obs: np.ndarray
    #: ``(num_envs,)`` float64.
    rewards: np.ndarray
    #: ``(num_envs,)`` bool each: the episode flags (``engine/episode.py``).
    terminated: np.ndarray
    truncated: np.ndarray
    #: Each env's ``info``, as its own ``step`` builds it.
    infos: list[dict[str, Any]]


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
        spin_us: how long (microseconds) a helper thread that has finished its envs keeps polling for
            the next step before it blocks (>= 0; default ``SPIN_US``). Polling saves the wake-up on every
            step; 0 blocks at once, which costs the least CPU when other processes want the cores.
        **env_kwargs: the robot env's keywords, the same for every env.
    """

    #: Robot name (``tt_envs.registry``); set by the per-robot subclasses made from the registry (below).
    robot: str = ""

    def __init__(self, num_envs: int = 1, *, num_threads: int | None = None,
                 autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP, spin_us: float = SPIN_US,
                 robot: str | None = None, **env_kwargs: Any):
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
        if (isinstance(spin_us, bool) or not isinstance(spin_us, (int, float, np.integer, np.floating))
                or not math.isfinite(spin_us) or spin_us < 0):
            raise ValueError(f"spin_us={spin_us!r} is not allowed; use a finite number of microseconds >= 0")
        self.spin_us = float(spin_us)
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
        self._n_task = first.n_task
        self.frame_skip = first.frame_skip

        # The batch's own arrays (row b is env b's buffer): no stacking per step.
        a = self.batch.arrays
        self._obs = a["out.obs"]
        slices, flag_row = out_float_slices(self._n_task), {name: i for i, name in enumerate(OUT_FLAGS)}
        self._reward = a["out.float"][:, slices["reward"][0]]
        self._k = a["out.k"][:, 0]
        self._ended = a["out.flags"][:, flag_row["ended"]]
        # Where _gather's blocks hold each info entry: the float fields' rows, then the gains'.
        n_float = out_float_width(self._n_task)
        self._float_info = [("time", *slices["t"], False)] + [
            (key, *slices[field], vector) for key, field, vector in OUT_INFO if field in slices]
        self._flag_info = [(key, flag_row[field]) for key, field, _ in OUT_INFO if field in flag_row]
        self._gain_rows = [(name, n_float + j) for j, name in enumerate(first.law.gain_names)]
        self._n_float_rows, self._n_flag_rows = n_float + len(self._gain_rows), len(OUT_FLAGS)
        # The masks' keys, in the rows of _gather's mask block: every entry's, "_gains", each gain's.
        entries = [key for key, *_ in self._float_info] + [key for key, _ in self._flag_info] + ["selection"]
        self._mask_keys = [f"_{key}" for key in entries] + ["_gains"] + [f"_{name}" for name, _ in self._gain_rows]
        self._n_entry_masks = len(entries) + 1
        self._gather_in = (a["out.float"], a["out.flags"], a["law.gains"], a["out.k"], self.n_physics)
        self._counts = np.zeros(2, dtype=np.int64)  # _gather_step's envs ended, envs shown
        self._recs: TypedList | None = None
        self._team: StepTeam | None = None
        # The compiled step's inputs: the same arrays on every step (the helpers poll with them).
        self._action_shape = (self.num_envs, *self.single_action_space.shape)
        self._actions = np.zeros(self._action_shape, dtype=np.float64)
        self._active = np.zeros(self.num_envs, dtype=np.bool_)
        self._ok = np.ones(self.num_envs, dtype=np.bool_)
        self._all = np.ones(self.num_envs, dtype=np.bool_)
        self._none = np.zeros(self.num_envs, dtype=np.bool_)  # never written
        self._autoreset = np.zeros(self.num_envs, dtype=np.bool_)
        self._selection = np.stack([env.delta for env in self.envs])  # constant: info["selection"]

    # ------------------------------------------------------------ the engine
    def _compile(self) -> None:
        """The typed list of the envs' records and the batched step (after every env's first reset,
        which builds its record)."""
        recs = TypedList()
        for env in self.envs:
            recs.append(env._rec)
        self._recs = recs
        # More threads than envs would only wake helpers that find nothing to claim.
        helpers = min(self.num_threads, self.num_envs) - 1
        self._team = StepTeam(self.envs[0]._step_fns.batch_step, (recs, self._actions, self._active, self._ok),
                              helpers, self.spin_us)

    def check_actions(self, actions: Any) -> np.ndarray:
        """``actions`` copied into the step's float64 ``(num_envs, k)`` input buffer; refuses other kinds, shapes and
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
        a = self._actions  # the compiled step's input buffer
        a[...] = raw
        if not np.isfinite(a).all():
            bad = np.flatnonzero(~np.isfinite(a).all(axis=1)).tolist()
            raise ValueError(f"actions of env(s) {bad} contain non-finite values: {a[bad]!r}")
        return a

    def _advance(self, actions: np.ndarray, active: np.ndarray) -> None:
        """One agent step of every env with ``active[b]`` (checked actions), in one compiled call."""
        if self._team is None:
            if any(env._rec is None for env in self.envs):
                raise RuntimeError("step() needs reset() first")
            self._compile()
        over = active & self._ended
        if over.any():
            raise RuntimeError(f"env(s) {np.flatnonzero(over).tolist()} have ended and were not reset: "
                               f"reset them first (autoreset_mode={self.autoreset_mode.value})")
        if actions is not self._actions:
            self._actions[...] = actions
        self._active[...] = active
        self._ok[:] = True
        self._team.run()
        if not self._ok.all():  # unreachable after check_actions; the compiled step's own guard
            raise ValueError(f"env(s) {np.flatnonzero(~self._ok).tolist()} refused non-finite actions")

    def reset_env(self, i: int, seed: int | None = None, options: dict[str, Any] | None = None
                  ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset env ``i`` alone (Python, as a single env: its ``reset``), for a caller that drives the
        resets itself (``autoreset_mode=DISABLED``, as ``agents.vec_env`` does). Its observation is
        also its row of the batch."""
        return self.envs[i].reset(seed=seed, options=options)

    def step_envs(self, actions: Any) -> EnvSteps:
        """One agent step of every env, with no reset (``autoreset_mode=DISABLED``: every env must
        be running), and each env's ``info`` as the single env's ``step`` builds it
        (``TargetTrackEnv.step_info``): the form of an SB3 ``VecEnv``. :meth:`step` is Gymnasium's."""
        if self.autoreset_mode != AutoresetMode.DISABLED:
            raise RuntimeError(f"step_envs() leaves resets to the caller: build with autoreset_mode=DISABLED "
                               f"(this one has {self.autoreset_mode.value})")
        a = self.check_actions(actions)
        k0 = self._k.copy()
        self._advance(a, self._all)
        rewards, terminated, truncated, _, _ = self._gather(self._all, self._none)
        infos = [env.step_info(int(k)) for env, k in zip(self.envs, k0, strict=True)]
        return EnvSteps(obs=self._obs.copy(), rewards=rewards, terminated=terminated, truncated=truncated,
                        infos=infos)

    def _gather(self, stepped: np.ndarray, shown: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                                        dict[str, Any], int]:
        """rewards, terminated, truncated of the envs in ``stepped`` (zero / False elsewhere), the vector
        ``info`` of the envs in ``shown`` (the single env's step entries, TargetTrackEnv._info, as arrays
        with their ``_key`` masks; without the rare per-env ones) and how many envs ended, from one
        compiled pass over the batch's step outputs. The info arrays are views of two fresh blocks."""
        n = self.num_envs
        rewards, terminated, truncated = np.empty(n), np.empty(n, np.bool_), np.empty(n, np.bool_)
        floats, flags = np.empty((self._n_float_rows, n)), np.empty((self._n_flag_rows, n), np.bool_)
        counts = self._counts
        _gather_step(*self._gather_in, stepped, shown, rewards, terminated, truncated, floats, flags, counts)
        ended, n_shown = int(counts[0]), int(counts[1])
        if n_shown == 0:
            return rewards, terminated, truncated, {}, ended  # as Gymnasium: a key is absent when no env has it
        rows = list(floats)
        infos: dict[str, Any] = {key: floats[lo:hi].T if vector else rows[lo]
                                 for key, lo, hi, vector in self._float_info}
        for key, row in self._flag_info:
            infos[key] = flags[row]
        selection = self._selection.copy()
        if n_shown < n:
            selection[~shown] = 0.0
        infos["selection"] = selection
        # One block of masks, a row per key: each mask its own array, as Gymnasium's, for one allocation.
        keys = self._mask_keys
        masks = np.empty((len(keys), n), np.bool_)
        masks[:] = shown
        mask_rows = list(masks)
        infos.update(zip(keys[:self._n_entry_masks], mask_rows[:self._n_entry_masks], strict=True))
        # The single env's info["gains"] is a dict by gain name: here a dict of arrays with its masks.
        gains = {name: rows[row] for name, row in self._gain_rows}
        gains.update(zip(keys[self._n_entry_masks:], mask_rows[self._n_entry_masks:], strict=True))
        infos["gains"] = gains
        return rewards, terminated, truncated, infos, ended

    def _per_env_info(self, infos: dict[str, Any], shown: np.ndarray, ended: np.ndarray, k0: np.ndarray
                      ) -> dict[str, Any]:
        """``infos`` with the per-env entries: the robot's own step entries (``_robot_info``) of the envs in
        ``shown``, ``episode_metrics`` and ``scenario`` of the envs in ``ended``."""
        extra = self.envs[0]._has_robot_info
        for i in np.flatnonzero((shown & extra) | ended):
            env = self.envs[i]
            more = env._robot_info(int(k0[i])) if extra and shown[i] else {}
            if ended[i]:
                more.update(env._end_info())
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
            _, info = self.reset_env(int(i), seeds[i], per_env[i])
            infos = self._add_info(infos, info, int(i))
        self._autoreset[mask] = False
        return self._obs.copy(), infos

    def step(self, actions: Any):
        """One agent step of every env in one compiled call (see the module docstring for autoreset)."""
        a = self.check_actions(actions)
        k0 = self._k.copy()
        mode = self.autoreset_mode
        resetting = self._autoreset if mode == AutoresetMode.NEXT_STEP else self._none
        stepped = ~resetting
        self._advance(a, stepped)
        same_step = mode == AutoresetMode.SAME_STEP
        if not same_step:
            rewards, terminated, truncated, infos, n_ended = self._gather(stepped, stepped)
            done = terminated | truncated
            if n_ended or self.envs[0]._has_robot_info:
                infos = self._per_env_info(infos, stepped, done, k0)
        else:
            # SAME_STEP: an env that ended reports its step info in final_info only, its reset info on top.
            _, terminated, truncated, _, _ = self._gather(stepped, self._none)
            done = terminated | truncated
            rewards, terminated, truncated, infos, _ = self._gather(stepped, stepped & ~done)
            infos = self._per_env_info(infos, stepped & ~done, self._none, k0)
            final_obs = self._obs.copy()
            for i in np.flatnonzero(done):
                i = int(i)
                infos = self._add_info(infos, {"final_obs": final_obs[i],
                                               "final_info": self.envs[i].step_info(int(k0[i]))}, i)
                _, info = self.reset_env(i)
                infos = self._add_info(infos, info, i)
        for i in np.flatnonzero(resetting):
            _, info = self.reset_env(int(i))
            infos = self._add_info(infos, info, int(i))
        self._autoreset = done if mode == AutoresetMode.NEXT_STEP else self._none.copy()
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


def _vector_class(robot: Robot) -> type[TargetTrackVectorEnv]:
    """The batched vector env class of one registry entry (a module-level name, so it pickles)."""
    return type(robot.vector_class_name, (TargetTrackVectorEnv,),
                {"robot": robot.name, "__doc__": f"Batched ``{robot.env_id}``.", "__module__": __name__,
                 "__qualname__": robot.vector_class_name})


# One class per robot of the registry: PlanarVectorEnv, PumaVectorEnv, StewartVectorEnv, ...
for _robot in ROBOTS:
    globals()[_robot.vector_class_name] = _vector_class(_robot)
