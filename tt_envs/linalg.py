"""Small dense linear algebra as numba kernels (no LAPACK: numba's needs SciPy, which we do not ship).

Gaussian elimination with partial pivoting, O(n^3): the cost the paper attributes to hybrid control's
``J^-1``. One implementation serves the laws' solve (``control/kernels.py``) and the Stewart
platform's FK step and HC inversion (``robots/stewart/kinematics.py``).
"""

from __future__ import annotations

import numpy as np

from tt_envs.jit import njit


@njit(cache=True)
def gauss_solve(A: np.ndarray, rhs: np.ndarray, tol: float) -> bool:
    """Solve ``A X = rhs`` in place (``rhs`` becomes ``X``; ``A`` is destroyed) by Gaussian
    elimination with partial pivoting: O(n^3), the cost the paper attributes to HC. Returns False
    if a pivot falls below ``tol`` (singular to working precision)."""
    n = A.shape[0]
    m = rhs.shape[1]
    for c in range(n):
        p = c
        best = abs(A[c, c])
        for r in range(c + 1, n):
            if abs(A[r, c]) > best:
                best = abs(A[r, c])
                p = r
        if best <= tol:
            return False
        if p != c:
            for k in range(n):
                A[c, k], A[p, k] = A[p, k], A[c, k]
            for k in range(m):
                rhs[c, k], rhs[p, k] = rhs[p, k], rhs[c, k]
        inv = 1.0 / A[c, c]
        for r in range(c + 1, n):
            f = A[r, c] * inv
            if f != 0.0:
                for k in range(c, n):
                    A[r, k] -= f * A[c, k]
                for k in range(m):
                    rhs[r, k] -= f * rhs[c, k]
    for c in range(n - 1, -1, -1):
        for k in range(m):
            acc = rhs[c, k]
            for j in range(c + 1, n):
                acc -= A[c, j] * rhs[j, k]
            rhs[c, k] = acc / A[c, c]
    return True



@njit(cache=True)
def solve_into(A: np.ndarray, b: np.ndarray, work: np.ndarray, out: np.ndarray, rel_tol: float) -> bool:
    """``out = A^-1 b`` (``work``: n x n scratch; ``A``, ``b`` untouched). False if a pivot falls
    below ``rel_tol`` times the largest ``|A_ij|`` (singular to working precision)."""
    n = A.shape[0]
    scale = 0.0
    for r in range(n):
        out[r] = b[r]
        for c in range(n):
            work[r, c] = A[r, c]
            scale = max(scale, abs(A[r, c]))
    return gauss_solve(work, out.reshape((n, 1)), rel_tol * scale)


@njit(cache=True)
def invert_into(A: np.ndarray, work: np.ndarray, out: np.ndarray, rel_tol: float) -> bool:
    """``out = A^-1`` (``work``: n x n scratch; ``A`` untouched); False if singular (see ``solve_into``)."""
    n = A.shape[0]
    scale = 0.0
    for r in range(n):
        for c in range(n):
            work[r, c] = A[r, c]
            out[r, c] = 1.0 if r == c else 0.0
            scale = max(scale, abs(A[r, c]))
    return gauss_solve(work, out, rel_tol * scale)


@njit(cache=True)
def matvec_into(A: np.ndarray, x: np.ndarray, out: np.ndarray) -> None:
    """``out = A x`` summed in index order. The Python and compiled loops both use it, so that their
    results agree bit for bit (BLAS's ``np.matmul`` sums in another order and differs in the last bit,
    which chaotic high-gain runs then amplify)."""
    for i in range(A.shape[0]):
        acc = 0.0
        for j in range(A.shape[1]):
            acc += A[i, j] * x[j]
        out[i] = acc
