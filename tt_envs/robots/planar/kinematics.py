"""Kinematics and statics of the planar 3-link revolute arm, independent of MuJoCo.

The arm moves in the world x-y plane (gravity along -y), joints about +z. Task vector
``X = [x, y, theta]``: the tool point (end of link 3) and the hand angle ``theta = q1 + q2 + q3``
measured from +x. The arm's data live here once; the MJCF in ``robots/planar/model.xml`` is checked
against them by the tests.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from tt_envs.jit import njit

GRAVITY = 9.81


@njit(cache=True)
def planar_fk(p: np.ndarray, q: np.ndarray, out: np.ndarray) -> None:
    """Task pose ``[x, y, theta]``; ``p = (l1, l2, l3, m1, m2, m3, r1, r2, r3)``."""
    a1 = q[0]
    a2 = a1 + q[1]
    a3 = a2 + q[2]
    out[0] = p[0] * math.cos(a1) + p[1] * math.cos(a2) + p[2] * math.cos(a3)
    out[1] = p[0] * math.sin(a1) + p[1] * math.sin(a2) + p[2] * math.sin(a3)
    out[2] = a3


@njit(cache=True)
def planar_jacobian(p: np.ndarray, q: np.ndarray, out: np.ndarray) -> None:
    """``J`` with ``[xdot, ydot, thetadot] = J qdot``."""
    a1 = q[0]
    a2 = a1 + q[1]
    a3 = a2 + q[2]
    out[0, 2] = -p[2] * math.sin(a3)
    out[0, 1] = out[0, 2] - p[1] * math.sin(a2)
    out[0, 0] = out[0, 1] - p[0] * math.sin(a1)
    out[1, 2] = p[2] * math.cos(a3)
    out[1, 1] = out[1, 2] + p[1] * math.cos(a2)
    out[1, 0] = out[1, 1] + p[0] * math.cos(a1)
    out[2, 0] = 1.0
    out[2, 1] = 1.0
    out[2, 2] = 1.0


@njit(cache=True)
def planar_gravity(p: np.ndarray, q: np.ndarray, out: np.ndarray) -> None:
    """Joint torques ``g(q)`` that hold the arm against gravity (the paper's ``G``)."""
    l1, l2, m1, m2, m3, r1, r2, r3 = p[0], p[1], p[3], p[4], p[5], p[6], p[7], p[8]
    a1 = q[0]
    a2 = a1 + q[1]
    a3 = a2 + q[2]
    c1, c2, c3 = math.cos(a1), math.cos(a2), math.cos(a3)
    # Torque about joint i = sum over links j >= i of m_j g times the x-lever of CG_j from joint i.
    out[2] = GRAVITY * m3 * r3 * c3
    out[1] = GRAVITY * (m2 * r2 * c2 + m3 * (l2 * c2 + r3 * c3))
    out[0] = GRAVITY * (m1 * r1 * c1 + m2 * (l1 * c1 + r2 * c2) + m3 * (l1 * c1 + l2 * c2 + r3 * c3))


@dataclass(frozen=True)
class PlanarArm:
    """Link lengths (m), masses (kg), centre-of-mass distance along each link (m)."""

    lengths: tuple[float, float, float] = (0.6, 0.5, 0.15)
    masses: tuple[float, float, float] = (2.0, 1.5, 0.5)
    com: tuple[float, float, float] = (0.3, 0.25, 0.075)

    @cached_property
    def params(self) -> np.ndarray:
        """The flat parameter vector the kernels take: lengths, masses, CG distances."""
        return np.array([*self.lengths, *self.masses, *self.com], dtype=float)

    def fk(self, q: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Task pose ``[x, y, theta]`` of the tool point."""
        out = np.empty(3) if out is None else out
        planar_fk(self.params, np.asarray(q, dtype=float), out)
        return out

    def jacobian(self, q: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """``J`` with ``[xdot, ydot, thetadot] = J qdot``."""
        out = np.empty((3, 3)) if out is None else out
        planar_jacobian(self.params, np.asarray(q, dtype=float), out)
        return out

    def gravity(self, q: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Joint torques ``g(q)`` that hold the arm against gravity."""
        out = np.empty(3) if out is None else out
        planar_gravity(self.params, np.asarray(q, dtype=float), out)
        return out

    def ik(self, x: float, y: float, theta: float, elbow_up: bool = True) -> np.ndarray:
        """Closed-form inverse kinematics (used only to place the start pose; the controllers never
        call it). ``elbow_up`` puts the elbow above the shoulder-wrist line (``q2 < 0``)."""
        l1, l2, l3 = self.lengths
        wx, wy = x - l3 * math.cos(theta), y - l3 * math.sin(theta)
        c2 = (wx * wx + wy * wy - l1 * l1 - l2 * l2) / (2 * l1 * l2)
        if abs(c2) > 1:
            raise ValueError(f"pose ({x}, {y}, {theta}) is out of reach of the planar arm")
        q2 = math.acos(c2) * (-1.0 if elbow_up else 1.0)
        q1 = math.atan2(wy, wx) - math.atan2(l2 * math.sin(q2), l1 + l2 * math.cos(q2))
        return np.array([q1, q2, theta - q1 - q2])
