"""Both sides together, and the runners of ``rrc-drake control`` / ``sim-robot`` / ``hil``.

``hil``: the simulated robot and the controller, each its own Diagram as built for separate processes, in one
parent Diagram whose only link between them is one LCM bus (``memq://``, pumped by one LcmInterfaceSystem).
The Simulator runs as fast as it can (the messages carry the time), so the run is deterministic and a test
can compare it with ``simulate``.

The message path delays the loop by one sample: the robot publishes the status of x(t_k) at t_k; the
controller's update at t_k reads the newest status it has, x(t_{k−1}) (the message published at t_k is pumped
at the start of the next step); its command, published at t_{k+1}, is applied from t_{k+1}. ``simulate``
computes T_k from x(t_k) and applies it over [t_k, t_{k+1}).
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass, field

import numpy as np
from pydrake.lcm import DrakeLcm
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.lcm import LcmInterfaceSystem

from rrc_drake.diagrams.initial_pose import scenario_kinematics
from rrc_drake.hardware.controller_side import ControllerSide, MakeControllerSide, advance_safely
from rrc_drake.hardware.robot_side import (
    MakeRobotSide,
    RobotSide,
    publish_resting_status,
    set_robot_initial_state,
)
from rrc_drake.metrics import RunResult
from rrc_drake.scenario.schema import FAST_SIMULATOR, Scenario
from rrc_drake.simulation.simulate import apply_simulator_settings, sampled_at
from rrc_drake.systems.trajectory import DesiredTrajectory


@dataclass
class HilRun:
    """What a HIL run returns: the two sides, the simulator's end, and the logs."""

    robot: RobotSide
    controller: ControllerSide
    status: str
    reason: str
    stopped_at_s: float | None
    wall_time_s: float
    sim_time_s: float
    logs: dict[str, np.ndarray] = field(default_factory=dict)


def MakeHil(scenario: Scenario, controller_name: str, theta0: np.ndarray, lcm_url: str = "memq://"):
    """The parent diagram of both sides on one LCM bus; returns (diagram, robot, controller, lcm)."""
    lcm = DrakeLcm(lcm_url)
    builder = DiagramBuilder()
    builder.AddNamedSystem("lcm_bus", LcmInterfaceSystem(lcm))
    robot = MakeRobotSide(scenario, lcm, theta0)
    controller = MakeControllerSide(scenario, controller_name, theta0, lcm, clock="diagram_time")
    builder.AddSystem(robot.diagram)
    builder.AddSystem(controller.diagram)
    diagram = builder.Build()
    diagram.set_name(f"{scenario.name}_{controller_name}_hil")
    return diagram, robot, controller, lcm


def run_hil(
    scenario: Scenario,
    controller_name: str,
    theta0: np.ndarray,
    duration: float | None = None,
    monitor=None,
    realtime_rate: float = 0.0,
) -> HilRun:
    """Runs both sides over memq for ``duration`` (default: the scenario's) as fast as the machine can.

    Args:
        monitor: a Simulator monitor (``simulator.set_monitor``), e.g. to interrupt a run in a test.
        realtime_rate: > 0 paces the run at that multiple of real time (``--realtime``, the bench's loop
            timing: the status age and late cycles mean something only then); 0 runs as fast as it can.
    """
    diagram, robot, controller, lcm = MakeHil(scenario, controller_name, theta0)
    simulator = Simulator(diagram)
    apply_simulator_settings(simulator, FAST_SIMULATOR)  # the fused configuration's integrator, as simulate's
    if monitor is not None:
        simulator.set_monitor(monitor)
    simulator.set_target_realtime_rate(realtime_rate)
    context = simulator.get_mutable_context()
    set_robot_initial_state(robot, context, scenario, theta0)
    duration = scenario.duration if duration is None else duration
    start = time.perf_counter()
    publish_resting_status(robot, lcm, theta0)
    lcm.HandleSubscriptions(0)
    simulator.Initialize()
    reason, t_end = advance_safely(simulator, controller, duration)
    stopped = t_end if reason else None
    wall = time.perf_counter() - start
    logs = {}
    for side, loggers in (("robot", robot.loggers), ("controller", controller.loggers)):
        for name, logger in loggers.items():
            log = logger.FindLog(context)
            logs[f"{side}.{name}.t"] = log.sample_times().copy()
            logs[f"{side}.{name}"] = log.data().T.copy()
    return HilRun(
        robot,
        controller,
        "diverged" if reason else "complete",
        reason,
        stopped,
        wall,
        context.get_time(),
        logs,
    )


def hil_run_result(run: HilRun, scenario: Scenario, controller_name: str) -> RunResult:
    """The HIL run as a :class:`RunResult` of the robot's truth, so ``compute_metrics`` gives the numbers
    ``simulate`` gives: y from the plant's logged state (the controller's kinematic model), P the plant's
    contact force, T the command the controller sent (row k: the command in effect over [t_k, t_{k+1}))."""
    frame = scenario.task_frame
    t = run.logs["robot.state.t"]
    state = run.logs["robot.state"]
    n = run.controller.n
    kin = scenario_kinematics(scenario, run.controller.theta0)
    y = np.array([kin.evaluate(x[:n]).y for x in state])
    trajectory = DesiredTrajectory(frame.l_p, frame.j, scenario.trajectory)
    x_d, P_d = sampled_at(trajectory.x_d, t, frame.l_p), sampled_at(trajectory.P_d, t, frame.j)
    P = run.logs["robot.P"] if frame.j else np.zeros((len(t), 0))
    T = np.zeros((len(t), n))
    sent = run.logs["controller.T_command"]  # logged at t_k: the command published at t_{k−1} + offset
    T[: len(sent) - 1] = sent[1:]
    T[len(sent) - 1 :] = sent[-1]
    signals = {
        "t": t,
        "T": T,
        "y": y,
        "P": P,
        "x_d": x_d,
        "P_d": P_d,
        "E_p": x_d - y[:, : frame.l_p],
        "E_o": -y[:, frame.l_p : frame.l],
        "E_f": P_d - P,
        "theta": state[:, :n],
        "thetadot": state[:, n:],
    }
    result = RunResult(
        scenario.name,
        controller_name,
        np.asarray(run.controller.theta0, float),
        signals=signals,
        wall_time_s=run.wall_time_s,
        sim_time_s=run.sim_time_s,
        terminated_early=run.reason,
        stopped_at_s=run.stopped_at_s,
    )
    return result


def simulate_equivalent(scenario: Scenario, controller_name: str) -> Scenario:
    """The in-process scenario that a HIL run of ``controller_name`` should match: where the robot adds
    gravity (``hardware.robot_compensates_gravity``), the same g(q) of the nominal model as the controller's
    gravity compensation (the simulated firmware and ``gravity_compensation`` use one model)."""
    out = copy.deepcopy(scenario)
    if scenario.hardware.robot_compensates_gravity:
        out.controllers[controller_name].gravity_compensation = True
    return out
