"""Robot kinematics and statics computed by the project's own code, independent of MuJoCo."""

from tt_envs.robots.planar.kinematics import PlanarArm
from tt_envs.robots.puma.kinematics import PumaArm
from tt_envs.robots.stewart.kinematics import ForwardKinematics, StewartPlatform

__all__ = ["ForwardKinematics", "PlanarArm", "PumaArm", "StewartPlatform"]
