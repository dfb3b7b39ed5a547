"""Kinematic objectives G(θ), the null-space constraint g = A ∂G/∂θ (23)–(24), optimal configurations (29).

Everything here is kinematics only (docs/paper.md): joint axes, the tip Jacobian and its derivatives. No mass,
inertia, friction or contact parameter is read, so the model-free controller may use all of it.

Modules, each importing only the ones before it:

- :mod:`~rrc_drake.objectives.tensors`: exact derivative tensors of a serial revolute chain's tip
  kinematics, :class:`ChainState`, :class:`SerialChainKinematics` (and the array layouts used throughout).
- :mod:`~rrc_drake.objectives.measures`: objectives G(θ) (:class:`Manipulability`, ...),
  :func:`objective_named`.
- :mod:`~rrc_drake.objectives.null_space`: null-space bases A(θ), :func:`null_space_named`.
- :mod:`~rrc_drake.objectives.constraint`: g = A ∂G/∂θ (23) and ∂g/∂θ, :class:`OptimalityConstraint`.
- :mod:`~rrc_drake.objectives.optimal`: :func:`optimal_configuration` (29), :func:`max_manipulability_along`.

May import: rrc_drake.kinematics and rrc_drake.kernels.
"""

from rrc_drake.objectives.constraint import ConstraintValue, OptimalityConstraint, constraint_and_jacobian
from rrc_drake.objectives.measures import (
    OBJECTIVE_NAMES,
    JointRangeObjective,
    KinematicObjective,
    Manipulability,
    ObjectiveValue,
    PostureObjective,
    WeightedSum,
    objective_named,
    planar_absolute_angle_transform,
)
from rrc_drake.objectives.null_space import (
    NULL_SPACE_NAMES,
    NullspaceBasis,
    PartitionedNullspace,
    ProjectedNullspace,
    null_space_named,
)
from rrc_drake.objectives.optimal import (
    DidNotConvergeError,
    ObjectiveProfile,
    OptimumResult,
    max_manipulability_along,
    optimal_configuration,
)
from rrc_drake.objectives.tensors import (
    ChainState,
    SerialChainKinematics,
    tip_derivative_tensors,
    tip_jacobian_derivatives,
)

# Private helpers re-exported for tests/test_objectives.py.
from rrc_drake.objectives.tensors import _contract_second_derivatives as _contract_second_derivatives
from rrc_drake.objectives.tensors import _skew as _skew

__all__ = [
    "NULL_SPACE_NAMES",
    "OBJECTIVE_NAMES",
    "ChainState",
    "ConstraintValue",
    "DidNotConvergeError",
    "JointRangeObjective",
    "KinematicObjective",
    "Manipulability",
    "NullspaceBasis",
    "ObjectiveProfile",
    "ObjectiveValue",
    "OptimalityConstraint",
    "OptimumResult",
    "PartitionedNullspace",
    "PostureObjective",
    "ProjectedNullspace",
    "SerialChainKinematics",
    "WeightedSum",
    "constraint_and_jacobian",
    "max_manipulability_along",
    "null_space_named",
    "objective_named",
    "optimal_configuration",
    "planar_absolute_angle_transform",
    "tip_derivative_tensors",
    "tip_jacobian_derivatives",
]
