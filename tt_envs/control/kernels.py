"""The control laws' arithmetic as numba kernels: the one implementation behind the law classes and
the compiled inner loop. Plain arrays in, torques written into ``out``; integrator state is passed in
and updated in place. Symbols as in :mod:`tt_envs.control.laws`.

Gains arrays: HC and TT-serial ``(kp, ki, kd, c1, c2)``; TT-parallel ``(kp, ki, kd, c_f)``.

**One interface.** Each law's kernel (``hybrid_law``, ``tt_serial_law``, ``tt_parallel_law``) has the
same signature, ``law(state, J, X_e, V_e, F_e, F_d, g, dt, delta, out)``, where ``state`` is the
law's :class:`LawState` record (gains, integrator, scratch). The law class names its entry point
(``Law.kernel``), the compiled step is built around it (``envs/compiled.py``), ``compute_into``
calls it, and the benchmark times it: a new law is its kernel here and its class in ``laws.py``.
Loops are explicit because the vectors are short (3-6): a BLAS call per product would cost more
than the arithmetic. Scratch memory comes from a ``workspace`` made once per law: a control step
allocates nothing.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from tt_envs.jit import njit
from tt_envs.linalg import gauss_solve

#: A law's record, built once by the law object (``Law.state``) and updated in place:
#: ``gains`` in the law's ``gain_names`` order, ``windup`` the anti-windup bound, ``axis_w`` the
#: per-axis weights of TT-serial's virtual spring (ones elsewhere), ``integral`` the integrator,
#: ``prev``/``has_prev`` the last force error (TT-serial's derivative), ``work`` a ``workspace``.
LawState = namedtuple("LawState", ("gains", "windup", "axis_w", "integral", "prev", "has_prev", "work"))

#: Vector rows at the end of the workspace (see ``workspace``).
_N_VEC_ROWS = 10


def workspace(n_task: int, n_joints: int) -> np.ndarray:
    """Scratch memory for the kernels, made once per law, so a control step allocates nothing.

    Layout for ``m = max(n_task, n_joints)``: rows ``[0, m)`` the solve's matrix, ``[m, 2m)`` the
    damped least-squares matrix, ``[2m, 3m)`` and ``[3m, 4m)`` their right-hand sides (2 columns),
    then ``_N_VEC_ROWS`` vectors.
    """
    m = max(n_task, n_joints)
    return np.zeros((4 * m + _N_VEC_ROWS, max(m, 2)))


@njit(cache=True)
def clamp_integral(integral: np.ndarray, ki: float, windup: float) -> None:
    if ki > 0.0 and np.isfinite(windup):
        bound = windup / ki
        for i in range(integral.size):
            if integral[i] > bound:
                integral[i] = bound
            elif integral[i] < -bound:
                integral[i] = -bound


@njit(cache=True)
def solve2(J: np.ndarray, a: np.ndarray, b: np.ndarray, xa: np.ndarray, xb: np.ndarray, work: np.ndarray) -> None:
    """``J^-1 [a, b]`` into ``xa, xb``. Where ``J`` is singular, the damped least-squares solution
    ``(J^T J + lambda I)^-1 J^T [a, b]`` with a tiny ``lambda``, so a pass through a singularity
    never raises. ``work`` is a ``workspace``."""
    n, nu = J.shape
    m = max(n, nu)
    A = work[0:n, 0:nu]
    rhs = work[2 * m:2 * m + n, 0:2]
    scale = 0.0
    for i in range(n):
        for j in range(nu):
            scale = max(scale, abs(J[i, j]))
            A[i, j] = J[i, j]
        rhs[i, 0] = a[i]
        rhs[i, 1] = b[i]
    if n != nu or not gauss_solve(A, rhs, 1e-12 * max(scale, 1e-300)):
        N = work[m:m + nu, 0:nu]
        rhs = work[3 * m:3 * m + nu, 0:2]
        for j in range(nu):
            for k in range(nu):
                acc = 0.0
                for i in range(n):
                    acc += J[i, j] * J[i, k]
                N[j, k] = acc
            r0 = 0.0
            r1 = 0.0
            for i in range(n):
                r0 += J[i, j] * a[i]
                r1 += J[i, j] * b[i]
            rhs[j, 0] = r0
            rhs[j, 1] = r1
        lam = 1e-10 * (1.0 + scale * scale)
        for j in range(nu):
            N[j, j] += lam
        gauss_solve(N, rhs, 0.0)
    for j in range(nu):
        xa[j] = rhs[j, 0]
        xb[j] = rhs[j, 1]


@njit(cache=True)
def hybrid_law(s, J, X_e, V_e, F_e, F_d, g, dt, delta, out) -> None:
    """Raibert-Craig HC (paper Eq. 4 with S the position selector), see ``HybridControl``."""
    gains, windup, integral, work = s.gains, s.windup, s.integral, s.work
    kp, ki, kd, c1, c2 = gains[0], gains[1], gains[2], gains[3], gains[4]
    n, nu = J.shape
    v0 = work.shape[0] - _N_VEC_ROWS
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
    v0 = work.shape[0] - _N_VEC_ROWS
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


@njit(cache=True)
def tt_parallel_law(s, J_inv, X_e, V_e, F_e, F_d, g, dt, delta, out) -> None:
    """Target tracking for a parallel robot (paper Eq. 6), see ``TargetTrackingParallel``.

    ``F_d`` is unused: the force reference enters only through ``F_e`` (paper appendix).
    """
    gains, windup, integral, work = s.gains, s.windup, s.integral, s.work
    kp, ki, kd, c_f = gains[0], gains[1], gains[2], gains[3]
    nu, n = J_inv.shape
    v0 = work.shape[0] - _N_VEC_ROWS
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

