"""The LCM robot protocol (rrc_drake.hardware): safety stops, the simulated driver, and HIL vs simulate.

The controller side runs against a hand-driven status stream (a test publishes each lcmt_panda_status) for
the stops, and against the simulated robot over memq:// for the closed loop.
"""

import math

import numpy as np
import pytest
from drake import lcmt_panda_command, lcmt_panda_status
from pydrake.lcm import DrakeLcm
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.lcm import LcmInterfaceSystem

from rrc_drake import EXAMPLES_DIR
from rrc_drake.diagrams.closed_loop import MakeClosedLoop
from rrc_drake.hardware.controller_side import MakeControllerSide, command_zero_torque
from rrc_drake.hardware.hil import hil_run_result, run_hil, simulate_equivalent
from rrc_drake.hardware.safety import joint_limit_violation, rate_limited
from rrc_drake.metrics import compute_metrics
from rrc_drake.scenario.errors import ScenarioError
from rrc_drake.scenario.loading import LoadScenario
from rrc_drake.scenario.schema import AcceptanceConfig
from rrc_drake.simulation.simulate import simulate_closed_loop


@pytest.fixture(scope="module")
def panda():
    return LoadScenario(filename=EXAMPLES_DIR / "panda_table.yaml")


def _status(q, v=None, utime=0):
    msg = lcmt_panda_status()
    n = len(q)
    z = [0.0] * n
    msg.utime, msg.num_joints = int(utime), n
    msg.joint_position = [float(x) for x in q]
    msg.joint_velocity = z if v is None else [float(x) for x in v]
    msg.joint_position_desired = msg.joint_velocity_desired = msg.joint_acceleration_desired = z
    msg.joint_torque = msg.joint_torque_desired = msg.joint_torque_external = z
    return msg


class HandDrivenRobot:
    """The controller side alone; the test publishes the status of each sample by hand."""

    def __init__(self, scenario, controller="proposed"):
        self.lcm = DrakeLcm("memq://")
        self.theta0 = np.asarray(scenario.theta0, float)
        self.side = MakeControllerSide(scenario, controller, self.theta0, self.lcm)
        builder = DiagramBuilder()
        builder.AddSystem(LcmInterfaceSystem(self.lcm))
        builder.AddSystem(self.side.diagram)
        self.simulator = Simulator(builder.Build())
        self.commands = []
        self.lcm.Subscribe(
            scenario.hardware.command_channel,
            lambda data: self.commands.append(lcmt_panda_command.decode(data)),
        )
        self.k = 0

    def step(self, q=None, publish=True):
        """Publishes the status of sample k (unless not ``publish``) and advances one period; returns the
        simulator's status."""
        if publish:
            q = self.theta0 if q is None else q
            self.lcm.Publish("PANDA_STATUS", _status(q, utime=1000 * (self.k + 1)).encode())
            self.lcm.HandleSubscriptions(0)
        if self.k == 0:
            self.simulator.Initialize()
        self.k += 1
        status = self.simulator.AdvanceTo(self.k * 1e-3)
        self.lcm.HandleSubscriptions(0)
        return status

    def run(self, samples, **kw):
        for _ in range(samples):
            status = self.step(**kw)
            if status.reason() != status.ReturnReason.kReachedBoundaryTime:
                return status
        return None


def test_rate_limit_and_joint_limits_are_what_they_say():
    T = rate_limited(np.array([5.0, -5.0, 0.3]), np.array([0.0, 0.0, 0.0]), 1.0)
    np.testing.assert_array_equal(T, [1.0, -1.0, 0.3])
    lo, hi = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    assert joint_limit_violation(np.array([0.0, 0.94]), lo, hi, 0.05) == ""
    assert "joint 2" in joint_limit_violation(np.array([0.0, 0.96]), lo, hi, 0.05)
    assert "joint 1" in joint_limit_violation(np.array([-0.951, 0.0]), lo, hi, 0.05)


def test_stale_status_stops_and_zero_torque_is_the_last_command(panda):
    robot = HandDrivenRobot(panda)
    assert robot.run(10) is None  # a status every sample: no stop
    sent = len(robot.commands)
    assert sent >= 8
    status = robot.run(20, publish=False)  # the robot process stops publishing
    assert status is not None and "stale status" in status.message()
    stop_time = robot.simulator.get_context().get_time()
    # The newest status is from sample 10 (t = 9 ms as the controller sees it, utime 10 ms); the stop comes
    # after status_timeout = 5 ms without a new one.
    assert 0.014 <= stop_time <= 0.017
    command_zero_torque(robot.side, int(stop_time * 1e6))
    robot.lcm.HandleSubscriptions(0)
    assert list(robot.commands[-1].joint_torque) == [0.0] * 7
    n_after = len(robot.commands)
    robot.lcm.HandleSubscriptions(0)
    assert len(robot.commands) == n_after  # nothing more is sent


def test_a_nan_in_the_status_stops_the_run(panda):
    robot = HandDrivenRobot(panda)
    assert robot.run(3) is None
    q = robot.theta0.copy()
    q[3] = math.nan
    status = robot.run(2, q=q)  # seen at the next sample's update (the status of sample k arrives after it)
    assert status is not None and "not finite" in status.message()


def test_a_joint_near_its_limit_stops_the_run(panda):
    robot = HandDrivenRobot(panda)
    assert robot.run(3) is None
    upper = robot.side.control._kin.plant.GetPositionUpperLimits()
    q = robot.theta0.copy()
    q[5] = upper[5] - 0.01  # inside the 0.05 rad margin (θ₆(0) = 2.31, limit 3.75)
    status = robot.run(3, q=q)
    assert status is not None and "joint 6" in status.message() and "joint_limit_margin" in status.message()


def test_a_robot_away_from_theta0_is_refused_at_the_first_sample(panda):
    robot = HandDrivenRobot(panda)
    q = robot.theta0.copy()
    q[0] += 0.2
    status = robot.step(q=q)
    assert "not at the scenario's θ(0)" in status.message()


def test_gravity_compensation_twice_is_refused(panda):
    scenario = LoadScenario(filename=EXAMPLES_DIR / "panda_table.yaml")
    scenario.controllers["proposed"].gravity_compensation = True
    with pytest.raises(ScenarioError, match="robot adds gravity itself"):
        MakeControllerSide(scenario, "proposed", np.asarray(scenario.theta0), DrakeLcm("memq://"))


def test_hil_matches_simulate_and_its_commands_respect_the_rate_and_effort_limits(panda):
    """0.3 s of the Panda task over memq (the robot adds gravity, as the Panda's firmware) against simulate
    with the controller adding the same g(q); the message path delays the state by one sample."""
    scenario = LoadScenario(filename=EXAMPLES_DIR / "panda_table.yaml")
    scenario.duration = 0.3
    scenario.settle_time = 0.1
    scenario.controllers = {"proposed": scenario.controllers["proposed"]}
    scenario.controllers["proposed"].acceptance = AcceptanceConfig()  # its bounds are for 8 s, after 0.5 s
    # Only the message path differs from simulate: no torque-rate limits, no driver low-pass (the Panda's
    # table gains are not stable with them: docs/hardware.md).
    scenario.hardware.max_torque_rate = 1.0e3
    scenario.hardware.driver_max_torque_rate = 1.0e6
    scenario.hardware.driver_low_pass_hz = 1000.0
    theta0 = np.asarray(scenario.theta0)
    run = run_hil(scenario, "proposed", theta0)
    assert run.status == "complete", run.reason
    hil = compute_metrics(hil_run_result(run, scenario, "proposed"), settle_time=0.1)
    eq = simulate_equivalent(scenario, "proposed")
    loop = MakeClosedLoop(eq, "proposed", theta0, fused=True)
    sim = compute_metrics(simulate_closed_loop(loop, eq), settle_time=0.1)
    assert hil["max_abs_Ep_after_0.1s"] < 1e-3 and sim["max_abs_Ep_after_0.1s"] < 1e-3
    assert abs(hil["max_abs_Ef_after_0.1s"] - sim["max_abs_Ef_after_0.1s"]) < 2.0
    T = run.logs["controller.T_command"]
    effort = run.controller.safety._effort
    assert np.all(np.abs(T) <= effort + 1e-12)
    assert np.max(np.abs(np.diff(T, axis=0))) <= 1.0e3 + 1e-9


@pytest.mark.parametrize("source", ["joint_torque_external", "ft_sensor"])
def test_the_force_the_controller_reads_is_the_plants_contact_force(panda, source):
    """P from τ_ext (f̂ = (J_v J_vᵀ)⁻¹ J_v τ_ext) or from the F/T message equals the plant's contact force of
    the status it came from (the message path: two logged rows later)."""
    scenario = LoadScenario(filename=EXAMPLES_DIR / "panda_table.yaml")
    scenario.hardware.force_source = source
    run = run_hil(scenario, "proposed", np.asarray(scenario.theta0), duration=0.08)
    assert run.status == "complete", run.reason
    truth = run.logs["robot.P"][:, 0]
    j0 = 7 + 6 + 6  # control_state: [T (7) | y (6) | ẏ (6) | P (1) …]
    measured = run.logs["controller.control_state"][:, j0]
    assert truth.max() > 5.0  # the tip is on the table and pressing
    np.testing.assert_allclose(measured[2:], truth[:-2], rtol=1e-9, atol=1e-9)


def test_ctrl_c_commands_zero_torque_and_is_reraised(panda):
    scenario = LoadScenario(filename=EXAMPLES_DIR / "panda_table.yaml")
    seen = []

    def interrupt(context):
        if context.get_time() >= 0.02:
            raise KeyboardInterrupt

    lcm_commands = []
    original = command_zero_torque

    def record(side, utime=0):
        side.lcm.Subscribe(
            side.hardware.command_channel, lambda d: lcm_commands.append(lcmt_panda_command.decode(d))
        )
        original(side, utime)
        side.lcm.HandleSubscriptions(0)
        seen.append(utime)

    import rrc_drake.hardware.controller_side as cs

    cs.command_zero_torque = record
    try:
        with pytest.raises(KeyboardInterrupt):
            run_hil(scenario, "proposed", np.asarray(scenario.theta0), duration=0.5, monitor=interrupt)
    finally:
        cs.command_zero_torque = original
    assert len(seen) == 1 and 19_000 <= seen[0] <= 21_000
    assert list(lcm_commands[-1].joint_torque) == [0.0] * 7


def test_the_force_estimate_under_joint_torque_noise_has_the_predicted_covariance(panda):
    """τ_ext + ε, ε ~ N(0, σ² I): the estimate P̂ = R_f(−f̂) with f̂ = (J_v J_vᵀ)⁻¹ J_v (τ_ext + ε) (the compiled
    step's force_from_generalized) errs by R_f (J_v J_vᵀ)⁻¹ J_v ε, of variance σ² R_f (J_v J_vᵀ)⁻¹ R_fᵀ."""
    from rrc_drake.diagrams.initial_pose import scenario_kinematics
    from rrc_drake.kernels.step import force_from_generalized
    from rrc_drake.systems.fused import motion_rows

    theta0 = np.asarray(panda.theta0)
    kin = scenario_kinematics(panda, theta0)
    R_c, R_f = motion_rows(kin), kin.task_frame.R_force
    Jv = kin.evaluate(theta0).Jv_WE
    f_true = np.array([0.0, 0.0, 10.0])  # the table pushing the tool up with 10 N
    tau = Jv.T @ f_true
    sigma, rng = 0.5, np.random.default_rng(7)
    P = np.empty(1)
    estimates = []
    for _ in range(4000):
        assert force_from_generalized(Jv, R_c, R_f, tau + sigma * rng.standard_normal(7), P)
        estimates.append(P[0])
    estimates = np.array(estimates)
    predicted_std = sigma * np.sqrt(R_f @ np.linalg.inv(Jv @ Jv.T) @ R_f.T)[0, 0]
    assert abs(estimates.mean() - 10.0) < 4 * predicted_std / np.sqrt(len(estimates))  # unbiased
    assert abs(estimates.std() / predicted_std - 1.0) < 0.05  # 4000 samples: the std's own error is ~1 %
    assert predicted_std > sigma  # at this pose J_v's small singular values amplify the torque noise


def test_the_torque_rate_is_limited_to_the_pandas_1_nm_per_sample(panda):
    """The first samples ask for tens of N·m (the 10 N force error, the held weight); the command ramps."""
    robot = HandDrivenRobot(panda)
    assert robot.run(30) is None
    robot.lcm.HandleSubscriptions(0)
    T = np.array([c.joint_torque for c in robot.commands])
    assert np.max(np.abs(T[-1])) > 5.0  # it asked for more than one step
    steps = np.abs(np.diff(np.vstack([np.zeros(7), T]), axis=0))
    assert np.max(steps) <= 1.0 + 1e-12
    assert np.isclose(np.max(steps), 1.0)  # the limit is what bounds it


def test_the_runtime_monitor_stops_the_hardware_loop_as_in_simulation(panda):
    scenario = LoadScenario(filename=EXAMPLES_DIR / "panda_table.yaml")
    scenario.limits.max_joint_speed = 0.5  # [rad/s]
    robot = HandDrivenRobot(scenario)
    assert robot.run(3) is None
    v = np.zeros(7)
    v[2] = 0.8
    robot.lcm.Publish("PANDA_STATUS", _status(robot.theta0, v, utime=1000 * (robot.k + 1)).encode())
    robot.lcm.HandleSubscriptions(0)
    status = robot.run(3, publish=False)
    assert status is not None and "joint speed" in status.message()
