"""The controller side alone: ``rrc-drake control``, the scenario's controller on Drake's LCM Panda protocol.

One Diagram, sharing nothing with the robot but LCM messages (Drake's ``drake-franka-driver`` split)::

    LcmSubscriberSystem(PANDA_STATUS) ─► PandaStatusReceiver ─► [θ; θ̇] ─┐
        joint_torque_external ─► ×sign ─► generalized_contact_forces ─┼─► fused_control (the system
    [LcmSubscriberSystem(FT_SENSOR) ─► ft_force ─► measured_force] ─────┘   `simulate` runs: trajectory,
                                                                              laws, map, monitor), 1 ms
    fused_control.T ─► safety_filter (stale status, NaN, joint limits; rate limit, effort clip)
        ─► TorqueCommandSender (kTorque) ─► LcmPublisherSystem(PANDA_COMMAND), every 1 ms

The sender is :class:`~rrc_drake.hardware.messages.TorqueCommandSender`, not Drake's PandaCommandSender,
because the real driver expires commands that are not stamped with the wall clock (see that module).

The controller samples with a 1 kHz periodic update that reads the newest status message, not an event per
message arrival: it is the update that ``simulate`` runs, unchanged, and a missing status is then seen as a
status that did not change (the safety filter's stale-status stop) instead of as a sample that never
happens. The status arrives on LCM and is pumped into the subscriber by Drake's LcmInterfaceSystem.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from drake import lcmt_force_torque, lcmt_panda_command, lcmt_panda_status
from pydrake.lcm import DrakeLcm, DrakeLcmInterface
from pydrake.manipulation import PandaControlMode, PandaStatusReceiver
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.lcm import LcmPublisherSystem, LcmSubscriberSystem
from pydrake.systems.primitives import Gain, LogVectorOutput, Multiplexer, VectorLogSink

from rrc_drake.diagrams.fused_loop import MakeFusedControlSystem
from rrc_drake.hardware.force import FtSensorForce
from rrc_drake.hardware.messages import TorqueCommandSender, diagram_utime, resting_status, wall_clock_utime
from rrc_drake.hardware.safety import SafetyFilter
from rrc_drake.kinematics import TaskKinematics
from rrc_drake.plant.arm_and_wall import MakeControllerPlant
from rrc_drake.plant.arm_model import TIP_FRAME_NAME, plant_effort_limits
from rrc_drake.scenario.errors import ScenarioError
from rrc_drake.scenario.hardware import HardwareConfig
from rrc_drake.scenario.schema import Scenario
from rrc_drake.systems.fused import FusedControlSystem
from rrc_drake.systems.sensors import MakeSliceSelector


@dataclass
class LoopStats:
    """Loop timing of a controller run (``--stats``): benchmark figures, never test assertions."""

    update_us: list[float] = field(default_factory=list)
    """Wall time of each controller update [µs]."""
    cycle_ms: list[float] = field(default_factory=list)
    """Wall time between successive controller updates [ms]."""
    status_age_ms: list[float] = field(default_factory=list)
    """Age of the newest status at each controller update (wall time since it arrived) [ms]."""
    last_arrival: float | None = None
    last_update: float | None = None

    def status_arrived(self, now: float) -> None:
        self.last_arrival = now

    def update_started(self, now: float) -> None:
        if self.last_update is not None:
            self.cycle_ms.append(1e3 * (now - self.last_update))
        self.last_update = now
        if self.last_arrival is not None:
            self.status_age_ms.append(1e3 * (now - self.last_arrival))

    def summary(self, period: float) -> dict[str, float]:
        """p50, p99 and max of the update time and the status age; late cycles (> 1.5 periods apart)."""

        def pct(values: list[float], q: float) -> float:
            return float(np.percentile(values, q)) if values else float("nan")

        return {
            "cycles": len(self.update_us),
            "update_us_p50": pct(self.update_us, 50),
            "update_us_p99": pct(self.update_us, 99),
            "update_us_max": max(self.update_us, default=float("nan")),
            "late_cycles": sum(1 for c in self.cycle_ms if c > 1.5e3 * period),
            "status_age_ms_p50": pct(self.status_age_ms, 50),
            "status_age_ms_p99": pct(self.status_age_ms, 99),
            "status_age_ms_max": max(self.status_age_ms, default=float("nan")),
        }


@dataclass
class ControllerSide:
    """The built controller diagram and handles to its parts."""

    diagram: Diagram
    control: FusedControlSystem
    safety: SafetyFilter
    loggers: dict[str, VectorLogSink]
    lcm: DrakeLcmInterface
    hardware: HardwareConfig
    theta0: np.ndarray
    n: int
    clock: str = "wall_clock"
    """What the commands are stamped with: ``wall_clock`` (the real driver's) or ``diagram_time``."""
    stats: LoopStats = field(default_factory=LoopStats)
    """Loop timing, recorded at every controller update (``--stats``)."""


class _TimedFusedControlSystem(FusedControlSystem):
    """The fused control system, with each update's wall time recorded in ``self.stats``."""

    stats: LoopStats | None = None

    def _Update(self, context, discrete_state):
        start = time.perf_counter()
        if self.stats is not None:
            self.stats.update_started(start)
        status = super()._Update(context, discrete_state)
        if self.stats is not None:
            self.stats.update_us.append(1e6 * (time.perf_counter() - start))
        return status


def check_hardware(scenario: Scenario, controller_name: str) -> list[str]:
    """What stops ``controller_name`` of ``scenario`` from running on the LCM protocol, one line each."""
    hw: HardwareConfig = scenario.hardware
    errors = hw.validate()
    config = scenario.controllers.get(controller_name)
    if config is None:
        return [
            *errors,
            f"controllers: no controller {controller_name!r}; the scenario has "
            f"{', '.join(scenario.controllers)}",
        ]
    if hw.robot_compensates_gravity and config.gravity_compensation:
        errors.append(
            f"controllers.{controller_name}.gravity_compensation: the robot adds gravity itself "
            "(hardware.robot_compensates_gravity); the controller must not add it again"
        )
    if abs(hw.status_period - config.period) > 1e-12:
        errors.append(
            f"hardware.status_period: {hw.status_period:g} s must equal the controller's period "
            f"{config.period:g} s (one status, one sample)"
        )
    if scenario.task_frame.j == 0 and hw.force_source == "ft_sensor":
        errors.append("hardware.force_source: ft_sensor needs a task with a force subspace")
    return errors


def MakeControlSystem(
    scenario: Scenario, controller_name: str, theta0: np.ndarray, force_source: str
) -> tuple[FusedControlSystem, TaskKinematics, np.ndarray]:
    """The fused control system that ``simulate`` runs (one builder,
    :func:`~rrc_drake.diagrams.fused_loop.MakeFusedControlSystem`), on the controller's own model of the arm,
    with each update's wall time recorded.

    Returns:
        the system, its kinematics, the arm's effort limits [N·m].
    """
    plant = MakeControllerPlant(scenario.plant)  # kinematics (and the effort limits) of the model
    effort = plant_effort_limits(plant)
    kin = TaskKinematics(plant, TIP_FRAME_NAME, scenario.task_frame, theta0)
    control = MakeFusedControlSystem(
        scenario, controller_name, kin, effort, theta0, force_source, system_class=_TimedFusedControlSystem
    )
    return control, kin, effort


def MakeControllerSide(
    scenario: Scenario,
    controller_name: str,
    theta0: np.ndarray,
    lcm: DrakeLcmInterface | None = None,
    wait_for_status: float = 0.0,
    clock: str | None = None,
) -> ControllerSide:
    """Builds the controller diagram of ``controller_name`` (module docstring) on ``lcm``.

    Args:
        lcm: the LCM bus (default: a DrakeLcm on ``scenario.hardware.lcm_url``); the caller pumps it with an
            LcmInterfaceSystem (one per process).
        clock: the command stamp, ``wall_clock`` or ``diagram_time`` (default: ``hardware.command_clock``).
        wait_for_status: at initialization, wait up to this long [s] for the first status (0: use what has
            arrived; Drake's ``wait_for_message_on_initialization_timeout``).

    Raises:
        ScenarioError: every problem, one line each.
    """
    errors = check_hardware(scenario, controller_name)
    if errors:
        raise ScenarioError("\n".join(errors))
    hw: HardwareConfig = scenario.hardware
    lcm = lcm or DrakeLcm(hw.lcm_url)
    clock = clock or hw.command_clock
    force_source = "force" if hw.force_source == "ft_sensor" else "generalized_contact_forces"
    control, kin, effort = MakeControlSystem(scenario, controller_name, theta0, force_source)
    n, j, period = kin.n, kin.j, control.period
    b = DiagramBuilder()
    status = b.AddNamedSystem(
        "status_subscriber",
        LcmSubscriberSystem.Make(
            hw.status_channel,
            lcmt_panda_status,
            lcm,
            use_cpp_serializer=True,
            wait_for_message_on_initialization_timeout=wait_for_status,
        ),
    )
    # The same messages as Python objects for the safety filter (it reads utime, which the receiver drops).
    status_py = b.AddNamedSystem(
        "status_subscriber_py",
        LcmSubscriberSystem.Make(
            hw.status_channel,
            lcmt_panda_status,
            lcm,
            wait_for_message_on_initialization_timeout=wait_for_status,
        ),
    )
    receiver = b.AddNamedSystem("status_receiver", PandaStatusReceiver(n))
    b.Connect(status.get_output_port(), receiver.get_input_port())
    joint_state = b.AddNamedSystem("joint_state", Multiplexer([n, n]))
    b.Connect(receiver.GetOutputPort("position_measured"), joint_state.get_input_port(0))
    b.Connect(receiver.GetOutputPort("velocity_measured"), joint_state.get_input_port(1))
    b.AddNamedSystem("fused_control", control)
    b.Connect(joint_state.get_output_port(), control.GetInputPort("joint_state"))
    if j and force_source == "generalized_contact_forces":
        sign = b.AddNamedSystem("external_torque_sign", Gain(hw.external_torque_sign, n))
        b.Connect(receiver.GetOutputPort("torque_external"), sign.get_input_port())
        b.Connect(sign.get_output_port(), control.GetInputPort("generalized_contact_forces"))
    elif j:
        ft = b.AddNamedSystem(
            "ft_subscriber", LcmSubscriberSystem.Make(hw.ft_channel, lcmt_force_torque, lcm)
        )
        force = b.AddNamedSystem("ft_force", FtSensorForce(kin, hw.ft_sensor_frame))
        b.Connect(ft.get_output_port(), force.GetInputPort("lcmt_force_torque"))
        b.Connect(joint_state.get_output_port(), force.GetInputPort("joint_state"))
        b.Connect(force.GetOutputPort("P"), control.GetInputPort("measured_force"))
    state = control.GetOutputPort("control_state")
    split = b.AddNamedSystem(
        "T_from_state", MakeSliceSelector(state.size(), [("T", n), ("rest", state.size() - n)])
    )
    b.Connect(state, split.get_input_port())
    lower, upper = kin.plant.GetPositionLowerLimits(), kin.plant.GetPositionUpperLimits()
    safety = b.AddNamedSystem(
        "safety_filter",
        SafetyFilter(
            n,
            period,
            effort,
            lower,
            upper,
            theta0=theta0,
            start_tolerance=hw.start_tolerance,
            max_torque_rate=hw.max_torque_rate,
            joint_limit_margin=hw.joint_limit_margin,
            status_timeout=hw.status_timeout,
        ),
    )
    b.Connect(split.GetOutputPort("T"), safety.GetInputPort("T_desired"))
    b.Connect(status_py.get_output_port(), safety.GetInputPort("lcmt_panda_status"))
    stamp = wall_clock_utime if clock == "wall_clock" else diagram_utime
    sender = b.AddNamedSystem("command_sender", TorqueCommandSender(n, stamp))
    b.Connect(safety.GetOutputPort("T_command"), sender.GetInputPort("torque"))
    publisher = b.AddNamedSystem(
        "command_publisher",
        LcmPublisherSystem.Make(
            hw.command_channel,
            lcmt_panda_command,
            lcm,
            publish_period=period,
            publish_offset=hw.command_offset,
        ),
    )
    b.Connect(sender.get_output_port(), publisher.get_input_port())
    loggers = {
        "control_state": LogVectorOutput(state, b, period),
        "joint_state": LogVectorOutput(joint_state.get_output_port(), b, period),
        "T_command": LogVectorOutput(safety.GetOutputPort("T_command"), b, period),
    }
    diagram = b.Build()
    diagram.set_name(f"{scenario.name}_{controller_name}_controller")
    side = ControllerSide(diagram, control, safety, loggers, lcm, hw, np.asarray(theta0, float), n, clock)
    control.stats = side.stats
    lcm.Subscribe(hw.status_channel, lambda _data: side.stats.status_arrived(time.perf_counter()))
    return side


#: The zero-torque command after a stop is sent this many times, one :data:`ZERO_TORQUE_SPACING` apart: over
#: UDP a single message can be lost, and the driver keeps the last command it got until it expires.
ZERO_TORQUE_REPEATS = 10
ZERO_TORQUE_SPACING = 1e-3


def command_zero_torque(side: ControllerSide, utime: int | None = None) -> None:
    """Publishes the zero-torque command on the command channel (after a stop, before exiting),
    :data:`ZERO_TORQUE_REPEATS` times over about 10 ms.

    Args:
        utime: the stamp [µs]; None: the side's clock at each send (the wall clock by default:
            drake-franka-driver discards a command whose stamp is not recent by its clock).
    """
    msg = lcmt_panda_command()
    msg.control_mode_expected = PandaControlMode.kTorque
    msg.num_joint_position = msg.num_joint_velocity = 0
    msg.num_joint_torque = side.n
    msg.joint_position, msg.joint_velocity = [], []
    msg.joint_torque = [0.0] * side.n
    wall = side.clock == "wall_clock"
    for k in range(ZERO_TORQUE_REPEATS):
        if k:
            time.sleep(ZERO_TORQUE_SPACING)
        msg.utime = int(utime) if utime is not None else (wall_clock_utime(None) if wall else 0)
        side.lcm.Publish(side.hardware.command_channel, msg.encode())


def advance_safely(simulator, side: ControllerSide, duration: float) -> tuple[str, float]:
    """Runs ``simulator`` to ``duration``; after a stop, Ctrl-C, SIGTERM or the end, commands zero torque
    (:func:`command_zero_torque`).

    Returns:
        ("", t) at the end, or (the stop's reason, its time). Ctrl-C (KeyboardInterrupt) is re-raised after
        the zero-torque command.
    """
    context = simulator.get_context()
    wall = side.clock == "wall_clock"

    def stamp() -> int | None:  # the wall clock (the real driver's), or the Diagram's time
        return None if wall else round(context.get_time() * 1e6)

    try:
        status = simulator.AdvanceTo(duration)
    except KeyboardInterrupt:  # Ctrl-C, or SIGTERM (rrc_drake.console.sigterm_as_interrupt)
        command_zero_torque(side, stamp())
        raise
    command_zero_torque(side, stamp())
    if status.reason() != status.ReturnReason.kReachedBoundaryTime:
        return status.message(), context.get_time()
    return "", context.get_time()


def warm_up(scenario: Scenario, controller_name: str, theta0: np.ndarray, samples: int = 3) -> float:
    """Runs a throwaway controller side on its own ``memq://`` bus for a few samples on a resting status at
    θ(0) (its state discarded), so that the compiled step is compiled or loaded from numba's cache and every
    first call is paid before the real side subscribes: a cold start then costs start-up time, never a
    stale-status stop. Returns the wall time it took [s]."""
    start = time.perf_counter()
    lcm = DrakeLcm("memq://")
    side = MakeControllerSide(scenario, controller_name, theta0, lcm)
    simulator = Simulator(side.diagram)
    period = side.control.period
    for k in range(samples):
        lcm.Publish(side.hardware.status_channel, resting_status(theta0, round(k * period * 1e6)).encode())
        lcm.HandleSubscriptions(0)
        if k == 0:
            simulator.Initialize()
        simulator.AdvanceTo((k + 1) * period)
    return time.perf_counter() - start
