"""Compiled once per machine: a fresh process loads the step from numba's disk cache (tt_envs.jit,
engine/build.py), compiles nothing, and gets bit-equal results; a stale or damaged cache is rebuilt.

The processes run a copy of the package with its cache in the copy's own folders (a writable install's
default), compiled cold once for the module (the planar step, by two processes started together);
each test copies that copy, cache and all, so the module pays for one compilation of the planar step
per test that invalidates a cache. That every robot's step caches is checked in this checkout's own cache, which the
rest of the suite fills anyway. Where ``NUMBA_CACHE_DIR`` sends the files is test_the_cache_folder_follows_..."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from tt_envs import jit

ROOT = Path(__file__).resolve().parents[1]

# Import, make, reset, step: counts numba's compilations (its "numba:compile" event fires only for a real
# compile, not for a cache load) and prints the episode's results exactly (float.hex).
PROBE = textwrap.dedent("""
    import hashlib, json, sys
    from numba.core import event
    with event.install_recorder("numba:compile") as compiles:
        import gymnasium as gym
        import numpy as np
        import tt_envs  # noqa: F401
        out = {}
        for env_id in sys.argv[1:]:
            env = gym.make(env_id, episode_length=0.5)
            obs, _ = env.reset(seed=3)
            rng = np.random.default_rng(0)
            h = hashlib.sha256(obs.tobytes())
            total = 0.0
            for _ in range(10):
                obs, r, term, trunc, info = env.step(rng.uniform(-0.5, 0.5, env.action_space.shape))
                h.update(obs.tobytes())
                total += r
                if term or trunc:
                    break
            out[env_id] = [float(total).hex(), h.hexdigest()]
    starts = [e[1].data for e in compiles.buffer if e[1].is_start]
    names = sorted(f"{d['dispatcher'].py_func.__module__}.{d['dispatcher'].py_func.__qualname__}{d['args']}"
                   for d in starts)
    print(json.dumps({"compiles": len(starts), "compiled": names, "results": out}))
""")

ENVS = ["TargetTrack-Planar-v0", "TargetTrack-PUMA-v0", "TargetTrack-Stewart-v0"]


def _probe_env(package: Path) -> dict[str, str]:
    """A fresh process's environment importing the tt_envs under ``package``, numba's cache in that package's
    folders (``NUMBA_CACHE_DIR`` unset: numba's default, ``__pycache__`` beside each source)."""
    return {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"} | {"PYTHONPATH": str(package)}


def _probe(package: Path, envs: list[str]) -> dict:
    """The probe in a fresh process (:func:`_probe_env`)."""
    proc = subprocess.run([sys.executable, "-c", PROBE, *envs], capture_output=True, text=True,
                          env=_probe_env(package), cwd=package, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return {**json.loads(proc.stdout.strip().splitlines()[-1]), "stderr": proc.stderr}


def _copy(src: Path, dst: Path) -> Path:
    """A copy of a package folder, compiled cache included (copytree keeps the files' times, which numba's
    index checks, so the copy's cache stays valid: its files are keyed on names relative to the sources)."""
    shutil.copytree(src, dst)
    return dst


def _fresh(folder: Path) -> Path:
    """A copy of the package with no compiled cache."""
    shutil.copytree(ROOT / "tt_envs", folder / "tt_envs", ignore=shutil.ignore_patterns("__pycache__"))
    return folder


def _together(package: Path, envs: list[str]) -> list[dict]:
    """The probe in two fresh processes started at once."""
    procs = [subprocess.Popen([sys.executable, "-c", PROBE, *envs], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True, env=_probe_env(package), cwd=package) for _ in range(2)]
    outs = [p.communicate(timeout=600) for p in procs]
    assert all(p.returncode == 0 for p in procs), [err[-2000:] for _, err in outs]
    return [json.loads(out.strip().splitlines()[-1]) for out, _ in outs]


@pytest.fixture(scope="module")
def compiled(tmp_path_factory) -> tuple[Path, dict]:
    """A copy of the package whose cache (in the package's own ``__pycache__``, the cache folder of a
    writable install) two processes started together compiled cold: the one cold compilation of this
    module, shared by its tests (each works on its own copy of this one)."""
    package = _fresh(tmp_path_factory.mktemp("compiled"))
    runs = _together(package, ENVS[:1])
    return package, {"runs": runs, "results": runs[0]["results"]}


def test_processes_starting_together_compile_each_function_once(compiled):
    """Two processes on one cold cache (workers starting together): one compiles each function, the
    other waits for its lock and loads it (tt_envs.jit.CheckedCache), and both get the same results.
    Without the lock each would compile every function."""
    runs = compiled[1]["runs"]
    names = [set(r["compiled"]) for r in runs]
    assert all(len(r["compiled"]) == len(n) for r, n in zip(runs, names, strict=True))  # once within a process
    assert names[0] | names[1] and not names[0] & names[1], sorted(names[0] & names[1])[:5]
    assert any("agent_step" in name for name in names[0] | names[1])
    assert runs[0]["results"] == runs[1]["results"]


def test_second_process_compiles_nothing_and_matches_the_first(compiled):
    package, first = compiled
    second = _probe(package, ENVS[:1])
    assert second["compiles"] == 0, "a fresh process compiled again: the cache did not apply"
    assert second["results"] == first["results"]
    steps = list((package / "tt_envs" / "__pycache__" / "tt-envs" / "steps").glob("*/step_*.py"))
    assert len(steps) == 1  # one generated step per (robot, law), in the package's cache folder


def test_every_robot_is_loaded_from_the_cache():
    """Every robot's step caches, in this checkout's own cache (the one its tests and users fill): once a
    process has run the three envs (compiling what no process had yet), the next compiles nothing and
    matches it. A hook that bakes a process's address into its code would compile again here."""
    first = _probe(ROOT, ENVS)
    second = _probe(ROOT, ENVS)
    assert second["compiles"] == 0, "a fresh process compiled again: some robot's step did not cache"
    assert second["results"] == first["results"]


def test_a_damaged_cache_is_rebuilt_not_trusted(compiled, tmp_path):
    package = _copy(compiled[0], tmp_path / "pkg")
    envs = ENVS[:1]
    want = {e: compiled[1]["results"][e] for e in envs}
    valid = _probe(package, envs)  # the copy's cache is valid before it is damaged
    assert valid["compiles"] == 0 and valid["results"] == want
    damaged = [p for p in package.rglob("*") if p.suffix in (".nbi", ".nbc")]
    assert damaged
    for i, path in enumerate(damaged):  # truncated files and foreign bytes
        path.write_bytes(path.read_bytes()[:40] if i % 2 else b"not a numba cache file")
    for step in (package / "tt_envs" / "__pycache__" / "tt-envs" / "steps").glob("*/step_*.py"):
        step.write_text("raise RuntimeError('a damaged generated step module')\n")
    second = _probe(package, envs)
    assert second["compiles"] > 0 and "unreadable numba cache" in second["stderr"]
    assert second["results"] == want
    third = _probe(package, envs)  # what the second process wrote back is a valid cache
    assert third["compiles"] == 0 and third["results"] == want


def test_an_edit_in_another_module_rebuilds_the_step(compiled, tmp_path):
    """numba checks only the timestamp of a function's own file; the step inlines kernels of other
    modules. Edit a callee (the contact law, in tasks/kernels.py) in a copy of the package whose cache is
    valid: the next process must compile again and see the edit."""
    package = _copy(compiled[0], tmp_path / "pkg")
    envs = ENVS[:1]
    before = _probe(package, envs)
    assert before["compiles"] == 0 and before["results"] == {e: compiled[1]["results"][e] for e in envs}
    kernels = package / "tt_envs" / "tasks" / "kernels.py"
    text = kernels.read_text()
    marker = "def contact_force("
    assert marker in text
    # Double every contact force: a different physics, from a file the step module does not name.
    head, tail = text.split(marker, 1)
    body_end = tail.index("\n@njit")
    kernels.write_text(head + marker + tail[:body_end] + "\n\n" + textwrap.dedent("""
        _contact_force_once = contact_force


        @njit(cache=True)
        def contact_force(params, depth, rate, normal, v_tangent, out):
            fn = _contact_force_once(params, depth, rate, normal, v_tangent, out)
            for i in range(3):
                out[i] *= 2.0
            return 2.0 * fn
        """) + tail[body_end:])
    after = _probe(package, envs)
    assert after["compiles"] > 0
    assert after["results"] != before["results"]


def test_the_cache_folder_follows_numba_then_the_package_then_the_user(monkeypatch, tmp_path):
    monkeypatch.setattr(jit.numba.config, "CACHE_DIR", str(tmp_path / "numba"))
    assert jit.cache_root() == tmp_path / "numba" / "tt-envs"
    monkeypatch.setattr(jit.numba.config, "CACHE_DIR", "")
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    assert jit.cache_root() == jit._PACKAGE / "__pycache__" / "tt-envs"
    # A read-only package folder (a wheel in a system site-packages): the user's cache folder.
    monkeypatch.setattr(jit, "_writable", lambda folder: False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    if sys.platform.startswith("linux"):
        assert jit.cache_root() == tmp_path / "xdg" / "tt-envs"


def test_the_source_digest_covers_every_module_and_only_sources():
    files = [p for p in jit._PACKAGE.rglob("*.py") if "__pycache__" not in p.parts]
    assert jit.source_digest.__wrapped__() == jit.file_digest(files)  # fresh: the cached one is per process
    assert len(jit.source_digest()) == 64


@pytest.mark.parametrize("env_id", ENVS)
def test_python_reference_loop_compiles_no_step(env_id):
    """inner_loop="python" runs the step's source as plain Python: no step module is compiled for it."""
    import gymnasium as gym

    from tt_envs.engine import build as compiled

    env = gym.make(env_id, inner_loop="python", episode_length=0.1).unwrapped
    env.reset(seed=0)
    env.step(env.action_space.sample())
    fns = env._step_fns
    assert not hasattr(fns.agent_step, "overloads")
    assert fns.observe is compiled.observe_python
