"""Target tracking for a parallel robot (TT), paper Eq. 6: its kernel, its class and its docs text."""

from __future__ import annotations

from tt_envs.control.kernels import N_VEC_ROWS, clamp_integral
from tt_envs.control.law import Law
from tt_envs.jit import njit


@njit(cache=True)
def tt_parallel_law(s, J_inv, X_e, V_e, F_e, F_d, g, dt, delta, out) -> None:
    """Target tracking for a parallel robot (paper Eq. 6), see ``TargetTrackingParallel``.

    ``F_d`` is unused: the force reference enters only through ``F_e`` (paper appendix).
    """
    gains, windup, integral, work = s.gains, s.windup, s.integral, s.work
    kp, ki, kd, c_f = gains[0], gains[1], gains[2], gains[3]
    nu, n = J_inv.shape
    v0 = work.shape[0] - N_VEC_ROWS
    a, b = work[v0 + 8, 0:n], work[v0 + 9, 0:n]
    for i in range(n):
        a[i] = delta[i] * X_e[i] + c_f * (1.0 - delta[i]) * F_e[i]
        b[i] = delta[i] * V_e[i]
    for j in range(nu):
        u = 0.0
        ud = 0.0
        for i in range(n):
            u += J_inv[j, i] * a[i]
            ud += J_inv[j, i] * b[i]
        integral[j] += u * dt
        out[j] = g[j] + kp * u + kd * ud
    clamp_integral(integral, ki, windup)
    for j in range(nu):
        out[j] += ki * integral[j]


class TargetTrackingParallel(Law):
    """Target tracking for a parallel robot, paper Eq. 6 and appendix::

        tau = g + Kp J^-1 [S X_e + c_f (I-S) F_e] + Kd J^-1 S V_e
                + Ki ∫ J^-1 [S X_e + c_f (I-S) F_e] dt

    Force errors become virtual displacements (``c_f`` in m/N), so only the inverse Jacobian
    ``J_inv`` is needed. ``tau`` are actuator (leg) forces. With our force sign (the wrench the tool
    exerts), ``c_f > 0``; the paper's ``c_F = -0.05`` is the same law written with the reaction.
    """

    name = "target_tracking_parallel"
    # kp and ki act on the leg-space error that packs both (S X_e + c_f (I-S) F_e); kd on S V_e alone.
    gain_roles = {"kp": "both", "ki": "both", "kd": "position", "c_f": "force"}
    kernel = tt_parallel_law
    takes = "J_inv"
    short = "TT"
    summary = "paper Eq. 6, ``J^-1`` only"
