"""Control laws of the paper, restated with one convention (DESIGN.md section 3).

Nomenclature, used throughout the package:

``J``
    Task Jacobian, ``Xdot = J qdot`` and ``tau = J^T F`` (paper Eqs. 2-3). Serial laws take ``J``;
    the parallel law takes the inverse Jacobian ``J_inv`` (``qdot = J_inv Xdot``, paper Eq. 14).
``S``
    Selection matrix ``diag(delta)``: ``delta_i = 1`` for a position-controlled task direction and
    0 for a force-controlled one. ``I - S`` selects the force directions. The laws take the mask
    ``delta`` itself (Isaac Lab style 0/1 axis mask), never a dense matrix.
``X_e, V_e, F_e``
    Task-space errors ``X^d - X^a``, ``V^d - V^a``, ``F^d - F^a``. ``F`` is the wrench the tool
    exerts on the surface (pressing a wall with 10 N is +10 along its inward normal).
``F_d``
    Desired task wrench (only its force-controlled components are used).
``g``
    Joint-space gravity compensation ``g(q)`` (the paper's ``G``), added unchanged by every law.

The laws are MuJoCo-free: plain numpy arrays in, joint torques (or leg forces) out. Each holds its
integrator state, which :meth:`reset` clears at the start of an episode. The integral is clamped
(anti-windup) so that the integral term alone never exceeds ``windup_limit`` in the law's output
units before any Jacobian is applied (joint torque for HC and TT-parallel, task force for TT-serial).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

ArrayLike = Sequence[float] | np.ndarray


def selection_matrix(delta: ArrayLike) -> np.ndarray:
    """Dense ``S = diag(delta)`` for documentation and tests; the laws use the mask directly."""
    return np.diag(validate_delta(delta))


def validate_delta(delta: ArrayLike) -> np.ndarray:
    """Return ``delta`` as a float array, checking every entry is exactly 0 or 1."""
    d = np.asarray(delta, dtype=float)
    if d.ndim != 1 or d.size == 0:
        raise ValueError(f"selection mask must be a non-empty 1-D sequence of 0/1, got {delta!r}")
    if not np.all((d == 0.0) | (d == 1.0)):
        raise ValueError(f"selection mask entries must be 0 (force) or 1 (position), got {delta!r}")
    return d


class _Law:
    """Shared gain handling and integrator state."""

    #: Names of the scalar gains this law uses, in the order the action vector addresses them.
    gain_names: tuple[str, ...] = ()
    #: The controller keyword this law answers to (used in error messages).
    name: str = ""

    def __init__(self, delta: ArrayLike, gains: Mapping[str, float], windup_limit: float = np.inf):
        self.delta = validate_delta(delta)
        self.force_mask = 1.0 - self.delta
        self.n_task = self.delta.size
        if not windup_limit > 0:
            raise ValueError(f"windup_limit must be > 0, got {windup_limit!r}")
        self.windup_limit = float(windup_limit)
        self.gains: dict[str, float] = {}
        self.set_gains(gains)
        self.reset()

    def set_gains(self, gains: Mapping[str, float]) -> None:
        """Replace the gains; missing names keep their current value (all are needed at first)."""
        unknown = set(gains) - set(self.gain_names)
        if unknown:
            raise ValueError(f"unknown gain(s) {sorted(unknown)} for {self.name}; allowed: {list(self.gain_names)}")
        merged = {**self.gains, **{k: float(v) for k, v in gains.items()}}
        missing = [k for k in self.gain_names if k not in merged]
        if missing:
            raise ValueError(f"{self.name} needs gains {missing}")
        for k, v in merged.items():
            if not np.isfinite(v) or v < 0:
                raise ValueError(
                    f"gain {k}={v!r} for {self.name} makes no sense: gains must be finite and >= 0"
                    + (" (c_f uses the action sign convention: +c_f moves into the surface)" if k == "c_f" else "")
                )
        self.gains = merged
        for k in self.gain_names:
            setattr(self, k, merged[k])

    def reset(self) -> None:
        """Clear the integrator (and any derivative memory) at the start of an episode."""
        self._integral: np.ndarray | None = None

    def _integrate(self, integrand: np.ndarray, dt: float, ki: float) -> np.ndarray:
        if self._integral is None:
            self._integral = np.zeros_like(integrand)
        self._integral += integrand * dt
        if ki > 0 and np.isfinite(self.windup_limit):
            bound = self.windup_limit / ki
            np.clip(self._integral, -bound, bound, out=self._integral)
        return self._integral


def _solve(J: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """``J^-1 rhs``; least squares where ``J`` is singular so a pass through a singularity never raises."""
    try:
        return np.linalg.solve(J, rhs)
    except np.linalg.LinAlgError:
        return np.linalg.lstsq(J, rhs, rcond=None)[0]


class HybridControl(_Law):
    """Raibert-Craig hybrid control, paper Eq. 4 with ``S`` the position selector::

        tau = g + J^T (I-S) F_d
                + Kp [J^-1 S X_e + c1 J^T (I-S) F_e]
                + Kd J^-1 S V_e
                + Ki ∫ [J^-1 S X_e + c2 J^T (I-S) F_e] dt

    Position control is this law with ``S = I``; force control is ``S = 0``. The position loop is a
    joint-space PID on ``J^-1 S X_e`` (so ``Kp`` is a joint stiffness); the force loop's effective
    gains are ``Kp c1`` and ``Ki c2``. Needs ``J^-1``: one linear solve per call.
    """

    gain_names = ("kp", "ki", "kd", "c1", "c2")
    name = "hybrid"

    def __call__(self, J: np.ndarray, X_e: np.ndarray, V_e: np.ndarray, F_e: np.ndarray,
                 F_d: np.ndarray, g: np.ndarray, dt: float) -> np.ndarray:
        s, f = self.delta, self.force_mask
        # One solve for both position-loop inputs: J^-1 [S X_e, S V_e].
        q_e, qd_e = _solve(J, np.stack((s * X_e, s * V_e), axis=1)).T
        JtFe = J.T @ (f * F_e)
        integral = self._integrate(q_e + self.c2 * JtFe, dt, self.ki)
        return (g + J.T @ (f * F_d) + self.kp * (q_e + self.c1 * JtFe) + self.kd * qd_e
                + self.ki * integral)


class TargetTrackingSerial(_Law):
    """Target tracking for a serial arm, paper Eq. 5 (DESIGN.md reading)::

        tau = g + J^T [(I-S) F_d + S (c1 X_e + c2 V_e)]
                + J^T (I-S) [Kp F_e + Ki ∫F_e dt + Kd dF_e/dt]

    Position errors become virtual forces (``c1`` a virtual spring, ``c2`` a damper), so only ``J^T``
    is needed. ``dF_e/dt`` is the backward difference of ``F_e`` between calls (zero on the first).

    ``axis_weights`` (default ones) scales the virtual spring and damper per task axis. The paper's
    scalar ``c1`` is a force per metre; on an orientation axis it would be a moment per radian of
    the same number, far too stiff for a light wrist. The weight plays the role of the paper's
    ``C_A`` "scaling factor for angular quantities" (appendix): e.g. ``(1, 1, 0.1)`` for ``[x, y, theta]``.
    """

    gain_names = ("kp", "ki", "kd", "c1", "c2")
    name = "target_tracking"

    def __init__(self, delta: ArrayLike, gains: Mapping[str, float], windup_limit: float = np.inf,
                 axis_weights: ArrayLike | None = None):
        super().__init__(delta, gains, windup_limit)
        w = np.ones(self.n_task) if axis_weights is None else np.asarray(axis_weights, dtype=float)
        if w.shape != (self.n_task,) or not np.isfinite(w).all() or (w < 0).any():
            raise ValueError(f"axis_weights={axis_weights!r} must be {self.n_task} finite values >= 0")
        self.axis_weights = w
        self._sw = self.delta * w

    def reset(self) -> None:
        super().reset()
        self._F_e_prev: np.ndarray | None = None

    def __call__(self, J: np.ndarray, X_e: np.ndarray, V_e: np.ndarray, F_e: np.ndarray,
                 F_d: np.ndarray, g: np.ndarray, dt: float) -> np.ndarray:
        f = self.force_mask
        fFe = f * F_e
        prev = self._F_e_prev
        dFe = np.zeros_like(fFe) if prev is None else (fFe - prev) / dt
        self._F_e_prev = fFe.copy()
        integral = self._integrate(fFe, dt, self.ki)
        wrench = (f * F_d + self._sw * (self.c1 * X_e + self.c2 * V_e)
                  + self.kp * fFe + self.ki * integral + self.kd * dFe)
        return g + J.T @ wrench


class TargetTrackingParallel(_Law):
    """Target tracking for a parallel robot, paper Eq. 6 and appendix::

        tau = g + Kp J^-1 [S X_e + c_f (I-S) F_e] + Kd J^-1 S V_e
                + Ki ∫ J^-1 [S X_e + c_f (I-S) F_e] dt

    Force errors become virtual displacements (``c_f`` in m/N), so only the inverse Jacobian
    ``J_inv`` is needed. ``tau`` are actuator (leg) forces. With our force sign (the wrench the tool
    exerts), ``c_f > 0``; the paper's ``c_F = -0.05`` is the same law written with the reaction.
    """

    gain_names = ("kp", "ki", "kd", "c_f")
    name = "target_tracking_parallel"

    def __call__(self, J_inv: np.ndarray, X_e: np.ndarray, V_e: np.ndarray, F_e: np.ndarray,
                 F_d: np.ndarray, g: np.ndarray, dt: float) -> np.ndarray:
        s, f = self.delta, self.force_mask
        # F_d is unused: the force reference enters only through F_e (paper appendix).
        del F_d
        u, ud = (J_inv @ np.stack((s * X_e + self.c_f * (f * F_e), s * V_e), axis=1)).T
        integral = self._integrate(u, dt, self.ki)
        return g + self.kp * u + self.kd * ud + self.ki * integral
