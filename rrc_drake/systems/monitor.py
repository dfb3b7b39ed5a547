"""The runtime monitor: a run that went bad stops at the first sample that shows it.

Every controller sample (the controller's period, 1 ms by default) checks the measured joint state, the
applied torque and the contact force against the scenario's :class:`RuntimeLimits`. The first violation
ends the simulation through Drake's event status (``EventStatus.ReachedTermination``), so the simulator
returns at that sample with everything logged so far; the run is then reported as diverged, with the reason
and the time.

Two places run the same check, :func:`limit_violation`: the fused control system's update (no extra cost
but a few comparisons), and, in the modular diagram, :class:`RuntimeMonitor`, a LeafSystem whose periodic
publish event reads the plant state, the torque and the force sensor.
"""

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from pydrake.systems.framework import Context, EventStatus, LeafSystem


@dataclass
class RuntimeLimits:
    """What a run may reach before it counts as diverged (all > 0; NaN anywhere always stops it).

    Attributes:
        max_joint_speed: the largest |θ̇_i| [rad/s]. A real arm's joints are rated at a few rad/s (the
            Panda's 2.2–2.6 rad/s); 100 rad/s is far past any of them and still below a blow-up.
        max_torque_norm: the largest ‖T‖ [N·m] the controller may command (after the effort limits).
        max_contact_force: the largest contact force component |P_i| [N].
    """

    max_joint_speed: float = 100.0
    max_torque_norm: float = 1.0e6
    max_contact_force: float = 1.0e6

    def validate(self) -> None:
        for name in ("max_joint_speed", "max_torque_norm", "max_contact_force"):
            value = getattr(self, name)
            ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
            if not (ok and value > 0):
                raise ValueError(f"limits.{name} must be a positive number, got {value!r}")


@njit(cache=True)
def _largest_abs(x):  # pragma: no cover (compiled)
    """max |x_i| (0 for an empty x), NaN if any entry is NaN."""
    out = 0.0
    for value in x:
        if value != value:
            return value
        out = max(out, abs(value))
    return out


@njit(cache=True)
def _worst(v, T, P):  # pragma: no cover (compiled)
    """(max |θ̇_i|, ‖T‖, max |P_i|), NaN where an entry is NaN."""
    torque = 0.0
    for x in T:
        torque += x * x
    return _largest_abs(v), math.sqrt(torque), _largest_abs(P)


def limit_violation(limits: RuntimeLimits, v: np.ndarray, T: np.ndarray, P: np.ndarray) -> str:
    """ "" if the sample is within ``limits``, else the reason (the first violated limit, with its value).

    Args:
        v: θ̇ (n,) [rad/s]; T: the applied torque (n,) [N·m]; P: the contact force (j,) [N].
    """
    speed, torque, force = _worst(v, T, P)
    if not speed <= limits.max_joint_speed:  # also true for NaN
        return f"joint speed {speed:.4g} rad/s beyond limits.max_joint_speed = {limits.max_joint_speed:g}"
    if not torque <= limits.max_torque_norm:
        return f"torque norm {torque:.4g} N·m beyond limits.max_torque_norm = {limits.max_torque_norm:g}"
    if not force <= limits.max_contact_force:
        return f"contact force {force:.4g} N beyond limits.max_contact_force = {limits.max_contact_force:g}"
    return ""


class RuntimeMonitor(LeafSystem):
    """Checks :func:`limit_violation` at every controller sample; stops the simulation at the first one.

    Ports: inputs ``joint_state`` (2n) [rad, rad/s], ``T`` (n) [N·m], ``P`` (j) [N] (size 0 without a force
    subspace). No outputs, no state.

    Args:
        n: joints; j: force-subspace size; period: the controller period [s]; limits: the limits.
    """

    def __init__(self, n: int, j: int, period: float, limits: RuntimeLimits) -> None:
        super().__init__()
        limits.validate()
        self.limits = limits
        self._n = n
        self._state = self.DeclareVectorInputPort(name="joint_state", size=2 * n)
        self._T = self.DeclareVectorInputPort(name="T", size=n)
        self._P = self.DeclareVectorInputPort(name="P", size=j) if j else None
        self._zero = np.zeros(0)
        self.DeclarePeriodicPublishEvent(period_sec=period, offset_sec=0.0, publish=self._Check)

    def _Check(self, context: Context) -> EventStatus:
        v = self._state.Eval(context)[self._n :]
        P = self._P.Eval(context) if self._P is not None else self._zero
        reason = limit_violation(self.limits, v, self._T.Eval(context), P)
        if reason:
            return EventStatus.ReachedTermination(self, reason)
        return EventStatus.Succeeded()
