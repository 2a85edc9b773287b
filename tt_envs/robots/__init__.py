"""Robot kinematics and statics computed by the project's own code, independent of MuJoCo."""

from tt_envs.robots.planar import PlanarArm
from tt_envs.robots.puma import PumaArm
from tt_envs.robots.stewart import ForwardKinematics, StewartPlatform

__all__ = ["ForwardKinematics", "PlanarArm", "PumaArm", "StewartPlatform"]
