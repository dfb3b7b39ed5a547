"""The null-space optimality constraint g = A ∂G/∂θ (23) and its exact Jacobian.

The constraint (23), g = A ∂G/∂θ [units of G per rad], and its exact Jacobian
∂g/∂θ = (∂A/∂θ) ∂G/∂θ + A ∂²G/∂θ² (r×n) come from :class:`OptimalityConstraint` in one kinematics evaluation.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from rrc_drake.kinematics import TaskKinematics
from rrc_drake.objectives.measures import KinematicObjective, ObjectiveValue
from rrc_drake.objectives.null_space import NullspaceBasis, PartitionedNullspace, make_null_space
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
