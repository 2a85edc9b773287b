"""Task-space impedance: the action space of robosuite's OSC and Isaac Lab's operational-space controller.

The agent moves a target pose ``X^t`` (and, in the variable variant, sets the stiffness); a spring-damper
pulls the tool towards it in the 1 kHz inner loop. The contact force comes from where the agent puts the
target relative to the surface, as in the wiping tasks of VICES and robosuite. Per task axis ``i``:

    w_i = kp_i (X^t - X^a)_i - kd_i V^a_i,        kd_i = 2 damping_ratio sqrt(kp_i)

``kp`` is an acceleration gain (1/s^2), as robosuite's: the inertia turns it into a stiffness, so one value
suits an arm and a platform. ``w`` becomes torques in one of two ways:

* a serial arm (``J``: joint rates -> task rates): ``tau = g + J^T Lambda w`` with the task-space inertia
  ``Lambda = (J M^-1 J^T)^-1`` (Khatib's operational-space form; ``M`` the joint-space inertia);
* a parallel robot (``J^-1``: task rates -> leg rates, the only Jacobian the paper's parallel law needs):
  leg forces ``tau = g + J^-T (Lambda w)``, the wrench ``Lambda w`` carried by the legs through the inverse
  Jacobian's transpose, with ``Lambda`` the platform's own (diagonal) mass and inertia.

MuJoCo-free: the env supplies ``M^-1 J^T`` (``mj_solveM``) and the inertia. Gravity is compensated with the
laws' ``g``; Coriolis terms are not (as the paper's laws).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from tt_envs.jit import njit
from tt_envs.linalg import gauss_solve
from tt_envs.validation import real

#: ``ActionState.impedance_kind`` values: no impedance law, the serial form, the parallel form.
IMPEDANCE_OFF, IMPEDANCE_SERIAL, IMPEDANCE_PARALLEL = 0, 1, 2
#: Largest ``kp_decades``: the variable stiffness spans ``kp * 10**(+-kp_decades)``.
MAX_KP_DECADES = 3.0


@dataclass(frozen=True)
class ImpedanceConfig:
    """The impedance modes' parameters (the ``impedance`` keyword overrides any of them)."""

    #: 1/s^2, every task axis: the stiffness of ``"impedance"`` and the centre of ``"impedance_variable"``'s
    #: range (robosuite's OSC default, a natural frequency of ~2 Hz; a robot may set its own, the PUMA does).
    kp: float = 150.0
    #: ``"impedance_variable"``: ``kp_i = kp * 10**(a_i kp_decades)``, so ``a = 0`` is ``kp``.
    kp_decades: float = 1.0
    #: ``kd = 2 damping_ratio sqrt(kp)``: 1 is critical damping of the free tool.
    damping_ratio: float = 1.0
    #: m/s of target motion per unit action on translation axes (the action moves the target by ``a *
    #: linear_speed * agent_dt`` each agent step); above the trajectories' top speed (0.16 m/s).
    linear_speed: float = 0.25
    #: rad/s per unit action on rotation axes.
    angular_speed: float = 0.5

    @classmethod
    def keys(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))

    @classmethod
    def of(cls, overrides: Mapping[str, Any] | None, defaults: Mapping[str, float] | None = None) -> ImpedanceConfig:
        """The defaults (the class's, then a robot's ``defaults``) with ``overrides`` applied; a ValueError
        names a bad key or value."""
        base = replace(cls(), **dict(defaults or {}))
        if overrides is None:
            return base
        if not isinstance(overrides, Mapping):
            raise ValueError(f"impedance={overrides!r} must be a dict of {list(cls.keys())} -> value")
        bad = sorted(set(overrides) - set(cls.keys()), key=str)
        if bad:
            raise ValueError(f"impedance: unknown key(s) {bad}; allowed: {list(cls.keys())}")
        values = {k: real(f"impedance: {k}", v, lo=0.0, lo_open=True) for k, v in overrides.items()}
        if "kp_decades" in values:
            real("impedance: kp_decades", values["kp_decades"], lo=0.0, hi=MAX_KP_DECADES, lo_open=True,
                 reason=f"a stiffness 10^{MAX_KP_DECADES} times kp is far past the 1 kHz loop's stability")
        return replace(base, **values)


@njit(cache=True)
def damping_into(kp: np.ndarray, damping_ratio: float, kd: np.ndarray) -> None:
    """``kd = 2 damping_ratio sqrt(kp)``, per axis."""
    for i in range(kp.size):
        kd[i] = 2.0 * damping_ratio * math.sqrt(kp[i])


@njit(cache=True)
def spring_into(kp: np.ndarray, kd: np.ndarray, e: np.ndarray, v: np.ndarray, out: np.ndarray) -> None:
    """``w = kp e - kd v`` (per axis): the commanded task acceleration."""
    for i in range(e.size):
        out[i] = kp[i] * e[i] - kd[i] * v[i]


@njit(cache=True)
def _task_mobility_into(J: np.ndarray, MinvJT: np.ndarray, A: np.ndarray, lam: float) -> float:
    """``A = J M^-1 J^T + lam I`` (the inverse task inertia, damped by ``lam``); its largest entry."""
    n, nv = J.shape
    scale = 0.0
    for i in range(n):
        for k in range(n):
            acc = 0.0
            for j in range(nv):
                acc += J[i, j] * MinvJT[k, j]
            A[i, k] = acc + (lam if i == k else 0.0)
            scale = max(scale, abs(acc))
    return scale


@njit(cache=True)
def osc_serial_into(J: np.ndarray, MinvJT: np.ndarray, w: np.ndarray, g: np.ndarray, work: np.ndarray,
                    tau: np.ndarray) -> None:
    """``tau = g + J^T (J M^-1 J^T)^-1 w`` for ``J`` (n x nv) and ``MinvJT`` (n x nv, row ``i`` is ``M^-1``
    times row ``i`` of ``J``). ``work``: at least (2n) x max(n, 1). Where ``J M^-1 J^T`` is singular (a
    singular arm) a damped solve, so the law never raises."""
    n, nv = J.shape
    A = work[0:n, 0:n]
    rhs = work[n:2 * n, 0:1]
    scale = _task_mobility_into(J, MinvJT, A, 0.0)
    for i in range(n):
        rhs[i, 0] = w[i]
    if not gauss_solve(A, rhs, 1e-12 * max(scale, 1e-300)):
        _task_mobility_into(J, MinvJT, A, 1e-6 * max(scale, 1e-300))  # the solve destroyed A
        for i in range(n):
            rhs[i, 0] = w[i]
        gauss_solve(A, rhs, 0.0)
    for j in range(nv):
        acc = g[j]
        for i in range(n):
            acc += J[i, j] * rhs[i, 0]
        tau[j] = acc


@njit(cache=True)
def osc_parallel_into(J_inv: np.ndarray, inertia: np.ndarray, w: np.ndarray, g: np.ndarray, work: np.ndarray,
                      tau: np.ndarray) -> None:
    """Leg forces ``tau = g + J^-T (inertia * w)``: the solve of ``J^-1^T f = inertia * w`` (``J_inv`` is
    nu x n, square). ``work``: at least (2n) x n. A singular ``J^-1`` (outside the workspace) gets a
    damped solve."""
    nu, n = J_inv.shape
    A = work[0:n, 0:nu]
    rhs = work[n:2 * n, 0:1]
    scale = 0.0
    for i in range(n):
        for j in range(nu):
            A[i, j] = J_inv[j, i]
            scale = max(scale, abs(J_inv[j, i]))
        rhs[i, 0] = inertia[i] * w[i]
    if not gauss_solve(A, rhs, 1e-12 * max(scale, 1e-300)):
        lam = 1e-6 * max(scale * scale, 1e-300)
        for i in range(n):
            for j in range(nu):
                acc = 0.0
                for k in range(n):
                    acc += J_inv[i, k] * J_inv[j, k]  # (J^-1 J^-T) f = J^-1 (inertia w): least squares
                A[i, j] = acc + (lam if i == j else 0.0)
        for j in range(nu):
            acc = 0.0
            for k in range(n):
                acc += J_inv[j, k] * inertia[k] * w[k]
            rhs[j, 0] = acc
        gauss_solve(A, rhs, 0.0)
    for j in range(nu):
        tau[j] = g[j] + rhs[j, 0]
