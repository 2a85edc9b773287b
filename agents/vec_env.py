"""SB3 ``VecEnv`` over the batched vector env (``tt_envs.vector``): N envs in one compiled, threaded
step, with no worker processes.

SB3's conventions (as ``DummyVecEnv``, which it reproduces bit for bit: ``tests/test_vector_sb3.py``):
``reset()`` returns the observations only and leaves each env's reset ``info`` in ``reset_infos``;
seeds and options set with ``seed()`` / ``set_options()`` apply to the next ``reset()`` once (env ``i``
gets ``seed + i``); an env whose episode ends is reset in the same step, its last observation in
``info["terminal_observation"]`` and ``info["TimeLimit.truncated"]`` set when the time limit ended it.
Rewards are float32, dones bool, infos a list of the single env's ``info`` dicts.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn

from tt_envs.registry import robot as find_robot


class BatchedVecEnv(VecEnv):
    """``num_envs`` envs of ``env_id`` built with ``env_kwargs``, stepped in one compiled call on
    ``num_threads`` threads (default: ``min(cores, num_envs)``)."""

    def __init__(self, env_id: str, num_envs: int, env_kwargs: Mapping[str, Any] | None = None, *,
                 num_threads: int | None = None):
        import tt_envs  # noqa: F401  (registers the ids)
        from tt_envs.vector import TargetTrackVectorEnv

        spec = find_robot(env_id)
        # The engine's own resets are driven from here (DISABLED: it never resets an env by itself).
        self.vector_env = TargetTrackVectorEnv(num_envs, num_threads=num_threads, robot=spec.name,
                                               autoreset_mode=AutoresetMode.DISABLED, **dict(env_kwargs or {}))
        self.envs = self.vector_env.envs
        self.num_threads = self.vector_env.num_threads
        self._actions: np.ndarray | None = None
        super().__init__(num_envs, self.vector_env.single_observation_space, self.vector_env.single_action_space)

    # ------------------------------------------------------------ stepping
    def reset(self) -> np.ndarray:
        v = self.vector_env
        obs = []
        for i in range(self.num_envs):
            o, self.reset_infos[i] = v.reset_env(i, self._seeds[i], self._options[i] or None)
            obs.append(o)
        self._reset_seeds()
        self._reset_options()
        return np.stack(obs)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = self.vector_env.check_actions(actions)

    def step_wait(self) -> VecEnvStepReturn:
        v = self.vector_env
        if self._actions is None:
            raise RuntimeError("step_wait() needs step_async(actions) first")
        actions, self._actions = self._actions, None
        out = v.step_envs(actions)
        dones = out.terminated | out.truncated
        obs, infos = out.obs, out.infos
        for i in np.flatnonzero(dones):
            i = int(i)
            infos[i]["TimeLimit.truncated"] = bool(out.truncated[i] and not out.terminated[i])
            infos[i]["terminal_observation"] = obs[i].copy()
            obs[i], self.reset_infos[i] = v.reset_env(i)
        for i in np.flatnonzero(~dones):
            infos[int(i)]["TimeLimit.truncated"] = False
        return obs, out.rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        self.vector_env.close()

    # ------------------------------------------------------------ the envs
    def _targets(self, indices: VecEnvIndices) -> list[Any]:
        return [self.envs[i] for i in self._get_indices(indices)]

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [getattr(env, attr_name) for env in self._targets(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        for env in self._targets(indices):
            setattr(env, attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: VecEnvIndices = None,
                   **method_kwargs: Any) -> list[Any]:
        return [getattr(env, method_name)(*method_args, **method_kwargs) for env in self._targets(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        # The batched envs are bare envs (no Gymnasium wrapper can sit inside one compiled step).
        return [isinstance(env, wrapper_class) for env in self._targets(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        if self.render_mode != "rgb_array":
            return [None for _ in self.envs]
        return [env.render() for env in self.envs]
