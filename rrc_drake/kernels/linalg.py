"""Small dense linear algebra for the kernels: products and solves written as loops.

numba's ``@`` and ``np.linalg`` need SciPy's BLAS/LAPACK bindings, which this project does not depend on;
the matrices here are tiny (m ≤ 6, n ≤ a few tens), where loops are as fast as BLAS calls.
"""

import math

import numpy as np
from numba import njit


@njit(cache=True)
def matmul(A, B, out):  # pragma: no cover (compiled)
    """out = A B."""
    for r in range(A.shape[0]):
        for c in range(B.shape[1]):
            acc = 0.0
            for k in range(A.shape[1]):
                acc += A[r, k] * B[k, c]
            out[r, c] = acc


@njit(cache=True)
def matmul_at(A, B, out):  # pragma: no cover
    """out = Aᵀ B."""
    for r in range(A.shape[1]):
        for c in range(B.shape[1]):
            acc = 0.0
            for k in range(A.shape[0]):
                acc += A[k, r] * B[k, c]
            out[r, c] = acc


@njit(cache=True)
def matmul_bt(A, B, out):  # pragma: no cover
    """out = A Bᵀ."""
    for r in range(A.shape[0]):
        for c in range(B.shape[0]):
            acc = 0.0
            for k in range(A.shape[1]):
                acc += A[r, k] * B[c, k]
            out[r, c] = acc


@njit(cache=True)
def put(dst, at, src):  # pragma: no cover (compiled)
    """dst[at : at + len(src)] = src, as a loop: a slice assignment's shape check compiles numba's string
    formatting (seconds of a cold compile) into every kernel that has one."""
    for i in range(src.shape[0]):
        dst[at + i] = src[i]


@njit(cache=True)
def matvec(A, x, out):  # pragma: no cover (compiled)
    """out = A x."""
    for r in range(A.shape[0]):
        acc = 0.0
        for c in range(A.shape[1]):
            acc += A[r, c] * x[c]
        out[r] = acc


@njit(cache=True)
def matTvec(A, x, out):  # pragma: no cover
    """out = Aᵀ x."""
    for c in range(A.shape[1]):
        out[c] = 0.0
    for r in range(A.shape[0]):
        xr = x[r]
        for c in range(A.shape[1]):
            out[c] += A[r, c] * xr


@njit(cache=True)
def cholesky(H, L):  # pragma: no cover
    """L (lower triangular) with H = L Lᵀ for a symmetric positive definite H; False if H is not SPD."""
    n = H.shape[0]
    L[:, :] = 0.0
    for j in range(n):
        s = H[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            return False
        L[j, j] = math.sqrt(s)
        for i in range(j + 1, n):
            s = H[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / L[j, j]
    return True


@njit(cache=True)
def cholesky_solve(H, B, X):  # pragma: no cover
    """X = H⁻¹ B for a symmetric positive definite H (n×n), B (n×k). Returns False if H is not SPD."""
    n = H.shape[0]
    L = np.empty((n, n))
    if not cholesky(H, L):
        return False
    for col in range(B.shape[1]):
        for i in range(n):  # L z = b
            s = B[i, col]
            for k in range(i):
                s -= L[i, k] * X[k, col]
            X[i, col] = s / L[i, i]
        for i in range(n - 1, -1, -1):  # Lᵀ x = z
            s = X[i, col]
            for k in range(i + 1, n):
                s -= L[k, i] * X[k, col]
            X[i, col] = s / L[i, i]
    return True


@njit(cache=True)
def lu_solve(A, B, X):  # pragma: no cover
    """X = A⁻¹ B (A m×m, B m×k) by Gaussian elimination with partial pivoting. Returns False if A is
    singular to working precision (a pivot below 1e-14 of A's largest entry)."""
    m = A.shape[0]
    M = A.copy()
    R = B.copy()
    scale = 0.0
    for i in range(m):
        for j in range(m):
            scale = max(scale, abs(M[i, j]))
    tiny = 1e-14 * scale
    for col in range(m):
        pivot = col
        for r in range(col + 1, m):
            if abs(M[r, col]) > abs(M[pivot, col]):
                pivot = r
        if not abs(M[pivot, col]) > tiny:
            return False
        if pivot != col:
            for c in range(m):
                M[col, c], M[pivot, c] = M[pivot, c], M[col, c]
            for c in range(R.shape[1]):
                R[col, c], R[pivot, c] = R[pivot, c], R[col, c]
        for r in range(col + 1, m):
            f = M[r, col] / M[col, col]
            if f != 0.0:
                for c in range(col, m):
                    M[r, c] -= f * M[col, c]
                for c in range(R.shape[1]):
                    R[r, c] -= f * R[col, c]
    for c in range(R.shape[1]):
        for i in range(m - 1, -1, -1):
            s = R[i, c]
            for k in range(i + 1, m):
                s -= M[i, k] * X[k, c]
            X[i, c] = s / M[i, i]
    return True
