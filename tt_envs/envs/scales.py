"""Where the ``"torque"`` mode's default ``torque_scale`` comes from: the nominal controller's own torques,
and SB3's first exploration.

A unit torque action should span what the task needs beyond holding the arm up: the torques the
nominal law (the robot's default controller and gains) adds to the gravity compensation ``g(q)`` while it
tracks and presses on the nominal scenario. Each motor's 99th percentile of ``|tau - g(q)|`` over that
episode, not the peak: the peak is the first contact's transient, tens of times the rest. With the motors'
whole range as the scale (before 0.5), SB3's initial exploration (a Gaussian of std ``exp(-2) = 0.135``
per step) ended nearly every episode early (issue 31).

That percentile is then halved until the initial exploration is safe: per-step Gaussian actions of std
:data:`EXPLORATION_STD` finish at least :data:`SAFE_FINISHES` of :data:`SAFE_EPISODES` nominal episodes.
The serial arms keep the full percentile. The platform gets an eighth of it: nothing holds it in place
(no gravity by default, six free axes), so white-noise leg forces integrate into a tumble within 15 s at
the full percentile (5 of 20 finish).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

#: Which percentile of ``|tau - g(q)|`` over the nominal episode sets each motor's scale.
PERCENTILE = 99.0
#: SB3's initial action noise (``log_std_init = -2``): what a first rollout explores with.
EXPLORATION_STD = math.exp(-2.0)
SAFE_EPISODES = 20
SAFE_FINISHES = 19


def round_up(value: float, digits: int = 2) -> float:
    """``value`` rounded up to ``digits`` significant digits (a stored default stays readable)."""
    if value <= 0:
        return 0.0
    e = math.floor(math.log10(value)) - digits + 1
    return float(f"{math.ceil(value / 10.0 ** e - 1e-9) * 10.0 ** e:.{digits}g}")


def gaussian_finishes(env_id: str, env_kwargs: Mapping[str, Any], *, std: float = EXPLORATION_STD,
                      episodes: int = SAFE_EPISODES, seed: int = 0) -> int:
    """How many of ``episodes`` nominal episodes (``reset(seed=seed + i)``) finish without a protective stop
    under per-step Gaussian actions of ``std`` (noise seeded ``seed + i`` too; clipped to [-1, 1] by the env)."""
    import gymnasium as gym

    env = gym.make(env_id, **dict(env_kwargs))
    try:
        shape, finished = env.action_space.shape, 0
        for i in range(episodes):
            env.reset(seed=seed + i)
            rng = np.random.default_rng(seed + i)
            while True:
                _, _, terminated, truncated, _ = env.step(rng.normal(0.0, std, shape).astype(np.float32))
                if terminated or truncated:
                    break
            finished += not terminated
        return finished
    finally:
        env.close()


def nominal_torque_percentile(env_id: str, seed: int = 0) -> np.ndarray:
    """Each motor's ``PERCENTILE``-th percentile of ``|tau - g(q)|`` under the nominal controller on the
    nominal scenario (``reset(seed=seed)``, default keywords). The controller runs as a scripted torque
    policy acting every physics step at the motors' whole range, which reproduces the inner loop exactly
    (``Sensing.scripted_torque``)."""
    import gymnasium as gym

    probe = gym.make(env_id)
    dt, limit = float(probe.unwrapped.dt_physics), probe.unwrapped.torque_limit.tolist()
    probe.close()
    env = gym.make(env_id, action_mode="torque", agent_dt=dt, torque_scale=limit)
    try:
        u = env.unwrapped
        env.reset(seed=seed)
        rows = []
        while True:
            tau = u.scripted_torque()
            rows.append(np.abs(tau - u._g))
            _, _, terminated, truncated, _ = env.step(u.torque_action(tau).astype(np.float32))
            if terminated or truncated:
                break
        if terminated:
            raise RuntimeError(f"{env_id}: the nominal controller's episode ended early; no torque scale")
        return np.percentile(np.array(rows), PERCENTILE, axis=0)
    finally:
        env.close()


def derive_torque_scale(env_id: str) -> tuple[float, ...]:
    """The robot's ``nominal_torque_scale``: :func:`nominal_torque_percentile`, halved until
    :func:`gaussian_finishes` gives at least ``SAFE_FINISHES``, each motor rounded up to two digits."""
    p = nominal_torque_percentile(env_id)
    for halvings in range(8):
        scale = tuple(round_up(float(v) / 2 ** halvings) for v in p)
        if gaussian_finishes(env_id, {"action_mode": "torque", "torque_scale": list(scale)}) >= SAFE_FINISHES:
            return scale
    raise RuntimeError(f"{env_id}: no torque scale down to 1/128 of the nominal torques explores safely")
