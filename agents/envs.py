"""Vector envs for training and held-out evaluation, over :class:`tt_envs.wrappers.EnvFactory` recipes."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym

from agents.config import VEC_ENV_KINDS
from tt_envs.wrappers import EnvFactory


def env_properties(env_id: str, env_kwargs: Mapping[str, Any]) -> dict[str, Any]:
    """Facts about an env built with these keywords: ``episode_length``, ``agent_dt``, whether it is
    episode-level (one agent step per episode), ``action_gains``, ``nominal_gains``, ``gain_decades``,
    ``controller``, ``action_dim``. Builds the env once (cheap: nothing runs or compiles)."""
    import tt_envs  # noqa: F401

    env = gym.make(env_id, **dict(env_kwargs))
    try:
        base = env.unwrapped
        return {
            "episode_length": float(base.episode_length),
            "agent_dt": float(base.agent_dt),
            "episode_level": bool(base.frame_skip >= base.n_physics),
            "action_gains": list(base.action_gains),
            "law_gains": list(base.law.gain_names),
            "nominal_gains": {k: float(base.nominal_gains[k]) for k in base.action_gains},
            "gain_decades": float(base.gain_decades),
            "controller": getattr(base, "controller", None),
            "action_dim": int(env.action_space.shape[0]),
        }
    finally:
        env.close()


def without_randomize(env_kwargs: Mapping[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in env_kwargs.items() if k != "randomize"}


def heldout_env_kwargs(env_id: str, train_kwargs: Mapping[str, Any], heldout_kwargs: Mapping[str, Any]
                       ) -> dict[str, Any]:
    """Env keywords for the held-out episodes of a policy trained with ``train_kwargs``.

    The training keywords without ``randomize`` (the scenario comes from the held-out set), then the
    held-out set's own common keywords (they define the suite, so they win). A policy trained
    episode-level (``agent_dt >= episode_length``) stays episode-level: ``agent_dt`` becomes the
    held-out episode length.
    """
    kw = without_randomize(train_kwargs)
    episode_level = env_properties(env_id, train_kwargs)["episode_level"]
    kw.update(dict(heldout_kwargs))
    if episode_level:
        kw["agent_dt"] = env_properties(env_id, kw)["episode_length"]
    return kw


def make_vec_env(factories: Sequence[EnvFactory], *, subprocess: bool | None = None, reward_floor: float | None = None,
                 reward_cap: float | None = None, kind: str | None = None):
    """A vector env over ``factories``, wrapped in ``VecMonitor`` (which logs the true rewards), then in
    :func:`reward_floor_wrapper` if ``reward_floor`` is set or :func:`bounded_reward_wrapper` if ``reward_cap`` is.

    ``kind`` is one of :data:`VEC_ENV_KINDS`; ``"batched"`` needs factories that all build the same
    ``tt_envs`` env with the same keywords and no scenario list. Without ``kind``: ``SubprocVecEnv``
    for several factories, ``DummyVecEnv`` for one (``subprocess`` forces either)."""
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecMonitor

    if kind is None:
        kind = ("subproc" if len(factories) > 1 else "dummy") if subprocess is None else (
            "subproc" if subprocess else "dummy")
    if kind not in VEC_ENV_KINDS:
        raise ValueError(f"vec_env={kind!r} is not allowed; choose one of {list(VEC_ENV_KINDS)}")
    if kind == "batched":
        first = factories[0]
        if any(f != first for f in factories) or first.scenarios is not None:
            raise ValueError("vec_env='batched' needs every env built alike (one env id, the same keywords, no "
                             "scenario list); use 'dummy' or 'subproc' otherwise")
        from agents.vec_env import BatchedVecEnv

        venv = BatchedVecEnv(first.env_id, len(factories), first.env_kwargs)
    elif kind == "subproc":
        venv = SubprocVecEnv(list(factories), start_method="forkserver")
    else:
        venv = DummyVecEnv(list(factories))
    venv = VecMonitor(venv)
    if reward_cap is not None:
        props = env_properties(factories[0].env_id, factories[0].env_kwargs)
        return bounded_reward_wrapper(venv, reward_cap, agent_dt=props["agent_dt"],
                                      episode_length=props["episode_length"])
    return venv if reward_floor is None else reward_floor_wrapper(venv, reward_floor)


def steps_per_episode(agent_dt: float, episode_length: float) -> int:
    """Agent steps in a full episode (the last one may be shorter)."""
    return max(1, math.ceil(episode_length / agent_dt - 1e-9))


def bounded_reward(errors: float, stopped: bool, step: int, cap: float, n_steps: int) -> float:
    """One step's bounded reward (:func:`bounded_reward_wrapper`): ``errors`` (the env's ``reward_position +
    reward_force``) raised to ``-cap``, or, on the ``step``-th step of the episode (from 1) when it ended the
    episode early, ``-cap`` for it and for every step it cut off of ``n_steps``."""
    if stopped:
        return -cap * max(n_steps - step + 1, 1)
    return max(errors, -cap)


def bounded_reward_wrapper(venv: Any, reward_cap: float, *, agent_dt: float, episode_length: float):
    """Training only: a bounded reward that keeps ending early dearer than finishing.

    Each step's reward is its error terms, raised to at least ``-cap`` with ``cap = reward_cap * agent_dt``;
    a step that ends the episode early (force limit or divergence) instead gets ``-cap`` times the agent
    steps it and the rest of the episode would have taken (:func:`bounded_reward`). Finishing those steps
    costs at most ``cap`` each, so under this reward too ending early is never cheaper than finishing,
    while one stop costs at most ``reward_cap * episode_length`` instead of the env's thousands (its
    worst-case rate and penalty, which drown the ranking of the episodes that finish). ``reward_cap`` is a
    cost per second of simulated time, so the bound does not change with ``agent_dt``. Evaluation,
    ``train_summary.json`` and ``rollout/ep_rew_mean`` (VecMonitor sits below) use the env's own rewards.
    """
    import numpy as np
    from stable_baselines3.common.vec_env import VecEnvWrapper

    cap = float(reward_cap) * float(agent_dt)
    n_steps = steps_per_episode(agent_dt, episode_length)

    class _BoundedReward(VecEnvWrapper):
        def __init__(self, venv: Any):
            super().__init__(venv)
            self.reward_cap, self.cap, self.steps_per_episode = float(reward_cap), cap, n_steps
            self.steps = np.zeros(self.num_envs, dtype=np.int64)  # agent steps so far, per env

        def reset(self):
            self.steps[:] = 0
            return self.venv.reset()

        def step_wait(self):
            obs, _, dones, infos = self.venv.step_wait()
            self.steps += 1
            rewards = np.array([bounded_reward(info["reward_position"] + info["reward_force"],
                                               bool(info.get("diverged") or info.get("force_limit_exceeded")),
                                               int(self.steps[i]), cap, n_steps)
                                for i, info in enumerate(infos)], dtype=np.float32)
            self.steps[dones] = 0
            return obs, rewards, dones, infos

    return _BoundedReward(venv)


def reward_floor_wrapper(venv, floor: float):
    """Training only: raise each step's reward to at least ``floor`` before the learner sees it.

    A diverged or over-force episode costs its penalty plus the time it cut off at the worst-case
    rate (thousands; ``tt_envs`` Episode End), three to four orders of magnitude above a typical
    episode's cost (~0.5-5). With exploration noise a few such episodes per batch can dominate the
    reward statistics (VecNormalize's scale, PPO's advantage normalisation). But a floor also makes
    ending early cheap again (a floor of -20 is cheaper than finishing a poor episode), which is the
    incentive the env's termination cost removes. A per-step config is refused one (``agents.config``):
    :func:`bounded_reward_wrapper` (``reward_cap``) bounds the reward without reopening it. Evaluation,
    ``train_summary.json`` and ``rollout/ep_rew_mean`` (VecMonitor sits below this wrapper) use the
    true rewards.
    """
    import numpy as np
    from stable_baselines3.common.vec_env import VecEnvWrapper

    class _RewardFloor(VecEnvWrapper):
        def reset(self):
            return self.venv.reset()

        def step_wait(self):
            obs, rewards, dones, infos = self.venv.step_wait()
            return obs, np.maximum(rewards, floor), dones, infos

    return _RewardFloor(venv)
