"""The runtime monitor: a run that went bad stops at the first sample that shows it.

Every controller sample (the controller's period, 1 ms by default) checks the measured joint state, the
applied torque and the contact force against the scenario's :class:`RuntimeLimits`, and whether the torque
chatters: a joint held at its effort limit, or flipping sign at every sample, for ``limits.chatter_window``
(:class:`ChatterCheck`, kernel :func:`rrc_drake.kernels.monitor.chatter_step`, its counters in the discrete
state). The first violation ends the simulation through Drake's event status
(``EventStatus.ReachedTermination``), so the simulator returns at that sample with everything logged so far;
the run is then reported as diverged, with the reason and the time.

Two places run the same checks, :func:`limit_violation` and :class:`ChatterCheck`: the fused control
system's update (no extra cost but a few comparisons), and, in the modular configuration,
:class:`RuntimeMonitor`, a LeafSystem whose periodic discrete update reads the plant state, the torque and
the force sensor.
"""

import math
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, EventStatus, LeafSystem

from rrc_drake.kernels.monitor import CHATTER_FLIPPING, CHATTER_SATURATED, chatter_step, worst_sample


@dataclass
class RuntimeLimits:
    """What a run may reach before it counts as diverged (all > 0; NaN anywhere always stops it).

    Attributes:
        max_joint_speed: the largest |θ̇_i| [rad/s]. A real arm's joints are rated at a few rad/s (the
            Panda's 2.2–2.6 rad/s); 100 rad/s is far past any of them and still below a blow-up.
        max_torque_norm: the largest ‖T‖ [N·m] the controller may command (after the effort limits).
        max_contact_force: the largest contact force component |P_i| [N].
        chatter_window: [s] how long a joint's torque may stay at its effort limit, or flip sign at every
            sample, before the run counts as diverged (rounded to controller samples, at least one). 50 ms
            is 50 samples at 1 ms: a stable loop's start-up transient (the paper's 115 N·m first sample)
            is over long before, and 50 sign flips in a row are a pole near −1, not noise (2⁻⁵⁰).
        check_saturation: stop a run whose torque stays at an effort limit on some joint for the window.
        check_sign_flips: stop a run whose torque flips sign at every sample on some joint for the window.
    """

    max_joint_speed: float = 100.0
    max_torque_norm: float = 1.0e6
    max_contact_force: float = 1.0e6
    chatter_window: float = 0.05
    check_saturation: bool = True
    check_sign_flips: bool = True

    def validate(self) -> None:
        for name in ("max_joint_speed", "max_torque_norm", "max_contact_force", "chatter_window"):
            value = getattr(self, name)
            ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
            if not (ok and value > 0):
                raise ValueError(f"limits.{name} must be a positive number, got {value!r}")
        for name in ("check_saturation", "check_sign_flips"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"limits.{name} must be true or false, got {getattr(self, name)!r}")


def limit_violation(limits: RuntimeLimits, v: np.ndarray, T: np.ndarray, P: np.ndarray) -> str:
    """ "" if the sample is within ``limits``, else the reason (the first violated limit, with its value).

    Args:
        v: θ̇ (n,) [rad/s]; T: the applied torque (n,) [N·m]; P: the contact force (j,) [N].
    """
    speed, torque, force = worst_sample(v, T, P)
    if not speed <= limits.max_joint_speed:  # also true for NaN
        return f"joint speed {speed:.4g} rad/s beyond limits.max_joint_speed = {limits.max_joint_speed:g}"
    if not torque <= limits.max_torque_norm:
        return f"torque norm {torque:.4g} N·m beyond limits.max_torque_norm = {limits.max_torque_norm:g}"
    if not force <= limits.max_contact_force:
        return f"contact force {force:.4g} N beyond limits.max_contact_force = {limits.max_contact_force:g}"
    return ""


class ChatterCheck:
    """The chatter check of one run: :func:`~rrc_drake.kernels.monitor.chatter_step` with its constants.

    The counters are the caller's discrete state (``size`` = 2n entries, zero at the start): the check
    reads ``counts`` and writes ``counts_new``; it keeps nothing between samples itself.

    Args:
        limits: the window and the switches; period: the controller period [s]; n: joints;
        effort_limits: the actuators' effort limits (n) [N·m], None or +inf: no limit (never saturated).
    """

    def __init__(
        self, limits: RuntimeLimits, period: float, n: int, effort_limits: np.ndarray | None
    ) -> None:
        self.limits = limits
        self.period = float(period)
        self.window = max(1, round(limits.chatter_window / period))
        effort = np.full(n, np.inf) if effort_limits is None else np.asarray(effort_limits, dtype=float)
        if effort.shape != (n,):
            raise ValueError(f"effort_limits must have {n} entries, got {effort_limits!r}")
        self.effort = effort
        self.size = 2 * n

    def __call__(self, T: np.ndarray, T_prev: np.ndarray, counts: np.ndarray, counts_new: np.ndarray) -> str:
        """ "" or the reason the run must stop (the joint, 1-based, and what its torque did)."""
        kind, joint = chatter_step(
            T,
            T_prev,
            self.effort,
            counts,
            counts_new,
            float(self.window),
            self.limits.check_saturation,
            self.limits.check_sign_flips,
        )
        return self.reason(kind, joint)

    def reason(self, kind: int, joint: int) -> str:
        """The words for what :func:`~rrc_drake.kernels.monitor.chatter_step` found ("" for nothing)."""
        ms = self.window * self.period * 1e3
        span = f"{self.window} samples in a row ({ms:.4g} ms, limits.chatter_window)"
        if kind == CHATTER_SATURATED:
            return (
                f"torque of joint {joint + 1} at its effort limit {self.effort[joint]:g} N·m for {span}: "
                "saturated, not controlled"
            )
        if kind == CHATTER_FLIPPING:
            return (
                f"torque of joint {joint + 1} flipped sign at every sample for {span}: the sampled loop "
                "chatters (unstable at the controller period)"
            )
        return ""


class RuntimeMonitor(LeafSystem):
    """Checks :func:`limit_violation` and :class:`ChatterCheck` at every controller sample; stops the
    simulation at the first violation.

    A periodic discrete update (it reads the inputs before any update of the same instant, as a publish
    would, so the ``T`` it sees at t_k is the one held over [t_{k−1}, t_k)). Its state is
    [T of the sample before (n) | the chatter counters (2n)].

    Ports: inputs ``joint_state`` (2n) [rad, rad/s], ``T`` (n) [N·m], ``P`` (j) [N] (size 0 without a force
    subspace). No outputs.

    Args:
        n: joints; j: force-subspace size; period: the controller period [s]; limits: the limits;
        effort_limits: the actuators' effort limits (n) [N·m] for the saturation check (None: none).
    """

    def __init__(
        self, n: int, j: int, period: float, limits: RuntimeLimits, effort_limits: np.ndarray | None = None
    ) -> None:
        super().__init__()
        limits.validate()
        self.limits = limits
        self.chatter = ChatterCheck(limits, period, n, effort_limits)
        self._n = n
        self._state = self.DeclareVectorInputPort(name="joint_state", size=2 * n)
        self._T = self.DeclareVectorInputPort(name="T", size=n)
        self._P = self.DeclareVectorInputPort(name="P", size=j) if j else None
        self._zero = np.zeros(0)
        self.DeclareDiscreteState(BasicVector(np.zeros(n + self.chatter.size)))
        self.DeclarePeriodicDiscreteUpdateEvent(period_sec=period, offset_sec=0.0, update=self._Check)

    def _Check(self, context: Context, discrete_state: DiscreteValues) -> EventStatus:
        n = self._n
        v = self._state.Eval(context)[n:]
        P = self._P.Eval(context) if self._P is not None else self._zero
        T = self._T.Eval(context)
        reason = limit_violation(self.limits, v, T, P)
        if not reason:
            x = context.get_discrete_state(0).get_value()
            x_new = discrete_state.get_mutable_vector(0).get_mutable_value()
            reason = self.chatter(T, x[:n], x[n:], x_new[n:])
            x_new[:n] = T
        if reason:
            return EventStatus.ReachedTermination(self, reason)
        return EventStatus.Succeeded()
