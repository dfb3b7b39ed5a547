"""Kinematic objectives G(θ), the null-space constraint g = A ∂G/∂θ (23)–(24), optimal configurations (29).

Everything here is kinematics only (SPEC §3): joint axes, the tip Jacobian and its derivatives. No mass,
inertia, friction or contact parameter is read, so the model-free controller may use all of it.

Derivative tensors of a serial chain of revolute joints (world frame W, tip point E, angles θ [rad]).
With a_i the world unit axis of joint i and o_i a point on it, the columns of the tip Jacobian are
J_k = ∂p_WE/∂θ_k = a_k × (p_WE − o_k) [m/rad]. Joints are numbered from the base, so θ_l rotates a_k, o_k
only for l < k, with ∂a_k/∂θ_l = a_l × a_k. Then (Jacobi identity) ::

    ∂J_k/∂θ_l        = a_min(k,l) × J_max(k,l)                    (symmetric in k, l)
    ∂²J_k/∂θ_l∂θ_q   = a_s1 × (a_s2 × J_s3),  (s1 ≤ s2 ≤ s3) = sorted(k, l, q)   (symmetric in k, l, q)

(the second line is ∂/∂θ_q (a_i × J_j), i = min(k, l), j = max(k, l), by the product rule). Only a_i and
J_k enter, so one spatial-Jacobian evaluation gives everything (the angular rows of the tip's spatial Jacobian
are the a_i). Task-frame (constraint frame C) versions are R_CW times these: J = R_CW J_W, etc.

Array layouts: J (m×n); dJ (m×n×n) with dJ[i, j, k] = ∂J[i, j]/∂θ_k; d2J (m×n×n×n) with
d2J[i, j, k, q] = ∂²J[i, j]/∂θ_k∂θ_q; grad (n,), hess (n×n); A (r×n); dA (r×n×n) with
dA[a, j, k] = ∂A[a, j]/∂θ_k; dg_dtheta (r×n).

Objectives (the abr_control shape: small interchangeable objects), each giving G, ∂G/∂θ and ∂²G/∂θ²:

- :class:`Manipulability` (28), w = √det(J W Jᵀ) = √det(J̃ J̃ᵀ) with J̃ = J L, W = L Lᵀ. Two conventions
  (SPEC §6): ``"joint"`` L = I (the joint-angle Jacobian), ``"absolute"`` L = S⁻¹ (J_φ = J S⁻¹, the Jacobian
  with respect to the absolute link angles φ = Sθ of a planar serial arm; S lower-triangular ones). With
  Q = J̃J̃ᵀ, P = J̃ᵀQ⁻¹, K_k = ∂J̃/∂θ_k P (m×m), u_k = tr K_k = ∂ln w/∂θ_k::

      ∂w/∂θ_k       = w u_k
      ∂²w/∂θ_k∂θ_q  = w [u_k u_q − tr(K_k K_q) − tr(K_qᵀ Q⁻¹K_k Q) + tr(Q⁻¹ ∂J̃/∂θ_k ∂J̃/∂θ_qᵀ)
                         + tr(∂²J̃/∂θ_k∂θ_q P)]

  The last term is a contraction of ∂²J with a fixed matrix; for n > 12 it is summed in O(n²) without
  forming the n³ tensor (:func:`_contract_second_derivatives`), so n = 32 stays cheap.

- :class:`JointRangeObjective`, G = −½ Σ ((θ_i − θ_mid,i)/range_i)² (dimensionless).
- :class:`WeightedSum` of objectives.

Null-space bases A (r×n, r = n − m) with A Jᵀ = 0 and rank A = r:

- :class:`PartitionedNullspace` (24): A = [−J₂ᵀ J₁⁻ᵀ | I_r], J = [J₁ | J₂], J₁ m×m. With X = J₁⁻¹J₂,
  ∂X/∂θ_k = J₁⁻¹(∂J₂/∂θ_k − ∂J₁/∂θ_k X) and ∂A/∂θ_k = [−∂X/∂θ_kᵀ | 0]. Undefined where J₁ is singular.
- :class:`ProjectedNullspace`: A = B N, N = I − J⁺J, J⁺ = Jᵀ(JJᵀ)⁻¹, B a fixed r×n matrix (default the
  orthonormal null-space basis of J at a reference pose). ∂N/∂θ_k = −(N ∂J/∂θ_kᵀ J⁺ᵀ + J⁺ ∂J/∂θ_k N).

The constraint (23), g = A ∂G/∂θ [units of G per rad], and its exact Jacobian
∂g/∂θ = (∂A/∂θ) ∂G/∂θ + A ∂²G/∂θ² (r×n) come from :class:`OptimalityConstraint` in one kinematics evaluation.

:func:`optimal_configuration` integrates (29) with a task-space correction,
θ̇ = N ∂G/∂θ + J⁺ K (y* − f(θ)), then polishes with Newton on [f(θ) − y*; g(θ)] = 0 (Jacobian [J; ∂g/∂θ]).
:func:`max_manipulability_along` gives w_max along a path of tip targets (Figure 3d).
"""

from __future__ import annotations

import abc
import functools
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Literal

import numpy as np
from pydrake.multibody.tree import RevoluteJoint

from rrc_drake.kinematics import TaskKinematics

# ----------------------------------------------------------------------------------------------------------
# Derivative tensors of the tip position of a serial revolute chain.
# ----------------------------------------------------------------------------------------------------------

# _LEVI_CIVITA[k, r, c] = ε_{r k c}, so that skew(a)[r, c] = Σ_k a_k ε_{r k c} and skew(a) b = a × b.
_LEVI_CIVITA = np.zeros((3, 3, 3))
for _r, _k, _c in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
    _LEVI_CIVITA[_k, _r, _c] = 1.0
    _LEVI_CIVITA[_c, _r, _k] = -1.0
_LEVI_CIVITA_FLAT = _LEVI_CIVITA.reshape(3, 9)


def _skew(a: np.ndarray) -> np.ndarray:
    """skew(a) (n×3×3) with skew(a)[i] b = a_i × b, for a (n×3)."""
    return (a @ _LEVI_CIVITA_FLAT).reshape(-1, 3, 3)


@lru_cache(maxsize=64)
def _sorted_index_maps(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Flat gather indices for dJ (min(k,l)·n + max(k,l)) and d2J (sorted triple s1·n² + s2·n + s3)."""
    k, l = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    pair = np.minimum(k, l) * n + np.maximum(k, l)
    t = np.sort(np.stack(np.meshgrid(np.arange(n), np.arange(n), np.arange(n), indexing="ij")), axis=0)
    triple = t[0] * n * n + t[1] * n + t[2]
    pair.setflags(write=False)
    triple.setflags(write=False)
    return pair, triple


#: Up to this n, ChainState.contract_d2J forms ∂²J (n³) and contracts it; beyond, the O(n²) sums are faster.
_DENSE_CONTRACTION_MAX_N = 12


@lru_cache(maxsize=64)
def _diagonal_index(n: int) -> np.ndarray:
    """idx[j, c] = flat index of X[j, c, j] in an (n, 3, n) array X."""
    j = np.arange(n)[:, None]
    idx = j * 3 * n + np.arange(3)[None, :] * n + j
    idx.setflags(write=False)
    return idx


def _check_axes_and_jacobian(a: np.ndarray, J_W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    a = np.asarray(a, dtype=float)
    J_W = np.asarray(J_W, dtype=float)
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"joint axes a must be n×3, got shape {a.shape}")
    if J_W.shape != (3, a.shape[0]):
        raise ValueError(f"tip Jacobian J_W must be 3×{a.shape[0]} (3×n), got shape {J_W.shape}")
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(J_W))):
        raise ValueError("joint axes a and tip Jacobian J_W must be finite")
    return a, J_W


def tip_jacobian_derivatives(
    a: np.ndarray, J_W: np.ndarray, order: int = 2
) -> tuple[np.ndarray | None, np.ndarray | None]:
    """World-frame derivatives of the tip Jacobian of a serial revolute chain, from axes and Jacobian.

    Args:
        a: world unit joint axes a_i (n×3), joints numbered from the base.
        J_W: world tip Jacobian J_W = ∂p_WE/∂θ (3×n) [m/rad], columns J_k = a_k × (p_WE − o_k).
        order: 1 for dJ only, 2 for dJ and d2J.

    Returns:
        dJ_W (3×n×n), dJ_W[c, k, l] = ∂J_W[c, k]/∂θ_l = (a_min(k,l) × J_max(k,l))_c [m/rad²], and
        d2J_W (3×n×n×n), d2J_W[c, k, l, q] = (a_s1 × (a_s2 × J_s3))_c with s = sorted(k, l, q) [m/rad³]
        (None if order < 2).
    """
    a, J_W = _check_axes_and_jacobian(a, J_W)
    if order not in (1, 2):
        raise ValueError(f"order must be 1 or 2, got {order!r}")
    return _tip_jacobian_derivatives(a, J_W, order)


def _first_derivatives(a: np.ndarray, J_W: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(skew(a) (n×3×3), C (n×3×n) with C[i, :, j] = a_i × J_j, dJ_W (3×n×n))."""
    n = a.shape[0]
    pair, _ = _sorted_index_maps(n)
    skew_a = _skew(a)
    C = skew_a @ J_W
    # dJ_W[c, k, l] = C[min, c, max]; gather from C laid out as (c, i·n + j).
    dJ_W = C.transpose(1, 0, 2).reshape(3, n * n)[:, pair]
    return skew_a, C, dJ_W


def _second_derivatives(skew_a: np.ndarray, C: np.ndarray) -> np.ndarray:
    """d2J_W (3×n×n×n): F[p, c, i, j] = (a_p × (a_i × J_j))_c by one matmul, gathered at sorted triples."""
    n = skew_a.shape[0]
    _, triple = _sorted_index_maps(n)
    F = (skew_a.reshape(3 * n, 3) @ C.transpose(1, 0, 2).reshape(3, n * n)).reshape(n, 3, n * n)
    return F.transpose(1, 0, 2).reshape(3, n * n * n)[:, triple]


def _tip_jacobian_derivatives(
    a: np.ndarray, J_W: np.ndarray, order: int
) -> tuple[np.ndarray, np.ndarray | None]:
    skew_a, C, dJ_W = _first_derivatives(a, J_W)
    return dJ_W, _second_derivatives(skew_a, C) if order >= 2 else None


def _contract_second_derivatives(
    a: np.ndarray, J_W: np.ndarray, skew_a: np.ndarray, C: np.ndarray, V: np.ndarray
) -> np.ndarray:
    """T[k, q] = Σ_l V_l · ∂²J_l/∂θ_k∂θ_q (n×n) in O(n²), without forming the n³ tensor.

    With i = min(k, q), j = max(k, q), ∂²J_l/∂θ_k∂θ_q = a_s1 × (a_s2 × J_s3) for s = sorted(l, i, j); split
    the sum over l:
      l ≤ i:      V_l·(a_l × C_ij)            = C_ij · Σ_{l≤i} V_l × a_l
      i < l ≤ j:  V_l·(a_i × C_lj)            = a_i · Σ_{i<l≤j} C_lj × V_l
      l > j:      V_l·(a_i × (a_j × J_l))     = a_jᵀ(Σ_{l>j} V_l J_lᵀ)a_i − (a_i·a_j) Σ_{l>j} V_l·J_l
    with C_ij = a_i × J_j.
    """
    n = a.shape[0]
    skew_V = _skew(V)
    # l ≤ i
    W = np.cumsum((skew_V @ a[:, :, None])[:, :, 0], axis=0)  # Σ_{l≤i} V_l × a_l (n×3)
    U = (W[:, None, :] @ C)[:, 0, :]  # [i, j]
    # i < l ≤ j: Cum[l', :, j] = Σ_{l≤l'} C_lj × V_l = −Σ skew(V_l) C_lj
    Cum = np.cumsum(skew_V @ C, axis=0)  # minus Cum (n, 3, n)
    Cum_jj = Cum.reshape(-1)[_diagonal_index(n)]  # Cum[j, :, j] (n×3)
    U -= a @ Cum_jj.T - (a[:, None, :] @ Cum)[:, 0, :]
    # l > j
    J_l = J_W.T  # (n, 3)
    cs = np.cumsum(V[:, :, None] * J_l[:, None, :], axis=0)
    P_after = cs[-1] - cs  # Σ_{l>j} V_l J_lᵀ (n, 3, 3)
    cs = np.cumsum((V * J_l).sum(axis=1))
    s_after = cs[-1] - cs  # Σ_{l>j} V_l·J_l
    Y = (a[:, None, :] @ P_after)[:, 0, :]  # Y[j] = a_jᵀ P_after[j]
    U += a @ Y.T - (a @ a.T) * s_after
    # T[k, q] = U[min(k, q), max(k, q)]
    return U.reshape(n * n)[_sorted_index_maps(n)[0]]


def tip_derivative_tensors(
    a: np.ndarray, o: np.ndarray, p_WE: np.ndarray, order: int = 2
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """J_W, ∂J_W/∂θ and ∂²J_W/∂θ² of the tip of a serial revolute chain, exact, from a_i, o_i and p_WE.

    Args:
        a: world unit joint axes a_i (n×3), from the base outwards.
        o: world points o_i on the axes (n×3) [m].
        p_WE: world tip position (3,) [m].
        order: 1 or 2 (highest derivative of J computed).

    Returns:
        (J_W (3×n), dJ_W (3×n×n), d2J_W (3×n×n×n) or None); layouts as in the module docstring.
    """
    a = np.asarray(a, dtype=float)
    o = np.asarray(o, dtype=float)
    p_WE = np.asarray(p_WE, dtype=float)
    if o.shape != a.shape or p_WE.shape != (3,):
        raise ValueError(
            f"o must have the shape of a ({a.shape}) and p_WE shape (3,), got {o.shape} and {p_WE.shape}"
        )
    J_W = (_skew(a) @ (p_WE - o)[:, :, None])[:, :, 0].T
    dJ_W, d2J_W = tip_jacobian_derivatives(a, J_W, order)
    return J_W, dJ_W, d2J_W


@lru_cache(maxsize=64)
def _eye(n: int) -> np.ndarray:
    eye = np.eye(n)
    eye.setflags(write=False)
    return eye


@lru_cache(maxsize=64)
@functools.lru_cache(maxsize=64)
def absolute_angle_transform(n: int) -> np.ndarray:
    """S⁻¹ (n×n): θ = S⁻¹φ for absolute link angles φ = Sθ (S lower-triangular ones); J_φ = J S⁻¹.

    Cached per n (read-only), since the constraint evaluates it at every controller sample.
    """
    L = np.eye(n) - np.eye(n, k=-1)
    L.setflags(write=False)
    return L


def _inv_det(Q: np.ndarray) -> tuple[np.ndarray, float]:
    """(Q⁻¹, det Q) of a small square matrix (closed form for 1×1 and 2×2, the hot path for m ≤ 2)."""
    m = Q.shape[0]
    if m == 2:
        a, b, c, d = Q.ravel().tolist()
        det = a * d - b * c
        if det == 0.0:
            raise np.linalg.LinAlgError("singular matrix")
        return np.array([[d, -b], [-c, a]]) / det, det
    if m == 1:
        det = float(Q[0, 0])
        if det == 0.0:
            raise np.linalg.LinAlgError("singular matrix")
        return np.array([[1.0 / det]]), det
    return np.linalg.inv(Q), float(np.linalg.det(Q))


class ChainState:
    """A serial revolute arm's kinematics at one θ: y, J (frame C), axes, and lazy derivative tensors.

    Attributes:
        q: θ (n,) [rad].
        y: y_C = f(θ) (m,) [m].
        J: J_C (m×n) [m/rad].
        a: world joint axes (n×3).
        J_W: world tip Jacobian (3×n) [m/rad].
        R_CW: rows of the constraint frame's axes (m×3).
    """

    __slots__ = ("J", "J_W", "R_CW", "_C", "_d2J", "_d2J_W", "_dJ", "_dJ_W", "_skew_a", "a", "q", "y")

    def __init__(
        self,
        q: np.ndarray,
        y: np.ndarray,
        J_W: np.ndarray,
        a: np.ndarray,
        R_CW: np.ndarray,
        J: np.ndarray | None = None,
    ) -> None:
        self.q = q
        self.y = y
        self.J_W = J_W
        self.a = a
        self.R_CW = R_CW
        self.J = R_CW @ J_W if J is None else J
        self._dJ_W: np.ndarray | None = None
        self._skew_a: np.ndarray | None = None
        self._C: np.ndarray | None = None
        self._d2J_W: np.ndarray | None = None
        self._dJ: np.ndarray | None = None
        self._d2J: np.ndarray | None = None

    @property
    def n(self) -> int:
        return self.J.shape[1]

    @property
    def m(self) -> int:
        return self.J.shape[0]

    def _ensure(self, order: int) -> None:
        if self._dJ_W is None:
            self._skew_a, self._C, self._dJ_W = _first_derivatives(self.a, self.J_W)
        if order >= 2 and self._d2J_W is None:
            self._d2J_W = _second_derivatives(self._skew_a, self._C)

    @property
    def dJ_W(self) -> np.ndarray:
        """∂J_W/∂θ (3×n×n) [m/rad²]."""
        self._ensure(1)
        return self._dJ_W

    @property
    def d2J_W(self) -> np.ndarray:
        """∂²J_W/∂θ² (3×n×n×n) [m/rad³]."""
        self._ensure(2)
        return self._d2J_W

    @property
    def dJ(self) -> np.ndarray:
        """∂J_C/∂θ (m×n×n) [m/rad²], dJ[i, j, k] = ∂J[i, j]/∂θ_k."""
        if self._dJ is None:
            self._ensure(1)
            n = self.n
            self._dJ = (self.R_CW @ self._dJ_W.reshape(3, n * n)).reshape(self.m, n, n)
        return self._dJ

    @property
    def d2J(self) -> np.ndarray:
        """∂²J_C/∂θ² (m×n×n×n) [m/rad³]."""
        if self._d2J is None:
            self._ensure(2)
            n = self.n
            self._d2J = (self.R_CW @ self._d2J_W.reshape(3, n**3)).reshape(self.m, n, n, n)
        return self._d2J

    def contract_d2J(self, M: np.ndarray) -> np.ndarray:
        """Σ_ij M[i, j] ∂²J[i, j]/∂θ_k∂θ_q (n×n), for M (m×n).

        Small arms (n ≤ 12) contract the n³ tensor (fewer numpy calls); larger ones use the O(n²) sums of
        :func:`_contract_second_derivatives` and never form it.
        """
        n = self.n
        V = M.T @ self.R_CW  # V_l = R_CWᵀ M[:, l] (n×3)
        if n <= _DENSE_CONTRACTION_MAX_N:
            self._ensure(2)
            return (V.T.reshape(3 * n) @ self._d2J_W.reshape(3 * n, n * n)).reshape(n, n)
        self._ensure(1)
        return _contract_second_derivatives(self.a, self.J_W, self._skew_a, self._C, V)


class SerialChainKinematics:
    """Exact θ-derivatives of a serial revolute arm's tip kinematics in the constraint frame.

    Wraps a :class:`~rrc_drake.kinematics.TaskKinematics` (its plant, tip frame and constraint frame) and
    reads its evaluation (:meth:`~rrc_drake.kinematics.TaskKinematics.evaluate`, one ``SetPositions`` +
    ``CalcJacobianSpatialVelocity`` + ``CalcPointsPositions``, memoized there), so a sensor, an F→T map and
    a kinematic constraint built on one TaskKinematics share θ_k's plant evaluation. The angular rows of the
    tip's spatial Jacobian are the world joint axes a_i, the translational rows are J_W, and every derivative
    tensor follows from them (module docstring). The ChainState for the last θ is memoized.

    Raises:
        ValueError: if the arm's joints are not n revolute joints forming a chain from the base to the tip
            frame in velocity-index order.
    """

    def __init__(self, kinematics: TaskKinematics) -> None:
        plant = kinematics.plant
        self.kinematics = kinematics
        self.plant = plant
        self.n = kinematics.n
        self.m = kinematics.m
        self.R_CW = kinematics.task_frame.R_CW
        self.p_WCo = kinematics.task_frame.p_WCo
        self.tip = kinematics.tip
        joints = [
            plant.get_joint(i) for i in plant.GetJointIndices() if plant.get_joint(i).num_velocities() > 0
        ]
        joints.sort(key=lambda jnt: jnt.velocity_start())
        if len(joints) != self.n or not all(isinstance(jnt, RevoluteJoint) for jnt in joints):
            raise ValueError(
                "SerialChainKinematics needs an arm whose n moving joints are all revolute, got "
                f"{[type(jnt).__name__ for jnt in joints]}"
            )
        for prev, nxt in itertools.pairwise(joints):
            if nxt.parent_body().index() != prev.child_body().index():
                raise ValueError(
                    f"SerialChainKinematics needs a serial chain numbered from the base: joint "
                    f"{nxt.name()!r} does not hang from joint {prev.name()!r}'s child body"
                )
        if self.n and self.tip.body().index() != joints[-1].child_body().index():
            raise ValueError(
                "SerialChainKinematics needs the tip frame on the last link "
                f"({joints[-1].child_body().name()!r}), got a frame on {self.tip.body().name()!r}"
            )
        self._last: ChainState | None = None

    def evaluate(self, q: np.ndarray) -> ChainState:
        """The :class:`ChainState` at θ = q (memoized on the last q)."""
        q = np.asarray(q, dtype=float)
        last = self._last
        if last is not None and q.shape == last.q.shape and q.tobytes() == last.q.tobytes():
            return last
        if q.shape != (self.n,):
            raise ValueError(f"joint positions θ must have size {self.n}, got shape {q.shape}")
        if not np.isfinite(q).all():
            raise ValueError(f"joint positions θ must be finite, got {q}")
        # The shared TaskKinematics evaluation (memoized there too): the sensor and the F→T map read the
        # same θ_k, so one plant evaluation serves them all.
        s = self.kinematics.evaluate(q)
        state = ChainState(s.q, s.y, s.Jv_WE, s.Jw_WE.T.copy(), self.R_CW, J=s.J)
        self._last = state
        return state


# ----------------------------------------------------------------------------------------------------------
# Objectives.
# ----------------------------------------------------------------------------------------------------------


@dataclass
class ObjectiveValue:
    """G(θ), ∂G/∂θ (n,) and ∂²G/∂θ² (n×n) of one objective at one θ (None where not requested)."""

    G: float
    grad: np.ndarray | None = None
    hess: np.ndarray | None = None


class KinematicObjective(abc.ABC):
    """A kinematic performance objective G(θ) to be maximized (20), with its exact derivatives."""

    @abc.abstractmethod
    def evaluate(self, state: ChainState, order: int = 2) -> ObjectiveValue:
        """G, and ∂G/∂θ if order ≥ 1, and ∂²G/∂θ² if order ≥ 2, at ``state.q``."""


class Manipulability(KinematicObjective):
    """Manipulability (28), w = √det(J W Jᵀ) [m^m/rad^m], to be maximized.

    Args:
        measure: ``"joint"``: J the joint-angle Jacobian (W = I). ``"absolute"``: J_φ = J S⁻¹, the Jacobian
            with respect to the absolute link angles of a planar serial arm (W = S⁻¹S⁻ᵀ); the paper's
            Simulation 2 used this one (SPEC §6).
        min_value: w below which the arm counts as singular (the gradient of √det is undefined at w = 0).
    """

    def __init__(self, measure: Literal["joint", "absolute"] = "joint", min_value: float = 1e-12) -> None:
        if measure not in ("joint", "absolute"):
            raise ValueError(f"Manipulability measure must be 'joint' or 'absolute', got {measure!r}")
        self.measure = measure
        self.min_value = float(min_value)

    def __repr__(self) -> str:
        return f"Manipulability(measure={self.measure!r})"

    def _column_transform(self, X: np.ndarray) -> np.ndarray:
        """X L along axis 1 (L = I or S⁻¹: column j becomes X_j − X_{j+1})."""
        if self.measure == "joint":
            return X
        Y = X.copy()
        Y[:, :-1] -= X[:, 1:]
        return Y

    def evaluate(self, state: ChainState, order: int = 2) -> ObjectiveValue:
        Jt = self._column_transform(state.J)  # J̃ = J L (m×n)
        Q = Jt @ Jt.T
        Qi, detQ = _inv_det(Q)
        w = math.sqrt(detQ) if detQ > 0.0 else 0.0
        if order == 0:
            return ObjectiveValue(w)
        if w <= self.min_value:
            raise ValueError(
                f"manipulability w = {w:.3g} ≤ {self.min_value:g}: the arm is singular at θ = {state.q}, "
                "where ∂w/∂θ is undefined"
            )
        n, m = state.n, state.m
        D = self._column_transform(state.dJ).transpose(2, 0, 1)  # D[k] = ∂J̃/∂θ_k (n, m, n)
        P = Jt.T @ Qi  # J̃ᵀQ⁻¹ (n×m)
        K = D @ P  # K[k] = ∂J̃/∂θ_k J̃ᵀQ⁻¹ (n, m, m)
        Kf = K.reshape(n, m * m)
        u = Kf[:, :: m + 1].sum(axis=1)  # u_k = tr K_k = ∂ln w/∂θ_k
        grad = w * u
        if order < 2:
            return ObjectiveValue(w, grad)
        # The Hessian terms of the module docstring: tr(K_kK_q), tr(K_qᵀQ⁻¹K_kQ), tr(Q⁻¹ ∂J̃_k ∂J̃_qᵀ),
        # and tr(∂²J̃_kq P) = Σ (L P)ᵀ[i, l] ∂²J[i, l]/∂θ_k∂θ_q since ∂²J̃ = ∂²J L.
        KfT = K.transpose(0, 2, 1).reshape(n, m * m)
        Mf = (Qi @ K @ Q).reshape(n, m * m)
        Df = D.reshape(n, m * n)
        QiDf = (Qi @ D).reshape(n, m * n)
        LP = P if self.measure == "joint" else absolute_angle_transform(n) @ P
        T2 = state.contract_d2J(LP.T)
        inner = u[:, None] * u[None, :] - Kf @ KfT.T - Kf @ Mf.T + QiDf @ Df.T + T2
        hess = w * inner
        hess = 0.5 * (hess + hess.T)
        return ObjectiveValue(w, grad, hess)


class JointRangeObjective(KinematicObjective):
    """Joint-range objective G = −½ Σ_i ((θ_i − θ_mid,i)/range_i)² (dimensionless), maximal at mid-range.

    Args:
        lower, upper: joint limits θ_lo, θ_hi (n,) [rad]; θ_mid = (θ_lo + θ_hi)/2, range = θ_hi − θ_lo > 0.
    """

    def __init__(self, lower: Sequence[float] | np.ndarray, upper: Sequence[float] | np.ndarray) -> None:
        lo = np.asarray(lower, dtype=float)
        hi = np.asarray(upper, dtype=float)
        if lo.ndim != 1 or lo.shape != hi.shape:
            raise ValueError(
                f"joint limits lower and upper must be vectors of one size, got {lo.shape}, {hi.shape}"
            )
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(hi > lo)):
            raise ValueError(f"joint limits must be finite with upper > lower, got lower={lo}, upper={hi}")
        self.mid = 0.5 * (lo + hi)
        self.inv_range2 = 1.0 / (hi - lo) ** 2

    def evaluate(self, state: ChainState, order: int = 2) -> ObjectiveValue:
        if state.q.shape != self.mid.shape:
            raise ValueError(
                f"JointRangeObjective was built for n = {self.mid.size}, got θ of size {state.q.size}"
            )
        e = state.q - self.mid
        G = -0.5 * float(e @ (self.inv_range2 * e))
        grad = -self.inv_range2 * e if order >= 1 else None
        hess = -np.diag(self.inv_range2) if order >= 2 else None
        return ObjectiveValue(G, grad, hess)


class WeightedSum(KinematicObjective):
    """G = Σ c_i G_i for objectives G_i and weights c_i."""

    def __init__(self, terms: Sequence[tuple[float, KinematicObjective]]) -> None:
        if not terms:
            raise ValueError("WeightedSum needs at least one (weight, objective) term")
        self.terms = [(float(c), obj) for c, obj in terms]

    def evaluate(self, state: ChainState, order: int = 2) -> ObjectiveValue:
        out = ObjectiveValue(
            0.0, np.zeros(state.n) if order >= 1 else None, np.zeros((state.n,) * 2) if order >= 2 else None
        )
        for c, obj in self.terms:
            v = obj.evaluate(state, order)
            out.G += c * v.G
            if order >= 1:
                out.grad += c * v.grad
            if order >= 2:
                out.hess += c * v.hess
        return out


# ----------------------------------------------------------------------------------------------------------
# Null-space bases A (r×n): A Jᵀ = 0, rank A = r.
# ----------------------------------------------------------------------------------------------------------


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
                    f"{cond:.3g} > {self.max_condition:g}. Use ProjectedNullspace (A = B(I − J⁺J), an "
                    "orthonormal null-space basis projected along the motion) instead, or renumber the joints"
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
        # (∂A/∂θ) v = −(Λ[m:, :] − Xᵀ Λ[:m, :]).
        m, n = J.shape
        A, J1inv, X = self._A(J)
        lam = J1inv.T @ v[:m]
        Lam = (lam @ dJ.reshape(m, n * n)).reshape(n, n)
        return A, X.T @ Lam[:m] - Lam[m:]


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
        m, n = J.shape
        Jp = self._pinv(J)
        BJp = self.B @ Jp
        A = self.B - BJp @ J
        s = Jp.T @ v  # J⁺ᵀ v (m,)
        Nv = v - Jp @ (J @ v)
        U = (s @ dJ.reshape(m, n * n)).reshape(n, n)  # U[j, k] = (∂J_kᵀ s)_j
        V = dJ.transpose(0, 2, 1) @ Nv  # V[i, k] = (∂J_k N v)_i
        return A, -(A @ U + BJp @ V)


#: Objectives by name (:func:`make_objective`).
OBJECTIVE_NAMES: dict[str, str] = {
    "manipulability_absolute": "w = √det(J_φ J_φᵀ), J_φ = J S⁻¹ (absolute link angles; the paper's Sim. 2)",
    "manipulability_joint": "w = √det(J Jᵀ) (joint-angle Jacobian)",
}

#: Null-space bases by name (:func:`make_null_space`).
NULL_SPACE_NAMES: dict[str, str] = {
    "partitioned": "(24) A = [−J₂ᵀJ₁⁻ᵀ | I_r]",
    "projected": "A = B(I − J⁺J), B an orthonormal null-space basis at a reference pose",
}


def make_objective(name: str, kinematics: TaskKinematics | None = None) -> KinematicObjective:
    """The objective called ``name`` (one of :data:`OBJECTIVE_NAMES`); these need no ``kinematics``."""
    if name == "manipulability_absolute":
        return Manipulability("absolute")
    if name == "manipulability_joint":
        return Manipulability("joint")
    raise ValueError(f"unknown objective {name!r}; one of {', '.join(OBJECTIVE_NAMES)}")


def make_null_space(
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
    if name == "projected":
        if kinematics is None or reference is None:
            raise ValueError("the 'projected' null space needs the kinematics and a reference pose θ_ref")
        return ProjectedNullspace.at_pose(kinematics, reference)
    raise ValueError(f"unknown null space {name!r}; one of {', '.join(NULL_SPACE_NAMES)}")


# ----------------------------------------------------------------------------------------------------------
# The constraint g = A ∂G/∂θ (23) and its Jacobian.
# ----------------------------------------------------------------------------------------------------------


@dataclass
class ConstraintValue:
    """g(θ) = A ∂G/∂θ (r,) and everything computed on the way at one θ."""

    g: np.ndarray
    dg_dtheta: np.ndarray | None
    A: np.ndarray
    objective: ObjectiveValue
    state: ChainState


class OptimalityConstraint:
    """The kinematic constraint (17) with g(θ) = A(θ) ∂G/∂θ (23), ψ_d = 0 at a constrained maximum of G.

    ∂g/∂θ = (∂A/∂θ) ∂G/∂θ + A ∂²G/∂θ² (r×n) is exact (analytic). Model-free: kinematics only.

    Args:
        kinematics: the arm's task kinematics (constraint frame C).
        objective: G(θ) to be maximized.
        null_space: the basis A, or its name (:data:`NULL_SPACE_NAMES`); default :class:`PartitionedNullspace`
            (24), as in the paper.
        reference: θ_ref [rad] for ``null_space="projected"``.
    """

    def __init__(
        self,
        kinematics: TaskKinematics | SerialChainKinematics,
        objective: KinematicObjective,
        null_space: NullspaceBasis | str | None = None,
        reference: Sequence[float] | np.ndarray | None = None,
    ) -> None:
        self.chain = (
            kinematics if isinstance(kinematics, SerialChainKinematics) else SerialChainKinematics(kinematics)
        )
        self.objective = objective
        if null_space is None:
            null_space = PartitionedNullspace()
        elif isinstance(null_space, str):
            null_space = make_null_space(null_space, self.chain, reference)
        self.null_space = null_space
        self.n = self.chain.n
        self.m = self.chain.m
        self.r = self.n - self.m
        if self.r < 1:
            raise ValueError(
                f"the constraint g needs a redundant arm (n > m), got n = {self.n}, m = {self.m}"
            )

    def evaluate(self, q: np.ndarray, jacobian: bool = True) -> ConstraintValue:
        """g and (if ``jacobian``) ∂g/∂θ at θ = q, from one kinematics evaluation."""
        state = self.chain.evaluate(q)
        obj = self.objective.evaluate(state, order=2 if jacobian else 1)
        if jacobian:
            A, dAg = self.null_space.derivative_times(state.J, state.dJ, obj.grad)
            return ConstraintValue(A @ obj.grad, dAg + A @ obj.hess, A, obj, state)
        A = self.null_space.matrix(state.J)
        return ConstraintValue(A @ obj.grad, None, A, obj, state)

    def __call__(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(g (r,), ∂g/∂θ (r×n)) at θ = q."""
        c = self.evaluate(q)
        return c.g, c.dg_dtheta


def constraint_and_jacobian(
    kinematics: TaskKinematics | SerialChainKinematics,
    objective: KinematicObjective,
    q: np.ndarray,
    null_space: NullspaceBasis | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """(g, ∂g/∂θ) of (23) at θ = q: g = A ∂G/∂θ (r,), ∂g/∂θ (r×n). Builds the helpers on each call; in a loop
    keep an :class:`OptimalityConstraint` instead."""
    return OptimalityConstraint(kinematics, objective, null_space)(q)


# ----------------------------------------------------------------------------------------------------------
# Optimal configuration (29) and w_max along a path.
# ----------------------------------------------------------------------------------------------------------


class DidNotConvergeError(RuntimeError):
    """The optimal-configuration search did not converge."""


@dataclass
class OptimalConfiguration:
    """Result of :func:`optimal_configuration`.

    Attributes:
        theta: θ* (n,) [rad].
        g_norm: ‖g(θ*)‖ with the chosen basis A.
        tip_error: ‖f(θ*) − y*‖ [m].
        objective: G(θ*).
        flow_steps: Euler steps of (29); newton_steps: Newton iterations after it.
        converged: whether ‖g‖ ≤ g_tol, the tip error ≤ tip_tol and θ* is a local maximum.
        reduced_hessian_eigenvalues: eigenvalues of Zᵀ(∂²G/∂θ² − Σ λ_i ∂²f_i/∂θ²)Z on null(J) (λ the Lagrange
            multipliers of (22)); all ≤ 0 at a local maximum.
        saddle_escapes: how often a saddle was left along an ascending direction.
        message: what happened.
    """

    theta: np.ndarray
    g_norm: float
    tip_error: float
    objective: float
    flow_steps: int
    newton_steps: int
    converged: bool
    reduced_hessian_eigenvalues: np.ndarray = field(default_factory=lambda: np.zeros(0))
    saddle_escapes: int = 0
    message: str = ""

    @property
    def iterations(self) -> int:
        return self.flow_steps + self.newton_steps

    @property
    def is_local_max(self) -> bool:
        return _is_local_max(self.reduced_hessian_eigenvalues)


def _reduced_hessian(state: ChainState, obj: ObjectiveValue) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues and (joint-space) eigenvectors of Zᵀ(∂²G/∂θ² − Σ_i λ_i ∂²f_i/∂θ²)Z on null(J)."""
    J = state.J
    lam = np.linalg.lstsq(J.T, obj.grad, rcond=None)[0]  # ∂G/∂θ = Jᵀλ (22)
    hessL = obj.hess - np.tensordot(lam, state.dJ, axes=(0, 0))  # ∂²f_i/∂θ_j∂θ_k = dJ[i, j, k]
    Z = np.linalg.svd(J)[2][J.shape[0] :].T
    ev, vec = np.linalg.eigh(Z.T @ (0.5 * (hessL + hessL.T)) @ Z)
    return ev, Z @ vec


def _is_local_max(ev: np.ndarray) -> bool:
    return bool(ev.size and np.all(ev <= 1e-9 * max(1.0, float(np.max(np.abs(ev))))))


def optimal_configuration(
    kinematics: TaskKinematics | SerialChainKinematics,
    objective: KinematicObjective,
    y_target: Sequence[float] | np.ndarray,
    theta0: Sequence[float] | np.ndarray,
    *,
    null_space: NullspaceBasis | None = None,
    step: float = 0.2,
    task_gain: float = 2.5,
    max_step_norm: float = 0.1,
    flow_tol: float = 1e-4,
    max_flow_steps: int = 20000,
    newton: bool = True,
    g_tol: float = 1e-10,
    tip_tol: float = 1e-10,
    max_newton_steps: int = 30,
    max_saddle_escapes: int = 3,
    saddle_step: float = 0.05,
    raise_on_failure: bool = True,
) -> OptimalConfiguration:
    """Maximize G(θ) subject to f(θ) = y* (20): integrate (29) with a tip correction, then polish with Newton.

    Flow (explicit Euler, pseudo-time step ``step``): θ̇ = [I − J⁺J] ∂G/∂θ + J⁺ K (y* − f(θ)), K =
    ``task_gain`` [1/s], each step's ‖Δθ‖ clipped to ``max_step_norm`` [rad]; it stops when
    ‖[I − J⁺J]∂G/∂θ‖ ≤ ``flow_tol`` and ‖y* − f‖ ≤ ``flow_tol``. Newton then solves [f(θ) − y*; g(θ)] = 0
    (n equations in n unknowns, Jacobian [J; ∂g/∂θ]) until ‖g‖ ≤ ``g_tol`` and ‖f − y*‖ ≤ ``tip_tol``.
    Newton converges to any stationary point; if the reduced Hessian of the Lagrangian has a positive
    eigenvalue there (a saddle, met near bifurcations where the flow is slow), the pose is moved by
    ``saddle_step`` [rad] along that eigenvector and the flow resumed, at most ``max_saddle_escapes`` times.

    Args:
        kinematics: the arm's task kinematics; y* is in its constraint-frame coordinates [m].
        objective: G(θ).
        y_target: y* (m,) [m].
        theta0: starting pose (n,) [rad]; the tip need not be at y* (the correction moves it there).
        null_space: A used for g (default (24)).
        newton: polish with Newton (else stop after the flow; convergence is then judged on the flow alone).
        raise_on_failure: raise :class:`DidNotConvergeError` instead of returning ``converged=False``.

    Returns:
        :class:`OptimalConfiguration`; ``converged`` requires ‖g‖ ≤ ``g_tol``, the tip error ≤ ``tip_tol``
        and (with Newton) a local maximum.
    """
    constraint = OptimalityConstraint(kinematics, objective, null_space)
    chain = constraint.chain
    y_star = np.asarray(y_target, dtype=float)
    q = np.array(theta0, dtype=float)
    if y_star.shape != (chain.m,) or not np.all(np.isfinite(y_star)):
        raise ValueError(f"tip target y* must be {chain.m} finite numbers, got {y_target!r}")
    if q.shape != (chain.n,) or not np.all(np.isfinite(q)):
        raise ValueError(f"starting pose θ0 must be {chain.n} finite numbers, got {theta0!r}")
    if not (step > 0 and task_gain > 0 and max_step_norm > 0):
        raise ValueError("step, task_gain and max_step_norm must be positive")

    def flow(q: np.ndarray) -> tuple[np.ndarray, bool, int]:
        for k in range(1, max_flow_steps + 1):
            state = chain.evaluate(q)
            grad = objective.evaluate(state, order=1).grad
            J = state.J
            Jp = np.linalg.solve(J @ J.T, J).T
            proj_grad = grad - Jp @ (J @ grad)
            e = y_star - state.y
            if np.linalg.norm(proj_grad) <= flow_tol and np.linalg.norm(e) <= flow_tol:
                return q, True, k
            dq = step * (proj_grad + task_gain * (Jp @ e))
            nrm = np.linalg.norm(dq)
            if nrm > max_step_norm:
                dq *= max_step_norm / nrm
            q = q + dq
        return q, False, max_flow_steps

    def polish(q: np.ndarray) -> tuple[np.ndarray, ConstraintValue, int]:
        c = constraint.evaluate(q)
        res = np.concatenate([c.state.y - y_star, c.g])
        k = 0
        while k < max_newton_steps and not (
            np.linalg.norm(c.g) <= g_tol and np.linalg.norm(res[: chain.m]) <= tip_tol
        ):
            dq = -np.linalg.solve(np.vstack([c.state.J, c.dg_dtheta]), res)
            # Backtracking on the residual norm keeps Newton in the basin the flow has found.
            t, r0 = 1.0, np.linalg.norm(res)
            while True:
                c_new = constraint.evaluate(q + t * dq)
                res_new = np.concatenate([c_new.state.y - y_star, c_new.g])
                if np.linalg.norm(res_new) < r0 or t < 1e-4:
                    break
                t *= 0.5
            q, c, res = q + t * dq, c_new, res_new
            k += 1
        return q, c, k

    flow_steps = newton_steps = escapes = 0
    eig = np.zeros(0)
    while True:
        q, flow_ok, k = flow(q)
        flow_steps += k
        if not newton:
            c = constraint.evaluate(q, jacobian=False)
            break
        q, c, k = polish(q)
        newton_steps += k
        g_norm = float(np.linalg.norm(c.g))
        tip_err = float(np.linalg.norm(c.state.y - y_star))
        if not (g_norm <= g_tol and tip_err <= tip_tol):
            break
        eig, vec = _reduced_hessian(c.state, c.objective)
        if _is_local_max(eig) or escapes >= max_saddle_escapes:
            break
        q = q + saddle_step * vec[:, -1]  # ascend along the eigenvector of the largest eigenvalue
        escapes += 1

    g_norm = float(np.linalg.norm(c.g))
    tip_err = float(np.linalg.norm(c.state.y - y_star))
    message = "" if flow_ok else f"flow (29) did not reach ‖(I − J⁺J)∂G/∂θ‖ ≤ {flow_tol:g}; "
    if newton:
        solved = g_norm <= g_tol and tip_err <= tip_tol
        converged = solved and _is_local_max(eig)
    else:
        solved = converged = flow_ok
    if not solved:
        message += (
            f"did not converge: ‖g‖ = {g_norm:.3g} (tol {g_tol:g}), "
            f"tip error {tip_err:.3g} m (tol {tip_tol:g})"
        )
    elif not converged:
        message += (
            f"did not converge to a maximum: a stationary point with reduced-Hessian eigenvalues {eig} "
            f"after {escapes} saddle escapes"
        )
    else:
        message += "converged" + (f" after {escapes} saddle escapes" if escapes else "")
    result = OptimalConfiguration(
        theta=q.copy(),
        g_norm=g_norm,
        tip_error=tip_err,
        objective=float(c.objective.G),
        flow_steps=flow_steps,
        newton_steps=newton_steps,
        converged=converged,
        reduced_hessian_eigenvalues=eig,
        saddle_escapes=escapes,
        message=message,
    )
    if not converged and raise_on_failure:
        raise DidNotConvergeError(f"optimal_configuration from θ0 = {np.asarray(theta0)}: {message}")
    return result


@dataclass
class ObjectiveProfile:
    """Result of :func:`max_manipulability_along`.

    Attributes:
        targets: tip targets y* (N×m) [m].
        values: G_max along the path from continuation (N,).
        thetas: the optima (N×n) [rad].
        multistart_values: the best G found by multi-start at each checked point (N,), NaN where unchecked
            or where no start converged.
        multistart_larger: where multi-start found a G larger than the continuation's (N,) bool.
        multistart_thetas: the poses of ``multistart_values`` (N×n), NaN where none.
    """

    targets: np.ndarray
    values: np.ndarray
    thetas: np.ndarray
    multistart_values: np.ndarray
    multistart_larger: np.ndarray
    multistart_thetas: np.ndarray

    @property
    def any_larger(self) -> bool:
        return bool(np.any(self.multistart_larger))

    @property
    def best_values(self) -> np.ndarray:
        """The larger of the continuation's and multi-start's G at each target (N,): the w_max estimate."""
        return np.where(self.multistart_larger, self.multistart_values, self.values)

    @property
    def best_thetas(self) -> np.ndarray:
        """The poses of :attr:`best_values` (N×n) [rad]."""
        return np.where(self.multistart_larger[:, None], self.multistart_thetas, self.thetas)


def max_manipulability_along(
    kinematics: TaskKinematics | SerialChainKinematics,
    objective: KinematicObjective,
    targets: Sequence[Sequence[float]] | np.ndarray,
    theta0: Sequence[float] | np.ndarray,
    *,
    num_starts: int = 3,
    check_every: int = 1,
    seed: int = 0,
    rtol: float = 1e-7,
    **options: float | int | bool,
) -> ObjectiveProfile:
    """G_max(y*) along a path of tip targets (Figure 3d, w_max(x) at targets (x, 0)), by continuation.

    The first optimum starts from ``theta0``; each next one from the previous optimum. Every
    ``check_every``-th point is re-solved from ``num_starts`` random poses (uniform in (−π, π]ⁿ, seeded) and
    the best value found is compared with the continuation's (relative tolerance ``rtol``). Continuation
    can stay on a branch of local maxima (see the report of issue 4: it does for the absolute-angle measure
    of the four-link arm at some x); :attr:`ObjectiveProfile.best_values` takes the larger of the two.

    Args:
        kinematics: the arm's task kinematics (constraint frame coordinates for the targets).
        objective: G(θ), e.g. :class:`Manipulability`.
        targets: tip targets y* (N×m) [m], e.g. ``[[x, 0.0] for x in xs]``.
        theta0: starting pose for the first target [rad].
        options: passed to :func:`optimal_configuration`.

    Raises:
        DidNotConvergeError: if the continuation fails at some target.
    """
    chain = kinematics if isinstance(kinematics, SerialChainKinematics) else SerialChainKinematics(kinematics)
    Y = np.atleast_2d(np.asarray(targets, dtype=float))
    if Y.ndim != 2 or Y.shape[1] != chain.m:
        raise ValueError(f"targets must be N×{chain.m}, got shape {Y.shape}")
    rng = np.random.default_rng(seed)
    N = Y.shape[0]
    values = np.empty(N)
    thetas = np.empty((N, chain.n))
    ms_values = np.full(N, np.nan)
    ms_thetas = np.full((N, chain.n), np.nan)
    larger = np.zeros(N, dtype=bool)
    q = np.asarray(theta0, dtype=float)
    for i, y in enumerate(Y):
        res = optimal_configuration(chain, objective, y, q, **options)
        values[i], thetas[i], q = res.objective, res.theta, res.theta
        if num_starts > 0 and check_every > 0 and i % check_every == 0:
            best, best_theta = -np.inf, None
            for _ in range(num_starts):
                start = rng.uniform(-np.pi, np.pi, chain.n)
                try:
                    r = optimal_configuration(chain, objective, y, start, raise_on_failure=False, **options)
                except ValueError:  # a start that passes a singularity
                    continue
                if r.converged and r.objective > best:
                    best, best_theta = r.objective, r.theta
            if best_theta is not None:
                ms_values[i], ms_thetas[i] = best, best_theta
                larger[i] = best > values[i] + rtol * max(1.0, abs(values[i]))
    return ObjectiveProfile(Y, values, thetas, ms_values, larger, ms_thetas)
