"""The F→T maps as compiled kernels: paper eqs (8), (15), (16), (18), (27) (see rrc_drake.systems.maps).

With X = H⁻¹Jᵀ (n×m, a Cholesky solve) and Λ⁻¹ = J X (m×m)::

    (16) T = JᵀF
    (18) T = JᵀF + ρ (∂g/∂θ)ᵀ F_c
    (8)  T = X (XᵀX)⁻¹ Λ⁻¹ F                                  (minimum ‖T‖ with M T = F)
    (15) T = JᵀF + v − Jᵀ Λ Xᵀ v,  v = V_f + G                (exact minimum kinetic energy)
    (27) T = JᵀF + v − Jᵀ Λ Xᵀ v,  v = V_cc + V_f + G         (the weighted pseudoinverse, WP)

The model-based kernels return a status: 0 success, 1 H not positive definite, 2 J H⁻¹ Jᵀ singular, 3 J H⁻² Jᵀ
singular (the wrappers raise with the reason).
"""

import numpy as np
from numba import njit

from rrc_drake.kernels.linalg import cholesky_solve, lu_solve, matmul, matmul_at, matTvec, matvec


@njit(cache=True)
def jacobian_transpose(J, F, T):  # pragma: no cover (compiled)
    """(16) T = JᵀF."""
    matTvec(J, F, T)


@njit(cache=True)
def constrained(J, F, dg, F_c, rho, T):  # pragma: no cover
    """(18) T = JᵀF + ρ (∂g/∂θ)ᵀ F_c."""
    matTvec(J, F, T)
    for a in range(dg.shape[0]):
        w = rho * F_c[a]
        for i in range(dg.shape[1]):
            T[i] += w * dg[a, i]


@njit(cache=True)
def _X_and_Linv(J, H, X, Linv):  # pragma: no cover
    """X = H⁻¹Jᵀ (a Cholesky solve) and Λ⁻¹ = J X; False if H is not positive definite."""
    if not cholesky_solve(H, J.T.copy(), X):
        return False
    matmul(J, X, Linv)
    return True


@njit(cache=True)
def min_torque(J, H, F, T):  # pragma: no cover
    """(8) T = X (XᵀX)⁻¹ Λ⁻¹ F."""
    m, n = J.shape
    X, Linv = np.empty((n, m)), np.empty((m, m))
    if not _X_and_Linv(J, H, X, Linv):
        return 1
    XtX = np.empty((m, m))
    matmul_at(X, X, XtX)
    rhs = np.empty((m, 1))
    matvec(Linv, F, rhs[:, 0])
    z = np.empty((m, 1))
    if not lu_solve(XtX, rhs, z):
        return 3
    matvec(X, z[:, 0], T)
    return 0


@njit(cache=True)
def null_space_compensation(J, H, F, v, T):  # pragma: no cover
    """(15)/(27): T = JᵀF + v − Jᵀ Λ Xᵀ v for the given model torque v (V_f + G, or V_cc + V_f + G)."""
    m, n = J.shape
    X, Linv = np.empty((n, m)), np.empty((m, m))
    if not _X_and_Linv(J, H, X, Linv):
        return 1
    Xtv = np.empty((m, 1))
    matTvec(X, v, Xtv[:, 0])
    w = np.empty((m, 1))
    if not lu_solve(Linv, Xtv, w):
        return 2
    matTvec(J, F - w[:, 0], T)  # Jᵀ(F − Λ Xᵀ v)
    for i in range(n):
        T[i] += v[i]
    return 0


@njit(cache=True)
def saturate(T, limits, out):  # pragma: no cover
    """out = T clipped to ±limits (the actuators' effort limits)."""
    for i in range(T.shape[0]):
        out[i] = min(max(T[i], -limits[i]), limits[i])
