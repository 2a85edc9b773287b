"""Control laws of the paper, restated with one convention (docs/design.md, Control laws).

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
from typing import Any

import numpy as np

from tt_envs.control import kernels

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


class Law:
    """Shared gain handling and integrator state.

    A law is its kernel (``kernel``, one signature for all laws: :mod:`tt_envs.control.kernels`)
    and its record ``state`` (:class:`~tt_envs.control.kernels.LawState`: gains, integrator,
    scratch), which the compiled step reads and writes in place.
    """

    #: Names of the scalar gains this law uses, in the order the action vector addresses them.
    gain_names: tuple[str, ...] = ()
    #: The controller keyword this law answers to (used in error messages).
    name: str = ""
    #: The law's compiled entry point ``kernel(state, J, X_e, V_e, F_e, F_d, g, dt, delta, out)``.
    kernel: Any = None
    #: Whether the output has J's row count (parallel law: J_inv is legs x task) or column count.
    _output_rows = False

    def __init__(self, delta: ArrayLike, gains: Mapping[str, float], windup_limit: float = np.inf):
        self.delta = validate_delta(delta)
        self.force_mask = 1.0 - self.delta
        self.n_task = self.delta.size
        if not windup_limit > 0:
            raise ValueError(f"windup_limit must be > 0, got {windup_limit!r}")
        self.windup_limit = float(windup_limit)
        self.axis_weights = np.ones(self.n_task)  # TT-serial's per-axis spring weights; unused elsewhere
        # The kernels read the gains from this vector (in gain_names order), updated in place.
        self.gain_vector = np.full(len(self.gain_names), np.nan)
        self.state: kernels.LawState | None = None
        self.set_gains(gains)

    @property
    def gains(self) -> dict[str, float]:
        """The current gains by name (read from ``gain_vector``, which the compiled step may rewrite)."""
        return dict(zip(self.gain_names, self.gain_vector.tolist(), strict=True))

    def __getattr__(self, name: str) -> float:
        # law.kp etc.: the gain of that name now.
        names = type(self).gain_names
        if name in names:
            return float(self.__dict__["gain_vector"][names.index(name)])
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def set_gains(self, gains: Mapping[str, float]) -> None:
        """Replace the gains; missing names keep their current value (all are needed at first)."""
        unknown = set(gains) - set(self.gain_names)
        if unknown:
            raise ValueError(f"unknown gain(s) {sorted(unknown)} for {self.name}; allowed: {list(self.gain_names)}")
        current = {k: v for k, v in zip(self.gain_names, self.gain_vector.tolist(), strict=True) if not np.isnan(v)}
        merged = {**current, **{k: float(v) for k, v in gains.items()}}
        missing = [k for k in self.gain_names if k not in merged]
        if missing:
            raise ValueError(f"{self.name} needs gains {missing}")
        for k, v in merged.items():
            if not np.isfinite(v) or v < 0:
                raise ValueError(
                    f"gain {k}={v!r} for {self.name} makes no sense: gains must be finite and >= 0"
                    + (" (c_f uses the action sign convention: +c_f moves into the surface)" if k == "c_f" else "")
                )
        self.gain_vector[:] = [merged[k] for k in self.gain_names]

    def reset(self) -> None:
        """Clear the integrator (and any derivative memory) at the start of an episode.

        The state arrays are cleared in place: the compiled step holds references to them.
        """
        if self.state is not None:
            self.state.integral[:] = 0.0
            self.state.prev[:] = 0.0
            self.state.has_prev[0] = False

    def state_size(self, J: np.ndarray) -> int:
        """Length of the integrator state for a Jacobian of this shape."""
        return J.shape[1]

    def prepare(self, n_state: int, n_joints: int | None = None) -> kernels.LawState:
        """Build the law's record (integrator state and the kernels' workspace) for ``n_state``
        integrator entries and ``n_joints`` joints, once; returns it."""
        s = self.state
        if s is None or s.integral.size != n_state or s.work.shape[0] < kernels.workspace(
                self.n_task, max(n_state, n_joints or 0)).shape[0]:
            self.state = kernels.LawState(
                gains=self.gain_vector, windup=self.windup_limit, axis_w=self.axis_weights,
                integral=np.zeros(n_state), prev=np.zeros(self.n_task), has_prev=np.zeros(1, dtype=np.bool_),
                work=kernels.workspace(self.n_task, max(n_state, n_joints or 0)))
        return self.state

    def compute_into(self, out: np.ndarray, J: np.ndarray, X_e: np.ndarray, V_e: np.ndarray, F_e: np.ndarray,
                     F_d: np.ndarray, g: np.ndarray, dt: float) -> np.ndarray:
        """One control step written into ``out`` (no allocation beyond the kernel's scratch)."""
        if self.state is None:
            self.prepare(self.state_size(J), max(J.shape))
        type(self).kernel(self.state, J, X_e, V_e, F_e, F_d, g, float(dt), self.delta, out)
        return out

    def __call__(self, J: np.ndarray, X_e: np.ndarray, V_e: np.ndarray, F_e: np.ndarray,
                 F_d: np.ndarray, g: np.ndarray, dt: float) -> np.ndarray:
        """Joint torques (or leg forces) for one control step; updates the integrator."""
        J = np.ascontiguousarray(J, dtype=float)
        args = [np.ascontiguousarray(a, dtype=float) for a in (X_e, V_e, F_e, F_d, g)]
        return self.compute_into(np.zeros(J.shape[0] if self._output_rows else J.shape[1]), J, *args, float(dt))

    def output_size(self, J: np.ndarray) -> int:
        """Length of the law's output for a matrix of ``J``'s shape."""
        return J.shape[0] if self._output_rows else J.shape[1]


class HybridControl(Law):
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
    kernel = kernels.hybrid_law


class TargetTrackingSerial(Law):
    """Target tracking for a serial arm, paper Eq. 5 (as docs/design.md, Control laws, reads it)::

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
    kernel = kernels.tt_serial_law

    def __init__(self, delta: ArrayLike, gains: Mapping[str, float], windup_limit: float = np.inf,
                 axis_weights: ArrayLike | None = None):
        super().__init__(delta, gains, windup_limit)
        w = np.ones(self.n_task) if axis_weights is None else np.asarray(axis_weights, dtype=float)
        if w.shape != (self.n_task,) or not np.isfinite(w).all() or (w < 0).any():
            raise ValueError(f"axis_weights={axis_weights!r} must be {self.n_task} finite values >= 0")
        self.axis_weights = w

    def state_size(self, J: np.ndarray) -> int:
        return J.shape[0]  # the integral of the task-space force error


class TargetTrackingParallel(Law):
    """Target tracking for a parallel robot, paper Eq. 6 and appendix::

        tau = g + Kp J^-1 [S X_e + c_f (I-S) F_e] + Kd J^-1 S V_e
                + Ki ∫ J^-1 [S X_e + c_f (I-S) F_e] dt

    Force errors become virtual displacements (``c_f`` in m/N), so only the inverse Jacobian
    ``J_inv`` is needed. ``tau`` are actuator (leg) forces. With our force sign (the wrench the tool
    exerts), ``c_f > 0``; the paper's ``c_F = -0.05`` is the same law written with the reaction.
    """

    gain_names = ("kp", "ki", "kd", "c_f")
    name = "target_tracking_parallel"
    kernel = kernels.tt_parallel_law
    _output_rows = True
