"""The ``hardware`` section of a scenario: how the controller talks to a robot over Drake's LCM protocol.

The defaults are Drake's: the channels of ``drake-franka-driver`` (``PANDA_STATUS``, ``PANDA_COMMAND``), a
1 kHz status, torque mode, and the Panda's firmware adding gravity to the commanded torque.
"""

# No `from __future__ import annotations`: Drake's yaml_load_typed reads the fields' real types.
import math
import re
from dataclasses import dataclass

#: hardware.force_source values: an F/T sensor on its own channel, or the status's external joint torques.
FORCE_SOURCES = ("joint_torque_external", "ft_sensor")


def lcm_url_problem(url: str) -> str | None:
    """None for an LCM URL the robot path can use, else what is wrong with it: ``memq://`` (one process) or
    ``udpm://GROUP:PORT[?ttl=N]`` with GROUP an IPv4 multicast address (224.0.0.0/4), PORT 1–65535 and
    N 0–255 (ttl=0: this host only; two PCs need ttl=1)."""
    expected = "memq:// or udpm://GROUP:PORT[?ttl=N] with a multicast GROUP (224.0.0.0 to 239.255.255.255)"
    if not isinstance(url, str) or not url:
        return f"{expected}, got {url!r}"
    if url.startswith("memq://"):
        return None
    match = re.fullmatch(r"udpm://(\d+)\.(\d+)\.(\d+)\.(\d+):(\d+)(\?ttl=(\d+))?", url)
    if not match:
        return f"{expected}, got {url!r}"
    octets, port, ttl = [int(match.group(i)) for i in range(1, 5)], int(match.group(5)), match.group(7)
    if not (224 <= octets[0] <= 239 and all(0 <= o <= 255 for o in octets)):
        return f"{expected}: {'.'.join(map(str, octets))} is not a multicast group, got {url!r}"
    if not 1 <= port <= 65535:
        return f"{expected}: port {port} is not in 1–65535, got {url!r}"
    if ttl is not None and not 0 <= int(ttl) <= 255:
        return f"{expected}: ttl {ttl} is not in 0–255, got {url!r}"
    return None


@dataclass
class HardwareConfig:
    """The robot side of ``rrc-drake control`` / ``sim-robot`` / ``hil``.

    Attributes:
        lcm_url: the LCM bus: ``memq://`` (one process: ``hil`` and the tests) or ``udpm://GROUP:PORT?ttl=0``
            on a lab network (Drake's default bus is udpm://239.255.76.67:7667?ttl=0).
        status_channel: ``lcmt_panda_status`` messages from the robot (drake-franka-driver: PANDA_STATUS).
        command_channel: ``lcmt_panda_command`` messages to the robot (drake-franka-driver: PANDA_COMMAND).
        ft_channel: ``lcmt_force_torque`` messages of an F/T sensor (force_source ``ft_sensor``).
        status_period: the robot's status period [s] (the Panda's 1 kHz); it equals the controller's period.
        force_source: where the controller's P comes from: ``joint_torque_external`` (the status's external
            joint torques τ_ext, f̂ = (J Jᵀ)⁻¹ J τ_ext restricted to the force rows: a Panda without an F/T
            sensor) or ``ft_sensor`` (the F/T channel, in the tool frame, rotated into the task frame).
        external_torque_sign: +1 if the status's ``joint_torque_external`` is the torque the environment
            applies TO the robot (Drake's generalized contact forces; the simulated driver's), −1 if the
            driver reports the torque the robot applies to the environment. Check it at first contact
            (docs/hardware.md).
        ft_sensor_frame: the model frame in which the F/T sensor's force is expressed ("" = the tip frame).
        robot_compensates_gravity: the robot adds g(q) to every commanded torque (the Panda's firmware:
            libfranka's torque commands are "without gravity"); the controller then adds none itself (a
            controller with gravity_compensation: true is refused) and the simulated driver adds g(q) of its
            model, as the firmware does.
        status_timeout: the largest age [s] of the newest status at a controller sample; older: stale, stop.
        joint_limit_margin: stop when a joint comes within this margin [rad] of the model's position limits.
        max_torque_rate: the largest change of any commanded joint torque per controller sample [N·m] (the
            Panda's 1 N·m per 1 ms); larger steps are limited to it.
        start_tolerance: the largest |θᵢ − θᵢ(0)| [rad] of the robot at the first sample: the scenario's task
            starts at θ(0) (its x_d(0), its posture); move the robot there first.
        command_clock: what stamps a command's ``utime``: ``wall_clock`` (microseconds since the epoch, what
            drake-franka-driver compares with its system clock to expire commands) or ``diagram_time`` (the
            controller Diagram's time; ``hil`` always uses it: both sides share one simulated clock).
        driver_low_pass_hz: the simulated driver's low-pass on the received torque (drake-franka-driver's
            ``--low_pass_freq``, default 30 Hz, passed to libfranka; ≥ 1000 Hz: off).
        driver_max_torque_rate: the simulated driver's torque-rate limit [N·m/s] (libfranka's limitRate,
            1000 N·m/s, on because drake-franka-driver calls robot.control with limit_rate = true).
        wait_for_status: how long ``rrc-drake control`` waits for the first status [s] before giving up.
        command_offset: the command of the sample at t_k is published at t_k + command_offset [s] (0 <
            offset < period): the controller's compute and network time, after which a real robot applies it
            within the same 1 ms cycle.
    """

    lcm_url: str = "memq://"
    status_channel: str = "PANDA_STATUS"
    command_channel: str = "PANDA_COMMAND"
    ft_channel: str = "FT_SENSOR"
    status_period: float = 1e-3
    force_source: str = "joint_torque_external"
    external_torque_sign: float = 1.0
    ft_sensor_frame: str = ""
    robot_compensates_gravity: bool = True
    status_timeout: float = 5e-3
    joint_limit_margin: float = 0.05
    max_torque_rate: float = 1.0
    command_offset: float = 1e-4
    start_tolerance: float = 0.05
    command_clock: str = "wall_clock"
    driver_low_pass_hz: float = 30.0
    driver_max_torque_rate: float = 1000.0
    wait_for_status: float = 5.0

    def validate(self) -> list[str]:
        """The problems of this section, one line each naming its field (empty if none)."""
        errors = []
        for name in ("status_channel", "command_channel", "ft_channel"):
            if not getattr(self, name).strip():
                errors.append(f"hardware.{name}: an LCM channel name, not empty")
        problem = lcm_url_problem(self.lcm_url)
        if problem:
            errors.append(f"hardware.lcm_url: {problem}")
        channels = [self.status_channel, self.command_channel, self.ft_channel]
        if len(set(channels)) < len(channels):
            errors.append(
                "hardware: status_channel, command_channel and ft_channel must be distinct (a node would "
                f"read its own messages), got {channels}"
            )
        if self.force_source not in FORCE_SOURCES:
            errors.append(
                f"hardware.force_source: one of {', '.join(FORCE_SOURCES)}, got {self.force_source!r}"
            )
        if self.external_torque_sign not in (1.0, -1.0):
            errors.append(f"hardware.external_torque_sign: +1 or -1, got {self.external_torque_sign!r}")
        for name in ("status_period", "status_timeout", "max_torque_rate"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                errors.append(f"hardware.{name}: a positive number, got {value!r}")
        if self.command_clock not in ("wall_clock", "diagram_time"):
            errors.append(f"hardware.command_clock: wall_clock or diagram_time, got {self.command_clock!r}")
        for name in ("start_tolerance", "wait_for_status", "driver_low_pass_hz", "driver_max_torque_rate"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                errors.append(f"hardware.{name}: a positive number, got {value!r}")
        if not (math.isfinite(self.joint_limit_margin) and self.joint_limit_margin >= 0):
            errors.append(f"hardware.joint_limit_margin: a number ≥ 0 [rad], got {self.joint_limit_margin!r}")
        if not (0 < self.command_offset < self.status_period):
            errors.append(
                f"hardware.command_offset: between 0 and the status period ({self.status_period:g} s), "
                f"got {self.command_offset!r}"
            )
        if self.status_timeout < self.status_period:
            errors.append(
                f"hardware.status_timeout: at least one status period ({self.status_period:g} s), "
                f"got {self.status_timeout:g}"
            )
        return errors
