"""Kinematic objectives G(θ) to be maximized, with exact ∂G/∂θ and ∂²G/∂θ² (array layouts in
:mod:`rrc_drake.objectives.tensors`).

Objectives (the abr_control shape: small interchangeable objects), each giving G, ∂G/∂θ and ∂²G/∂θ²:

- :class:`Manipulability` (28), w = √det(J W Jᵀ) = √det(J̃ J̃ᵀ) with J̃ = J L, W = L Lᵀ. Two conventions
  (docs/manipulability.md): ``"joint"`` L = I (the joint-angle Jacobian), ``"absolute"`` L = S⁻¹ (J_φ = J
  S⁻¹, the Jacobian with respect to the absolute link angles φ = Sθ of a planar serial arm; S
  lower-triangular ones). With Q = J̃J̃ᵀ, P = J̃ᵀQ⁻¹, K_k = ∂J̃/∂θ_k P (m×m), u_k = tr K_k = ∂ln w/∂θ_k::

      ∂w/∂θ_k       = w u_k
      ∂²w/∂θ_k∂θ_q  = w [u_k u_q − tr(K_k K_q) − tr(K_qᵀ Q⁻¹K_k Q) + tr(Q⁻¹ ∂J̃/∂θ_k ∂J̃/∂θ_qᵀ)
                         + tr(∂²J̃/∂θ_k∂θ_q P)]

  The last term is a contraction of ∂²J with a fixed matrix; for n > 12 it is summed in O(n²) without
  forming the n³ tensor (:func:`~rrc_drake.objectives.tensors._contract_second_derivatives`), so n = 32
  stays cheap.

- :class:`JointRangeObjective`, G = −½ Σ ((θ_i − θ_mid,i)/range_i)² (dimensionless).
- :class:`WeightedSum` of objectives.
"""

from __future__ import annotations

import abc
import functools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from rrc_drake.kernels import objectives as kernels
from rrc_drake.kinematics import TaskKinematics
from rrc_drake.objectives.tensors import ChainState


@functools.lru_cache(maxsize=64)
def planar_absolute_angle_transform(n: int) -> np.ndarray:
    """S⁻¹ (n×n): θ = S⁻¹φ for absolute link angles φ = Sθ (S lower-triangular ones); J_φ = J S⁻¹.

    Planar arms only: φ_i = θ_1 + … + θ_i is a link's absolute angle only when all joint axes are parallel.

    Cached per n (read-only), since the constraint evaluates it at every controller sample.
    """
    L = np.eye(n) - np.eye(n, k=-1)
    L.setflags(write=False)
    return L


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
        measure: ``"joint"``: J the joint-angle Jacobian (W = I). ``"absolute"`` (planar arms only): J_φ =
            J S⁻¹, the Jacobian with respect to the absolute link angles of a planar serial arm
            (W = S⁻¹S⁻ᵀ); the paper's Simulation 2 used this one (docs/manipulability.md). The absolute link
            angles φ = Sθ (:func:`planar_absolute_angle_transform`) mean nothing for a spatial chain, where
            this measure is only a weighted ``"joint"`` one; it is not checked.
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
        """w, ∂w/∂θ, ∂²w/∂θ² (the module docstring's formulas) from the compiled kernel
        :func:`rrc_drake.kernels.objectives.manipulability_terms`."""
        n = state.n
        L = _column_matrix(self.measure, n)
        if order >= 2:
            state.require_second_derivatives()
        grad = np.empty(n) if order >= 1 else _EMPTY
        hess = np.empty((n, n)) if order >= 2 else _EMPTY2
        dJ = state.dJ if order >= 1 else np.empty((state.m, n, n))
        w = kernels.manipulability_terms(
            np.ascontiguousarray(state.J),
            np.ascontiguousarray(dJ),
            state.a_c,
            state.J_W_c,
            state.R_c,
            L,
            order,
            grad,
            hess,
        )
        if w < 0.0:  # J̃J̃ᵀ singular
            w = 0.0
        if order == 0:
            return ObjectiveValue(w)
        if w <= self.min_value:
            raise ValueError(
                f"manipulability w = {w:.3g} ≤ {self.min_value:g}: the arm is singular at θ = {state.q}, "
                "where ∂w/∂θ is undefined"
            )
        return ObjectiveValue(w, grad, hess if order >= 2 else None)


_EMPTY = np.empty(0)
_EMPTY2 = np.empty((0, 0))


@functools.lru_cache(maxsize=64)
def _column_matrix(measure: str, n: int) -> np.ndarray:
    """L of the measure: I (joint angles) or S⁻¹ (a planar arm's absolute link angles), n×n."""
    L = np.eye(n) if measure == "joint" else np.ascontiguousarray(planar_absolute_angle_transform(n))
    L.setflags(write=False)
    return L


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


class PostureObjective(KinematicObjective):
    """Posture objective G = −½ Σ_i w_i (θ_i − θ_nom,i)² [rad²·w], maximal at the nominal pose θ_nom.

    The paper's objectives are maximized (20); this is the issue's G = ½ Σ w_i (θ_i − θ_nom,i)² with the sign
    that makes it one. The constraint g = A ∂G/∂θ (23) is the same up to sign either way, so map (18) drives
    the self-motion toward the nominal pose: on an arm under gravity, law (19)'s adaptive terms then take up
    the null-space gravity load with no model.

    Args:
        nominal: θ_nom (n,) [rad].
        weights: w (n,) > 0, or None for all ones.
    """

    def __init__(
        self, nominal: Sequence[float] | np.ndarray, weights: Sequence[float] | np.ndarray | None = None
    ):
        self.nominal = np.array(nominal, dtype=float)
        if self.nominal.ndim != 1 or not np.all(np.isfinite(self.nominal)):
            raise ValueError(f"posture nominal θ_nom must be a vector of finite numbers, got {nominal!r}")
        w = (
            np.ones_like(self.nominal)
            if weights is None or len(weights) == 0
            else np.array(weights, dtype=float)
        )
        if w.shape != self.nominal.shape or not np.all(np.isfinite(w)) or not np.all(w > 0):
            raise ValueError(
                f"posture weights must be {self.nominal.size} positive numbers (one per joint), "
                f"got {weights!r}"
            )
        self.weights = w
        self._hess = -np.diag(w)

    def evaluate(self, state: ChainState, order: int = 2) -> ObjectiveValue:
        if state.q.shape != self.nominal.shape:
            raise ValueError(
                f"PostureObjective was built for n = {self.nominal.size}, got θ of size {state.q.size}"
            )
        e = state.q - self.nominal
        G = -0.5 * float(e @ (self.weights * e))
        grad = -self.weights * e if order >= 1 else None
        return ObjectiveValue(G, grad, self._hess.copy() if order >= 2 else None)


#: Objectives by name (:func:`objective_named`).
OBJECTIVE_NAMES: dict[str, str] = {
    "manipulability_absolute": "w = √det(J_φ J_φᵀ), J_φ = J S⁻¹ (planar arms: absolute link angles; the "
    "paper's Sim. 2)",
    "manipulability_joint": "w = √det(J Jᵀ) (joint-angle Jacobian)",
    "posture": "G = −½ Σ w_i (θ_i − θ_nom,i)², θ_nom = θ(0) by default (weights, nominal)",
    "joint_limits": "G = −½ Σ ((θ_i − θ_mid,i)/range_i)², from the model's joint limits",
}


def objective_named(
    name: str,
    kinematics: TaskKinematics | None = None,
    *,
    nominal: Sequence[float] | np.ndarray | None = None,
    weights: Sequence[float] | np.ndarray | None = None,
) -> KinematicObjective:
    """The objective called ``name`` (one of :data:`OBJECTIVE_NAMES`).

    Args:
        kinematics: the arm (``joint_limits`` reads its plant's position limits, which must be finite).
        nominal: θ_nom of ``posture`` [rad] (the caller passes θ(0) by default).
        weights: w of ``posture`` (None or empty: ones).
    """
    if name == "manipulability_absolute":
        return Manipulability("absolute")
    if name == "manipulability_joint":
        return Manipulability("joint")
    if name == "posture":
        if nominal is None:
            raise ValueError("the 'posture' objective needs a nominal pose θ_nom")
        return PostureObjective(nominal, weights)
    if name == "joint_limits":
        if kinematics is None:
            raise ValueError("the 'joint_limits' objective needs the arm's kinematics (its joint limits)")
        plant = kinematics.plant
        lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
        if not (np.all(np.isfinite(lower)) and np.all(np.isfinite(upper))):
            raise ValueError(
                "the 'joint_limits' objective needs finite joint limits in the model, got "
                f"lower={lower.tolist()}, upper={upper.tolist()}"
            )
        return JointRangeObjective(lower, upper)
    raise ValueError(f"unknown objective {name!r}; one of {', '.join(OBJECTIVE_NAMES)}")
