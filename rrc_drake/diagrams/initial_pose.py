"""θ(0) from a tool pose: inverse kinematics within the joint limits, nearest to a seed.

A user bringing up an arm knows where the tool should start ("10 cm above the table, pointing down"), not
the joint angles. ``theta0: {tool_position: [x, y, z], tool_rpy: [r, p, y], seed: [...]}``
(:class:`~rrc_drake.scenario.schema.ToolPose`) is solved here with pydrake's ``InverseKinematics``:

- the tip point E (``plant.tip``: its frame's origin plus the offset, the project's frame
  :data:`~rrc_drake.plant.arm_model.TIP_FRAME_NAME`) at ``tool_position`` in world, a position constraint;
- with ``tool_rpy``, the tip frame's orientation R* = RollPitchYaw(tool_rpy): two more points of the tip frame
  (E + L x̂ and E + L ŷ, L = :data:`AXIS_POINT_LENGTH`) at their places. Three points fix the pose with
  well-conditioned equality constraints; Drake's ``AddOrientationConstraint`` with a zero angle bound is a
  degenerate inequality (trace R ≥ 3) at which the solver stops 1e-5 rad short and away from the optimum;
- the model's joint limits (``with_joint_limits``), and seed ± π for a revolute joint (:func:`search_box`);
  the cost ‖θ − seed‖², the seed being ``seed`` or the centres of the joint ranges (0 for an unbounded
  joint);
- solved by ``pydrake.solvers.Solve`` from the seed, then from the range centres and a few fixed points inside
  the limits until one succeeds; then a few Gauss–Newton steps on the pose residual (minimum-norm, Drake's
  Jacobian) take the solver's ~1e-7 m feasibility down to round-off. A solution is accepted only if E is
  within :data:`POSITION_TOLERANCE` of the target, the orientation within :data:`ANGLE_TOLERANCE`, and θ
  within the limits; else the scenario is refused with the closest miss.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from pydrake.math import RollPitchYaw, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable, RevoluteJoint
from pydrake.solvers import Solve

from rrc_drake.console import shown
from rrc_drake.diagrams.loop_parts import MakeObjective
from rrc_drake.kinematics import TaskKinematics, rotation_vector
from rrc_drake.objectives import DidNotConvergeError, optimal_configuration
from rrc_drake.plant.arm_and_wall import MakeControllerPlant
from rrc_drake.plant.arm_model import TIP_FRAME_NAME
from rrc_drake.scenario.errors import ScenarioError
from rrc_drake.scenario.schema import Scenario, ToolPose, wall_surface_coordinates
from rrc_drake.systems.trajectory import DesiredTrajectory

if TYPE_CHECKING:  # imported where a tool pose is solved: pydrake's IK module (and pydrake.planning, which
    # it loads) cost about 4 MB of resident memory in every process that imports this one
    from pydrake.multibody.inverse_kinematics import InverseKinematics

__all__ = [
    "initial_configuration",
    "joint_range_centres",
    "pose_residual",
    "scenario_kinematics",
    "search_box",
    "solve_tool_pose",
    "task_start",
]

#: The distance [m] of the two extra points of the tip frame that fix its orientation.
AXIS_POINT_LENGTH = 0.1
#: The largest accepted distance [m] of E from tool_position.
POSITION_TOLERANCE = 1e-9
#: The largest accepted angle [rad] between the tip frame and RollPitchYaw(tool_rpy).
ANGLE_TOLERANCE = 1e-9
#: How far [rad] θ may lie beyond a joint limit (round-off of the solver).
LIMIT_TOLERANCE = 1e-9
#: Starting points tried before the pose is refused (the seed, the range centres, fixed points).
STARTS = 8
#: Gauss–Newton steps after the solver.
POLISH_STEPS = 8


def joint_range_centres(plant: MultibodyPlant) -> np.ndarray:
    """The centres of the joint ranges (n,) [rad]; 0 for a joint that is unbounded on a side."""
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    finite = np.isfinite(lower) & np.isfinite(upper)
    return np.where(finite, 0.5 * (lower + upper), np.clip(0.0, lower, upper))


def _target(pose: ToolPose) -> tuple[np.ndarray, np.ndarray | None]:
    p = np.asarray(pose.tool_position, dtype=float)
    R = (
        RotationMatrix(RollPitchYaw(np.asarray(pose.tool_rpy, dtype=float))).matrix()
        if pose.tool_rpy
        else None
    )
    return p, R


def pose_residual(plant: MultibodyPlant, context, pose: ToolPose, theta: np.ndarray) -> tuple[float, float]:
    """(|E − tool_position| [m], the angle of R_WE R*ᵀ [rad], 0 without tool_rpy) at θ."""
    p, R = _target(pose)
    plant.SetPositions(context, np.asarray(theta, dtype=float))
    X = plant.GetFrameByName(TIP_FRAME_NAME).CalcPoseInWorld(context)
    angle = float(np.linalg.norm(rotation_vector(X.rotation().matrix() @ R.T))) if R is not None else 0.0
    return float(np.linalg.norm(X.translation() - p)), angle


def search_box(plant: MultibodyPlant, seed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) [rad] of the search: the joint limits, and for a revolute joint also seed ± π.

    A revolute joint's angles repeat every 2π, so seed ± π holds every configuration; without it, a model
    with no real limits (the paper's URDF says ±1e6 rad) lets the solver wander to θ ~ 1e5 rad.
    """
    lower, upper = plant.GetPositionLowerLimits().copy(), plant.GetPositionUpperLimits().copy()
    for index in plant.GetJointIndices():
        joint = plant.get_joint(index)
        if isinstance(joint, RevoluteJoint):
            i = joint.position_start()
            lower[i] = max(lower[i], seed[i] - np.pi)
            upper[i] = min(upper[i], seed[i] + np.pi)
    return lower, upper


def _program(plant: MultibodyPlant, pose: ToolPose, seed: np.ndarray) -> InverseKinematics:
    tip, world = plant.GetFrameByName(TIP_FRAME_NAME), plant.world_frame()
    from pydrake.multibody.inverse_kinematics import InverseKinematics

    p, R = _target(pose)
    ik = InverseKinematics(plant, with_joint_limits=True)
    points = [np.zeros(3)]
    if R is not None:
        points += [AXIS_POINT_LENGTH * np.eye(3)[0], AXIS_POINT_LENGTH * np.eye(3)[1]]
    for p_EQ in points:
        p_WQ = p + (R @ p_EQ if R is not None else 0.0)
        ik.AddPositionConstraint(tip, p_EQ, world, p_WQ, p_WQ)
    ik.get_mutable_prog().AddQuadraticErrorCost(np.eye(plant.num_positions()), seed, ik.q())
    ik.get_mutable_prog().AddBoundingBoxConstraint(*search_box(plant, seed), ik.q())
    return ik


def _polish(plant: MultibodyPlant, context, pose: ToolPose, theta: np.ndarray) -> np.ndarray:
    """Gauss–Newton on [E − p*; rotvec(R_WE R*ᵀ)] with the minimum-norm step (the pose is an equality)."""
    p, R = _target(pose)
    tip, world = plant.GetFrameByName(TIP_FRAME_NAME), plant.world_frame()
    q = theta.copy()
    for _ in range(POLISH_STEPS):
        plant.SetPositions(context, q)
        X = tip.CalcPoseInWorld(context)
        Js = plant.CalcJacobianSpatialVelocity(
            context, JacobianWrtVariable.kQDot, tip, np.zeros(3), world, world
        )
        r, J = X.translation() - p, Js[3:]
        if R is not None:
            r = np.concatenate([r, rotation_vector(X.rotation().matrix() @ R.T)])
            J = np.vstack([J, Js[:3]])
        if np.linalg.norm(r) < 1e-14:
            break
        q = q - np.linalg.lstsq(J, r, rcond=None)[0]
    return q


def _starts(plant: MultibodyPlant, seed: np.ndarray) -> list[np.ndarray]:
    """The seed, the range centres, then fixed points spread inside the search box (reproducible)."""
    lower, upper = search_box(plant, seed)
    lo, hi = np.where(np.isfinite(lower), lower, seed - 1.0), np.where(np.isfinite(upper), upper, seed + 1.0)
    rng = np.random.default_rng(0)
    spread = [lo + (hi - lo) * rng.uniform(0.1, 0.9, lo.size) for _ in range(STARTS - 2)]
    return [seed, np.clip(joint_range_centres(plant), lo, hi), *spread]


def solve_tool_pose(plant: MultibodyPlant, pose: ToolPose) -> np.ndarray:
    """θ within the joint limits with the tip at ``pose``, nearest to its seed (module docstring).

    Args:
        plant: a finalized plant of the arm with the tip frame (``MakeControllerPlant``).

    Raises:
        ScenarioError: naming theta0, if no θ within the limits reaches the pose (with the closest miss).
    """
    n = plant.num_positions()
    seed = np.asarray(pose.seed, dtype=float) if len(pose.seed) else joint_range_centres(plant)
    if seed.shape != (n,):
        raise ScenarioError(f"theta0.seed must be {n} numbers (one per joint), got {pose.seed!r}")
    lower, upper = search_box(plant, seed)
    context = plant.CreateDefaultContext()
    ik = _program(plant, pose, seed)
    best: tuple[float, float] | None = None
    for start in _starts(plant, seed):
        result = Solve(ik.prog(), start)
        q = _polish(plant, context, pose, result.GetSolution(ik.q()))
        miss = pose_residual(plant, context, pose, q)
        inside = bool(np.all(q >= lower - LIMIT_TOLERANCE) and np.all(q <= upper + LIMIT_TOLERANCE))
        if inside and miss[0] <= POSITION_TOLERANCE and miss[1] <= ANGLE_TOLERANCE:
            return np.clip(q, lower, upper)
        if inside and (best is None or sum(miss) < sum(best)):
            best = miss
    rpy = f" with tool_rpy {shown(pose.tool_rpy)}" if pose.tool_rpy else ""
    closest = f"; the closest found misses by {best[0]:.3g} m and {best[1]:.3g} rad" if best else ""
    raise ScenarioError(
        f"theta0: no θ within the model's joint limits puts the tip at tool_position "
        f"{shown(pose.tool_position)}{rpy} ({STARTS} starts){closest}: move it into the arm's workspace"
    )


def initial_configuration(scenario: Scenario) -> np.ndarray:
    """θ(0): the scenario's vector, or (for "optimal") the maximizer of (29) at the trajectory's start, or
    (for a :class:`~rrc_drake.scenario.schema.ToolPose`) the inverse kinematics of the tool pose.

    Raises:
        ScenarioError: if (29) cannot be solved from ``theta0_start`` (singular pose, no convergence), or
            no θ within the joint limits reaches the tool pose.
    """
    if isinstance(scenario.theta0, ToolPose):  # inverse kinematics within the joint limits
        return solve_tool_pose(MakeControllerPlant(scenario.plant), scenario.theta0)
    try:
        return _initial_configuration(scenario)
    except (ValueError, np.linalg.LinAlgError, DidNotConvergeError) as e:
        raise ScenarioError(f"theta0: 'optimal' from theta0_start: {str(e).strip().splitlines()[0]}") from e


def scenario_kinematics(scenario: Scenario, theta_reference: np.ndarray | None = None) -> TaskKinematics:
    """The task kinematics of ``scenario`` on its own controller plant (kinematics only: positions)."""
    plant = MakeControllerPlant(scenario.plant)
    return TaskKinematics(plant, TIP_FRAME_NAME, scenario.task_frame, theta_reference)


def _initial_configuration(scenario: Scenario) -> np.ndarray:
    if not isinstance(scenario.theta0, str):
        return np.asarray(scenario.theta0, dtype=float)
    start = np.asarray(scenario.theta0_start, dtype=float)
    kin = scenario_kinematics(scenario, start)
    config = next(c for c in scenario.controllers.values() if c.map == "constrained")
    objective = MakeObjective(config, kin, start)
    result = optimal_configuration(kin, objective, task_start(scenario), start)
    return result.theta


def task_start(scenario: Scenario) -> np.ndarray:
    """y at t = 0 (m): the trajectory's start x_d(0), the held orientation (x_o = 0), the tip on the wall
    surface (the force-subspace coordinates of a point of the wall, in C)."""
    frame = scenario.task_frame
    x_d0 = DesiredTrajectory(frame.l_p, frame.j, scenario.trajectory).x_d(0.0)
    return np.concatenate([x_d0, np.zeros(frame.l_o), wall_surface_coordinates(scenario)])
