"""The null-space optimality constraint g = A ∂G/∂θ (23) and its exact Jacobian.

The constraint (23), g = A ∂G/∂θ [units of G per rad], and its exact Jacobian
∂g/∂θ = (∂A/∂θ) ∂G/∂θ + A ∂²G/∂θ² (r×n) come from :class:`OptimalityConstraint` in one kinematics evaluation.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from rrc_drake.kernels import constraint as kernel
from rrc_drake.kinematics import TaskKinematics
from rrc_drake.objectives.measures import (
    JointRangeObjective,
    KinematicObjective,
    Manipulability,
    ObjectiveValue,
    PostureObjective,
    WeightedSum,
    _column_matrix,
)
from rrc_drake.objectives.null_space import (
    NullspaceBasis,
    PartitionedNullspace,
    ProjectedNullspace,
    null_space_named,
)
from rrc_drake.objectives.tensors import ChainState, SerialChainKinematics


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
            null_space = null_space_named(null_space, self.chain, reference)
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


@dataclass
class PackedConstraint:
    """An :class:`OptimalityConstraint`'s constants for the compiled kernel
    :func:`rrc_drake.kernels.constraint.optimality_constraint_terms` (its module docstring has the layout)."""

    S_v: np.ndarray  # (m×3): J = S_v J_W + S_w aᵀ
    S_w: np.ndarray  # (m×3), zeros without orientation rows
    orientation: bool
    terms: np.ndarray  # count × term_size(n)
    count: int
    null_kind: int
    B: np.ndarray  # (r×n) of the projected basis, else empty
    max_condition: float


def pack_constraint(constraint: OptimalityConstraint) -> PackedConstraint | None:
    """The kernel's constants of ``constraint``, or None where the kernel does not cover it (another
    objective or basis class, manipulability with orientation rows): that constraint stays in Python."""
    chain, n = constraint.chain, constraint.n
    objective = constraint.objective
    parts = objective.terms if isinstance(objective, WeightedSum) else [(1.0, objective)]
    rows = []
    for coef, term in parts:
        row = np.zeros(kernel.term_size(n))
        row[1] = coef
        if isinstance(term, Manipulability) and chain.S_w is None:
            row[0], row[2] = kernel.TERM_MANIPULABILITY, term.min_value
            row[3 : 3 + n * n] = _column_matrix(term.measure, n).ravel()
        elif isinstance(term, (PostureObjective, JointRangeObjective)):
            posture = isinstance(term, PostureObjective)
            centre, weights = (term.nominal, term.weights) if posture else (term.mid, term.inv_range2)
            row[0] = kernel.TERM_QUADRATIC
            row[3 + n * n : 3 + n * n + n], row[3 + n * n + n :] = centre, weights
        else:
            return None
        rows.append(row)
    basis = constraint.null_space
    if isinstance(basis, PartitionedNullspace):
        null_kind, B, max_condition = kernel.NULL_PARTITIONED, np.zeros((0, n)), basis.max_condition
    elif isinstance(basis, ProjectedNullspace):
        null_kind, B, max_condition = kernel.NULL_PROJECTED, basis.B, 0.0
    else:
        return None
    orientation = chain.S_w is not None
    S_w = chain.S_w if orientation else np.zeros_like(chain.R_CW)
    return PackedConstraint(
        np.ascontiguousarray(chain.R_CW), np.ascontiguousarray(S_w), orientation, np.concatenate(rows),
        len(rows), null_kind, np.ascontiguousarray(B), max_condition,
    )  # fmt: skip
