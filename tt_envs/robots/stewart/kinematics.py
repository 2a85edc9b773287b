"""Kinematics and statics of the paper's Stewart platform (Tables 6-7, Eqs. 11-18), MuJoCo-free.

Geometry (paper Tables 6-7): base points ``M_i`` on a circle of radius 1.0 in the base plane
``z = 0`` at angles ``(0, 0, 2pi/3, 2pi/3, 4pi/3, 4pi/3)`` (so ``M_0 = M_1``, ``M_2 = M_3``,
``M_4 = M_5``), platform points ``N_i`` on a circle of radius 0.7 in the platform plane at angles
``(-pi/6, pi/6, pi/2, 5pi/6, 7pi/6, 3pi/2)``. Leg ``i`` joins ``M_i`` (universal joint) to ``N_i``
(spherical joint). The tool point H is the platform centre ``O_n``; home pose ``p = (0, 0, 1)``,
zero orientation.

Pose: ``p`` (world position of H) and ``R`` (platform orientation); the task vector is
``[x, y, z, rx, ry, rz]`` with ``(rx, ry, rz)`` the paper's XYZ Euler angles, ``R = Rx(rx) Ry(ry)
Rz(rz)`` (:func:`euler_xyz`, :func:`rotation_xyz`). Their rates map to the world angular
velocity with the appendix's ``B`` matrix (:func:`euler_rate_matrix`), ``omega = B d(angles)/dt``.

* Leg lengths, Eq. 13: ``q_i = |p + R n_i - m_i|`` (Eq. 12 expanded, term by term, is the tests'
  reference, ``tests/oracles.py``: equal to rounding).
* Inverse Jacobian, Eq. 18 with its two column blocks swapped to our ``[v; omega]`` order:
  ``qdot = J^-1 [v; omega]``, row ``i = [w_i^T, ((R n_i) x w_i)^T]`` with ``w_i`` the unit leg
  vector (Eq. 16). By virtual work ``J^-T tau`` is the wrench about H the leg forces exert on the
  platform.
* Forward kinematics (:class:`ForwardKinematics`): Newton's method on the six leg lengths, the
  pose increment ``[dp; dtheta]`` (``dtheta`` a world-frame rotation vector, ``R <- exp(dtheta) R``)
  solving ``J^-1 [dp; dtheta] = q_measured - q(p, R)`` (the Jacobian of the leg lengths with respect
  to that increment is exactly ``J^-1``). Warm-started from the last solution it converges in one
  or two iterations per millisecond; iteration count and residual are reported.
* Gravity compensation in leg space (:meth:`StewartPlatform.gravity_into`): the leg forces that
  hold platform and legs at rest, from the statics of the UPS legs (derivation in the method).

Everything here works on plain numpy arrays. The 1 kHz hot path (leg lengths and ``J^-1``, the FK
Newton loop, the velocity solve, the inversion HC needs, the gravity compensation, Euler angles,
``B`` and the angle wrap) runs in numba kernels (:func:`sense_kernel`, :func:`fk_kernel`,
:func:`velocity_kernel`, :func:`jacobian_kernel`, :func:`gravity_kernel`, :func:`euler_xyz_into`,
:func:`euler_rate_matrix_into`, :func:`wrap_angle`) that allocate nothing; both of the env's inner
loops (Python and compiled) call them. A singular ``J^-1`` falls back to :func:`pinv_kernel`. The
readable NumPy references the tests hold them to are test code (``tests/oracles.py``), not shipped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tt_envs.jit import njit
from tt_envs.linalg import invert_into, solve_into
from tt_envs.validation import is_integer

GRAVITY = 9.81

#: Paper Table 7 (base points M_i) and Table 6 (platform points N_i): radius (m) and angles (rad).
BASE_RADIUS = 1.0
BASE_ANGLES = (0.0, 0.0, 2 * math.pi / 3, 2 * math.pi / 3, 4 * math.pi / 3, 4 * math.pi / 3)
PLATFORM_RADIUS = 0.7
PLATFORM_ANGLES = (-math.pi / 6, math.pi / 6, math.pi / 2, 5 * math.pi / 6, 7 * math.pi / 6, 3 * math.pi / 2)
HOME_POSITION = (0.0, 0.0, 1.0)


# ----------------------------------------------------------------------------- rotations
def rotation_xyz(angles, out: np.ndarray | None = None) -> np.ndarray:
    """``R = Rx(a) Ry(b) Rz(c)`` for the paper's XYZ Euler angles ``(a, b, c)``."""
    a, b, c = float(angles[0]), float(angles[1]), float(angles[2])
    ca, sa, cb, sb, cc, sc = math.cos(a), math.sin(a), math.cos(b), math.sin(b), math.cos(c), math.sin(c)
    out = np.empty((3, 3)) if out is None else out
    out[0, 0], out[0, 1], out[0, 2] = cb * cc, -cb * sc, sb
    out[1, 0], out[1, 1], out[1, 2] = ca * sc + sa * sb * cc, ca * cc - sa * sb * sc, -sa * cb
    out[2, 0], out[2, 1], out[2, 2] = sa * sc - ca * sb * cc, sa * cc + ca * sb * sc, ca * cb
    return out


def euler_xyz(R: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """XYZ Euler angles ``(a, b, c)`` with ``R = Rx(a) Ry(b) Rz(c)``, ``b`` in ``[-pi/2, pi/2]``
    (:func:`euler_xyz_into`, the kernel both inner loops call)."""
    out = np.empty(3) if out is None else out
    euler_xyz_into(np.asarray(R, dtype=float), out)
    return out


@njit(cache=True)
def euler_xyz_into(R: np.ndarray, out: np.ndarray) -> None:
    """:func:`euler_xyz` into ``out`` (3), no allocation."""
    out[0] = math.atan2(-R[1, 2], R[2, 2])
    out[1] = math.asin(max(-1.0, min(1.0, R[0, 2])))
    out[2] = math.atan2(-R[0, 1], R[0, 0])


def euler_rate_matrix(angles, out: np.ndarray | None = None) -> np.ndarray:
    """The appendix's ``B`` (``omega = B d(a, b, c)/dt``; the paper's theta = a, phi = b).

    ::

        B = [[1, 0,       sin b        ],
             [0, cos a,  -sin a cos b  ],
             [0, sin a,   cos a cos b  ]]
    """
    out = np.empty((3, 3)) if out is None else out
    euler_rate_matrix_into(float(angles[0]), float(angles[1]), out)
    return out


@njit(cache=True)
def euler_rate_matrix_into(a: float, b: float, out: np.ndarray) -> None:
    """:func:`euler_rate_matrix` of the angles ``(a, b, .)`` into ``out`` (3x3), no allocation."""
    ca, sa, cb, sb = math.cos(a), math.sin(a), math.cos(b), math.sin(b)
    out[0, 0], out[0, 1], out[0, 2] = 1.0, 0.0, sb
    out[1, 0], out[1, 1], out[1, 2] = 0.0, ca, -sa * cb
    out[2, 0], out[2, 1], out[2, 2] = 0.0, sa, ca * cb


@njit(cache=True)
def wrap_angle(e: float) -> float:
    """``e`` wrapped to ``[-pi, pi]`` (``math.remainder(e, 2 pi)``, which numba lacks; exact for
    ``|e| < pi``)."""
    return e - 2.0 * math.pi * round(e / (2.0 * math.pi))


def rotation_exp(w: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Rotation matrix of the rotation vector ``w`` (Rodrigues)."""
    out = np.empty((3, 3)) if out is None else out
    x, y, z = float(w[0]), float(w[1]), float(w[2])
    th2 = x * x + y * y + z * z
    if th2 < 1e-16:  # second-order series: exact to rounding at these angles
        s, c = 1.0 - th2 / 6.0, 0.5 - th2 / 24.0
    else:
        th = math.sqrt(th2)
        s, c = math.sin(th) / th, (1.0 - math.cos(th)) / th2
    out[0, 0], out[0, 1], out[0, 2] = 1.0 - c * (y * y + z * z), c * x * y - s * z, c * x * z + s * y
    out[1, 0], out[1, 1], out[1, 2] = c * x * y + s * z, 1.0 - c * (x * x + z * z), c * y * z - s * x
    out[2, 0], out[2, 1], out[2, 2] = c * x * z - s * y, c * y * z + s * x, 1.0 - c * (x * x + y * y)
    return out


# ------------------------------------------------------------------ compiled kernels
# The 1 kHz hot path (leg lengths + J^-1, the FK Newton loop, HC's inversion) as numba kernels:
# explicit loops over 6 legs, no allocation. The numpy methods below are the readable reference the
# tests compare them with.
@njit(cache=True)
def _leg(M: np.ndarray, N: np.ndarray, p: np.ndarray, R: np.ndarray, i: int) -> tuple:
    """Leg ``i``: ``R N_i`` (platform point, world-aligned) and the leg vector ``p + R N_i - M_i`` (Eq. 11)."""
    rx = R[0, 0] * N[i, 0] + R[0, 1] * N[i, 1] + R[0, 2] * N[i, 2]
    ry = R[1, 0] * N[i, 0] + R[1, 1] * N[i, 1] + R[1, 2] * N[i, 2]
    rz = R[2, 0] * N[i, 0] + R[2, 1] * N[i, 1] + R[2, 2] * N[i, 2]
    return rx, ry, rz, p[0] + rx - M[i, 0], p[1] + ry - M[i, 1], p[2] + rz - M[i, 2]


@njit(cache=True)
def sense_kernel(M: np.ndarray, N: np.ndarray, p: np.ndarray, R: np.ndarray, J_inv: np.ndarray,
                 q: np.ndarray) -> None:
    """Leg lengths ``q`` (Eq. 13) and ``J^-1`` (Eq. 18, ``[v; omega]`` order) at pose ``(p, R)``."""
    for i in range(6):
        rx, ry, rz, lx, ly, lz = _leg(M, N, p, R, i)
        L = math.sqrt(lx * lx + ly * ly + lz * lz)
        q[i] = L
        wx, wy, wz = lx / L, ly / L, lz / L
        J_inv[i, 0], J_inv[i, 1], J_inv[i, 2] = wx, wy, wz
        J_inv[i, 3] = ry * wz - rz * wy
        J_inv[i, 4] = rz * wx - rx * wz
        J_inv[i, 5] = rx * wy - ry * wx


@njit(cache=True)
def solve_kernel(A: np.ndarray, b: np.ndarray, work: np.ndarray, out: np.ndarray) -> bool:
    """``out = A^-1 b`` by Gaussian elimination with partial pivoting (``work`` is n x n scratch;
    ``A`` and ``b`` are untouched). Returns False if ``A`` is singular to working precision."""
    return solve_into(A, b, work, out, 1e-14)


@njit(cache=True)
def invert_kernel(A: np.ndarray, work: np.ndarray, out: np.ndarray) -> bool:
    """``out = A^-1``: the O(n^3) inversion HC needs for ``J = (J^-1)^-1`` (``work`` is n x n
    scratch). False if ``A`` is singular."""
    return invert_into(A, work, out, 1e-14)


@njit(cache=True)
def _rotate_left(w: np.ndarray, R: np.ndarray, tmp: np.ndarray) -> None:
    """``R <- exp(w) R`` (Rodrigues), then one polar-decomposition step ``R <- 1.5 R - 0.5 R R^T R``
    that keeps ``R`` orthonormal over millions of warm-started updates."""
    x, y, z = w[0], w[1], w[2]
    th2 = x * x + y * y + z * z
    if th2 < 1e-16:
        s, c = 1.0 - th2 / 6.0, 0.5 - th2 / 24.0
    else:
        th = math.sqrt(th2)
        s, c = math.sin(th) / th, (1.0 - math.cos(th)) / th2
    E00, E01, E02 = 1.0 - c * (y * y + z * z), c * x * y - s * z, c * x * z + s * y
    E10, E11, E12 = c * x * y + s * z, 1.0 - c * (x * x + z * z), c * y * z - s * x
    E20, E21, E22 = c * x * z - s * y, c * y * z + s * x, 1.0 - c * (x * x + y * y)
    for j in range(3):
        a, b, d = R[0, j], R[1, j], R[2, j]
        tmp[0, j] = E00 * a + E01 * b + E02 * d
        tmp[1, j] = E10 * a + E11 * b + E12 * d
        tmp[2, j] = E20 * a + E21 * b + E22 * d
    # R = 1.5 T - 0.5 T (T^T T)
    for i in range(3):
        for j in range(3):
            acc = 0.0
            for k in range(3):
                g = tmp[0, k] * tmp[0, j] + tmp[1, k] * tmp[1, j] + tmp[2, k] * tmp[2, j]
                acc += tmp[i, k] * g
            R[i, j] = 1.5 * tmp[i, j] - 0.5 * acc


@njit(cache=True)
def fk_kernel(M: np.ndarray, N: np.ndarray, q_meas: np.ndarray, p: np.ndarray, R: np.ndarray,
              J_inv: np.ndarray, q: np.ndarray, res: np.ndarray, step: np.ndarray, work: np.ndarray,
              tmp: np.ndarray, tol: float, max_iter: int) -> tuple[int, float]:
    """Newton on the leg lengths from the pose ``(p, R)`` (updated in place); returns
    ``(iterations, largest residual)``. ``J_inv`` and ``q`` end at the returned pose."""
    it = 0
    while True:
        sense_kernel(M, N, p, R, J_inv, q)
        worst = 0.0
        for i in range(6):
            res[i] = q_meas[i] - q[i]
            worst = max(worst, abs(res[i]))
        if worst <= tol or it >= max_iter or not math.isfinite(worst):
            return it, worst
        if not solve_kernel(J_inv, res, work, step):
            return it, worst     # singular: report the residual, keep the pose
        for i in range(3):
            p[i] += step[i]
        _rotate_left(step[3:6], R, tmp)
        it += 1


@njit(cache=True)
def pinv_kernel(A: np.ndarray, out: np.ndarray) -> None:
    """``out = pinv(A)`` for a square ``A``: the fallback when ``A`` is singular (numba has no LAPACK
    here). One-sided Jacobi SVD; singular values below ``n eps sigma_max`` are dropped, as
    ``np.linalg.pinv`` and ``np.linalg.lstsq`` do. Allocates, but only on that path."""
    n = A.shape[0]
    U, V = np.empty((n, n)), np.zeros((n, n))
    for r in range(n):
        V[r, r] = 1.0
        for c in range(n):
            U[r, c] = A[r, c]
    for _ in range(60):
        rotated = False
        for i in range(n - 1):
            for j in range(i + 1, n):
                a = b = g = 0.0
                for k in range(n):
                    a += U[k, i] * U[k, i]
                    b += U[k, j] * U[k, j]
                    g += U[k, i] * U[k, j]
                if a == 0.0 or b == 0.0 or abs(g) <= 1e-15 * math.sqrt(a * b):
                    continue
                rotated = True
                zeta = (b - a) / (2.0 * g)
                t = (1.0 if zeta >= 0.0 else -1.0) / (abs(zeta) + math.sqrt(1.0 + zeta * zeta))
                c = 1.0 / math.sqrt(1.0 + t * t)
                sn = c * t
                for k in range(n):
                    ui, uj = U[k, i], U[k, j]
                    U[k, i], U[k, j] = c * ui - sn * uj, sn * ui + c * uj
                    vi, vj = V[k, i], V[k, j]
                    V[k, i], V[k, j] = c * vi - sn * vj, sn * vi + c * vj
        if not rotated:
            break
    s2 = np.empty(n)   # squared singular values: the squared column norms of U = A V
    smax = 0.0
    for j in range(n):
        acc = 0.0
        for k in range(n):
            acc += U[k, j] * U[k, j]
        s2[j] = acc
        smax = max(smax, math.sqrt(acc))
    cut = n * 2.220446049250313e-16 * smax
    for r in range(n):
        for c in range(n):
            acc = 0.0
            for j in range(n):
                if s2[j] > 0.0 and math.sqrt(s2[j]) > cut:
                    acc += V[r, j] * U[c, j] / s2[j]   # v_j u_j^T / sigma_j with u_j = U[:, j] / sigma_j
            out[r, c] = acc


@njit(cache=True)
def jacobian_kernel(J_inv: np.ndarray, work: np.ndarray, J: np.ndarray) -> None:
    """HC's ``J = (J^-1)^-1`` (:func:`invert_kernel`); the pseudo-inverse if ``J^-1`` is singular."""
    if not invert_kernel(J_inv, work, J):
        pinv_kernel(J_inv, J)


@njit(cache=True)
def velocity_kernel(J_inv: np.ndarray, qdot: np.ndarray, work: np.ndarray, out: np.ndarray) -> None:
    """Platform velocity ``[v; omega]`` from leg rates: ``J^-1 out = qdot`` (:func:`solve_kernel`);
    the least-squares solution (:func:`pinv_kernel`) if ``J^-1`` is singular."""
    if solve_kernel(J_inv, qdot, work, out):
        return
    n = J_inv.shape[0]
    P = np.empty((n, n))
    pinv_kernel(J_inv, P)
    for r in range(n):
        acc = 0.0
        for k in range(n):
            acc += P[r, k] * qdot[k]
        out[r] = acc


@njit(cache=True)
def gravity_kernel(M: np.ndarray, N: np.ndarray, p: np.ndarray, R: np.ndarray, J_inv: np.ndarray,
                   gravity: np.ndarray, masses: np.ndarray, A: np.ndarray, work: np.ndarray, wrench: np.ndarray,
                   out: np.ndarray) -> None:
    """:meth:`StewartPlatform.gravity_into`'s arithmetic without allocation (``masses`` = platform, cylinder,
    cylinder CG distance, rod, rod CG distance; ``A``, ``work`` 6x6 and ``wrench`` 6 are scratch).
    ``J_inv`` must be the one at ``(p, R)``."""
    gx, gy, gz = gravity[0], gravity[1], gravity[2]
    if gx == 0.0 and gy == 0.0 and gz == 0.0:
        for i in range(6):
            out[i] = 0.0
        return
    m_p, m_cyl, d_cyl, m_rod, d_rod = masses[0], masses[1], masses[2], masses[3], masses[4]
    f0, f1, f2 = m_p * gx, m_p * gy, m_p * gz
    t0 = t1 = t2 = 0.0
    for i in range(6):
        rx, ry, rz, lx, ly, lz = _leg(M, N, p, R, i)
        q = math.sqrt(lx * lx + ly * ly + lz * lz)
        wx, wy, wz = J_inv[i, 0], J_inv[i, 1], J_inv[i, 2]
        gw = wx * gx + wy * gy + wz * gz
        c = (m_cyl * d_cyl + m_rod * (q - d_rod)) / q
        hx = m_rod * gw * wx + c * (gx - gw * wx)
        hy = m_rod * gw * wy + c * (gy - gw * wy)
        hz = m_rod * gw * wz + c * (gz - gw * wz)
        f0 += hx
        f1 += hy
        f2 += hz
        t0 += ry * hz - rz * hy
        t1 += rz * hx - rx * hz
        t2 += rx * hy - ry * hx
    wrench[0], wrench[1], wrench[2], wrench[3], wrench[4], wrench[5] = -f0, -f1, -f2, -t0, -t1, -t2
    for r in range(6):
        for c in range(6):
            A[r, c] = J_inv[c, r]
    if solve_kernel(A, wrench, work, out):
        return
    P = np.empty((6, 6))
    pinv_kernel(A, P)
    for r in range(6):
        acc = 0.0
        for k in range(6):
            acc += P[r, k] * wrench[k]
        out[r] = acc


def _ring(radius: float, angles) -> np.ndarray:
    return np.array([[radius * math.cos(a), radius * math.sin(a), 0.0] for a in angles])


# ---------------------------------------------------------------------------- platform
@dataclass(frozen=True)
class LegMasses:
    """Masses (kg) and centre-of-mass distances (m) of one leg; the MJCF uses the same numbers.

    ``cylinder``: the lower part, on the universal joint at ``M_i``, CG ``cylinder_com`` from ``M_i``.
    ``rod``: the piston, sliding in the cylinder, CG ``rod_com`` below its tip at ``N_i``.
    """

    cylinder: float = 0.3
    cylinder_com: float = 0.3
    rod: float = 0.15
    rod_com: float = 0.3


class StewartPlatform:
    """The paper's platform: geometry, leg lengths (Eq. 13), ``J^-1`` (Eq. 18), statics.

    ``platform_mass`` (kg, CG at H) and ``legs`` are used only by :meth:`gravity_into`.
    """

    n_legs = 6

    def __init__(self, platform_mass: float = 2.0, legs: LegMasses | None = None):
        self.base_points = _ring(BASE_RADIUS, BASE_ANGLES)                 # m_i, world frame
        self.platform_points = _ring(PLATFORM_RADIUS, PLATFORM_ANGLES)    # n_i, platform frame
        self.home_position = np.array(HOME_POSITION)
        self.home_rotation = np.eye(3)
        self.platform_mass = float(platform_mass)
        self.legs = legs or LegMasses()
        self._L = np.zeros((6, 3))   # leg vectors of leg_lengths
        self._q = np.zeros(6)        # leg lengths of sense() without a q argument
        self.home_lengths = self.leg_lengths(self.home_position, self.home_rotation).copy()
        lg = self.legs
        #: ``[platform, cylinder, cylinder_com, rod, rod_com]``: the masses :func:`gravity_kernel` takes.
        self.masses = np.array([self.platform_mass, lg.cylinder, lg.cylinder_com, lg.rod, lg.rod_com])
        self._gA, self._gwork, self._gwrench = np.zeros((6, 6)), np.zeros((6, 6)), np.zeros(6)

    # ------------------------------------------------------------------ kinematics
    def leg_vectors(self, p: np.ndarray, R: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """``L_i = p + R n_i - m_i`` (Eq. 11), one row per leg."""
        out = np.empty((6, 3)) if out is None else out
        np.matmul(self.platform_points, R.T, out=out)
        out += p
        out -= self.base_points
        return out

    def leg_lengths(self, p: np.ndarray, R: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Eq. 13: ``q_i = |L_i|``."""
        out = np.empty(6) if out is None else out
        L = self.leg_vectors(p, R, self._L)
        np.einsum("ij,ij->i", L, L, out=out)
        np.sqrt(out, out=out)
        return out

    def sense(self, p: np.ndarray, R: np.ndarray, J_inv: np.ndarray, q: np.ndarray | None = None) -> np.ndarray:
        """Leg lengths (returned; written into ``q`` if given) and ``J^-1`` (into ``J_inv``) at one pose.

        Eq. 18 reordered to ``[v; omega]``: row ``i`` is ``[w_i^T, (r_i x w_i)^T]`` with
        ``r_i = R n_i`` (Eq. 16). The compiled :func:`sense_kernel`: no allocation. All arrays must
        be C-contiguous float64 (``p`` 3, ``R`` 3x3, ``J_inv`` 6x6, ``q`` 6).
        """
        q = self._q if q is None else q
        sense_kernel(self.base_points, self.platform_points, p, R, J_inv, q)
        return q

    def inverse_jacobian(self, p: np.ndarray, R: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """``J^-1`` with ``qdot = J^-1 [v; omega]`` (Eq. 18, blocks swapped to our order)."""
        out = np.empty((6, 6)) if out is None else out
        self.sense(np.ascontiguousarray(p, dtype=float), np.ascontiguousarray(R, dtype=float), out, np.empty(6))
        return out

    # --------------------------------------------------------------------- statics
    def gravity_into(self, p: np.ndarray, R: np.ndarray, gravity: np.ndarray, J_inv: np.ndarray,
                     out: np.ndarray) -> np.ndarray:
        """Leg forces ``tau_g`` that hold platform and legs at rest under ``gravity`` (m/s^2, world), through
        the compiled :func:`gravity_kernel` (no allocation; the env's hot path). ``J_inv`` must be the one
        at ``(p, R)``; all arrays C-contiguous float64.

        Leg ``i`` (cylinder + rod) turns freely about ``M_i`` except about its own axis. Moments
        about ``M_i`` then fix the transverse part of the force the leg exerts on the platform,
        ``(c_i / q_i) g_perp`` with ``c_i = m_cyl d_cyl + m_rod (q_i - d_rod)``, and the rod's axial
        balance gives its axial part ``tau_i + m_rod g.w_i``. The platform (CG at H) is at rest when
        ``J^-T tau = -[m_p g; 0] - sum_i [h_i; r_i x h_i]`` with
        ``h_i = m_rod (g.w_i) w_i + (c_i / q_i)(g - (g.w_i) w_i)``: one 6x6 solve with ``J^-T``.
        Every controller adds this same ``tau_g`` (the ``g`` of the laws).
        """
        gravity_kernel(self.base_points, self.platform_points, p, R, J_inv, gravity, self.masses, self._gA,
                       self._gwork, self._gwrench, out)
        return out

    def leg_forces_for_wrench(self, J_inv: np.ndarray, wrench: np.ndarray) -> np.ndarray:
        """Leg forces whose platform wrench ``J^-T tau`` equals ``wrench`` (a solve with ``J^-T``)."""
        return np.linalg.solve(J_inv.T, wrench)


# ------------------------------------------------------------------ forward kinematics
@dataclass
class FKResult:
    """Outcome of one forward-kinematics solve."""

    iterations: int
    residual: float      # max_i |q_i(p, R) - q_i measured| at the returned pose (m)
    converged: bool


class ForwardKinematics:
    """Numerical forward kinematics: the pose whose Eq. 13 leg lengths equal the measured ones.

    Newton's method, warm-started from the previous solution (``p``, ``R``, kept in this object):
    each iteration evaluates the leg lengths and ``J^-1`` at the current pose and solves
    ``J^-1 [dp; dtheta] = q_meas - q``, then ``p += dp``, ``R = exp(dtheta) R``. It stops when the
    largest leg-length residual is at most ``tol`` (m) or after ``max_iter`` iterations. ``J_inv``
    holds the inverse Jacobian at the returned pose, so a caller gets it for free.
    """

    def __init__(self, platform: StewartPlatform, tol: float = 1e-12, max_iter: int = 20):
        if not (tol > 0 and math.isfinite(tol)):
            raise ValueError(f"fk_tolerance={tol!r} must be a finite number > 0 (m)")
        if not (is_integer(max_iter) and max_iter >= 1):
            raise ValueError(f"fk_max_iterations={max_iter!r} must be an integer >= 1 (int or NumPy integer, not a "
                             "bool or a float)")
        self.platform = platform
        self.tol = float(tol)
        self.max_iter = int(max_iter)
        self.p = np.zeros(3)
        self.R = np.eye(3)
        self.J_inv = np.zeros((6, 6))
        self._q = np.zeros(6)
        self._res = np.zeros(6)
        self._step = np.zeros(6)
        self._work = np.zeros((6, 6))
        self._tmp = np.zeros((3, 3))
        self.reset()

    def reset(self, p: np.ndarray | None = None, R: np.ndarray | None = None) -> None:
        """Set the warm start (default: the home pose)."""
        self.p[:] = self.platform.home_position if p is None else p
        self.R[:] = self.platform.home_rotation if R is None else R

    def solve(self, q_meas: np.ndarray) -> FKResult:
        """Pose for the measured leg lengths ``q_meas`` (6, float64), into ``p``, ``R``, ``J_inv``."""
        it, res = fk_kernel(self.platform.base_points, self.platform.platform_points, q_meas, self.p, self.R,
                            self.J_inv, self._q, self._res, self._step, self._work, self._tmp,
                            self.tol, self.max_iter)
        return FKResult(iterations=int(it), residual=float(res), converged=bool(res <= self.tol))

    def velocity(self, qdot: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Platform velocity ``[v; omega]`` from leg rates at the last solution: ``J^-1 out = qdot``
        (a 6x6 solve: the one non-``J^-1`` operation a velocity measurement in task space needs;
        :func:`velocity_kernel`; least squares if ``J^-1`` is singular)."""
        velocity_kernel(self.J_inv, qdot, self._work, out)
        return out
