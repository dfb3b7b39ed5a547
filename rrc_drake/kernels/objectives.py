"""The kinematic constraint's heavy parts as compiled kernels: manipulability (28) with its exact gradient
and Hessian, and the null-space bases of (23)–(24) with (∂A/∂θ)·v (see :mod:`rrc_drake.objectives`).

Notation of :mod:`rrc_drake.objectives.tensors` and :mod:`~rrc_drake.objectives.measures`: a (n×3) world
joint axes, J_W (3×n) the translational tip Jacobian, R (m×3) the task rows, J = R J_W, dJ[i, j, k] =
∂J[i, j]/∂θ_k, L the measure's column transform (I, or S⁻¹ for the planar absolute-angle measure), J̃ = J L,
Q = J̃J̃ᵀ, P = J̃ᵀQ⁻¹, K_k = ∂J̃/∂θ_k P, u_k = tr K_k::

    w = √det Q,   ∂w/∂θ_k = w u_k,
    ∂²w/∂θ_k∂θ_q = w [u_k u_q − tr(K_k K_q) − tr(K_qᵀ Q⁻¹K_k Q) + tr(Q⁻¹ ∂J̃_k ∂J̃_qᵀ)
                      + Σ_l V_l·∂²J_W,l/∂θ_k∂θ_q]

with V = (L P) R (n×3); the last sum is :func:`contract_second_derivatives`, O(n²).
"""

import numpy as np
from numba import njit

from rrc_drake.kernels.linalg import (
    cholesky,
    cholesky_solve,
    lu_solve,
    matmul,
    matmul_at,
    matmul_bt,
    matTvec,
    matvec,
)


@njit(cache=True)
def _cross(a, b, out):  # pragma: no cover (compiled)
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@njit(cache=True)
def first_derivatives(a, J_W, R, dJ):  # pragma: no cover
    """dJ[i, j, k] = R_i · (a_min(j,k) × J_W,max(j,k)) (m×n×n)."""
    n = a.shape[0]
    m = R.shape[0]
    c = np.empty(3)
    for j in range(n):
        for k in range(j, n):
            _cross(a[j], J_W[:, k], c)  # j ≤ k: a_j × J_k
            for i in range(m):
                v = R[i, 0] * c[0] + R[i, 1] * c[1] + R[i, 2] * c[2]
                dJ[i, j, k] = v
                dJ[i, k, j] = v


@njit(cache=True)
def contract_second_derivatives(a, J_W, V, out):  # pragma: no cover
    """out[k, q] = Σ_l V_l · ∂²J_W,l/∂θ_k∂θ_q (n×n) in O(n²) (see rrc_drake.objectives.tensors):
    with i = min(k, q), j = max(k, q) and C_ij = a_i × J_j, the sum over l splits into l ≤ i:
    C_ij·Σ_{l≤i} V_l × a_l; i < l ≤ j: a_i·Σ_{i<l≤j} C_lj × V_l;
    l > j: (a_j·V_l)(a_i·J_l) − (a_i·a_j)(V_l·J_l).
    """
    n = a.shape[0]
    C = np.empty((n, n, 3))  # C[i, j] = a_i × J_j
    for i in range(n):
        for j in range(n):
            _cross(a[i], J_W[:, j], C[i, j])
    W = np.zeros((n, 3))  # W[i] = Σ_{l≤i} V_l × a_l
    t = np.empty(3)
    acc = np.zeros(3)
    for l in range(n):
        _cross(V[l], a[l], t)
        acc += t
        W[l] = acc
    Cum = np.zeros((n, n, 3))  # Cum[l', j] = Σ_{l≤l'} C_lj × V_l
    for j in range(n):
        acc[:] = 0.0
        for l in range(n):
            _cross(C[l, j], V[l], t)
            acc += t
            Cum[l, j] = acc
    S = np.zeros((n, 3, 3))  # S[j] = Σ_{l>j} V_l J_lᵀ
    s = np.zeros(n)  # s[j] = Σ_{l>j} V_l · J_l
    for j in range(n - 2, -1, -1):
        l = j + 1
        for r in range(3):
            for c in range(3):
                S[j, r, c] = S[l, r, c] + V[l, r] * J_W[c, l]
        s[j] = s[l] + V[l, 0] * J_W[0, l] + V[l, 1] * J_W[1, l] + V[l, 2] * J_W[2, l]
    for i in range(n):
        for j in range(i, n):
            u = W[i, 0] * C[i, j, 0] + W[i, 1] * C[i, j, 1] + W[i, 2] * C[i, j, 2]
            for c in range(3):
                u += a[i, c] * (Cum[j, j, c] - Cum[i, j, c])
            aSa = 0.0
            for r in range(3):
                for c in range(3):
                    aSa += a[j, r] * S[j, r, c] * a[i, c]
            u += aSa - (a[i, 0] * a[j, 0] + a[i, 1] * a[j, 1] + a[i, 2] * a[j, 2]) * s[j]
            out[i, j] = u
            out[j, i] = u


@njit(cache=True)
def manipulability_terms(J, dJ, a, J_W, R, L, order, grad, hess):  # pragma: no cover
    """w (returned) and, for order ≥ 1 / 2, ∂w/∂θ into ``grad`` and ∂²w/∂θ² into ``hess``. Returns −1.0 if
    J̃J̃ᵀ is singular."""
    m, n = J.shape
    Jt = np.empty((m, n))  # J̃ = J L
    matmul(J, L, Jt)
    Q = np.empty((m, m))
    matmul_bt(Jt, Jt, Q)
    Qi = np.empty((m, m))
    Lq = np.empty((m, m))
    if not cholesky(Q, Lq):  # Q = J̃J̃ᵀ is SPD unless J̃ lost rank
        return -1.0
    w = 1.0
    for x in range(m):
        w *= Lq[x, x]  # √det Q = Π L_xx
    if not cholesky_solve(Q, np.eye(m), Qi):
        return -1.0
    if order == 0:
        return w
    P = np.empty((n, m))  # J̃ᵀ Q⁻¹
    matmul_at(Jt, Qi, P)
    D = np.empty((n, m, n))  # D[k] = ∂J̃/∂θ_k = dJ[:, :, k] L
    for k in range(n):
        matmul(dJ[:, :, k], L, D[k])
    K = np.empty((n, m, m))  # K[k] = D[k] P
    u = np.empty(n)
    for k in range(n):
        matmul(D[k], P, K[k])
        tr = 0.0
        for x in range(m):
            tr += K[k, x, x]
        u[k] = tr
        grad[k] = w * tr
    if order < 2:
        return w
    Mq = np.empty((n, m, m))  # Q⁻¹ K_k Q
    QiD = np.empty((n, m, n))  # Q⁻¹ D_k
    tmp = np.empty((m, m))
    for k in range(n):
        matmul(Qi, K[k], tmp)
        matmul(tmp, Q, Mq[k])
        matmul(Qi, D[k], QiD[k])
    LP = np.empty((n, m))
    matmul(L, P, LP)
    V = np.empty((n, 3))  # (L P) R
    matmul(LP, R, V)
    T2 = np.empty((n, n))
    contract_second_derivatives(a, J_W, V, T2)
    inner = np.empty((n, n))  # the bracket of the module docstring's ∂²w/∂θ_k∂θ_q, for every (k, q)
    for k in range(n):
        for q in range(n):
            t_kk = 0.0
            t_m = 0.0
            for x in range(m):
                for y in range(m):
                    t_kk += K[k, x, y] * K[q, y, x]
                    t_m += K[q, x, y] * Mq[k, x, y]
            t_d = 0.0
            for x in range(m):
                for j in range(n):
                    t_d += QiD[k, x, j] * D[q, x, j]
            inner[k, q] = u[k] * u[q] - t_kk - t_m + t_d + T2[k, q]
    for k in range(n):  # ½(H + Hᵀ): the bracket is symmetric only up to rounding
        for q in range(n):
            hess[k, q] = 0.5 * (w * inner[k, q] + w * inner[q, k])
    return w


@njit(cache=True)
def partitioned_times(J, dJ, v, J1inv, A, dAv):  # pragma: no cover
    """(24) A = [−Xᵀ | I_r], X = J₁⁻¹J₂, and (∂A/∂θ)·v = Xᵀ Λ[:m] − Λ[m:] with λ = J₁⁻ᵀ v₁,
    Λ[j, k] = Σ_i λ_i ∂J[i, j]/∂θ_k; J1inv = J₁⁻¹ (m×m) is given (its conditioning is checked by the
    caller)."""
    m, n = J.shape
    r = n - m
    X = np.empty((m, r))  # J₁⁻¹ J₂
    matmul(J1inv, J[:, m:], X)
    for b in range(r):
        for i in range(m):
            A[b, i] = -X[i, b]
        for c in range(r):
            A[b, m + c] = 1.0 if b == c else 0.0
    lam = np.empty(m)
    for i in range(m):
        acc = 0.0
        for c in range(m):
            acc += J1inv[c, i] * v[c]
        lam[i] = acc
    Lam = np.zeros((n, n))
    for i in range(m):
        for j in range(n):
            for k in range(n):
                Lam[j, k] += lam[i] * dJ[i, j, k]
    for b in range(r):
        for k in range(n):
            acc = -Lam[m + b, k]
            for i in range(m):
                acc += X[i, b] * Lam[i, k]
            dAv[b, k] = acc


@njit(cache=True)
def projected_times(J, dJ, B, v, A, dAv):  # pragma: no cover
    """A = B(I − J⁺J), J⁺ = Jᵀ(JJᵀ)⁻¹, and (∂A/∂θ)·v = −(A U + B J⁺ V) with s = J⁺ᵀv, N v = v − J⁺Jv,
    U[j, k] = Σ_i s_i ∂J[i, j]/∂θ_k, V[i, k] = Σ_j ∂J[i, j]/∂θ_k (Nv)_j. Returns False if JJᵀ is singular."""
    m, n = J.shape
    r = B.shape[0]
    JJt = np.empty((m, m))
    matmul_bt(J, J, JJt)
    inv = np.empty((m, m))
    if not lu_solve(JJt, np.eye(m), inv):
        return False
    Jp = np.empty((n, m))  # J⁺ = Jᵀ (JJᵀ)⁻¹
    matmul_at(J, inv, Jp)
    BJp = np.empty((r, m))
    matmul(B, Jp, BJp)
    for b in range(r):
        for j in range(n):
            acc = B[b, j]
            for y in range(m):
                acc -= BJp[b, y] * J[y, j]
            A[b, j] = acc
    s = np.empty(m)  # J⁺ᵀ v
    matTvec(Jp, v, s)
    Jv = np.empty(m)
    matvec(J, v, Jv)
    Nv = np.empty(n)  # (I − J⁺J) v
    matvec(Jp, Jv, Nv)
    for j in range(n):
        Nv[j] = v[j] - Nv[j]
    U = np.zeros((n, n))
    Vm = np.zeros((m, n))
    for i in range(m):
        for j in range(n):
            for k in range(n):
                d = dJ[i, j, k]
                U[j, k] += s[i] * d
                Vm[i, k] += d * Nv[j]
    for b in range(r):
        for k in range(n):
            acc = 0.0
            for j in range(n):
                acc += A[b, j] * U[j, k]
            for y in range(m):
                acc += BJp[b, y] * Vm[y, k]
            dAv[b, k] = -acc
    return True
