"""Environments: one base step loop and one small module per robot."""

from tt_envs.envs.base import TargetTrackEnv
from tt_envs.envs.planar import PlanarWallEnv
from tt_envs.envs.puma import PumaWallEnv
from tt_envs.envs.stewart import StewartPlaneEnv

__all__ = ["PlanarWallEnv", "PumaWallEnv", "StewartPlaneEnv", "TargetTrackEnv"]
