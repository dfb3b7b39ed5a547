"""The fused configuration of the closed loop: the plant and ONE FusedControlSystem (one compiled call per
sample, :mod:`rrc_drake.systems.fused`), two loggers.

The contact force: by default from the plant's generalized contact forces on the arm (a vector port; P is
recovered inside the compiled step from the tip's Jacobian). Where that is not exact, the fused system reads
the contact results instead, and :func:`choose_force_source` says why: ``plant.link_collisions`` (contact can
be anywhere on the arm), ``plant.wall.friction`` > 0 (a tangential force on the sphere has a moment about its
centre), ``sensors.delay_samples`` > 0 (the delayed force is the delayed contact results').
"""

from __future__ import annotations

import numpy as np
from pydrake.geometry import Meshcat, MeshcatVisualizer
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from rrc_drake.diagrams.loop_parts import (
    ClosedLoop,
    MakeCartesianController,
    MakeMap,
    MakeNullSpace,
    MakeObjective,
)
from rrc_drake.kinematics import TaskKinematics
from rrc_drake.objectives import OptimalityConstraint
from rrc_drake.plant.arm_and_wall import ArmAndWall
from rrc_drake.plant.measurement import AddMeasurements
from rrc_drake.scenario.schema import Scenario
from rrc_drake.systems.adaptive import AdaptiveConstraintController
from rrc_drake.systems.fused import FusedControlSystem
from rrc_drake.systems.sensors import ContactForceSensor, MakeSliceSelector
from rrc_drake.systems.trajectory import DesiredTrajectory


def choose_force_source(scenario: Scenario) -> tuple[str, str]:
    """(the fused system's force source, why it is not the default: "" when it is)."""
    if scenario.plant.link_collisions:
        return "contact_results", "plant.link_collisions: contact can be anywhere on the arm"
    if scenario.plant.wall.friction:
        return "contact_results", "plant.wall.friction > 0: τ_c = J_cᵀf misses the friction's moment"
    if scenario.sensors.delay_samples:
        return "contact_results", "sensors.delay_samples > 0: the delayed contact results give the force"
    return "generalized_contact_forces", ""


def MakeFusedControlSystem(
    scenario: Scenario,
    controller_name: str,
    kin: TaskKinematics,
    effort_limits: np.ndarray,
    theta0: np.ndarray,
    force_source: str,
    force_sensor: ContactForceSensor | None = None,
    measured: bool = False,
    force_noise: bool = False,
    system_class: type[FusedControlSystem] = FusedControlSystem,
) -> FusedControlSystem:
    """The fused control system of ``controller_name``: sensing, trajectory, laws, map and monitor, on the
    kinematics ``kin`` (of the simulated plant, or of a controller's own model on a real robot,
    :mod:`rrc_drake.hardware`); ``force_sensor`` reads P from contact results (force source
    "contact_results" only)."""
    config = scenario.controllers[controller_name]
    frame = scenario.task_frame
    constraint = constraint_controller = None
    if config.map == "constrained":
        objective = MakeObjective(config, kin, theta0)
        constraint = OptimalityConstraint(kin, objective, null_space=MakeNullSpace(config, kin, theta0))
        constraint_controller = AdaptiveConstraintController(constraint.r, config.constraint, config.period)
    return system_class(
        kin,
        kin.plant,
        force_sensor,
        DesiredTrajectory(frame.l_p, frame.j, scenario.trajectory),
        MakeCartesianController(frame, config),
        MakeMap(config, scenario, kin, effort_limits),
        constraint,
        constraint_controller,
        scenario.limits,
        measured=measured,
        force_noise=force_noise,
        force_source=force_source,
    )


def MakeFusedClosedLoop(
    scenario: Scenario,
    controller_name: str,
    builder: DiagramBuilder,
    arm: ArmAndWall,
    theta0: np.ndarray,
    meshcat: Meshcat | None,
    force_source: str | None = None,
) -> ClosedLoop:
    """The fused configuration of :func:`~rrc_drake.diagrams.closed_loop.MakeClosedLoop`: plant + one
    FusedControlSystem + two loggers, on ``builder`` that already holds the plant ``arm``.

    Args:
        force_source: the fused system's force source (default: :func:`choose_force_source` of the scenario).
    """
    config = scenario.controllers[controller_name]
    frame = scenario.task_frame
    meas = AddMeasurements(builder, arm, scenario.sensors, config.period, frame.j)
    source = choose_force_source(scenario)[0] if force_source is None else force_source
    control = builder.AddNamedSystem(
        "fused_control",
        MakeFusedControlSystem(
            scenario,
            controller_name,
            TaskKinematics(arm.plant, arm.tip_frame, frame, theta0),
            arm.effort_limits,
            theta0,
            source,
            force_sensor=ContactForceSensor(arm.plant, arm.tip_body, frame) if frame.j else None,
            measured=not meas.trivial,
            force_noise=meas.force_noise is not None,
        ),
    )
    state_port = arm.plant.get_state_output_port(arm.model_instance)
    builder.Connect(state_port, control.GetInputPort("joint_state"))
    if frame.j and source == "generalized_contact_forces":
        tau_c = arm.plant.get_generalized_contact_forces_output_port(arm.model_instance)
        builder.Connect(tau_c, control.GetInputPort("generalized_contact_forces"))
    elif frame.j:
        builder.Connect(arm.plant.get_contact_results_output_port(), control.GetInputPort("contact_results"))
        if not meas.trivial:
            builder.Connect(meas.contact_results, control.GetInputPort("measured_contact_results"))
    if not meas.trivial:
        builder.Connect(meas.joint_state, control.GetInputPort("measured_joint_state"))
    if meas.force_noise is not None:
        builder.Connect(meas.force_noise, control.GetInputPort("force_noise"))
    # T = the first n entries of the fused state, cut in C++ (the "T" port would be a Python callback).
    state, n = control.GetOutputPort("control_state"), arm.plant.num_velocities()
    split = builder.AddNamedSystem(
        "T_from_state", MakeSliceSelector(state.size(), [("T", n), ("rest", state.size() - n)])
    )
    builder.Connect(state, split.get_input_port())
    builder.Connect(split.GetOutputPort("T"), arm.plant.get_actuation_input_port(arm.model_instance))
    log_period = scenario.simulator.log_period
    loggers = {
        "state": LogVectorOutput(state_port, builder, log_period),
        "control_state": LogVectorOutput(control.GetOutputPort("control_state"), builder, log_period),
    }
    visualizer = None
    if meshcat is not None:
        visualizer = MeshcatVisualizer.AddToBuilder(builder, arm.scene_graph, meshcat)
    diagram = builder.Build()
    diagram.set_name(f"{scenario.name}_{controller_name}_fused")
    return ClosedLoop(diagram, arm, None, loggers, theta0, controller_name, visualizer, control, meas)
