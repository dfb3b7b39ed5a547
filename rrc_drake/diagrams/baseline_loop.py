"""The closed loop of a baseline controller (``kind: osc`` or ``kind: impedance``), in both configurations.

Modular (``fused=False``)::

    plant.state ─► [noise, delay] ─► joint_state ──────────────────┐
    plant.contact_results ─► [delay] ─► force_sensor [+ noise] ─► P ┼─► baseline (1 ms) ─► T ─► plant
    trajectory ─► x_d, ẋ_d, ẍ_d, P_d ──────────────────────────────┘
    plant.state, T, P ─► runtime_monitor
    loggers: state, T, F, adaptive_state (the controller's state), y, P, x_d, P_d

Fused (``fused=True``, the fused configuration): the baseline system does the sensing, the trajectory, the
law, the effort clip and the monitor's check in its one update and is logged like the paper's
:class:`~rrc_drake.systems.fused.FusedControlSystem` (``state``, ``control_state``). Both reuse the project's
measurements (noise, delay), sensors, trajectory, kinematics, monitor and loggers; the laws and their
conventions are in :mod:`rrc_drake.systems.baselines.osc` and :mod:`rrc_drake.systems.baselines.impedance`.
"""

from __future__ import annotations

import numpy as np
from pydrake.geometry import Meshcat, MeshcatVisualizer
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, VectorLogSink

from rrc_drake.diagrams.loop_parts import AddMeasuredForce, ClosedLoop, controller_model_config
from rrc_drake.kinematics import TaskKinematics
from rrc_drake.plant.arm_and_wall import AddSensors, ArmAndWall, MakeControllerPlant
from rrc_drake.plant.arm_model import set_arm_parameters
from rrc_drake.plant.measurement import AddMeasurements
from rrc_drake.scenario.schema import Scenario
from rrc_drake.systems.baselines.base import BaselineController
from rrc_drake.systems.baselines.impedance import CartesianImpedanceController
from rrc_drake.systems.baselines.osc import OperationalSpaceController
from rrc_drake.systems.maps import ControllerModel
from rrc_drake.systems.monitor import RuntimeMonitor
from rrc_drake.systems.sensors import ContactForceSensor
from rrc_drake.systems.trajectory import DesiredTrajectory

#: The baseline controller systems by scenario kind.
BASELINE_SYSTEMS: dict[str, type[BaselineController]] = {
    "osc": OperationalSpaceController,
    "impedance": CartesianImpedanceController,
}


def MakeBaselineController(
    scenario: Scenario, controller_name: str, kin: TaskKinematics, arm: ArmAndWall, theta0: np.ndarray, **kw
) -> BaselineController:
    """The named controller's baseline system, with the controller model (the nominal plant by default)."""
    config = scenario.controllers[controller_name]
    model_config = controller_model_config(scenario)
    configure = lambda plant, context: set_arm_parameters(plant, context, model_config)  # noqa: E731
    model = ControllerModel(MakeControllerPlant(model_config), configure)
    cls = BASELINE_SYSTEMS[config.kind]
    return cls(
        kin, model, theta0, config.period, getattr(config, config.kind),
        effort_limits=arm.effort_limits, limits=scenario.limits, **kw,
    )  # fmt: skip


def MakeBaselineClosedLoop(
    scenario: Scenario,
    controller_name: str,
    builder: DiagramBuilder,
    arm: ArmAndWall,
    theta0: np.ndarray,
    meshcat: Meshcat | None = None,
    fused: bool = False,
) -> ClosedLoop:
    """Builds the Diagram of a baseline controller (module docstring) on ``builder``, which holds ``arm``."""
    config = scenario.controllers[controller_name]
    frame = scenario.task_frame
    l_p, j, n = frame.l_p, frame.j, arm.plant.num_velocities()
    meas = AddMeasurements(builder, arm, scenario.sensors, config.period, j)
    state_port = arm.plant.get_state_output_port(arm.model_instance)
    log_period = scenario.simulator.log_period
    loggers: dict[str, VectorLogSink] = {}

    def log(name: str, port) -> None:
        loggers[name] = LogVectorOutput(port, builder, log_period)
        loggers[name].set_name(f"log_{name}")

    trajectory = DesiredTrajectory(l_p, j, scenario.trajectory)
    sensors = None
    if fused:
        kin = TaskKinematics(arm.plant, arm.tip_frame, frame, theta0)
        sensor = ContactForceSensor(arm.plant, arm.tip_body, frame) if j else None
        control = builder.AddNamedSystem(
            "fused_control",
            MakeBaselineController(
                scenario, controller_name, kin, arm, theta0, fused=True, plant=arm.plant, force_sensor=sensor,
                trajectory=trajectory, measured=not meas.trivial, force_noise=meas.force_noise is not None,
            ),
        )  # fmt: skip
        builder.Connect(state_port, control.GetInputPort("joint_state"))
        builder.Connect(arm.plant.get_contact_results_output_port(), control.GetInputPort("contact_results"))
        if not meas.trivial:
            builder.Connect(meas.joint_state, control.GetInputPort("measured_joint_state"))
            builder.Connect(meas.contact_results, control.GetInputPort("measured_contact_results"))
        if meas.force_noise is not None:
            builder.Connect(meas.force_noise, control.GetInputPort("force_noise"))
        log("state", state_port)
        log("control_state", control.GetOutputPort("control_state"))
    else:
        sensors = AddSensors(builder, arm, frame, theta0, meas.joint_state, meas.contact_results)
        system = MakeBaselineController(scenario, controller_name, sensors.kinematics, arm, theta0)
        control = builder.AddNamedSystem("baseline_controller", system)
        traj = builder.AddNamedSystem("trajectory", trajectory)
        for name, size in (("x_d", l_p), ("xdot_d", l_p), ("xddot_d", l_p), ("P_d", j)):
            if size:
                builder.Connect(traj.GetOutputPort(name), control.GetInputPort(name))
        builder.Connect(meas.joint_state, control.GetInputPort("joint_state"))
        if j:
            builder.Connect(AddMeasuredForce(builder, sensors, meas), control.GetInputPort("P"))
        truth = sensors if meas.trivial else AddSensors(builder, arm, frame, theta0, prefix="true_")
        monitor = RuntimeMonitor(n, j, config.period, scenario.limits, arm.effort_limits)
        builder.AddNamedSystem("runtime_monitor", monitor)
        builder.Connect(state_port, monitor.GetInputPort("joint_state"))
        builder.Connect(control.GetOutputPort("T"), monitor.GetInputPort("T"))
        log("state", state_port)
        log("T", control.GetOutputPort("T"))
        log("F", control.GetOutputPort("F"))
        log("adaptive_state", control.GetOutputPort("control_state"))
        log("y", truth.task.GetOutputPort("y"))
        if j:
            builder.Connect(truth.force.GetOutputPort("P"), monitor.GetInputPort("P"))
            log("P", truth.force.GetOutputPort("P"))
            log("P_d", traj.GetOutputPort("P_d"))
        if l_p:
            log("x_d", traj.GetOutputPort("x_d"))
    builder.Connect(control.GetOutputPort("T"), arm.plant.get_actuation_input_port(arm.model_instance))
    visualizer = None
    if meshcat is not None:
        visualizer = MeshcatVisualizer.AddToBuilder(builder, arm.scene_graph, meshcat)
    diagram = builder.Build()
    diagram.set_name(f"{scenario.name}_{controller_name}" + ("_fused" if fused else ""))
    return ClosedLoop(
        diagram, arm, sensors, loggers, theta0, controller_name, visualizer, control if fused else None, meas
    )
