"""The closed loop of the paper: plant + wall + sensors + trajectory + adaptive controller + one F→T map.

Data flow (every signal on a port)::

    plant.state ──► task_space_sensor ──► x, ẋ, ż ──┐
    plant.contact_results ──► force_sensor ──► P ───┼─► cartesian_controller (4)-(6), 1 ms ──► F ─┐
    trajectory ──► x_d, ẋ_d, ẍ_d, P_d ──────────────┘                                              │
    plant.state ──► sample_and_hold (1 ms) ──► joint_state ─────────────────► ftot_map ──► T ──► plant
    [map (18) only]  plant.state ──► kinematic_constraint ──► ψ, ψ̇ ──► constraint_controller (19) ──► F_c

Sampling (SPEC §2): the controllers' periodic discrete updates at t_k read the measurements at t_k and store
their outputs, which are held until t_{k+1}; the map reads the held F (and F_c) and the joint state held by a
ZeroOrderHold that samples at the same instants, so T is constant between samples and computed from the
same θ_k as F (no one-sample delay; the kinematics objects memoize on θ, so θ_k's kinematics are computed
once per sample although two systems ask for them).

F (and F_c) reach the map as the first entries of the controllers' state, cut by C++ Selectors. The fast
configuration (``MakeClosedLoop(..., fused=True)``) replaces everything between the plant's outputs and its
actuation input by one :class:`~rrc_drake.systems.fused.FusedControlSystem` that runs the same objects in
the same order (bit-identical logs at equal simulator settings).

Loggers: Drake publishes a logger at t_k *before* the discrete updates at t_k, so a held signal logged at
t_k is the value held over [t_{k−1}, t_k). :func:`SimulateClosedLoop` aligns the held signals (T, F, F_c)
to the sample at which they were computed: row k is the value applied over [t_k, t_{k+1}).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from pydrake.geometry import Meshcat, MeshcatVisualizer
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import (
    Adder,
    ConstantVectorSource,
    LogVectorOutput,
    VectorLogSink,
    ZeroOrderHold,
)

from rrc_drake.diagrams.arm_model import TIP_FRAME_NAME, PayloadConfig, SetArmParameters
from rrc_drake.diagrams.logs import CHUNK_SAMPLES, LogCollector, Thinned
from rrc_drake.diagrams.measurement import (
    AddMeasurements,
    FillDelays,
    InitializeMeasurements,
    Measurements,
)
from rrc_drake.diagrams.plant import (
    AddArmAndWall,
    AddSensors,
    ArmAndWall,
    MakeControllerPlant,
    PlantConfig,
    Sensors,
)
from rrc_drake.diagrams.scenario import (
    ControllerConfig,
    Scenario,
    ScenarioError,
    ValidateScenario,
    WallSurfaceCoordinates,
)
from rrc_drake.kinematics import TaskFrameConfig, TaskKinematics
from rrc_drake.metrics import FullRateMetrics
from rrc_drake.objectives import (
    DidNotConvergeError,
    KinematicObjective,
    NullspaceBasis,
    OptimalityConstraint,
    make_null_space,
    make_objective,
    optimal_configuration,
)
from rrc_drake.systems.adaptive import AdaptiveCartesianController, AdaptiveConstraintController
from rrc_drake.systems.constraint import KinematicConstraint
from rrc_drake.systems.fused import FusedControlSystem
from rrc_drake.systems.maps import make_map
from rrc_drake.systems.monitor import RuntimeMonitor
from rrc_drake.systems.sensors import ContactForceSensor, SliceSelector
from rrc_drake.systems.trajectory import DesiredTrajectory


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


@dataclass
class RunResult:
    """Logged signals of one run, as arrays with one row per logged sample (time in ``t``)."""

    scenario: str
    controller: str
    theta0: np.ndarray
    signals: dict[str, np.ndarray] = field(default_factory=dict)
    wall_time_s: float = 0.0
    sim_time_s: float = 0.0
    terminated_early: str = ""
    stopped_at_s: float | None = None
    full_rate: FullRateMetrics | None = None
    """The metrics' sums over every sample, accumulated while the run streamed (rrc_drake.metrics)."""
    decimated: bool = False
    """Whether ``signals`` keep one sample in ``simulator.log_decimation`` (> 1)."""

    @property
    def status(self) -> str:
        """ "complete" (ran to the scenario's duration) or "diverged" (stopped: :attr:`terminated_early`)."""
        return "diverged" if self.terminated_early else "complete"

    @property
    def t(self) -> np.ndarray:
        return self.signals["t"]


def InitialConfiguration(scenario: Scenario) -> np.ndarray:
    """θ(0): the scenario's vector, or (for "optimal") the maximizer of (29) at the trajectory's start.

    Raises:
        ScenarioError: if (29) cannot be solved from ``theta0_start`` (singular pose, no convergence).
    """
    try:
        return _initial_configuration(scenario)
    except (ValueError, np.linalg.LinAlgError, DidNotConvergeError) as e:
        raise ScenarioError(f"theta0: 'optimal' from theta0_start: {str(e).strip().splitlines()[0]}") from e


def ScenarioKinematics(scenario: Scenario, theta_reference: np.ndarray | None = None) -> TaskKinematics:
    """The task kinematics of ``scenario`` on its own controller plant (kinematics only: positions)."""
    plant = MakeControllerPlant(scenario.plant)
    return TaskKinematics(plant, TIP_FRAME_NAME, scenario.task_frame, theta_reference)


def MakeObjective(config: ControllerConfig, kin: TaskKinematics, theta0: np.ndarray) -> KinematicObjective:
    """The kinematic objective G(θ) of a constrained controller (posture: θ_nom = θ(0) unless given)."""
    if config.objective == "posture":
        nominal = config.posture.nominal if len(config.posture.nominal) else theta0
        return make_objective("posture", kin, nominal=nominal, weights=config.posture.weights)
    return make_objective(config.objective, kin)


def _initial_configuration(scenario: Scenario) -> np.ndarray:
    if not isinstance(scenario.theta0, str):
        return np.asarray(scenario.theta0, dtype=float)
    start = np.asarray(scenario.theta0_start, dtype=float)
    kin = ScenarioKinematics(scenario, start)
    config = next(c for c in scenario.controllers.values() if c.map == "constrained")
    objective = MakeObjective(config, kin, start)
    result = optimal_configuration(kin, objective, TaskStart(scenario), start)
    return result.theta


def TaskStart(scenario: Scenario) -> np.ndarray:
    """y at t = 0 (m): the trajectory's start x_d(0), the held orientation (x_o = 0), the tip on the wall
    surface (the force-subspace coordinates of a point of the wall, in C)."""
    frame = scenario.task_frame
    x_d0 = DesiredTrajectory(frame.l_p, frame.j, scenario.trajectory).x_d(0.0)
    return np.concatenate([x_d0, np.zeros(frame.l_o), WallSurfaceCoordinates(scenario)])


def CheckScenario(scenario: Scenario) -> int:
    """Validates ``scenario`` completely, including sizes that need the model (θ(0) has n entries).

    Returns:
        n, the number of joints.

    Raises:
        ScenarioError: naming the field.
    """
    ValidateScenario(scenario)
    try:
        plant = MakeControllerPlant(scenario.plant)
        builder = DiagramBuilder()
        AddArmAndWall(builder, scenario.plant)  # the full model checks (tip frame, actuators, wall)
    except ValueError as e:
        raise ScenarioError(f"plant: {e}") from e
    n = plant.num_velocities()
    ValidateScenario(scenario, num_joints=n)
    frame = scenario.task_frame
    for name, c in scenario.controllers.items():  # sizes of the gains (e.g. initial_values) need l, j, r
        try:
            _CartesianController(frame, c)
            if c.map == "constrained":
                AdaptiveConstraintController(n - frame.m, c.constraint, c.period)
        except (ValueError, TypeError) as e:
            raise ScenarioError(f"controllers.{name}: {e}") from e
    return n


def MakeClosedLoop(
    scenario: Scenario,
    controller_name: str,
    theta0: np.ndarray | None = None,
    meshcat: Meshcat | None = None,
    fused: bool = False,
) -> ClosedLoop:
    """Builds the named Diagram for one controller of ``scenario``.

    Args:
        theta0: θ(0), if already known (saves recomputing "optimal" for each controller).
        meshcat: if given, a MeshcatVisualizer of the arm and the wall is added.
        fused: the fast configuration: the whole control subsystem as one
            :class:`~rrc_drake.systems.fused.FusedControlSystem` (the same objects and math, one Python
            callback per sample) instead of one system per signal.

    Raises:
        ScenarioError: naming the field, for anything the scenario gets wrong.
    """
    n = CheckScenario(scenario)
    if controller_name not in scenario.controllers:
        raise ScenarioError(
            f"controllers: no controller {controller_name!r}; "
            f"the scenario has {', '.join(scenario.controllers)}"
        )
    config: ControllerConfig = scenario.controllers[controller_name]
    builder = DiagramBuilder()
    arm = AddArmAndWall(builder, scenario.plant)
    theta0 = InitialConfiguration(scenario) if theta0 is None else np.asarray(theta0, dtype=float)
    if config.kind != "paper":  # Isaac Lab's OSC, franka_ros's impedance (docs/baselines.md)
        from rrc_drake.diagrams.baseline_loop import MakeBaselineClosedLoop  # it imports this module

        return MakeBaselineClosedLoop(scenario, controller_name, builder, arm, theta0, meshcat, fused)
    if fused:
        return _MakeFusedClosedLoop(scenario, controller_name, builder, arm, theta0, meshcat)
    frame = scenario.task_frame
    l_p, l_o, j = frame.l_p, frame.l_o, frame.j
    period = config.period
    state_port = arm.plant.get_state_output_port(arm.model_instance)  # the plant's truth
    meas = AddMeasurements(builder, arm, scenario.sensors, period, j)  # what the controller reads
    sensors = AddSensors(builder, arm, frame, theta0, meas.joint_state, meas.contact_results)
    kin = sensors.kinematics  # shared with the maps: one kinematics evaluation per sample

    trajectory = builder.AddNamedSystem("trajectory", DesiredTrajectory(l_p, j, scenario.trajectory))
    controller = builder.AddNamedSystem("cartesian_controller", _CartesianController(frame, config))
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
        P_measured = sensors.force.GetOutputPort("P")
        if meas.force_noise is not None:
            noisy = builder.AddNamedSystem("force_noise_adder", Adder(2, j))
            builder.Connect(P_measured, noisy.get_input_port(0))
            builder.Connect(meas.force_noise, noisy.get_input_port(1))
            P_measured = noisy.get_output_port()
        builder.Connect(P_measured, controller.GetInputPort("P"))

    hold = builder.AddNamedSystem("sample_and_hold", ZeroOrderHold(period, 2 * n))
    builder.Connect(meas.joint_state, hold.get_input_port())

    objective = MakeObjective(config, kin, theta0) if config.map == "constrained" else None
    ftot = builder.AddNamedSystem("ftot_map", _MakeMap(config, scenario, kin, arm))
    # F = the first m entries of the controller's state (its documented layout), cut in C++ (a Python
    # output port would cost a Python callback for the map and another for the logger at every sample).
    F_port = _StatePrefix(builder, controller, frame.m, "F")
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
            KinematicConstraint(kin, objective, null_space=_NullSpace(config, kin, theta0)),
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
        F_c_port = _StatePrefix(builder, constraint_controller, r, "F_c")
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
    monitor = builder.AddNamedSystem("runtime_monitor", RuntimeMonitor(n, j, config.period, scenario.limits))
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


def ControllerModelConfig(scenario: Scenario) -> PlantConfig:
    """The plant the model-based maps and gravity compensation believe in: ``scenario.controller_model``,
    or by default the nominal model of ``scenario.plant`` (no payload, unit mass and damping scales), so a
    perturbed plant does not perturb the comparison controllers' model."""
    if scenario.controller_model is not None:
        return scenario.controller_model
    return dataclasses.replace(scenario.plant, payload=PayloadConfig(), mass_scale=[1.0], damping_scale=[1.0])


def _ControllerPlantFor(config: ControllerConfig, scenario: Scenario) -> MultibodyPlant | None:
    """The dynamic model for the model-based maps (8), (15), (27) and gravity compensation; else None."""
    if config.gravity_compensation or config.map in MODEL_BASED_MAPS:
        return MakeControllerPlant(ControllerModelConfig(scenario))
    return None


#: The maps that use the dynamic model (SPEC §3): they, and ``gravity_compensation``, get a controller plant.
MODEL_BASED_MAPS = ("min_torque", "min_kinetic_energy", "weighted_pseudoinverse")


def _MakeMap(config: ControllerConfig, scenario: Scenario, kin: TaskKinematics, arm: ArmAndWall):
    """The controller's F→T map system, clipped to the arm's effort limits."""
    return make_map(
        config.map,
        kin,
        controller_plant=_ControllerPlantFor(config, scenario),
        rho=config.rho,
        effort_limits=arm.effort_limits,
        gravity_compensation=config.gravity_compensation,
        configure=lambda plant, context: SetArmParameters(plant, context, ControllerModelConfig(scenario)),
    )


def _CartesianController(frame: TaskFrameConfig, config: ControllerConfig) -> AdaptiveCartesianController:
    """The adaptive Cartesian controller (4)-(6) for the task's split (position, orientation, force)."""
    return AdaptiveCartesianController(
        frame.l, frame.j, config.position, config.force, config.period, config.orientation, frame.l_o
    )


def _NullSpace(config: ControllerConfig, kin: TaskKinematics, theta0: np.ndarray) -> NullspaceBasis:
    """The null-space basis A of (23): the configured one; "auto" and "projected" are built at θ(0)."""
    return make_null_space(config.null_space, kin, theta0)


def _MakeFusedClosedLoop(
    scenario: Scenario,
    controller_name: str,
    builder: DiagramBuilder,
    arm: ArmAndWall,
    theta0: np.ndarray,
    meshcat: Meshcat | None,
) -> ClosedLoop:
    """The fast configuration of :func:`MakeClosedLoop`: plant + one FusedControlSystem + two loggers."""
    config = scenario.controllers[controller_name]
    frame = scenario.task_frame
    meas = AddMeasurements(builder, arm, scenario.sensors, config.period, frame.j)
    kin = TaskKinematics(arm.plant, arm.tip_frame, frame, theta0)
    constraint = constraint_controller = None
    if config.map == "constrained":
        objective = MakeObjective(config, kin, theta0)
        constraint = OptimalityConstraint(kin, objective, null_space=_NullSpace(config, kin, theta0))
        constraint_controller = AdaptiveConstraintController(constraint.r, config.constraint, config.period)
    control = builder.AddNamedSystem(
        "fused_control",
        FusedControlSystem(
            kin,
            arm.plant,
            ContactForceSensor(arm.plant, arm.tip_body, frame) if frame.j else None,
            DesiredTrajectory(frame.l_p, frame.j, scenario.trajectory),
            _CartesianController(frame, config),
            _MakeMap(config, scenario, kin, arm),
            constraint,
            constraint_controller,
            scenario.limits,
            measured=not meas.trivial,
            force_noise=meas.force_noise is not None,
        ),
    )
    state_port = arm.plant.get_state_output_port(arm.model_instance)
    builder.Connect(state_port, control.GetInputPort("joint_state"))
    builder.Connect(arm.plant.get_contact_results_output_port(), control.GetInputPort("contact_results"))
    if not meas.trivial:
        builder.Connect(meas.joint_state, control.GetInputPort("measured_joint_state"))
        builder.Connect(meas.contact_results, control.GetInputPort("measured_contact_results"))
    if meas.force_noise is not None:
        builder.Connect(meas.force_noise, control.GetInputPort("force_noise"))
    # T = the first n entries of the fused state, cut in C++ (the "T" port would be a Python callback).
    state, n = control.GetOutputPort("control_state"), arm.plant.num_velocities()
    split = builder.AddNamedSystem(
        "T_from_state", SliceSelector(state.size(), [("T", n), ("rest", state.size() - n)])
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


def _StatePrefix(builder: DiagramBuilder, controller, size: int, name: str):
    """The first ``size`` entries of ``controller``'s "adaptive_state" port (its held outputs), cut in C++."""
    state = controller.GetOutputPort("adaptive_state")
    split = builder.AddNamedSystem(
        f"{name}_from_state", SliceSelector(state.size(), [(name, size), ("rest", state.size() - size)])
    )
    builder.Connect(state, split.get_input_port())
    return split.GetOutputPort(name)


def SimulateClosedLoop(loop: ClosedLoop, scenario: Scenario) -> RunResult:
    """Runs ``loop`` for ``scenario.duration`` from rest at θ(0); returns the aligned logs."""
    simulator = Simulator(loop.diagram)
    settings = scenario.simulator
    try:
        ResetIntegratorFromFlags(simulator, settings.integrator, settings.max_step)
    except Exception as e:
        raise ScenarioError(f"simulator.integrator: {settings.integrator!r}: {e}") from e
    integrator = simulator.get_mutable_integrator()
    if settings.integrator not in ("explicit_euler", "runge_kutta2", "semi_explicit_euler"):
        integrator.set_target_accuracy(settings.accuracy)  # error-controlled schemes
    context = simulator.get_mutable_context()
    if loop.measurements is not None:  # first: seeding the noise randomizes the whole context
        InitializeMeasurements(loop.diagram, context, loop.measurements, scenario.sensors)
    plant = loop.arm.plant
    plant_context = plant.GetMyContextFromRoot(context)
    SetArmParameters(plant, plant_context, scenario.plant)  # mass_scale (context parameters)
    plant.SetPositions(plant_context, loop.arm.model_instance, loop.theta0)
    plant.SetVelocities(plant_context, loop.arm.model_instance, np.zeros(len(loop.theta0)))
    if loop.measurements is not None:
        FillDelays(loop.measurements, context, np.concatenate([loop.theta0, np.zeros(len(loop.theta0))]))
    # The joint-state hold starts at the initial state (its default, θ = 0, is a singular pose).
    if loop.fused is None and loop.diagram.HasSubsystemNamed("sample_and_hold"):  # (baselines: none)
        hold = loop.diagram.GetSubsystemByName("sample_and_hold")
        hold.SetVectorState(
            hold.GetMyMutableContextFromRoot(context),
            np.concatenate([loop.theta0, np.zeros(len(loop.theta0))]),
        )
    if loop.visualizer is not None:
        loop.visualizer.StartRecording()
    terminated, stopped_at = "", None
    period = scenario.controllers[loop.controller_name].period
    collector = LogCollector(loop.loggers)
    full = FullRateMetrics(loop.theta0, scenario.settle_time, loop.arm.effort_limits)
    thin = Thinned(settings.log_decimation)

    def consume(t: np.ndarray, rows: dict, final: dict | None = None) -> None:
        """Names one aligned chunk's signals, adds every sample to the metrics, keeps 1 in d."""
        if len(t):
            named = _NamedSignals(loop, scenario, t, rows, final)
            full.add(named)
            thin.add(named)

    start = time.perf_counter()
    try:  # the runtime monitor ends a run that went bad at its first bad sample (systems.monitor)
        simulator.Initialize()
        chunk = 0
        while context.get_time() < scenario.duration:  # chunks end on sample instants (diagrams.logs)
            chunk += CHUNK_SAMPLES
            status = simulator.AdvanceTo(min(chunk * period, scenario.duration))
            consume(*collector.drain(context))
            if status.reason() != status.ReturnReason.kReachedBoundaryTime:
                terminated = status.message()
                break
    except (RuntimeError, ValueError) as e:  # e.g. a map refusing a singular Jacobian, Drake's integrator
        terminated = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        consume(*collector.drain(context))
    if terminated:
        stopped_at = context.get_time()
    wall = time.perf_counter() - start
    if loop.visualizer is not None:
        loop.visualizer.PublishRecording()
    t, rows, repeated = collector.finish(context)
    final = None
    if repeated and loop.fused is not None and full.samples:
        # The run ended on this sample, whose update did not happen: the held rows repeat the one before;
        # the measured y, P, ψ are those of the final state, as a sensor on the plant would log them.
        final = loop.fused.Measure(loop.fused.GetMyContextFromRoot(context))
    consume(t, rows, final)
    result = RunResult(
        scenario.name,
        loop.controller_name,
        loop.theta0.copy(),
        wall_time_s=wall,
        sim_time_s=context.get_time(),
        terminated_early=terminated,
        stopped_at_s=stopped_at,
        full_rate=full,
        decimated=settings.log_decimation > 1,
    )
    result.signals.update(thin.signals())
    return result


def _NamedSignals(
    loop: ClosedLoop, scenario: Scenario, t: np.ndarray, rows: dict[str, np.ndarray], final: dict | None
) -> dict[str, np.ndarray]:
    """The named signals of aligned log rows (the diagram's logger names, E_p, E_o, E_f, θ, θ̇).

    Args:
        final: y, P (ψ) to put in the last row (the fused system's measurement of the final state).
    """
    signals = {"t": t, **rows}
    frame = scenario.task_frame
    if loop.fused is not None:
        # The fused system logs its samples (y_k, P_k, F_k, T_k …) in one state vector; x_d, P_d are the
        # trajectory's functions of time, evaluated at the log times.
        signals.update(loop.fused.Unpack(signals.pop("control_state")))
        for key, value in (final or {}).items():
            signals[key] = signals[key].copy()
            signals[key][-1] = value
        traj = loop.fused.trajectory
        signals["x_d"] = _sampled(traj.x_d, t, frame.l_p)
        signals["P_d"] = _sampled(traj.P_d, t, frame.j)
    for name in ("P", "P_d", "x_d"):  # a subspace of size 0 has no sensor, no set-point and no logger
        signals.setdefault(name, np.zeros((len(t), 0)))
    # Tracking errors E_p = x_d − x, E_f = P_d − P from the logged signals (the same numbers as Adder/Gain
    # signals in the diagram, x_d + (−x) = x_d − x exactly, without two more systems and loggers per sample).
    y = signals["y"]
    signals["E_p"] = signals["x_d"] - y[:, : frame.l_p]
    signals["E_o"] = -y[:, frame.l_p : frame.l]  # the orientation rows track x_o = 0 (rrc_drake.kinematics)
    signals["E_f"] = signals["P_d"] - signals["P"]
    n = len(loop.theta0)
    signals["theta"] = signals["state"][:, :n]
    signals["thetadot"] = signals["state"][:, n:]
    return signals


def _sampled(fn, t: np.ndarray, size: int) -> np.ndarray:
    """fn(t_i) for every log time, into one (len(t), size) array (no list of small arrays)."""
    out = np.empty((len(t), size))
    for i, ti in enumerate(t):
        out[i] = fn(ti)
    return out


def RunScenario(scenario: Scenario, controller_name: str, theta0: np.ndarray | None = None) -> RunResult:
    """Builds and simulates one controller of ``scenario``."""
    return SimulateClosedLoop(MakeClosedLoop(scenario, controller_name, theta0), scenario)
