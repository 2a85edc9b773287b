"""Task pieces shared by every robot: trajectories, surfaces with penalty contact, disturbances."""

from tt_envs.tasks.disturbances import SinusoidalForce
from tt_envs.tasks.surfaces import PenaltyContact, Plane, RampPlane
from tt_envs.tasks.trajectories import AxisTrajectory, ConstantSpeedStroke, Sinusoid

__all__ = ["AxisTrajectory", "ConstantSpeedStroke", "PenaltyContact", "Plane", "RampPlane",
           "SinusoidalForce", "Sinusoid"]
