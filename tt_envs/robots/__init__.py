"""Robot kinematics and statics computed by the project's own code, independent of MuJoCo."""

from tt_envs.robots.planar import PlanarArm

__all__ = ["PlanarArm"]
