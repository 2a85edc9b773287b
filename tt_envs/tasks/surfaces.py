"""Surfaces and the penalty contact law (docs/design.md, Contact model).

A surface is described in world coordinates by a signed penetration function ``phi(p)`` (positive
inside the material) along an inward normal ``n``: the direction the tool pushes. The contact law is::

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

from tt_envs.tasks import kernels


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
        object.__setattr__(self, "params", np.array([self.stiffness, self.damping, self.friction, self.v_eps]))

    def force(self, depth: float, depth_rate: float, normal: np.ndarray, v_tangent: np.ndarray,
              out: np.ndarray) -> float:
        """Write the force the tool exerts on the surface into ``out`` (3,); return ``F_n``."""
        return kernels.contact_force(self.params, float(depth), float(depth_rate), normal, v_tangent, out)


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
        self.kernel_kind = kernels.PLANE
        self.params = np.zeros(kernels.N_SURFACE_PARAMS)
        self.params[0:3], self.params[3:6], self.params[6] = self.point, self.normal, self.offset

    def kernel_spec(self) -> tuple[int, np.ndarray]:
        return self.kernel_kind, self.params

    def height(self, s: float) -> float:
        """Surface displacement toward the robot at tangent coordinate ``s`` (zero for a plane)."""
        return 0.0

    def query(self, p: np.ndarray, v: np.ndarray, normal_out: np.ndarray) -> tuple[float, float]:
        """Penetration depth and its rate at tool position ``p``/velocity ``v``; writes the normal."""
        return kernels.surface_query(self.kernel_kind, self.params, p, v, normal_out)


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
        self.kernel_kind = kernels.RAMP
        self.params[7:10] = self.tangent
        self.params[10:14] = self.start, self.length, self.top, self.height_max

    def height(self, s: float) -> float:
        return kernels.ramp_height(self.params, float(s))
