"""Environments: the base episode API (``TargetTrackEnv``) and its mixins; each robot's env class lives in
its own folder (``tt_envs/robots/NAME/env.py``). The robots' classes are also read here by name
(``tt_envs.envs.PumaWallEnv``), loaded on first use so that a robot module can import the base."""

from typing import Any

from tt_envs.envs.base import TargetTrackEnv

__all__ = ["TargetTrackEnv"]


def __getattr__(name: str) -> Any:
    from tt_envs.registry import ROBOTS

    for robot in ROBOTS:
        if robot.entry_point.split(":")[1] == name:
            return robot.env_class()
    raise AttributeError(f"module 'tt_envs.envs' has no attribute {name!r}")
