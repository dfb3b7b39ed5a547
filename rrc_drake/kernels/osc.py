"""Isaac Lab's hybrid operational-space law (``OperationalSpaceController.compute``) as a compiled kernel.

Source: isaac-sim/IsaacLab, ``source/isaaclab/isaaclab/controllers/operational_space.py`` at commit
2860b3833a25fe4f144d167860d947cb85bec158 (the torch implementation; later commits hand the same law to
Newton), with the defaults of ``operational_space_cfg.py`` (commit 2620547034b1). The model terms (M, g) are
given; everything after them is here. Conventions are Isaac's: the Jacobian J (6×n) has the rows [v; ω]
(Drake's spatial-velocity Jacobian is [ω; v]: the caller reorders), the pose error e = [p_d − p;
axis-angle(q_d q⁻¹)], the wrench [f; τ] is the one the end effector applies to the environment, and g is the
torque that holds the arm against gravity (= −Drake's ``CalcGravityGeneralizedForces``).

    a     = K_p e − K_d J θ̇                                      (zero target velocity, as written)
    Λ     = (J M⁻¹ Jᵀ)⁻¹ (full), blockdiag((J_v M⁻¹ J_vᵀ)⁻¹, (J_ω M⁻¹ J_ωᵀ)⁻¹) (partial), or I (none)
    τ     = Jᵀ S_m Λ a + Jᵀ S_f (W_d + K_f (W_d − [f; W_d,τ])) + g + Nᵀ M (k_n (q_n − q) − d_n θ̇)
    Nᵀ    = I − Jᵀ (Λ J M⁻¹) (full), I − Jᵀ (J Jᵀ)⁻¹ J otherwise (the Moore-Penrose
            pseudoinverse of a full-rank J: torch.pinverse(J)ᵀ = (J Jᵀ)⁻¹ J)
"""

import numpy as np
from numba import njit

from rrc_drake.kernels.linalg import cholesky_solve, lu_solve, matmul, matmul_bt, matTvec, matvec

#: Inertial decoupling modes (the ``decoupling`` argument).
DECOUPLING = {"none": 0, "partial": 1, "full": 2}


@njit(cache=True)
def _inverse(A, out):  # pragma: no cover (compiled)
    """out = A⁻¹ (Gaussian elimination); False if A is singular."""
    return lu_solve(A, np.eye(A.shape[0]), out)


@njit(cache=True)
def task_inertia(J, Minv, decoupling, Lam):  # pragma: no cover
    """Λ (6×6) of the decoupling mode (module docstring); False if a block is singular."""
    Lam[:, :] = 0.0
    if decoupling == 0:
        for i in range(6):
            Lam[i, i] = 1.0
        return True
    JMi = np.empty((6, J.shape[1]))
    matmul(J, Minv, JMi)
    Linv = np.empty((6, 6))
    matmul_bt(JMi, J, Linv)
    if decoupling == 2:
        return _inverse(Linv, Lam)
    for b in range(2):  # partial: the translational and rotational blocks, their coupling ignored
        block = np.ascontiguousarray(Linv[3 * b : 3 * b + 3, 3 * b : 3 * b + 3])
        inv = np.empty((3, 3))
        if not _inverse(block, inv):
            return False
        Lam[3 * b : 3 * b + 3, 3 * b : 3 * b + 3] = inv
    return True


@njit(cache=True)
def osc_torque(
    J, M, g, q, v, e, Kp, Kd, S_m, S_f, K_f, W_d, f, q_n, k_n, d_n, decoupling, nullspace, gravity, T, W
):  # pragma: no cover
    """τ of the hybrid OSC (module docstring) into T (n); the commanded wrench Jᵀ-side, S_m Λ a + S_f(…),
    into W (6). Returns 0, or 1 if M is not positive definite, 2 if Λ⁻¹ (or J Jᵀ) is singular.

    Args: J (6×n, rows [v; ω]), M (n×n), g (n), q, v (n), e (6), Kp, Kd, S_m, S_f, K_f (6×6, world frame),
    W_d (6) the desired wrench, f (3) the measured contact force, q_n (n), k_n, d_n the null-space gains,
    decoupling (:data:`DECOUPLING`), nullspace and gravity (bool).
    """
    n = J.shape[1]
    Minv = np.empty((n, n))
    if not cholesky_solve(M, np.eye(n), Minv):
        return 1
    Lam = np.empty((6, 6))
    if not task_inertia(J, Minv, decoupling, Lam):
        return 2
    xdot = np.empty(6)
    matvec(J, v, xdot)
    a = np.empty(6)
    Kpe, Kdx = np.empty(6), np.empty(6)
    matvec(Kp, e, Kpe)
    matvec(Kd, xdot, Kdx)
    for i in range(6):
        a[i] = Kpe[i] - Kdx[i]
    La, Wm = np.empty(6), np.empty(6)
    matvec(Lam, a, La)
    matvec(S_m, La, Wm)
    contact = np.empty(6)  # only the force is measured: the moments stay open loop
    for i in range(3):
        contact[i] = f[i]
        contact[3 + i] = W_d[3 + i]
    err, Kfe, Wf = np.empty(6), np.empty(6), np.empty(6)
    for i in range(6):
        err[i] = W_d[i] - contact[i]
    matvec(K_f, err, Kfe)
    for i in range(6):
        Kfe[i] += W_d[i]
    matvec(S_f, Kfe, Wf)
    for i in range(6):
        W[i] = Wm[i] + Wf[i]
    matTvec(J, W, T)
    if gravity:
        for i in range(n):
            T[i] += g[i]
    if nullspace:
        JpinvT = np.empty((6, n))  # (J⁺)ᵀ
        if decoupling == 2:
            JMi = np.empty((6, n))
            matmul(J, Minv, JMi)
            matmul(Lam, JMi, JpinvT)
        else:
            JJt = np.empty((6, 6))
            matmul_bt(J, J, JJt)
            if not lu_solve(JJt, J.copy(), JpinvT):
                return 2
        acc = np.empty(n)
        for i in range(n):
            acc[i] = k_n * (q_n[i] - q[i]) - d_n * v[i]
        Macc = np.empty(n)
        matvec(M, acc, Macc)
        proj = np.empty(6)  # Nᵀ x = x − Jᵀ (J⁺ᵀ x)
        matvec(JpinvT, Macc, proj)
        back = np.empty(n)
        matTvec(J, proj, back)
        for i in range(n):
            T[i] += Macc[i] - back[i]
    return 0
