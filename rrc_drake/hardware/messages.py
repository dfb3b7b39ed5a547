"""LCM message systems that Drake's Panda drivers do not cover.

- :class:`TorqueCommandSender`: torque (n) → ``lcmt_panda_command`` in torque mode, stamped with a clock of
  the caller's choice. Drake's ``PandaCommandSender`` stamps ``utime`` with the Diagram's time, but
  drake-franka-driver (RobotLocomotion/drake-franka-driver, ``franka-driver/franka_driver.cc``, commit
  0a42044) drops a torque command whose ``utime`` is more than ``--expire_sec`` from the robot PC's system
  clock (microseconds since the epoch), and then runs its own gravity-and-damping controller instead: on a
  real robot the stamp must be the wall clock.
- :class:`LibfrankaTorqueFilter` (the simulated driver): what libfranka does to a torque command before the
  motors see it when drake-franka-driver calls ``robot.control(callback, limit_rate=true, low_pass_freq)``:
  a first-order low-pass (libfranka's ``lowpassFilter``, the driver's ``--low_pass_freq``, default 30 Hz) and
  the torque-rate limit (``limitRate``, 1000 N·m/s: 1 N·m per 1 ms cycle).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np
from drake import lcmt_panda_command, lcmt_panda_status
from pydrake.common.value import Value
from pydrake.manipulation import PandaControlMode
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem


def wall_clock_utime(_context: Context) -> int:
    """Microseconds since the epoch (the robot PC's clock, as drake-franka-driver reads it)."""
    return time.time_ns() // 1000


def diagram_utime(context: Context) -> int:
    """The Diagram's time in microseconds (what Drake's PandaCommandSender stamps; the simulated driver)."""
    return round(context.get_time() * 1e6)


class TorqueCommandSender(LeafSystem):
    """torque (n) [N·m] → ``lcmt_panda_command`` (torque mode, positions and velocities empty).

    Ports: input ``torque`` (n); output ``lcmt_panda_command`` (abstract).
    """

    def __init__(self, n: int, clock: Callable[[Context], int] = diagram_utime) -> None:
        super().__init__()
        self._n, self._clock = n, clock
        self._torque = self.DeclareVectorInputPort("torque", n)
        self.DeclareAbstractOutputPort("lcmt_panda_command", lambda: Value(lcmt_panda_command()), self._Calc)

    def _Calc(self, context: Context, output) -> None:
        msg = lcmt_panda_command()
        msg.utime = int(self._clock(context))
        msg.control_mode_expected = PandaControlMode.kTorque
        msg.num_joint_position = msg.num_joint_velocity = 0
        msg.joint_position, msg.joint_velocity = [], []
        msg.num_joint_torque = self._n
        msg.joint_torque = [float(x) for x in self._torque.Eval(context)]
        output.set_value(msg)


def lowpass_gain(period: float, cutoff_hz: float) -> float:
    """libfranka's lowpassFilter gain: y_k = a·u_k + (1 − a)·y_{k−1}, a = h / (h + 1/(2π f_c))."""
    return period / (period + 1.0 / (2.0 * math.pi * cutoff_hz))


class LibfrankaTorqueFilter(LeafSystem):
    """The robot's command path (module docstring): low-pass, then the torque-rate limit.

    The output follows a new command as soon as it arrives (the driver applies it in the cycle that reads
    it); the filter's memory, the last applied torque, is stored once per cycle.

    Ports: input ``torque`` (n), the received command; output ``torque`` (n), what the motors apply.
    State: the torque applied at the last cycle (n).
    """

    def __init__(self, n: int, period: float, cutoff_hz: float, max_rate: float) -> None:
        super().__init__()
        self._a = 1.0 if cutoff_hz >= 1000.0 else lowpass_gain(period, cutoff_hz)  # libfranka: ≥ 1 kHz = off
        self._max_step = max_rate * period
        self._state = self.DeclareDiscreteState(n)
        self._input = self.DeclareVectorInputPort("torque", n)
        self.DeclareVectorOutputPort("torque", n, self._Calc)
        self.DeclarePeriodicDiscreteUpdateEvent(period_sec=period, offset_sec=0.0, update=self._Update)

    def _Calc(self, context: Context, output: BasicVector) -> None:
        last = context.get_discrete_state(0).get_value()
        filtered = self._a * self._input.Eval(context) + (1.0 - self._a) * last
        output.SetFromVector(last + np.clip(filtered - last, -self._max_step, self._max_step))

    def _Update(self, context: Context, discrete_state: DiscreteValues) -> None:
        discrete_state.get_mutable_vector(0).SetFromVector(self.get_output_port().Eval(context))


def resting_status(theta0, utime: int = 0) -> lcmt_panda_status:
    """The status of the robot at rest at θ(0) (velocities, torques and external torques zero)."""
    n = len(theta0)
    msg = lcmt_panda_status()
    msg.utime = int(utime)
    msg.num_joints = n
    zeros = [0.0] * n
    msg.joint_position = [float(x) for x in theta0]
    msg.joint_position_desired = list(msg.joint_position)
    msg.joint_velocity = msg.joint_velocity_desired = msg.joint_acceleration_desired = zeros
    msg.joint_torque = msg.joint_torque_desired = msg.joint_torque_external = zeros
    msg.control_command_success_rate = 1.0
    msg.robot_utime = int(utime)
    return msg
