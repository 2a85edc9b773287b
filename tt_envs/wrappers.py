"""Wrappers over the target-tracking envs, and the picklable recipe that builds one.

``SubprocVecEnv`` starts its workers with forkserver/spawn, so each worker must be able to rebuild
its env from a pickled recipe: :class:`EnvFactory` is a plain dataclass (env id, keywords, optional
scenario list) that makes the env; unpickling it imports ``tt_envs``, which registers the ids. It lives here,
at the bottom of the layering, because both the benchmarks (``baselines.bench``) and the training
code (``agents``) start such workers.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym


class ScenarioCycle(gym.Wrapper):
    """Each ``reset`` pins the next scenario of a fixed list (cycling), e.g. a held-out set.

    ``scenarios`` are mappings of scenario parameters (:mod:`tt_envs.scenarios`), optionally with a
    ``name``; ``info["scenario_name"]`` reports it. Options passed to ``reset`` are merged on top.
    Useful for SB3's ``EvalCallback``, which resets its env without options.
    """

    def __init__(self, env: gym.Env, scenarios: Sequence[dict[str, Any]]):
        super().__init__(env)
        if not scenarios:
            raise ValueError("ScenarioCycle needs at least one scenario")
        self.scenarios = [dict(s) for s in scenarios]
        self._next = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        s = self.scenarios[self._next % len(self.scenarios)]
        self._next += 1
        name = s.get("name", f"scenario{(self._next - 1) % len(self.scenarios)}")
        scenario = {k: v for k, v in s.items() if k != "name"}
        opts = dict(options or {})
        opts["scenario"] = {**scenario, **opts.get("scenario", {})}
        obs, info = self.env.reset(seed=seed, options=opts)
        info["scenario_name"] = name
        return obs, info


@dataclass(frozen=True)
class EnvFactory:
    """Picklable ``() -> env``: ``gym.make(env_id, **env_kwargs)``, cycled through ``scenarios`` if given."""

    env_id: str
    env_kwargs: Mapping[str, Any] = field(default_factory=dict)
    scenarios: Sequence[Mapping[str, Any]] | None = None

    def __call__(self) -> gym.Env:
        env = gym.make(self.env_id, **dict(self.env_kwargs))
        if self.scenarios is not None:
            env = ScenarioCycle(env, [dict(s) for s in self.scenarios])
        return env
