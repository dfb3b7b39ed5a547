"""franka_ros's Cartesian impedance law (``CartesianImpedanceExampleController::update``) with a force
set-point, as a compiled kernel.

Source: frankaemika/franka_ros, ``franka_example_controllers/src/cartesian_impedance_example_controller.cpp``
and ``include/franka_example_controllers/pseudo_inversion.h`` at commit
c11f000c2737acc22ed8dfeff40555b2644a4294 (release 0.10.2, noetic); the force loop after
``force_example_controller.cpp`` (a feed-forward Jᵀ F_d with a PI on the force
error, here on the measured contact force, with libfranka's example gains k_p = 1, k_i = 2).
Conventions are franka's: the Jacobian J (6×n) has the rows [v; ω] (libfranka's zero Jacobian; Drake's is
[ω; v]), the error e = [p − p_d; −R vec(q⁻¹ q_d)] is "current minus desired" (:mod:`.rotation`).

    τ_d = Jᵀ(−K e − D J θ̇) + Jᵀ S_f (W_d + k_p e_f + k_i ∫e_f)            e_f = W_d − [f; W_d,τ]
          + (I − Jᵀ pinv_λ(Jᵀ)) (k_n (q_n − q) − 2√k_n θ̇) + C(q, θ̇)θ̇
    τ_d ← τ_prev + clip(τ_d − τ_prev, ±Δτ_max)           (saturateTorqueRate: Δτ_max = 1 N·m per 1 ms cycle)
    T   = τ_d + g(q)                                        (the Panda's firmware adds gravity)

pinv_λ is the damped SVD pseudoinverse of ``pseudo_inversion.h`` (λ = 0.2): for A = Jᵀ = U Σ Vᵀ,
V diag(σ/(σ² + λ²)) Uᵀ, which is exactly (J Jᵀ + λ² I)⁻¹ J (the form computed here; the test compares it
with the SVD as written).
"""

import math

import numpy as np
from numba import njit

from rrc_drake.kernels.linalg import lu_solve, matmul_bt, matTvec, matvec


@njit(cache=True)
def damped_pinv_transpose(J, lam, out):  # pragma: no cover (compiled)
    """out (6×n) = pinv_λ(Jᵀ) = (J Jᵀ + λ² I)⁻¹ J; False if singular (λ = 0, J rank-deficient)."""
    A = np.empty((6, 6))
    matmul_bt(J, J, A)
    for i in range(6):
        A[i, i] += lam * lam
    return lu_solve(A, J.copy(), out)


@njit(cache=True)
def impedance_torque(
    J, Cv, g, q, v, e, K, D, S_f, W_d, f, integral, k_pf, k_if, h, q_n, k_n, lam,
    coriolis, rate_limit, dtau_max, tau_prev, gravity, tau_d, T, W,
):  # fmt: skip  # pragma: no cover
    """The law of the module docstring. Updates ``integral`` (6, ∫e_f dt) in place, writes τ_d (n, the
    rate-limited command without gravity: the next sample's τ_prev), T (n) and the task wrench W (6) [the
    −K e − D J θ̇ + S_f(…) that Jᵀ maps]. Returns 0, or 2 if pinv_λ cannot be formed."""
    n = J.shape[1]
    xdot, Ke, Dx = np.empty(6), np.empty(6), np.empty(6)
    matvec(J, v, xdot)
    matvec(K, e, Ke)
    matvec(D, xdot, Dx)
    ef = np.empty(6)
    for i in range(6):
        measured = f[i] if i < 3 else W_d[i]  # only the force is measured: the moments stay open loop
        ef[i] = W_d[i] - measured
    Sef = np.empty(6)
    matvec(S_f, ef, Sef)
    for i in range(6):
        integral[i] += h * Sef[i]  # franka's tau_error_ += period · error, used in the same cycle
    ff = np.empty(6)
    matvec(S_f, W_d, ff)
    for i in range(6):
        W[i] = -Ke[i] - Dx[i] + ff[i] + k_pf * Sef[i] + k_if * integral[i]
    matTvec(J, W, tau_d)
    P = np.empty((6, n))
    if not damped_pinv_transpose(J, lam, P):
        return 2
    acc = np.empty(n)
    d_n = 2.0 * math.sqrt(k_n)
    for i in range(n):
        acc[i] = k_n * (q_n[i] - q[i]) - d_n * v[i]
    proj = np.empty(6)
    matvec(P, acc, proj)
    back = np.empty(n)
    matTvec(J, proj, back)
    for i in range(n):
        tau_d[i] += acc[i] - back[i]
        if coriolis:
            tau_d[i] += Cv[i]
        if rate_limit:
            tau_d[i] = tau_prev[i] + min(max(tau_d[i] - tau_prev[i], -dtau_max), dtau_max)
        T[i] = tau_d[i] + (g[i] if gravity else 0.0)
    return 0
