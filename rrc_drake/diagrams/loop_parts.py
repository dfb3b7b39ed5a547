"""The parts every closed-loop builder shares: the built loop's handles and the controller's pieces made
from a scenario (the adaptive Cartesian controller, the F→T map with its controller plant, the objective and
null-space basis of map (18))."""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np
from pydrake.geometry import MeshcatVisualizer
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import Adder, VectorLogSink

from rrc_drake.kinematics import TaskFrameConfig, TaskKinematics
from rrc_drake.objectives import (
    KinematicObjective,
    NullspaceBasis,
    PartitionedNullspace,
    null_space_named,
    objective_named,
)
from rrc_drake.plant.arm_and_wall import ArmAndWall, MakeControllerPlant, PlantConfig, Sensors
from rrc_drake.plant.arm_model import PayloadConfig, set_arm_parameters
from rrc_drake.plant.measurement import Measurements
from rrc_drake.scenario.schema import ControllerConfig, Scenario
from rrc_drake.systems.adaptive import AdaptiveCartesianController
from rrc_drake.systems.fused import FusedControlSystem
from rrc_drake.systems.maps import map_system
from rrc_drake.systems.sensors import MakeSliceSelector


class ClosedLoop(NamedTuple):
    """A built closed-loop diagram and handles to its parts."""

    diagram: Diagram
    arm: ArmAndWall
    sensors: Sensors | None  # None in the fused configuration
    loggers: dict[str, VectorLogSink]
    theta0: np.ndarray
    controller_name: str
    visualizer: MeshcatVisualizer | None = None
    fused: FusedControlSystem | None = None
    measurements: Measurements | None = None


def MakeObjective(config: ControllerConfig, kin: TaskKinematics, theta0: np.ndarray) -> KinematicObjective:
    """The kinematic objective G(θ) of a constrained controller (posture: θ_nom = θ(0) unless given)."""
    if config.objective == "posture":
        nominal = config.posture.nominal if len(config.posture.nominal) else theta0
        return objective_named("posture", kin, nominal=nominal, weights=config.posture.weights)
    return objective_named(config.objective, kin)


def controller_model_config(scenario: Scenario) -> PlantConfig:
    """The plant the model-based maps and gravity compensation believe in: ``scenario.controller_model``,
    or by default the nominal model of ``scenario.plant`` (no payload, unit mass and damping scales), so a
    perturbed plant does not perturb the comparison controllers' model."""
    if scenario.controller_model is not None:
        return scenario.controller_model
    return dataclasses.replace(scenario.plant, payload=PayloadConfig(), mass_scale=[1.0], damping_scale=[1.0])


def MakeControllerPlantFor(config: ControllerConfig, scenario: Scenario) -> MultibodyPlant | None:
    """The dynamic model for the model-based maps (8), (15), (27) and gravity compensation; else None."""
    if config.gravity_compensation or config.map in MODEL_BASED_MAPS:
        return MakeControllerPlant(controller_model_config(scenario))
    return None


#: The maps that use the dynamic model (docs/paper.md): they, and ``gravity_compensation``, get a
#: controller plant.
MODEL_BASED_MAPS = ("min_torque", "min_kinetic_energy", "weighted_pseudoinverse")


def MakeMap(config: ControllerConfig, scenario: Scenario, kin: TaskKinematics, effort_limits: np.ndarray):
    """The controller's F→T map system, clipped to the arm's effort limits [N·m]."""
    return map_system(
        config.map,
        kin,
        controller_plant=MakeControllerPlantFor(config, scenario),
        rho=config.rho,
        effort_limits=effort_limits,
        gravity_compensation=config.gravity_compensation,
        configure=lambda plant, context: set_arm_parameters(
            plant, context, controller_model_config(scenario)
        ),
    )


def MakeCartesianController(frame: TaskFrameConfig, config: ControllerConfig) -> AdaptiveCartesianController:
    """The adaptive Cartesian controller (4)-(6) for the task's split (position, orientation, force)."""
    return AdaptiveCartesianController(
        frame.l, frame.j, config.position, config.force, config.period, config.orientation, frame.l_o
    )


def MakeNullSpace(config: ControllerConfig, kin: TaskKinematics, theta0: np.ndarray) -> NullspaceBasis:
    """The null-space basis A of (23): the configured one; "auto" and "projected" are built at θ(0)."""
    return null_space_named(config.null_space, kin, theta0)


def null_space_choice(config: ControllerConfig, kin: TaskKinematics, theta0: np.ndarray) -> dict[str, object]:
    """The null-space basis that map (18) runs with (:func:`MakeNullSpace`), for the report (metrics.md):
    ``null_space`` as configured, ``null_space_basis`` the one built ("partitioned": (24); "projected": the
    orthonormal basis at θ(0)), and ``null_space_partitioned_norm``, ‖A‖₂ of (24) at θ(0), which ``auto``
    compares with 3 (None where (24) is undefined: J₁ singular). docs/any-arm.md, the `auto` null space."""
    basis = MakeNullSpace(config, kin, theta0)
    try:
        norm = float(np.linalg.norm(PartitionedNullspace().matrix(kin.jacobian(theta0)), 2))
    except ValueError:
        norm = None
    return {
        "null_space": config.null_space,
        "null_space_basis": "partitioned" if isinstance(basis, PartitionedNullspace) else "projected",
        "null_space_partitioned_norm": norm,
    }


def AddStatePrefix(builder: DiagramBuilder, controller, size: int, name: str):
    """The first ``size`` entries of ``controller``'s "adaptive_state" port (its held outputs), cut in C++."""
    state = controller.GetOutputPort("adaptive_state")
    split = builder.AddNamedSystem(
        f"{name}_from_state", MakeSliceSelector(state.size(), [(name, size), ("rest", state.size() - size)])
    )
    builder.Connect(state, split.get_input_port())
    return split.GetOutputPort(name)


def AddMeasuredForce(builder: DiagramBuilder, sensors: Sensors, meas: Measurements):
    """The force sensor's P (j) as the controller reads it: the sensor's output, plus the force noise of
    :mod:`rrc_drake.plant.measurement` where the scenario has it (never in the logged P)."""
    P_measured = sensors.force.GetOutputPort("P")
    if meas.force_noise is None:
        return P_measured
    noisy = builder.AddNamedSystem("force_noise_adder", Adder(2, P_measured.size()))
    builder.Connect(P_measured, noisy.get_input_port(0))
    builder.Connect(meas.force_noise, noisy.get_input_port(1))
    return noisy.get_output_port()
