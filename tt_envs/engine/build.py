"""The one way from the template to a step: ``make_step`` builds the agent step of one (robot hooks, law
kernel) pair, which runs the action, N physics steps (controller + penalty contact + ``mj_step1/2``),
reward terms, divergence and force-limit checks and the observation in one numba call.

The physics steps call MuJoCo's C API (``mj_step1``, ``mj_step2``, ``mj_applyFT``) by address
(``engine/mjc.py``) on the same ``mjModel``/``mjData`` the Python bindings hold (their ``_address``).
The step's source is ``engine/template.py``; the Python reference loop runs the same source as plain
Python (``make_step(..., python=True)``), and the tests run both and compare.

Everything the step touches arrives in one :class:`~tt_envs.engine.records.StepRecord` of named
records (see ``records.py`` for who owns which). A robot supplies three njit hooks that read its own
record ``robot`` by field name::

    sense(robot, mj, st, k)            # fill st.x, st.v, st.J, st.g, st.tool_pos, st.tool_vel
    pose_error(robot, x_d, x, out)     # X^d - X^a (angles wrapped, rotation vectors)
    task_wrench(robot, f_world, out)   # world force at the tool point -> task wrench

and the law its kernel (``Law.kernel``, one signature for all laws). ``make_step`` makes one step
per (robot hooks, law kernel) from the template ``engine/template.py``, as a generated module in the cache
folder (``tt_envs.jit.cache_root``), so that numba caches its machine code on disk: the first process
on a machine compiles it (seconds), later ones load it (milliseconds). Hooks that cannot be imported
by name (a closure, ``__main__``) still work, compiled in memory once per process.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.util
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

from tt_envs.engine.parts import observe, write_observation
from tt_envs.jit import as_python, cache_root, file_digest, package_root, source_digest


class CompiledStep(NamedTuple):
    """The compiled entry points of one (robot, law) pair."""

    #: ``agent_step(rec, action) -> ok``: check and apply the action, run one agent step, write ``rec.out``.
    agent_step: Callable
    #: ``observe(rec)``: write the observation of the current state into ``rec.out.obs``.
    observe: Callable
    #: ``sense_now(rec, k, mode) -> normal force``: the sensing half of physics step ``k`` at the current state,
    #: for Python callers (``template.SENSE_*`` modes).
    sense_now: Callable
    #: ``batch_step(recs, actions, active, ok, ctl, helper, seen, spin_ns, fns)``: ``agent_step`` over a
    #: vector env's envs (``tt_envs.vector``), by the caller and its helper threads at once (``engine/sync.py``).
    batch_step: Callable



_CACHE: dict[tuple[Callable, ...], CompiledStep] = {}
_TEMPLATE = Path(__file__).with_name("template.py")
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
    write_observation.py_func(rec.mj, rec.state, rec.task, rec.act, rec.out, rec.log, rec.cfg, rec.adapt)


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
            step = CompiledStep(agent_step=module.agent_step, observe=observe_python, sense_now=module.sense_now,
                                batch_step=module.batch_step)
        else:
            module = _step_module(key)
            step = CompiledStep(agent_step=module.agent_step, observe=observe, sense_now=module.sense_now,
                                batch_step=module.batch_step)
        table[key] = step
    return step
