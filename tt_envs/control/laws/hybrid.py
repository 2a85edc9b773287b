"""Raibert-Craig hybrid control (HC), paper Eq. 4: its kernel, its class and its docs text."""

from __future__ import annotations

from tt_envs.control.kernels import N_VEC_ROWS, clamp_integral, solve2
from tt_envs.control.law import Law
from tt_envs.jit import njit


@njit(cache=True)
def hybrid_law(s, J, X_e, V_e, F_e, F_d, g, dt, delta, out) -> None:
    """Raibert-Craig HC (paper Eq. 4 with S the position selector), see ``HybridControl``."""
    gains, windup, integral, work = s.gains, s.windup, s.integral, s.work
    kp, ki, kd, c1, c2 = gains[0], gains[1], gains[2], gains[3], gains[4]
    n, nu = J.shape
    v0 = work.shape[0] - N_VEC_ROWS
    sX, sV, fF, fFd = work[v0, 0:n], work[v0 + 1, 0:n], work[v0 + 2, 0:n], work[v0 + 3, 0:n]
    for i in range(n):
        sX[i] = delta[i] * X_e[i]
        sV[i] = delta[i] * V_e[i]
        fF[i] = (1.0 - delta[i]) * F_e[i]
        fFd[i] = (1.0 - delta[i]) * F_d[i]
    q_e, qd_e = work[v0 + 4, 0:nu], work[v0 + 5, 0:nu]
    solve2(J, sX, sV, q_e, qd_e, work)
    for j in range(nu):
        jtfe = 0.0
        jtfd = 0.0
        for i in range(n):
            jtfe += J[i, j] * fF[i]
            jtfd += J[i, j] * fFd[i]
        integral[j] += (q_e[j] + c2 * jtfe) * dt
        out[j] = g[j] + jtfd + kp * (q_e[j] + c1 * jtfe) + kd * qd_e[j]
    clamp_integral(integral, ki, windup)
    for j in range(nu):
        out[j] += ki * integral[j]


class HybridControl(Law):
    """Raibert-Craig hybrid control, paper Eq. 4 with ``S`` the position selector::

        tau = g + J^T (I-S) F_d
                + Kp [J^-1 S X_e + c1 J^T (I-S) F_e]
                + Kd J^-1 S V_e
                + Ki ∫ [J^-1 S X_e + c2 J^T (I-S) F_e] dt

    Position control is this law with ``S = I``; force control is ``S = 0`` (its ``variants``). The
    position loop is a joint-space PID on ``J^-1 S X_e`` (so ``Kp`` is a joint stiffness); the force
    loop's effective gains are ``Kp c1`` and ``Ki c2``. Needs ``J^-1``: one linear solve per call.
    """

    name = "hybrid"
    # kp and ki scale the force loop too (kp c1, ki c2), but c1 and c2 already address it: an action on
    # them alone keeps the force-only variant's box free of redundant directions.
    gain_roles = {"kp": "position", "ki": "position", "kd": "position", "c1": "force", "c2": "force"}
    kernel = hybrid_law
    short = "HC"
    summary = "paper Eq. 4"
    variants = {"position": 1.0, "force": 0.0}
    action_note = "HC's force-loop gains are ``kp c1`` and ``ki c2``"
