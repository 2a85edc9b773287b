"""The episodes a headroom cell runs: the families' schedule features, one episode as a picklable task, and the
runner that runs them in this process or a pool."""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np


# ------------------------------------------------------------------ families and features
def randomize_value(family: str) -> Any:
    return True if family == "stationary" else family


def _travel(env: Any) -> float:
    """The trajectory's travel along its axis (``TargetTrackEnv.stroke_length``), never 0."""
    base = env.unwrapped
    amp, _ = base.trajectory.amplitude_period()
    return max(base.stroke_length(amp), 1e-9)


def _nominal(env: Any, name: str) -> float:
    return float(env.unwrapped.nominal_scenario[name])


@dataclass(frozen=True)
class FeatureSpec:
    """How the schedule oracle reads one family's privileged state: ``fn(state, env) -> float``;
    ``scale`` is the feature's typical size (the slope is searched as ``s * scale`` in ``[-D, D]``)."""

    family: str
    fn: Callable[[Mapping[str, float], Any], float]
    scale: float
    binary: bool
    doc: str


FEATURES: dict[str, FeatureSpec] = {f.family: f for f in (
    FeatureSpec("stationary", lambda s, env: s["path"] / _travel(env), 1.0, False,
                "path / travel: the pose along the stroke, 0 at the start"),
    FeatureSpec("stiffness_patches", lambda s, env: math.log10(max(s["stiffness"], 1e-9) / _nominal(env, "stiffness")),
                0.5, False, "log10(stiffness / nominal stiffness) under the tool"),
    FeatureSpec("friction_patches", lambda s, env: s["friction"], 0.5, False, "friction coefficient under the tool"),
    FeatureSpec("force_bursts", lambda s, env: 1.0 if abs(s["burst_force"]) > 0.0 else 0.0, 1.0, True,
                "1 while a disturbance burst acts, else 0"),
    FeatureSpec("force_steps", lambda s, env: s["desired_force"] / _nominal(env, "desired_force") - 1.0, 0.5, False,
                "desired force / nominal desired force - 1"),
    FeatureSpec("surface_edges", lambda s, env: 1.0 if s["surface_height"] < 0.0 else 0.0, 1.0, True,
                "1 inside a groove or past an edge (surface_height < 0), else 0"),
)}


def state_reader(env: Any) -> Callable[[], Mapping[str, float]]:
    """After ``reset``: a ``() -> dict`` of the privileged state now (``TargetTrackEnv.privileged_state``)."""
    return env.unwrapped.privileged_state


# ------------------------------------------------------------------ episodes (in this process or a pool)
@dataclass(frozen=True)
class EpisodeTask:
    """One episode: ``x`` = log10 multipliers (constant), or ``c`` then ``s * scale`` (schedule)."""

    env_id: str
    env_kwargs_json: str  # sorted JSON: hashable, picklable, the env cache's key
    kind: str  # "constant" or "schedule"
    x: tuple[float, ...]
    seed: int
    scenario: tuple[tuple[str, float], ...] | None = None  # pinned (held-out) scenario
    family: str = "stationary"


@dataclass(frozen=True)
class EpisodeResult:
    cost: float
    penalised: bool  # the episode ended at the force limit or diverged


_ENVS: dict[tuple[str, str], Any] = {}


def _env_for(task: EpisodeTask) -> Any:
    key = (task.env_id, task.env_kwargs_json)
    env = _ENVS.get(key)
    if env is None:
        import gymnasium as gym

        import tt_envs  # noqa: F401  (registers the ids in a worker process)

        env = _ENVS[key] = gym.make(task.env_id, **json.loads(task.env_kwargs_json))
    return env


def run_task(task: EpisodeTask) -> EpisodeResult:
    env = _env_for(task)
    base = env.unwrapped
    decades = float(base.gain_decades)
    n = len(base.action_gains)
    options = None if task.scenario is None else {"scenario": dict(task.scenario)}
    env.reset(seed=int(task.seed), options=options)
    x = np.asarray(task.x, dtype=float)
    if task.kind == "constant":
        action = np.clip(x / decades, -1.0, 1.0)
        schedule = None
    else:
        spec = FEATURES[task.family]
        c, s = x[:n], x[n:] / spec.scale
        read = state_reader(env)
        schedule = (c, s, spec, read)
    total, info = 0.0, {}
    while True:
        if schedule is not None:
            c, s, spec, read = schedule
            f = float(spec.fn(read(), env))
            action = np.clip((c + s * f) / decades, -1.0, 1.0)
        _, reward, terminated, truncated, info = env.step(action)
        total += float(reward)
        if terminated or truncated:
            break
    metrics = info.get("episode_metrics", {})
    cost = float(metrics.get("cost", -total))
    ended_early = bool(metrics.get("diverged", 0.0) or metrics.get("force_limit_exceeded", 0.0))
    return EpisodeResult(cost if math.isfinite(cost) else 1e12, ended_early)


class Runner:
    """Runs lists of episodes, here or in a pool of ``workers`` processes (each caches its envs)."""

    def __init__(self, workers: int = 1):
        self.workers = workers
        self.pool = None
        if workers > 1:
            import multiprocessing as mp

            self.pool = mp.get_context("forkserver").Pool(workers)

    def run(self, tasks: Sequence[Any], fn: Callable[[Any], Any] | None = None) -> list[Any]:
        """``fn`` (default :func:`run_task`) of each task, in order; ``fn`` must be a module-level function
        (the pool pickles it by name)."""
        fn = run_task if fn is None else fn
        if self.pool is not None and len(tasks) > 1:
            return list(self.pool.map(fn, tasks, chunksize=max(1, len(tasks) // (4 * self.workers))))
        return [fn(t) for t in tasks]

    def close(self) -> None:
        if self.pool is not None:
            self.pool.close()
            self.pool.join()
            self.pool = None


def kwargs_json(kwargs: Mapping[str, Any]) -> str:
    return json.dumps(dict(kwargs), sort_keys=True)


