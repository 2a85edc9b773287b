"""Target tracking for a serial arm (TT), paper Eq. 5: its kernel, its class and its docs text."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from tt_envs.control.kernels import N_VEC_ROWS, clamp_integral
from tt_envs.control.law import ArrayLike, Law
from tt_envs.jit import njit


@njit(cache=True)
def tt_serial_law(s, J, X_e, V_e, F_e, F_d, g, dt, delta, out) -> None:
    """Target tracking for a serial arm (paper Eq. 5), see ``TargetTrackingSerial``.

    ``s.prev`` holds the last call's ``(I-S) F_e`` and ``s.has_prev[0]`` whether there was a last
    call (``dF_e/dt`` is zero on the first).
    """
    axis_w, gains, windup, integral, prev, has_prev, work = s.axis_w, s.gains, s.windup, s.integral, s.prev, \
        s.has_prev, s.work
    kp, ki, kd, c1, c2 = gains[0], gains[1], gains[2], gains[3], gains[4]
    n, nu = J.shape
    v0 = work.shape[0] - N_VEC_ROWS
    w, dFe = work[v0 + 6, 0:n], work[v0 + 7, 0:n]
    for i in range(n):
        fFe = (1.0 - delta[i]) * F_e[i]
        dFe[i] = (fFe - prev[i]) / dt if has_prev[0] else 0.0
        prev[i] = fFe
        integral[i] += fFe * dt
    has_prev[0] = True
    clamp_integral(integral, ki, windup)
    for i in range(n):
        f = 1.0 - delta[i]
        w[i] = (f * F_d[i] + delta[i] * axis_w[i] * (c1 * X_e[i] + c2 * V_e[i])
                + kp * f * F_e[i] + ki * integral[i] + kd * dFe[i])
    for j in range(nu):
        acc = g[j]
        for i in range(n):
            acc += J[i, j] * w[i]
        out[j] = acc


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

    name = "target_tracking"
    gain_roles = {"kp": "force", "ki": "force", "kd": "force", "c1": "position", "c2": "position"}
    kernel = tt_serial_law
    short = "TT"
    summary = "paper Eq. 5, ``J^T`` only"

    def __init__(self, delta: ArrayLike, gains: Mapping[str, float], windup_limit: float = np.inf,
                 axis_weights: ArrayLike | None = None):
        super().__init__(delta, gains, windup_limit)
        w = np.ones(self.n_task) if axis_weights is None else np.asarray(axis_weights, dtype=float)
        if w.shape != (self.n_task,) or not np.isfinite(w).all() or (w < 0).any():
            raise ValueError(f"axis_weights={axis_weights!r} must be {self.n_task} finite values >= 0")
        self.axis_weights = w

    def state_size(self, J: np.ndarray) -> int:
        return J.shape[0]  # the integral of the task-space force error
