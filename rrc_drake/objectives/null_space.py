"""Null-space bases A(θ) of the task Jacobian and their exact θ-derivatives.

Null-space bases A (r×n, r = n − m) with A Jᵀ = 0 and rank A = r:

- :class:`PartitionedNullspace` (24): A = [−J₂ᵀ J₁⁻ᵀ | I_r], J = [J₁ | J₂], J₁ m×m. With X = J₁⁻¹J₂,
  ∂X/∂θ_k = J₁⁻¹(∂J₂/∂θ_k − ∂J₁/∂θ_k X) and ∂A/∂θ_k = [−∂X/∂θ_kᵀ | 0]. Undefined where J₁ is singular.
- :class:`ProjectedNullspace`: A = B N, N = I − J⁺J, J⁺ = Jᵀ(JJᵀ)⁻¹, B a fixed r×n matrix (default the
  orthonormal null-space basis of J at a reference pose). ∂N/∂θ_k = −(N ∂J/∂θ_kᵀ J⁺ᵀ + J⁺ ∂J/∂θ_k N).
"""

from __future__ import annotations

import abc
import math
from collections.abc import Sequence

import numpy as np

from rrc_drake.kernels import objectives as kernels
from rrc_drake.kinematics import TaskKinematics
from rrc_drake.objectives._linalg import _eye, _inv_det
from rrc_drake.objectives.tensors import SerialChainKinematics


class NullspaceBasis(abc.ABC):
    """A matrix A(θ) (r×n) whose rows span the null space of J (23)."""

    @abc.abstractmethod
    def matrix(self, J: np.ndarray) -> np.ndarray:
        """A (r×n) for the task Jacobian J (m×n)."""

    @abc.abstractmethod
    def derivative(self, J: np.ndarray, dJ: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(A, dA) with dA (r×n×n), dA[a, j, k] = ∂A[a, j]/∂θ_k, given dJ (m×n×n)."""

    def derivative_times(self, J: np.ndarray, dJ: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(A, (∂A/∂θ)·v) with ((∂A/∂θ)·v)[a, k] = Σ_j ∂A[a, j]/∂θ_k v_j (r×n), for a fixed vector v (n,)."""
        A, dA = self.derivative(J, dJ)
        return A, np.einsum("ajk,j->ak", dA, v)


class PartitionedNullspace(NullspaceBasis):
    """A = [−J₂ᵀ J₁⁻ᵀ | I_r] of (24), J = [J₁ | J₂] with J₁ the first m columns.

    Args:
        max_condition: largest accepted condition number of J₁; beyond it (24) is treated as undefined.
    """

    def __init__(self, max_condition: float = 1e8) -> None:
        if not max_condition > 1.0:
            raise ValueError(f"max_condition must be > 1, got {max_condition!r}")
        self.max_condition = float(max_condition)

    def __repr__(self) -> str:
        return f"PartitionedNullspace(max_condition={self.max_condition:g})"

    def _inverse(self, J: np.ndarray) -> np.ndarray:
        """J₁⁻¹ (m×m), after checking cond(J₁) ≤ max_condition."""
        m, n = J.shape
        if n <= m:
            raise ValueError(f"a null-space basis needs a redundant arm (n > m), got J of shape {J.shape}")
        J1 = J[:, :m]
        try:
            J1inv = _inv_det(J1)[0]
        except np.linalg.LinAlgError:
            J1inv = None
        # ‖J₁‖_F ‖J₁⁻¹‖_F ≥ cond₂(J₁): a cheap test; the exact condition number only when it fails.
        if J1inv is None or not math.sqrt(np.vdot(J1, J1) * np.vdot(J1inv, J1inv)) <= self.max_condition:
            cond = np.linalg.cond(J1)
            if not cond <= self.max_condition:
                raise ValueError(
                    f"(24) is undefined here: J₁ (the first {m} columns of J) is singular, condition number "
                    f"{cond:.3g} > {self.max_condition:g}. Use null_space: projected (ProjectedNullspace, "
                    "A = B(I − J⁺J), an orthonormal null-space basis projected along the motion) or "
                    "null_space: auto instead, or renumber the joints"
                )
        return J1inv

    def _A(self, J: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(A, J₁⁻¹, X = J₁⁻¹J₂)."""
        m, n = J.shape
        J1inv = self._inverse(J)
        X = J1inv @ J[:, m:]
        return np.concatenate((-X.T, _eye(n - m)), axis=1), J1inv, X

    def matrix(self, J: np.ndarray) -> np.ndarray:
        return self._A(J)[0]

    def derivative(self, J: np.ndarray, dJ: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # ∂X/∂θ_k = J₁⁻¹(∂J₂/∂θ_k − ∂J₁/∂θ_k X), ∂A/∂θ_k = [−∂X/∂θ_kᵀ | 0].
        m, n = J.shape
        r = n - m
        A, J1inv, X = self._A(J)
        Y = dJ[:, m:, :] - (dJ[:, :m, :].transpose(0, 2, 1) @ X).transpose(0, 2, 1)  # (m, r, n)
        dX = (J1inv @ Y.reshape(m, r * n)).reshape(m, r, n)
        dA = np.zeros((r, n, n))
        dA[:, :m, :] = -dX.transpose(1, 0, 2)
        return A, dA

    def derivative_times(self, J: np.ndarray, dJ: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # (∂A/∂θ_k v)_a = −λ·(∂J₂/∂θ_k − ∂J₁/∂θ_k X)[:, a] with λ = J₁⁻ᵀv₁; with Λ = Σ_i λ_i ∂J_i/∂θ (n×n):
        # (∂A/∂θ) v = −(Λ[m:, :] − Xᵀ Λ[:m, :]); the compiled kernel rrc_drake.kernels.objectives.
        m, n = J.shape
        J1inv = self._inverse(J)  # checks the conditioning of J₁
        A, dAv = np.empty((n - m, n)), np.empty((n - m, n))
        kernels.partitioned_times(_c(J), _c(dJ), _c(v), _c(J1inv), A, dAv)
        return A, dAv


class ProjectedNullspace(NullspaceBasis):
    """A = B (I − J⁺J) with a fixed B (r×n): smooth, defined wherever J has full rank m.

    At a reference pose where B's rows are an orthonormal basis of null(J), A = B there; nearby A stays a
    valid basis (rank r) as long as B N Bᵀ stays well conditioned.

    Args:
        B: fixed r×n matrix of full row rank.
    """

    def __init__(self, B: np.ndarray) -> None:
        B = np.array(B, dtype=float)
        if B.ndim != 2 or B.shape[0] >= B.shape[1] or not np.all(np.isfinite(B)):
            raise ValueError(
                f"ProjectedNullspace needs a finite r×n matrix B with r < n, got shape {B.shape}"
            )
        self.B = B
        self._B = np.ascontiguousarray(B)

    @classmethod
    def at_reference(cls, J_ref: np.ndarray) -> ProjectedNullspace:
        """B = the orthonormal null-space basis of J_ref (the last n − m right singular vectors)."""
        J_ref = np.asarray(J_ref, dtype=float)
        m = J_ref.shape[0]
        _, s, Vt = np.linalg.svd(J_ref)
        if s[-1] <= 1e-12 * max(s[0], 1.0):
            raise ValueError(f"ProjectedNullspace reference Jacobian is singular (singular values {s})")
        return cls(Vt[m:])

    @classmethod
    def at_pose(
        cls, kinematics: TaskKinematics | SerialChainKinematics, theta_ref: Sequence[float] | np.ndarray
    ) -> ProjectedNullspace:
        """B = the orthonormal null-space basis of J(θ_ref) (constraint frame)."""
        q = np.asarray(theta_ref, dtype=float)
        if isinstance(kinematics, SerialChainKinematics):
            return cls.at_reference(kinematics.evaluate(q).J)
        return cls.at_reference(kinematics.jacobian(q))

    def _check(self, J: np.ndarray) -> None:
        if self.B.shape != (J.shape[1] - J.shape[0], J.shape[1]):
            raise ValueError(f"ProjectedNullspace B is {self.B.shape}, J is {J.shape}: B must be (n − m)×n")

    def _pinv(self, J: np.ndarray) -> np.ndarray:
        """J⁺ = Jᵀ(JJᵀ)⁻¹ (n×m)."""
        self._check(J)
        return J.T @ _inv_det(J @ J.T)[0]

    def matrix(self, J: np.ndarray) -> np.ndarray:
        Jp = self._pinv(J)
        return self.B - (self.B @ Jp) @ J

    def derivative(self, J: np.ndarray, dJ: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n = J.shape[1]
        Jp = self._pinv(J)
        BJp = self.B @ Jp
        A = self.B - BJp @ J
        N = np.eye(n) - Jp @ J
        # ∂A_k = −(A ∂J_kᵀ J⁺ᵀ + B J⁺ ∂J_k N)
        dJk = dJ.transpose(2, 0, 1)  # (n, m, n)
        term1 = A @ dJk.transpose(0, 2, 1) @ Jp.T  # (n, r, n)
        term2 = BJp @ dJk @ N
        dA = -(term1 + term2).transpose(1, 2, 0)
        return A, dA

    def derivative_times(self, J: np.ndarray, dJ: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # −(A U + B J⁺ V), s = J⁺ᵀv, U[j, k] = (∂J_kᵀ s)_j, V[i, k] = (∂J_k N v)_i: the compiled kernel
        # rrc_drake.kernels.objectives.
        self._check(J)
        m, n = J.shape
        A, dAv = np.empty((n - m, n)), np.empty((n - m, n))
        if not kernels.projected_times(_c(J), _c(dJ), self._B, _c(v), A, dAv):
            raise np.linalg.LinAlgError("J Jᵀ is singular: J has lost rank")
        return A, dAv


def _c(x: np.ndarray) -> np.ndarray:
    """A C-contiguous float array (the kernels' layout), without a copy when it is one already."""
    return np.ascontiguousarray(x, dtype=float)


#: Null-space bases by name (:func:`null_space_named`).
NULL_SPACE_NAMES: dict[str, str] = {
    "partitioned": "(24) A = [−J₂ᵀJ₁⁻ᵀ | I_r]",
    "projected": "A = B(I − J⁺J), B an orthonormal null-space basis at a reference pose",
    "auto": "'partitioned' where (24) gives a basis of moderate size at the reference pose (largest "
    "singular value of A ≤ 3), else 'projected'",
}

#: "auto" takes the partitioned basis (24) only where its A is this close to orthonormal at the reference
#: pose (largest singular value; its smallest is ≥ 1 by the I_r block). A scales the constraint gains of (19)
#: by up to ‖A‖² through (18): the paper's sim2 pose has 2.24; the Panda's elbow-up pose 7.7, which makes
#: the null-space damping of gains tuned for an orthonormal basis unstable at a 1 ms sample.
AUTO_PARTITIONED_MAX_GAIN = 3.0


def null_space_named(
    name: str,
    kinematics: TaskKinematics | SerialChainKinematics | None = None,
    reference: Sequence[float] | np.ndarray | None = None,
) -> NullspaceBasis:
    """The null-space basis called ``name`` (one of :data:`NULL_SPACE_NAMES`).

    ``"projected"`` needs ``kinematics`` and a reference pose θ_ref [rad]: B = the orthonormal null-space
    basis of J(θ_ref).
    """
    if name == "partitioned":
        return PartitionedNullspace()
    if name in ("projected", "auto"):
        if kinematics is None or reference is None:
            raise ValueError(f"the {name!r} null space needs the kinematics and a reference pose θ_ref")
        if name == "auto":
            J = (
                kinematics.evaluate(np.asarray(reference, dtype=float)).J
                if isinstance(kinematics, SerialChainKinematics)
                else kinematics.jacobian(np.asarray(reference, dtype=float))
            )
            try:
                A = PartitionedNullspace().matrix(J)
            except ValueError:  # J₁ singular: (24) is undefined here
                A = None
            if A is not None and np.linalg.norm(A, 2) <= AUTO_PARTITIONED_MAX_GAIN:
                return PartitionedNullspace()
        return ProjectedNullspace.at_pose(kinematics, reference)
    raise ValueError(f"unknown null space {name!r}; one of {', '.join(NULL_SPACE_NAMES)}")
