r"""What the gains act on: each subspace's inertia at a pose, and the largest velocity gain the sample allows.

The advice of ``rrc-drake pose`` and of the stability check's messages (docs/any-arm.md, step 7;
docs/stability.md). It uses the arm's dynamics (H, the joint damping D), which the model-free controller
never does: it is advice for choosing gains, not part of the loop.

**The inertia of a row group.** Every map of the paper gives the task rows the same motion for a force F,
ÿ = J H⁻¹ Jᵀ F + … (M T = F: (16), (18), and the model-based (8), (15), (27)), so a law whose output drives
the rows J_s of one group (position x, orientation o or force z rows of the task frame C) acts on the
inertia Λ_s = (J_s H⁻¹ J_sᵀ)⁻¹ (kg, or kg·m² for the orientation rows; the other groups free). The joint
damping seen along those rows, for the dynamically consistent motion θ̇ = H⁻¹ J_sᵀ Λ_s ẏ_s, is
B_s = Λ_s J_s H⁻¹ D H⁻¹ J_sᵀ Λ_s.

**The self-motion's inertia** (the null-space loop, law (19) through (18)): with N an orthonormal basis of
the null space of J (n×r), the self-motion θ̇ = N q̇ (task rows still) has inertia Nᵀ H N [kg·m²] and
damping Nᵀ D N; the constraint law sees it through ψ̇ = (∂g/∂θ) N q̇ = Q q̇ and acts on it with
ρ (∂g/∂θ)ᵀ F_c, so in ψ's units Λ_c = Q⁻ᵀ (Nᵀ H N) Q⁻¹ / ρ and B_c = Q⁻ᵀ (Nᵀ D N) Q⁻¹ / ρ. The null-space
basis enters through Q: (24)'s A of norm 7.7 on the Panda's pose makes Λ_c 60 times smaller than an
orthonormal basis does (docs/any-arm.md, the `auto` null space).

**The bound** (:func:`largest_velocity_gain`). One row of a sampled velocity feedback on a damped mass:
m v̇ = −b v + u, u = −K v_k held over each period h (zero-order hold, as the controllers run). Exactly
sampled, v_{k+1} = a v_k + (1 − a) u_k / b with a = exp(−b h / m), so v_{k+1} = (a − (1 − a) K / b) v_k,
which is stable (for K > 0) iff a − (1 − a) K / b > −1:

    K < K_max = b (1 + a) / (1 − a) = b · coth(b h / 2m)      → 2m/h for b h ≪ m,  → b for b h ≫ m.

For b = 0 this is the discrete PD on a mass: with x_{k+1} = x_k + h v_k + h² u_k / 2m, the closed loop's
characteristic polynomial passes Jury's test iff K_p h / 2 < K_v < 2m/h, whatever the stiffness K_p. A
subspace's bound is the smallest over its eigendirections (m_i an eigenvalue of Λ_s, b_i the damping B_s
along it). It leaves out what couples the groups (the other laws' gains, the null-space loop), the sensors'
delay (which lowers it), the adaptive terms' proportional part (κ2 W_v adds to K_vp) and the wall: the
stability check computes all of that (tests/test_gain_advice.py compares the two on the xArm7).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

__all__ = [
    "RowGroupAdvice",
    "gain_advice",
    "joint_damping",
    "largest_velocity_gain",
    "self_motion",
    "task_inertia",
]


def largest_velocity_gain(mass: float, damping: float, period: float) -> float:
    """K_max = b·coth(b h / 2m) (2m/h at b = 0): the largest stable K of u = −K v_k on m v̇ = −b v + u,
    sampled with zero-order hold at the period h [s] (module docstring: the derivation)."""
    if mass <= 0.0:
        return 0.0
    x = damping * period / (2.0 * mass)
    if x < 1e-8:
        return 2.0 * mass / period
    return damping / math.tanh(x)


def task_inertia(J_rows: np.ndarray, H: np.ndarray, D: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Λ_s = (J_s H⁻¹ J_sᵀ)⁻¹ and the joint damping along the rows, B_s = Λ_s J_s H⁻¹ D H⁻¹ J_sᵀ Λ_s."""
    X = np.linalg.solve(H, J_rows.T)  # H⁻¹ J_sᵀ
    Lam = np.linalg.inv(J_rows @ X)
    Lam = 0.5 * (Lam + Lam.T)
    B = Lam @ X.T @ D @ X @ Lam
    return Lam, 0.5 * (B + B.T)


def self_motion(J: np.ndarray, H: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """N (an orthonormal basis of the null space of J, n×r, by SVD) and the self-motion's inertia NᵀHN."""
    n = J.shape[1]
    _, s, Vt = np.linalg.svd(J)
    rank = int(np.sum(s > 1e-10 * max(s[0], 1e-300))) if s.size else 0
    N = Vt[rank:].T if rank < n else np.zeros((n, 0))
    return N, N.T @ H @ N


def joint_damping(plant, instance=None) -> np.ndarray:
    """The joint damping D (n×n, diagonal) of a finalized plant's one-dof joints, in velocity order."""
    n = plant.num_velocities()
    d = np.zeros(n)
    for i in plant.GetJointIndices() if instance is None else plant.GetJointIndices(instance):
        joint = plant.get_joint(i)
        if joint.num_velocities() == 1:
            d[joint.velocity_start()] = float(joint.default_damping_vector()[0])
    return np.diag(d)


@dataclasses.dataclass
class RowGroupAdvice:
    """The inertia one subspace's law acts on, and its largest velocity gain at the period."""

    subspace: str
    """position, orientation, force or constraint (the self-motion)."""
    inertia: np.ndarray
    """The eigenvalues of Λ_s [kg; kg·m² for orientation; the constraint: in ψ's units, module docstring]."""
    damping: np.ndarray
    """The joint damping along each eigendirection (B_s), same order."""
    max_velocity_gain: float
    """min_i of :func:`largest_velocity_gain` over the eigendirections."""


def _advice(subspace: str, Lam: np.ndarray, B: np.ndarray, period: float) -> RowGroupAdvice:
    m, U = np.linalg.eigh(Lam)
    b = np.array([U[:, i] @ B @ U[:, i] for i in range(m.size)])
    bound = min(largest_velocity_gain(mi, max(bi, 0.0), period) for mi, bi in zip(m, b, strict=True))
    return RowGroupAdvice(subspace, m, b, bound)


def gain_advice(
    J: np.ndarray,
    H: np.ndarray,
    D: np.ndarray,
    rows: dict[str, slice],
    period: float,
    dg_dtheta: np.ndarray | None = None,
    rho: float = 1.0,
) -> list[RowGroupAdvice]:
    """The advice per subspace at one pose: ``rows`` names the row groups of J (position, orientation,
    force; empty groups skipped); ``dg_dtheta`` (r×n, the constraint (23)'s Jacobian) adds the
    constraint law's, through the self-motion (module docstring)."""
    out = []
    for subspace, rs in rows.items():
        if rs.stop > rs.start:
            out.append(_advice(subspace, *task_inertia(J[rs], H, D), period))
    if dg_dtheta is not None and rho > 0.0:
        N, NHN = self_motion(J, H)
        if N.shape[1] == dg_dtheta.shape[0] and N.shape[1] > 0:
            Q = dg_dtheta @ N
            Qi = np.linalg.inv(Q)
            out.append(_advice("constraint", Qi.T @ NHN @ Qi / rho, Qi.T @ (N.T @ D @ N) @ Qi / rho, period))
    return out
