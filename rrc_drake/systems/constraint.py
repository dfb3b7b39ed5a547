"""The kinematic constraint (17), ψ = g(θ), with g = A ∂G/∂θ (23): the signals that the constrained map (18)
and the constraint law (19) read.

Inputs: ``joint_state`` (2n, [θ; θ̇] [rad, rad/s]). Outputs:

- ``psi`` (r) = g(θ) = A(θ) ∂G/∂θ [units of G per rad]
- ``psidot`` (r) = (∂g/∂θ) θ̇ [units of G per rad per s]
- ``dg_dtheta`` (r·n) = ∂g/∂θ, row-major r×n, exact (analytic,
  :class:`~rrc_drake.objectives.OptimalityConstraint`)

Model-free (kinematics only, SPEC §3). g and ∂g/∂θ come from one kinematics evaluation per change of the
input: a cache entry that depends on the ``joint_state`` port only, from which all three outputs are read.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, Context, LeafSystem, ValueProducer

from rrc_drake.kinematics import TaskKinematics
from rrc_drake.objectives import KinematicObjective, NullspaceBasis, OptimalityConstraint


class KinematicConstraint(LeafSystem):
    """ψ = g(θ) = A(θ) ∂G/∂θ (17), (23), its rate (∂g/∂θ) θ̇ and its Jacobian ∂g/∂θ.

    Args:
        kinematics: the arm's task kinematics (constraint frame).
        objective: G(θ) to be maximized (e.g. :class:`~rrc_drake.objectives.Manipulability`).
        null_space: the null-space basis A or its name, "partitioned" (24) (the default) or "projected"
            (:data:`~rrc_drake.objectives.NULL_SPACE_NAMES`).
        reference: θ_ref [rad], the pose at which the "projected" basis is orthonormal (e.g. θ(0)).
    """

    def __init__(
        self,
        kinematics: TaskKinematics,
        objective: KinematicObjective,
        null_space: NullspaceBasis | str | None = None,
        reference: Sequence[float] | np.ndarray | None = None,
    ) -> None:
        super().__init__()
        self.constraint = OptimalityConstraint(kinematics, objective, null_space, reference)
        self.n = self.constraint.n
        self.r = self.constraint.r
        self._joint_state = self.DeclareVectorInputPort(name="joint_state", size=2 * self.n)
        self._cache = self.DeclareCacheEntry(
            description="g and ∂g/∂θ",
            value_producer=ValueProducer(
                allocate=lambda: AbstractValue.Make((np.zeros(self.r), np.zeros((self.r, self.n)))),
                calc=self._calc_constraint,
            ),
            prerequisites_of_calc={self.input_port_ticket(self._joint_state.get_index())},
        )
        deps = {self._cache.ticket()}
        self.DeclareVectorOutputPort(name="psi", size=self.r, calc=self._calc_psi, prerequisites_of_calc=deps)
        self.DeclareVectorOutputPort(
            name="psidot",
            size=self.r,
            calc=self._calc_psidot,
            prerequisites_of_calc={
                self._cache.ticket(),
                self.input_port_ticket(self._joint_state.get_index()),
            },
        )
        self.DeclareVectorOutputPort(
            name="dg_dtheta", size=self.r * self.n, calc=self._calc_dg, prerequisites_of_calc=deps
        )

    def _state(self, context: Context) -> np.ndarray:
        x = self._joint_state.Eval(context)
        if not np.all(np.isfinite(x)):
            raise ValueError(f"{self.get_name()}: input 'joint_state' must be finite, got {x}")
        return x

    def _calc_constraint(self, context: Context, value: AbstractValue) -> None:
        g, dg = self.constraint(self._state(context)[: self.n])
        value.set_value((g, dg))

    def _calc_psi(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(self._cache.Eval(context)[0])

    def _calc_psidot(self, context: Context, output: BasicVector) -> None:
        dg = self._cache.Eval(context)[1]
        output.SetFromVector(dg @ self._joint_state.Eval(context)[self.n :])

    def _calc_dg(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(self._cache.Eval(context)[1].ravel())
