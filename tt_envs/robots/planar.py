"""Kinematics and statics of the planar 3-link revolute arm, independent of MuJoCo.

The arm moves in the world x-y plane (gravity along -y), joints about +z. Task vector
``X = [x, y, theta]``: the tool point (end of link 3) and the hand angle ``theta = q1 + q2 + q3``
measured from +x. The arm's data live here once; the MJCF in ``assets/planar.xml`` is checked
against them by the tests.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

GRAVITY = 9.81


@dataclass(frozen=True)
class PlanarArm:
    """Link lengths (m), masses (kg), centre-of-mass distance along each link (m), base position."""

    lengths: tuple[float, float, float] = (0.6, 0.5, 0.15)
    masses: tuple[float, float, float] = (2.0, 1.5, 0.5)
    com: tuple[float, float, float] = (0.3, 0.25, 0.075)

    def fk(self, q: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Task pose ``[x, y, theta]`` of the tool point."""
        out = np.empty(3) if out is None else out
        l1, l2, l3 = self.lengths
        a1 = q[0]
        a2 = a1 + q[1]
        a3 = a2 + q[2]
        out[0] = l1 * math.cos(a1) + l2 * math.cos(a2) + l3 * math.cos(a3)
        out[1] = l1 * math.sin(a1) + l2 * math.sin(a2) + l3 * math.sin(a3)
        out[2] = a3
        return out

    def jacobian(self, q: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """``J`` with ``[xdot, ydot, thetadot] = J qdot``."""
        out = np.empty((3, 3)) if out is None else out
        l1, l2, l3 = self.lengths
        a1 = q[0]
        a2 = a1 + q[1]
        a3 = a2 + q[2]
        c1, s1, c2, s2, c3, s3 = math.cos(a1), math.sin(a1), math.cos(a2), math.sin(a2), math.cos(a3), math.sin(a3)
        out[0, 2] = -l3 * s3
        out[0, 1] = out[0, 2] - l2 * s2
        out[0, 0] = out[0, 1] - l1 * s1
        out[1, 2] = l3 * c3
        out[1, 1] = out[1, 2] + l2 * c2
        out[1, 0] = out[1, 1] + l1 * c1
        out[2, :] = 1.0
        return out

    def gravity(self, q: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Joint torques ``g(q)`` that hold the arm against gravity (the paper's ``G``)."""
        out = np.empty(3) if out is None else out
        l1, l2, _ = self.lengths
        m1, m2, m3 = self.masses
        r1, r2, r3 = self.com
        a1 = q[0]
        a2 = a1 + q[1]
        a3 = a2 + q[2]
        c1, c2, c3 = math.cos(a1), math.cos(a2), math.cos(a3)
        # Torque about joint i = sum over links j >= i of m_j g times the x-lever of CG_j from joint i.
        t3 = m3 * r3 * c3
        t2 = m2 * r2 * c2 + m3 * (l2 * c2 + r3 * c3)
        t1 = m1 * r1 * c1 + m2 * (l1 * c1 + r2 * c2) + m3 * (l1 * c1 + l2 * c2 + r3 * c3)
        out[0], out[1], out[2] = GRAVITY * t1, GRAVITY * t2, GRAVITY * t3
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
