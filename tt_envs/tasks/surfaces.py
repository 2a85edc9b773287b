"""Surfaces and the penalty contact law (DESIGN.md section 4).

A surface is described in world coordinates by a signed penetration function ``phi(p)`` (positive
inside the material) along an inward normal ``n``: the direction the tool pushes. The contact law is

    F_n = max(0, k * depth + b * depth_rate)   while depth > 0, else 0  (never pulls)
    F_t = mu * F_n * v_t / sqrt(|v_t|^2 + v_eps^2)                       (smoothed Coulomb)

and the force the *tool exerts on the surface* is ``F = F_n n + F_t`` (the paper's measured force,
with our sign: pressing gives ``+F_n`` along ``n``). The surface pushes the tool with ``-F``.
The environment applies ``-F`` at the tool point with ``mj_applyFT``; MuJoCo's own collision between
tool and surface is off, so the force law is exact.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PenaltyContact:
    """Stiffness ``k`` (N/m), damping ``b`` (N s/m), Coulomb friction ``mu``, smoothing speed ``v_eps``."""

    stiffness: float = 1.0e4
    damping: float = 30.0
    friction: float = 0.0
    v_eps: float = 1.0e-3

    def __post_init__(self) -> None:
        for name, lo in (("stiffness", 0.0), ("damping", 0.0), ("friction", 0.0), ("v_eps", 0.0)):
            v = getattr(self, name)
            strict = name in ("stiffness", "v_eps")
            if not (isinstance(v, (int, float)) and math.isfinite(v)) or v < lo or (strict and v == 0):
                raise ValueError(f"contact {name}={v!r} makes no sense: must be finite and "
                                 f"{'> 0' if name in ('stiffness', 'v_eps') else '>= 0'}")

    def force(self, depth: float, depth_rate: float, normal: np.ndarray, v_tangent: np.ndarray,
              out: np.ndarray) -> float:
        """Write the force the tool exerts on the surface into ``out`` (3,); return ``F_n``."""
        if depth <= 0.0:
            out[:] = 0.0
            return 0.0
        fn = self.stiffness * depth + self.damping * depth_rate
        if fn <= 0.0:
            out[:] = 0.0
            return 0.0
        np.multiply(normal, fn, out=out)
        if self.friction > 0.0:
            vt2 = float(v_tangent @ v_tangent)
            out += (self.friction * fn / math.sqrt(vt2 + self.v_eps * self.v_eps)) * v_tangent
        return fn


class Plane:
    """Flat surface through ``point`` with inward unit normal ``normal`` (direction the tool pushes)."""

    kind = "flat"

    def __init__(self, point: np.ndarray, normal: np.ndarray):
        self.point = np.array(point, dtype=float)
        n = np.array(normal, dtype=float)
        norm = float(np.linalg.norm(n))
        if self.point.shape != (3,) or n.shape != (3,) or norm == 0.0 or not np.isfinite(norm):
            raise ValueError(f"Plane needs a 3-vector point and a nonzero 3-vector normal, got {point!r}, {normal!r}")
        self.normal = n / norm
        self.offset = float(self.normal @ self.point)

    def height(self, s: float) -> float:
        """Surface displacement toward the robot at tangent coordinate ``s`` (zero for a plane)."""
        return 0.0

    def query(self, p: np.ndarray, v: np.ndarray, normal_out: np.ndarray) -> tuple[float, float]:
        """Penetration depth and its rate at tool position ``p``/velocity ``v``; writes the normal."""
        normal_out[:] = self.normal
        return float(self.normal @ p) - self.offset, float(self.normal @ v)


class RampPlane(Plane):
    """A plane with a trapezoidal ramp fixed to it (the paper's "position disturbance").

    Along the tangent ``tangent`` (coordinate ``s = tangent . (p - point)``) the surface is raised
    toward the robot by ``h(s)``: zero before ``start``, rising linearly to ``height`` over ``length``,
    flat for ``top``, falling back over ``length``. Penetration is ``phi / |grad phi|`` with
    ``phi = n.(p - point) + h(s)``, and the normal tilts with the slope.
    """

    kind = "ramp"

    def __init__(self, point: np.ndarray, normal: np.ndarray, tangent: np.ndarray, *, start: float,
                 length: float, top: float, height: float):
        super().__init__(point, normal)
        t = np.array(tangent, dtype=float)
        t = t - (t @ self.normal) * self.normal
        if np.linalg.norm(t) < 1e-9:
            raise ValueError(f"ramp tangent {tangent!r} must not be parallel to the normal {normal!r}")
        self.tangent = t / np.linalg.norm(t)
        for name, v, ok in (("ramp_length", length, length > 0), ("ramp_top", top, top >= 0),
                            ("ramp_height", height, True), ("ramp_start", start, True)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and ok):
                raise ValueError(f"{name}={v!r} is not allowed (lengths finite, ramp_length > 0, ramp_top >= 0)")
        self.start, self.length, self.top, self.height_max = float(start), float(length), float(top), float(height)
        self._slope = self.height_max / self.length

    def _profile(self, s: float) -> tuple[float, float]:
        u = s - self.start
        if u <= 0.0:
            return 0.0, 0.0
        if u < self.length:
            return self._slope * u, self._slope
        u -= self.length
        if u <= self.top:
            return self.height_max, 0.0
        u -= self.top
        if u < self.length:
            return self.height_max - self._slope * u, -self._slope
        return 0.0, 0.0

    def height(self, s: float) -> float:
        return self._profile(s)[0]

    def query(self, p: np.ndarray, v: np.ndarray, normal_out: np.ndarray) -> tuple[float, float]:
        s = float(self.tangent @ (p - self.point))
        h, dh = self._profile(s)
        if dh == 0.0:
            normal_out[:] = self.normal
            return float(self.normal @ p) - self.offset + h, float(self.normal @ v)
        scale = 1.0 / math.sqrt(1.0 + dh * dh)
        np.multiply(self.normal + dh * self.tangent, scale, out=normal_out)
        phi = float(self.normal @ p) - self.offset + h
        return phi * scale, float(normal_out @ v)
