"""Wrappers over the target-tracking envs."""

from __future__ import annotations

from collections.abc import Sequence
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
