"""The safety stops between the controller and the robot: what a lab needs before anything runs on hardware.

:class:`SafetyFilter` sits between the controller's torque and the command sender. Every controller sample
t_k (its periodic update) it checks the newest status and stops the run (Drake's
``EventStatus.ReachedTermination``, with the reason) at the first of:

- a stale status: the status's ``utime`` has not changed for longer than ``hardware.status_timeout``;
- a status that is not finite (a NaN or inf in a joint position or velocity);
- a joint within ``hardware.joint_limit_margin`` of the model's position limits;
- at the first sample, a robot farther than ``hardware.start_tolerance`` from the scenario's θ(0);

and it shapes every command (its output, a function of the controller's held torque and its own state):

- the torque rate: no joint's command changes by more than ``hardware.max_torque_rate`` per sample (the
  Panda's 1 N·m per 1 ms);
- the effort limits: the command is clipped to the model's effort limits.

The runtime monitor's limits (joint speed, torque norm, contact force, chatter) stay in the controller system,
as in simulation. After a stop the caller commands zero torque once and sends nothing more
(:func:`rrc_drake.hardware.controller_side.command_zero_torque`).
"""

from __future__ import annotations

import numpy as np
from drake import lcmt_panda_status
from pydrake.common.value import Value
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, EventStatus, LeafSystem


def rate_limited(T_desired: np.ndarray, T_previous: np.ndarray, max_step: float) -> np.ndarray:
    """T_previous + clip(T_desired − T_previous, ±max_step), entry by entry [N·m]."""
    return T_previous + np.clip(T_desired - T_previous, -max_step, max_step)


def joint_limit_violation(q: np.ndarray, lower: np.ndarray, upper: np.ndarray, margin: float) -> str:
    """ "" if every joint is at least ``margin`` inside its limits, else the first joint that is not."""
    for i, (qi, lo, hi) in enumerate(zip(q, lower, upper, strict=True)):
        if qi < lo + margin or qi > hi - margin:
            return (
                f"joint {i + 1} at {qi:.4f} rad is within hardware.joint_limit_margin = {margin:g} rad "
                f"of its limits [{lo:.4f}, {hi:.4f}]"
            )
    return ""


class SafetyFilter(LeafSystem):
    """Stale-status, non-finite-status and joint-limit stops; torque-rate limit and effort clip on T.

    Ports:
        inputs ``T_desired`` (n) [N·m], the controller's held torque; ``lcmt_panda_status`` (abstract), the
            newest status message.
        output ``T_command`` (n) [N·m]: clip(T_prev + clip(T_desired − T_prev, ±rate), ±effort), T_prev the
            command of the previous sample (state).

    State: [T_prev (n) | last utime | time it was first seen [s] | samples]; updated at every sample.
    """

    def __init__(
        self,
        n: int,
        period: float,
        effort_limits: np.ndarray,
        position_lower: np.ndarray,
        position_upper: np.ndarray,
        *,
        theta0: np.ndarray,
        start_tolerance: float,
        max_torque_rate: float,
        joint_limit_margin: float,
        status_timeout: float,
    ) -> None:
        super().__init__()
        self.n, self.period = n, period
        self._effort = np.asarray(effort_limits, dtype=float)
        self._lower = np.asarray(position_lower, dtype=float)
        self._upper = np.asarray(position_upper, dtype=float)
        self._rate, self._margin, self._timeout = max_torque_rate, joint_limit_margin, status_timeout
        self._theta0, self._start_tolerance = np.asarray(theta0, dtype=float), start_tolerance
        self._state = self.DeclareDiscreteState(BasicVector(np.concatenate([np.zeros(n), [-1.0, 0.0, 0.0]])))
        self._T_desired = self.DeclareVectorInputPort(name="T_desired", size=n)
        self._status = self.DeclareAbstractInputPort("lcmt_panda_status", Value(lcmt_panda_status()))
        self.DeclareVectorOutputPort("T_command", n, self._CalcCommand)
        self.DeclarePeriodicDiscreteUpdateEvent(period_sec=period, offset_sec=0.0, update=self._Update)

    def _CalcCommand(self, context: Context, output: BasicVector) -> None:
        T_prev = context.get_discrete_state(0).get_value()[: self.n]
        T = rate_limited(self._T_desired.Eval(context), T_prev, self._rate)
        output.SetFromVector(np.clip(T, -self._effort, self._effort))

    def _Update(self, context: Context, discrete_state: DiscreteValues) -> EventStatus:
        x = context.get_discrete_state(0).get_value()
        new = discrete_state.get_mutable_vector(0).get_mutable_value()
        new[: self.n] = self.get_output_port().Eval(context)  # the command applied over [t_{k−1}, t_k)
        status = self._status.Eval(context)
        t = context.get_time()
        utime, seen_at, samples = x[self.n], x[self.n + 1], x[self.n + 2]
        new[self.n + 2] = samples + 1
        if status.utime != utime:
            new[self.n], new[self.n + 1] = status.utime, t
        elif t - seen_at > self._timeout + 1e-9:
            return EventStatus.ReachedTermination(
                self,
                f"stale status: no new lcmt_panda_status for {1e3 * (t - seen_at):.1f} ms "
                f"(hardware.status_timeout = {1e3 * self._timeout:g} ms)",
            )
        q = np.asarray(status.joint_position, dtype=float)
        v = np.asarray(status.joint_velocity, dtype=float)
        if q.size != self.n or v.size != self.n:
            return EventStatus.ReachedTermination(
                self, f"status with {q.size} joint positions and {v.size} velocities, expected {self.n}"
            )
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            return EventStatus.ReachedTermination(self, "status not finite (NaN or inf in a joint)")
        if samples == 0 and np.max(np.abs(q - self._theta0)) > self._start_tolerance:
            i = int(np.argmax(np.abs(q - self._theta0)))
            return EventStatus.ReachedTermination(
                self,
                f"the robot is not at the scenario's θ(0): joint {i + 1} at {q[i]:.4f} rad, θ(0) = "
                f"{self._theta0[i]:.4f} (hardware.start_tolerance = {self._start_tolerance:g} rad)",
            )
        reason = joint_limit_violation(q, self._lower, self._upper, self._margin)
        if reason:
            return EventStatus.ReachedTermination(self, reason)
        return EventStatus.Succeeded()
