"""The robot side for testing: ``rrc-drake sim-robot``, a simulated Panda driver in the style of Drake's
``hardware_sim``.

The scenario's plant and wall (the same MultibodyPlant that ``simulate`` runs), wired to LCM as
``drake-franka-driver`` wires the real robot::

    LcmSubscriberSystem(PANDA_COMMAND) ─► PandaCommandReceiver(kTorque) ─► τ_cmd ─► libfranka's low-pass
        and rate limit (rrc_drake.hardware.messages) ─► (+ g(q)) ─► plant
    plant ─► PandaStatusSender (θ, θ̇, τ_cmd, τ_ext = the generalized contact forces) ─► LcmPublisherSystem
        (PANDA_STATUS), every status period
    plant ─► FtSensorPublisher ─► LcmPublisherSystem(FT_SENSOR)

Gravity: with ``hardware.robot_compensates_gravity`` the driver adds g(q) of the robot's own model (the
nominal model, without any payload the scenario adds to the plant) to every command, as the Panda's firmware
does. Loggers keep the truth (the plant's state and contact force) for comparison.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from drake import lcmt_force_torque, lcmt_panda_command, lcmt_panda_status
from pydrake.lcm import DrakeLcmInterface
from pydrake.manipulation import PandaCommandReceiver, PandaControlMode, PandaStatusSender
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import Context, Diagram, DiagramBuilder, DiscreteValues, LeafSystem
from pydrake.systems.lcm import LcmPublisherSystem, LcmSubscriberSystem
from pydrake.systems.primitives import Adder, Demultiplexer, LogVectorOutput, VectorLogSink

from rrc_drake.diagrams.loop_parts import controller_model_config
from rrc_drake.hardware.force import FtSensorPublisher
from rrc_drake.hardware.messages import LibfrankaTorqueFilter, resting_status
from rrc_drake.plant.arm_and_wall import AddArmAndWall, ArmAndWall, MakeControllerPlant
from rrc_drake.plant.arm_model import set_arm_parameters
from rrc_drake.scenario.hardware import HardwareConfig
from rrc_drake.scenario.schema import Scenario
from rrc_drake.systems.sensors import ContactForceSensor


class GravityCompensation(LeafSystem):
    """[θ; θ̇] → −τ_g(θ_k) [N·m] of a model plant, sampled once per cycle as the firmware computes it: the
    torque that holds the arm against gravity (Drake's CalcGravityGeneralizedForces is τ_g on the right-hand
    side, M v̇ + C v = τ_g + τ). Model-based: the robot's own nominal model, as the firmware's.

    Ports: input ``state`` (2n); output ``g`` (n), held between samples.
    """

    def __init__(self, model: MultibodyPlant, period: float, theta0: np.ndarray) -> None:
        super().__init__()
        self._model, self._context = model, model.CreateDefaultContext()
        n = model.num_velocities()
        self._state = self.DeclareVectorInputPort("state", 2 * n)
        self._g = self.DeclareDiscreteState(self._gravity(theta0))
        self.DeclareStateOutputPort("g", self._g)
        self.DeclarePeriodicDiscreteUpdateEvent(period_sec=period, offset_sec=0.0, update=self._Update)

    def _gravity(self, q: np.ndarray) -> np.ndarray:
        self._model.SetPositions(self._context, q)
        return -self._model.CalcGravityGeneralizedForces(self._context)

    def _Update(self, context: Context, discrete_state: DiscreteValues) -> None:
        q = self._state.Eval(context)[: self._model.num_positions()]
        discrete_state.get_mutable_vector(0).SetFromVector(self._gravity(q))


@dataclass
class RobotSide:
    """The built robot diagram and handles to its parts."""

    diagram: Diagram
    arm: ArmAndWall
    loggers: dict[str, VectorLogSink]
    hardware: HardwareConfig


def MakeRobotSide(scenario: Scenario, lcm: DrakeLcmInterface, theta0: np.ndarray) -> RobotSide:
    """Builds the simulated robot of ``scenario`` (module docstring) on ``lcm`` (pumped by the caller),
    starting at rest at ``theta0``."""
    hw: HardwareConfig = scenario.hardware
    b = DiagramBuilder()
    arm = AddArmAndWall(b, scenario.plant)
    plant, n = arm.plant, arm.plant.num_velocities()
    period = hw.status_period
    command = b.AddNamedSystem(
        "command_subscriber",
        LcmSubscriberSystem.Make(hw.command_channel, lcmt_panda_command, lcm, use_cpp_serializer=True),
    )
    receiver = b.AddNamedSystem("command_receiver", PandaCommandReceiver(n, PandaControlMode.kTorque))
    b.Connect(command.get_output_port(), receiver.GetInputPort("lcmt_panda_command"))
    state = plant.get_state_output_port(arm.model_instance)
    split = b.AddNamedSystem("state_split", Demultiplexer([n, n]))
    b.Connect(state, split.get_input_port())
    b.Connect(split.get_output_port(0), receiver.GetInputPort("position_measured"))
    actuation = plant.get_actuation_input_port(arm.model_instance)
    libfranka = b.AddNamedSystem(
        "libfranka_filter",
        LibfrankaTorqueFilter(n, period, hw.driver_low_pass_hz, hw.driver_max_torque_rate),
    )
    b.Connect(receiver.GetOutputPort("torque"), libfranka.get_input_port())
    applied = libfranka.get_output_port()
    if hw.robot_compensates_gravity:
        gravity = b.AddNamedSystem(
            "firmware_gravity",
            GravityCompensation(MakeControllerPlant(controller_model_config(scenario)), period, theta0),
        )
        b.Connect(state, gravity.get_input_port())
        total = b.AddNamedSystem("command_plus_gravity", Adder(2, n))
        b.Connect(applied, total.get_input_port(0))
        b.Connect(gravity.get_output_port(), total.get_input_port(1))
        b.Connect(total.get_output_port(), actuation)
    else:
        b.Connect(applied, actuation)
    sender = b.AddNamedSystem("status_sender", PandaStatusSender(n))
    b.Connect(split.get_output_port(0), sender.GetInputPort("position_measured"))
    b.Connect(split.get_output_port(1), sender.GetInputPort("velocity_measured"))
    b.Connect(applied, sender.GetInputPort("torque_commanded"))
    b.Connect(
        plant.get_generalized_contact_forces_output_port(arm.model_instance),
        sender.GetInputPort("torque_external"),
    )
    publisher = b.AddNamedSystem(
        "status_publisher",
        LcmPublisherSystem.Make(
            hw.status_channel, lcmt_panda_status, lcm, publish_period=period, use_cpp_serializer=True
        ),
    )
    b.Connect(sender.get_output_port(), publisher.get_input_port())
    ft = b.AddNamedSystem(
        "ft_sensor", FtSensorPublisher(plant, hw.ft_sensor_frame or arm.tip_frame.name(), arm.tip_body.name())
    )
    b.Connect(plant.get_contact_results_output_port(), ft.GetInputPort("contact_results"))
    b.Connect(state, ft.GetInputPort("state"))
    ft_pub = b.AddNamedSystem(
        "ft_publisher", LcmPublisherSystem.Make(hw.ft_channel, lcmt_force_torque, lcm, publish_period=period)
    )
    b.Connect(ft.get_output_port(), ft_pub.get_input_port())
    loggers = {"state": LogVectorOutput(state, b, period)}
    if scenario.task_frame.j:
        truth = b.AddNamedSystem("true_force", ContactForceSensor(plant, arm.tip_body, scenario.task_frame))
        b.Connect(plant.get_contact_results_output_port(), truth.get_input_port())
        loggers["P"] = LogVectorOutput(truth.get_output_port(), b, period)
    diagram = b.Build()
    diagram.set_name(f"{scenario.name}_robot")
    return RobotSide(diagram, arm, loggers, hw)


def set_robot_initial_state(
    robot: RobotSide, root_context: Context, scenario: Scenario, theta0: np.ndarray
) -> None:
    """The plant at rest at θ(0), with the scenario's physical parameters (mass scale)."""
    plant = robot.arm.plant
    context = plant.GetMyMutableContextFromRoot(root_context)
    set_arm_parameters(plant, context, scenario.plant)
    plant.SetPositions(context, robot.arm.model_instance, theta0)
    plant.SetVelocities(context, robot.arm.model_instance, np.zeros(len(theta0)))


def publish_resting_status(robot: RobotSide, lcm: DrakeLcmInterface, theta0: np.ndarray) -> None:
    """One status of the robot at rest at θ(0), as a running driver has published before any controller
    connects (a controller's first sample then has a status to read)."""
    lcm.Publish(robot.hardware.status_channel, resting_status(theta0).encode())
