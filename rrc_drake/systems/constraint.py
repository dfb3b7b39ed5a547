"""The kinematic constraint (17), ψ = g(θ), with g = A ∂G/∂θ (23): the signals that the constrained map (18)
and the constraint law (19) read.

Inputs: ``joint_state`` (2n, [θ; θ̇] [rad, rad/s]). Outputs:

- ``psi`` (r) = g(θ) = A(θ) ∂G/∂θ [units of G per rad]
- ``psidot`` (r) = (∂g/∂θ) θ̇ [units of G per rad per s]
- ``dg_dtheta`` (r·n) = ∂g/∂θ, row-major r×n, exact (analytic,
  :class:`~rrc_drake.objectives.OptimalityConstraint`)

Model-free (kinematics only, docs/paper.md). g and ∂g/∂θ come from one kinematics evaluation per change of the
input: :class:`ConstraintSignals` computes [ψ; ψ̇; vec ∂g/∂θ] in one Python output that depends on the
``joint_state`` port only, and :class:`KinematicConstraint` is a small Diagram that cuts it into the three
outputs with a C++ Selector (so reading all three costs one Python callback per sample). The θ-kinematics
come from the :class:`~rrc_drake.kinematics.TaskKinematics` it is given, memoized there, so with the sensor's
kinematics object θ_k is evaluated once per sample for the sensor, the map and the constraint together.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from pydrake.systems.framework import BasicVector, Context, Diagram, DiagramBuilder, LeafSystem

from rrc_drake.kinematics import TaskKinematics
from rrc_drake.objectives import KinematicObjective, NullspaceBasis, OptimalityConstraint
from rrc_drake.systems.sensors import AddSplitOutputs


class ConstraintSignals(LeafSystem):
    """joint_state [θ; θ̇] (2n) → ``signals`` = [ψ (r); ψ̇ (r); vec ∂g/∂θ (r·n)], one evaluation per change.

    The computing part of :class:`KinematicConstraint` (see there for the arguments).
    """

    def __init__(self, constraint: OptimalityConstraint) -> None:
        super().__init__()
        self.constraint = constraint
        self.n = constraint.n
        self.r = constraint.r
        self._joint_state = self.DeclareVectorInputPort(name="joint_state", size=2 * self.n)
        self.DeclareVectorOutputPort(
            name="signals",
            size=self.r * (2 + self.n),
            calc=self._calc_signals,
            prerequisites_of_calc={self._joint_state.ticket()},
        )

    def _calc_signals(self, context: Context, output: BasicVector) -> None:
        x = self._joint_state.Eval(context)
        if not np.isfinite(x).all():
            raise ValueError(f"{self.get_name()}: input 'joint_state' must be finite, got {x}")
        n = self.n
        g, dg = self.constraint(x[:n])
        output.SetFromVector(np.concatenate((g, dg @ x[n:], dg.ravel())))


class KinematicConstraint(Diagram):
    """ψ = g(θ) = A(θ) ∂G/∂θ (17), (23), its rate (∂g/∂θ) θ̇ and its Jacobian ∂g/∂θ.

    Ports: input ``joint_state`` (2n); outputs ``psi`` (r), ``psidot`` (r), ``dg_dtheta`` (r·n, row-major).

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
        builder = DiagramBuilder()
        leaf = builder.AddNamedSystem("constraint_signals", ConstraintSignals(self.constraint))
        builder.ExportInput(leaf.get_input_port(), "joint_state")
        r, n = self.r, self.n
        AddSplitOutputs(builder, leaf.get_output_port(), (("psi", r), ("psidot", r), ("dg_dtheta", r * n)))
        builder.BuildInto(self)
