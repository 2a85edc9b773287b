"""Environments: one base step loop and one small module per robot."""

from tt_envs.envs.base import TargetTrackEnv
from tt_envs.envs.planar import PlanarWallEnv

__all__ = ["PlanarWallEnv", "TargetTrackEnv"]
