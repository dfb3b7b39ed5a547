"""The modular closed loop: one Drake system per signal, the readable reference of the fused configuration.

Data flow (every signal on a port)::

    plant.state ──► task_space_sensor ──► x, ẋ, ż ──┐
    plant.contact_results ──► force_sensor ──► P ───┼─► cartesian_controller (4)-(6), 1 ms ──► F ─┐
    trajectory ──► x_d, ẋ_d, ẍ_d, P_d ──────────────┘                                              │
    plant.state ──► sample_and_hold (1 ms) ──► joint_state ─────────────────► ftot_map ──► T ──► plant
    [map (18) only]  plant.state ──► kinematic_constraint ──► ψ, ψ̇ ──► constraint_controller (19) ──► F_c

Sampling (docs/frames-and-signs.md): the controllers' periodic discrete updates at t_k read the measurements
at t_k and store their outputs, which are held until t_{k+1}; the map reads the held F (and F_c) and the
joint state held by a ZeroOrderHold that samples at the same instants, so T is constant between samples and
computed from the same θ_k as F (no one-sample delay; the kinematics objects memoize on θ, so θ_k's
kinematics are computed once per sample although two systems ask for them). F (and F_c) reach the map as the
first entries of the controllers' state, cut by C++ Selectors.
"""

from __future__ import annotations

import numpy as np
from pydrake.geometry import Meshcat, MeshcatVisualizer
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import (
    ConstantVectorSource,
    LogVectorOutput,
    VectorLogSink,
    ZeroOrderHold,
)

from rrc_drake.diagrams.loop_parts import (
    AddMeasuredForce,
    AddStatePrefix,
    ClosedLoop,
    MakeCartesianController,
    MakeMap,
    MakeNullSpace,
    MakeObjective,
)
from rrc_drake.plant.arm_and_wall import AddSensors, ArmAndWall
from rrc_drake.plant.measurement import AddMeasurements
from rrc_drake.scenario.schema import Scenario
from rrc_drake.systems.adaptive import AdaptiveConstraintController
from rrc_drake.systems.constraint import KinematicConstraint
from rrc_drake.systems.monitor import RuntimeMonitor
from rrc_drake.systems.trajectory import DesiredTrajectory


def MakeModularClosedLoop(
    scenario: Scenario,
    controller_name: str,
    builder: DiagramBuilder,
    arm: ArmAndWall,
    theta0: np.ndarray,
    meshcat: Meshcat | None,
) -> ClosedLoop:
    """The modular configuration of :func:`~rrc_drake.diagrams.closed_loop.MakeClosedLoop` (module
    docstring), on
    ``builder`` that already holds the plant ``arm``."""
    config = scenario.controllers[controller_name]
    n = arm.plant.num_velocities()
    frame = scenario.task_frame
    l_p, l_o, j = frame.l_p, frame.l_o, frame.j
    period = config.period
    state_port = arm.plant.get_state_output_port(arm.model_instance)  # the plant's truth
    meas = AddMeasurements(builder, arm, scenario.sensors, period, j)  # what the controller reads
    sensors = AddSensors(builder, arm, frame, theta0, meas.joint_state, meas.contact_results)
    kin = sensors.kinematics  # shared with the maps: one kinematics evaluation per sample

    trajectory = builder.AddNamedSystem("trajectory", DesiredTrajectory(l_p, j, scenario.trajectory))
    controller = builder.AddNamedSystem("cartesian_controller", MakeCartesianController(frame, config))
    wired = {"x_d": l_p, "xdot_d": l_p, "xddot_d": l_p, "P_d": j}
    for name in (name for name, size in wired.items() if size):
        builder.Connect(trajectory.GetOutputPort(name), controller.GetInputPort(name))
    for name, size in (("x", l_p), ("xdot", l_p), ("o", l_o), ("odot", l_o), ("zdot", j)):
        if size:
            builder.Connect(sensors.task.GetOutputPort(name), controller.GetInputPort(name))
    if l_o:  # a held orientation: x_o → 0 at rest (rrc_drake.kinematics)
        zero_o = builder.AddNamedSystem("o_d", ConstantVectorSource(np.zeros(l_o)))
        for name in ("o_d", "odot_d", "oddot_d"):
            builder.Connect(zero_o.get_output_port(), controller.GetInputPort(name))
    if j:
        builder.Connect(AddMeasuredForce(builder, sensors, meas), controller.GetInputPort("P"))

    hold = builder.AddNamedSystem("sample_and_hold", ZeroOrderHold(period, 2 * n))
    builder.Connect(meas.joint_state, hold.get_input_port())

    objective = MakeObjective(config, kin, theta0) if config.map == "constrained" else None
    ftot = builder.AddNamedSystem("ftot_map", MakeMap(config, scenario, kin, arm.effort_limits))
    # F = the first m entries of the controller's state (its documented layout), cut in C++ (a Python
    # output port would cost a Python callback for the map and another for the logger at every sample).
    F_port = AddStatePrefix(builder, controller, frame.m, "F")
    builder.Connect(F_port, ftot.GetInputPort("F"))
    builder.Connect(hold.get_output_port(), ftot.GetInputPort("joint_state"))
    builder.Connect(ftot.GetOutputPort("T"), arm.plant.get_actuation_input_port(arm.model_instance))

    loggers: dict[str, VectorLogSink] = {}
    log_period = scenario.simulator.log_period

    def log(name: str, port) -> None:
        loggers[name] = LogVectorOutput(port, builder, log_period)
        loggers[name].set_name(f"log_{name}")

    if config.map == "constrained":
        constraint = builder.AddNamedSystem(
            "kinematic_constraint",
            KinematicConstraint(kin, objective, null_space=MakeNullSpace(config, kin, theta0)),
        )
        builder.Connect(meas.joint_state, constraint.GetInputPort("joint_state"))
        r = constraint.GetOutputPort("psi").size()
        constraint_controller = builder.AddNamedSystem(
            "constraint_controller", AdaptiveConstraintController(r, config.constraint, period)
        )
        zero = builder.AddNamedSystem("psi_d", ConstantVectorSource(np.zeros(r)))  # ψ_d = 0, eq (23)
        for name in ("psi_d", "psidot_d", "psiddot_d"):
            builder.Connect(zero.get_output_port(), constraint_controller.GetInputPort(name))
        builder.Connect(constraint.GetOutputPort("psi"), constraint_controller.GetInputPort("psi"))
        builder.Connect(constraint.GetOutputPort("psidot"), constraint_controller.GetInputPort("psidot"))
        F_c_port = AddStatePrefix(builder, constraint_controller, r, "F_c")
        builder.Connect(F_c_port, ftot.GetInputPort("F_c"))
        # ∂g/∂θ at θ_k, held like the joint state (it is sampled at t_k from the continuous state, and the
        # constraint controller's update reads ψ at the same θ_k, so g is evaluated once per sample).
        hold_dg = builder.AddNamedSystem("sample_and_hold_dg", ZeroOrderHold(period, r * n))
        builder.Connect(constraint.GetOutputPort("dg_dtheta"), hold_dg.get_input_port())
        builder.Connect(hold_dg.get_output_port(), ftot.GetInputPort("dg_dtheta"))
        log("F_c", F_c_port)
        log("psi", constraint.GetOutputPort("psi"))
        log("constraint_state", constraint_controller.GetOutputPort("adaptive_state"))

    log("state", state_port)
    log("T", ftot.GetOutputPort("T"))
    log("F", F_port)
    log("adaptive_state", controller.GetOutputPort("adaptive_state"))
    truth = sensors
    if not meas.trivial:  # the logs show the plant's truth, not the sensors' view
        truth = AddSensors(builder, arm, frame, theta0, prefix="true_")
    if j:
        log("P", truth.force.GetOutputPort("P"))
    monitor = builder.AddNamedSystem(
        "runtime_monitor", RuntimeMonitor(n, j, config.period, scenario.limits, arm.effort_limits)
    )
    builder.Connect(state_port, monitor.GetInputPort("joint_state"))
    builder.Connect(ftot.GetOutputPort("T"), monitor.GetInputPort("T"))
    if j:
        builder.Connect(truth.force.GetOutputPort("P"), monitor.GetInputPort("P"))
    log("y", truth.task.GetOutputPort("y"))
    if l_p:
        log("x_d", trajectory.GetOutputPort("x_d"))
    if j:
        log("P_d", trajectory.GetOutputPort("P_d"))

    visualizer = None
    if meshcat is not None:
        visualizer = MeshcatVisualizer.AddToBuilder(builder, arm.scene_graph, meshcat)
    diagram = builder.Build()
    diagram.set_name(f"{scenario.name}_{controller_name}")
    return ClosedLoop(diagram, arm, sensors, loggers, theta0, controller_name, visualizer, None, meas)
