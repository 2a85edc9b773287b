"""The compiled agent step: action, N physics steps (controller + penalty contact + ``mj_step1/2``),
reward terms, divergence and force-limit checks and the observation, in one numba call.

The physics steps call MuJoCo's C API (``mj_step1``, ``mj_step2``, ``mj_applyFT``) by address
(``envs/mjc.py``) on the same ``mjModel``/``mjData`` the Python bindings hold (their ``_address``).
The step's source is ``envs/step.py``; the Python reference loop runs the same source as plain
Python (``make_step(..., python=True)``), and the tests run both and compare.

Everything the step touches arrives in one :class:`~tt_envs.envs.records.StepRecord` of named
records (see ``records.py`` for who owns which). A robot supplies three njit hooks that read its own
record ``robot`` by field name::

    sense(robot, mj, st, k)            # fill st.x, st.v, st.J, st.g, st.tool_pos, st.tool_vel
    pose_error(robot, x_d, x, out)     # X^d - X^a (angles wrapped, rotation vectors)
    task_wrench(robot, f_world, out)   # world force at the tool point -> task wrench

and the law its kernel (``Law.kernel``, one signature for all laws). ``make_step`` makes one step
per (robot hooks, law kernel) from the template ``envs/step.py``, as a generated module in the cache
folder (``tt_envs.jit.cache_root``), so that numba caches its machine code on disk: the first process
on a machine compiles it (seconds), later ones load it (milliseconds). Hooks that cannot be imported
by name (a closure, ``__main__``) still work, compiled in memory once per process.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.util
import math
import os
import re
import shutil
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any, NamedTuple

import mujoco

from tt_envs.control.impedance import damping_into
from tt_envs.envs.episode import episode_flags
from tt_envs.jit import as_python, cache_root, file_digest, njit, package_root, source_digest
from tt_envs.tasks.kernels import phase_angle

#: ``act.mode`` of each ``action_mode`` keyword value.
ACTION_MODE_IDS = {"gains": 0, "residual": 1, "torque": 2, "impedance": 3, "impedance_variable": 4}


class CompiledStep(NamedTuple):
    """The compiled entry points of one (robot, law) pair."""

    #: ``agent_step(rec, action) -> ok``: check and apply the action, run one agent step, write ``rec.out``.
    agent_step: Callable
    #: ``observe(rec)``: write the observation of the current state into ``rec.out.obs``.
    observe: Callable
    #: ``batch_step(recs, actions, active, ok, ctl, helper, seen, spin_ns, fns)``: ``agent_step`` over a
    #: vector env's envs (``tt_envs.vector``), by the caller and its helper threads at once (``envs/sync.py``).
    batch_step: Callable



# The step's parts take the records they need (inlined into the step, so passing them costs nothing);
# only the entry points read them from the StepRecord, once per call: every read of a struct field
# takes (and later drops) a reference to each array in it.
@njit(inline="always")
def _observe(mj, st, task, act, out, log, cfg, ad) -> None:
    obs = out.obs
    n = task.delta.size
    k = max(out.k[0] - 1, 0)
    t = out.t[0]
    i = 0
    for j in range(n):
        obs[i + j] = st.X_e[j]
        obs[i + n + j] = st.V_e[j]
        obs[i + 2 * n + j] = st.F_e_meas[j]
        obs[i + 3 * n + j] = log.x[k, j]
        obs[i + 4 * n + j] = log.x_des[k, j]
        obs[i + 5 * n + j] = st.F_meas[j]
        obs[i + 6 * n + j] = task.F_d[j] * task.force_mask[j] + task.delta[j] * st.F_meas[j]
    i += 7 * n
    for j in range(mj.qpos.size):
        obs[i] = mj.qpos[j]
        i += 1
    for j in range(mj.qvel.size):
        obs[i] = mj.qvel[j]
        i += 1
    ph = phase_angle(task.traj_kind, task.traj_params, t)
    obs[i] = math.sin(ph)
    obs[i + 1] = math.cos(ph)
    obs[i + 2] = t / cfg.episode_length
    for j in range(3):
        obs[i + 3 + j] = task.command[j]
    i += 6
    if act.mode >= 3:  # impedance: the spring's extension X^t - X^a, then the stiffness part of the action
        e = act.target_err
        for j in range(e.size):
            obs[i + j] = e[j]
        for j in range(e.size, act.a.size):
            obs[i + j] = act.a[j]
        i += act.a.size
    else:
        src = act.log10 if act.mode == 0 else act.a
        for j in range(src.size):
            obs[i + j] = src[j]
        i += src.size
    if ad.on:
        for j in range(ad.size):
            obs[i + j] = ad.state[j]
        i += ad.size
        hist = ad.hist
        for r in range(hist.shape[0]):
            for j in range(hist.shape[1]):
                obs[i] = hist[r, j]
                i += 1
    for j in range(obs.size):
        v = obs[j]
        if not math.isfinite(v):
            obs[j] = 0.0 if math.isnan(v) else (1e6 if v > 0 else -1e6)


@njit(cache=True)
def observe(rec) -> None:
    """The observation vector (layout: ``TargetTrackEnv._observation_layout``) into ``rec.out.obs``,
    float32; non-finite entries (a diverged state) become 0 or +-1e6."""
    _observe(rec.mj, rec.state, rec.task, rec.act, rec.out, rec.log, rec.cfg, rec.adapt)


@njit(inline="always")
def apply_action(act, law) -> None:
    """What ``act.a`` (already checked and clipped) drives: gains ``K0 10^(a decades)`` (moving at most
    ``rate_step`` decades per agent step when that is >= 0), a residual torque ``a scale`` on top of the
    law, the motor torque ``a scale`` alone, or the impedance target (and stiffness)."""
    a = act.a
    if act.mode == 0:
        for i in range(a.size):
            if act.rate_step < 0.0:
                act.log10[i] = a[i] * act.decades
            else:
                now = act.log10[i]
                act.log10[i] = min(max(a[i] * act.decades, now - act.rate_step), now + act.rate_step)
            j = act.gain_index[i]
            law.gains[j] = act.nominal[j] * 10.0 ** act.log10[i]
    elif act.mode >= 3:
        # The target moves by at most ``scale`` (speed x agent_dt) per axis; the variable variant's second
        # half sets the stiffness, log-scaled about kp0.
        n = act.target.size
        for i in range(n):
            act.target[i] += a[i] * act.scale[i]
        if act.mode == 4:
            for i in range(n):
                act.kp[i] = act.kp0[i] * 10.0 ** (a[n + i] * act.decades)
            damping_into(act.kp, act.damping_ratio, act.kd)
    else:
        for i in range(a.size):
            act.tau_offset[i] = a[i] * act.scale[i]


#: ``physics``'s stop codes: the normal force exceeded ``force_limit``, or the simulation diverged.
STOP_FORCE, STOP_DIVERGED = 1, 2
#: MuJoCo's bad-qacc warning (its counter in ``mjData.warning``): the step read it as divergence.
BADQACC = int(mujoco.mjtWarning.mjWARN_BADQACC)


@njit(inline="always")
def finish_step(cfg, out, log, task, k0: int, stop: int) -> None:
    """Reward terms, peak normal force and contact fraction over the physics steps ``[k0, out.k)`` that
    count, and the charge of a protective stop (``stop``: ``physics``'s code), into ``out``."""
    n = task.delta.size
    k1 = out.k[0]
    fn_max = 0.0
    n_contact = 0
    e_pos = 0.0
    e_force = 0.0
    for k in range(k0, k1):
        fn = log.normal_force[k]
        if fn > fn_max:
            fn_max = fn
        if fn > 0.0:
            n_contact += 1
        sp = 0.0
        sf = 0.0
        for i in range(n):
            xe = log.X_e[k, i] * task.delta[i]
            fe = log.F_e[k, i] * task.force_mask[i]
            sp += xe * xe
            sf += fe * fe
        e_pos += math.sqrt(sp)
        e_force += math.sqrt(sf)
    r_pos = -cfg.position_weight * cfg.dt * e_pos / cfg.position_scale
    r_force = -cfg.force_weight * cfg.dt * e_force / cfg.force_scale
    penalty = 0.0
    remaining = 0.0
    if stop != 0:
        out.diverged[0] = stop == STOP_DIVERGED
        out.force_exceeded[0] = stop == STOP_FORCE
        penalty = cfg.divergence_penalty if stop == STOP_DIVERGED else cfg.safety_penalty
        # The time the stop cut off, from the first physics step whose errors do not count.
        remaining = cfg.termination_cost_rate * (cfg.n_physics - k1) * cfg.dt
    out.reward[0] = r_pos + r_force - penalty - remaining
    out.reward_position[0] = r_pos
    out.reward_force[0] = r_force
    out.penalty[0] = penalty
    out.total_position[0] += r_pos
    out.total_force[0] += r_force
    out.total_penalty[0] += penalty
    out.remaining_cost[0] = remaining
    out.total_remaining[0] += remaining
    out.max_normal_force[0] = fn_max
    m = k1 - k0
    out.contact_fraction[0] = n_contact / m if m > 0 else 0.0
    out.in_contact[0] = m > 0 and n_contact == m
    terminated, truncated = episode_flags(out.diverged[0], out.force_exceeded[0], k1, cfg.n_physics)
    out.ended[0] = terminated or truncated
    kl = max(k1 - 1, 0)
    for i in range(n):
        out.x[i] = log.x[kl, i]
        out.x_des[i] = log.x_des[kl, i]
        out.f[i] = log.f[kl, i]
        out.f_des[i] = log.f_des[kl, i]


_CACHE: dict[tuple[Callable, ...], CompiledStep] = {}
_TEMPLATE = Path(__file__).with_name("step.py")
_HOOKS = re.compile(r"^# <hooks>.*?^# </hooks>\n", re.S | re.M)
_NAMES = ("sense", "pose_error", "task_wrench", "law_kernel")


def _import_path(fn: Callable) -> tuple[str, str] | None:
    """``(module, name)`` that imports ``fn`` itself in a fresh process, or None (a closure, ``__main__``)."""
    py = getattr(fn, "py_func", fn)
    module, name = getattr(py, "__module__", None), getattr(py, "__qualname__", "")
    if not module or module == "__main__" or "<" in name:
        return None
    mod = sys.modules.get(module)
    if mod is None or getattr(mod, name, None) is not fn or not getattr(mod, "__file__", None):
        return None
    return module, name


def _step_source(imports: str) -> str:
    text = _TEMPLATE.read_text()
    if not _HOOKS.search(text):
        raise RuntimeError(f"{_TEMPLATE}: the '# <hooks>' ... '# </hooks>' block is missing")
    return _HOOKS.sub(lambda _: imports, text, count=1)


def _write_once(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` unless it already holds it (atomically: another process may be reading).
    Rewriting equal text would still change the file's time, which numba reads as a stale cache."""
    try:
        if path.read_text() == text:
            return
    except OSError:
        pass
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}-", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def _load_module(name: str, path: Path) -> ModuleType:
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise
    return module


def _step_module(hooks: tuple[Callable, ...]) -> ModuleType:
    """The generated step module for these hooks: on disk and cached when all can be imported by name,
    else compiled in memory."""
    paths = [_import_path(fn) for fn in hooks]
    if any(p is None for p in paths):
        text = _step_source("".join(f"{n} = __hooks__[{n!r}]\n" for n in _NAMES)).replace("cache=True", "cache=False")
        module = ModuleType(f"tt_envs_step_{id(hooks):x}")
        module.__dict__["__hooks__"] = dict(zip(_NAMES, hooks, strict=True))
        exec(compile(text, str(_TEMPLATE), "exec"), module.__dict__)  # noqa: S102 (our own template)
        return module
    # The key names the hooks and, for files outside the package's folder (the package is in
    # source_digest), their bytes: an edited test module, or a law found in a folder added to the law
    # catalogue's path, gets a fresh step.
    files = [Path(sys.modules[m].__file__).resolve() for m, _ in paths]
    outside = [f for f in files if not f.is_relative_to(package_root())]
    key = hashlib.sha256("\n".join([*(f"{m}:{q}" for m, q in paths), file_digest(outside)]).encode()).hexdigest()[:20]
    digest = source_digest()[:16]
    name = f"tt_envs_step_{digest}_{key}"
    if name in sys.modules:
        return sys.modules[name]
    folder = cache_root() / "steps" / digest
    imports = "".join(f"from {m} import {q} as {n}\n" for (m, q), n in zip(paths, _NAMES, strict=True))
    path = folder / f"step_{key}.py"
    _write_once(path, _step_source(imports))
    with contextlib.suppress(OSError):
        os.utime(folder)  # "in use": what _prune reads
    _prune(folder)
    return _load_module(name, path)


#: Generated steps of other package versions older than this are deleted (a week: another installed
#: version sharing the user cache folder, still in use, keeps its own).
_PRUNE_AGE_S = 7 * 24 * 3600


def _prune(keep: Path) -> None:
    """Drop the generated steps of other package versions not used for a week (best effort)."""
    now = time.time()
    for other in keep.parent.iterdir():
        with contextlib.suppress(OSError):
            if other != keep and other.is_dir() and now - other.stat().st_mtime > _PRUNE_AGE_S:
                shutil.rmtree(other, ignore_errors=True)


def _python_module(hooks: tuple[Callable, ...]) -> ModuleType:
    """The same template run as plain Python: the reference loop (``inner_loop="python"``)."""
    text = _step_source("".join(f"{n} = __hooks__[{n!r}]\n" for n in _NAMES))
    text = text.replace("from tt_envs.jit import njit\n", "from tt_envs.jit import interpreted as njit\n")
    module = ModuleType(f"tt_envs_step_python_{id(hooks):x}")
    module.__dict__["__hooks__"] = {n: as_python(fn) for n, fn in zip(_NAMES, hooks, strict=True)}
    exec(compile(text, str(_TEMPLATE), "exec"), module.__dict__)  # noqa: S102 (our own template)
    for name, value in list(module.__dict__.items()):
        module.__dict__[name] = as_python(value)
    return module


def observe_python(rec: Any) -> None:
    """:func:`observe` as plain Python (the reference loop's)."""
    _observe.py_func(rec.mj, rec.state, rec.task, rec.act, rec.out, rec.log, rec.cfg, rec.adapt)


_PYTHON: dict[tuple[Callable, ...], CompiledStep] = {}


def make_step(sense: Callable, pose_error: Callable, task_wrench: Callable, law_kernel: Callable, *,
              python: bool = False) -> CompiledStep:
    """The step for one robot's hooks and one law's kernel (memoised per process): compiled, or with
    ``python=True`` the same source run as plain Python (the reference loop)."""
    key = (sense, pose_error, task_wrench, law_kernel)
    table = _PYTHON if python else _CACHE
    step = table.get(key)
    if step is None:
        if python:
            module = _python_module(key)
            step = CompiledStep(agent_step=module.agent_step, observe=observe_python, batch_step=module.batch_step)
        else:
            module = _step_module(key)
            step = CompiledStep(agent_step=module.agent_step, observe=observe, batch_step=module.batch_step)
        table[key] = step
    return step
