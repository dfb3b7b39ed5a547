"""The desired position/force trajectory of the paper's scenarios, as a Drake LeafSystem.

Per component i of the position subspace (size l) and of the force subspace (size j), units m, N, s::

    x_d,i(t)   = x0_i + A0_i − A0_i cos(ω_i t)
    ẋ_d,i(t)   = A0_i ω_i sin(ω_i t)
    ẍ_d,i(t)   = A0_i ω_i² cos(ω_i t)
    P_d,i(t)   = P_d0,i + Ṗ_d,i t

The paper's Simulation 1 uses x_d = 2.0 + A0 − A0 cos(ωt), Simulation 2 x0 = √3; both hold P_d = 10 N (the
paper's "Ṗ_d = 10.0" is a typo for P_d, SPEC §7), so Ṗ_d defaults to 0. The profile starts at rest at x0
(ẋ_d(0) = 0) and, for ω > 0, reaches x0 + 2 A0 at rest at t = π/ω. Outputs are pure functions of time.
"""

import dataclasses
import math

import numpy as np
from pydrake.systems.framework import BasicVector, Context, LeafSystem

__all__ = ["DesiredTrajectory", "DesiredTrajectoryParams"]


@dataclasses.dataclass
class DesiredTrajectoryParams:
    """Parameters of x_d(t) = x0 + A0 − A0 cos(ωt) and P_d(t) = P_d0 + Ṗ_d t (defaults: Simulation 1a).

    Each field is a list with one entry (used for every component) or one entry per component (l entries
    for x0, A0, omega; j for P_d, Pdot_d). From Python a plain float is accepted too.
    """

    x0: list[float] = dataclasses.field(default_factory=lambda: [2.0])
    """x0: start of the position profile [m]."""

    A0: list[float] = dataclasses.field(default_factory=lambda: [0.5])
    """A0: half the travel of the position profile [m] (x_d goes from x0 to x0 + 2 A0)."""

    omega: list[float] = dataclasses.field(default_factory=lambda: [0.25])
    """ω: angular frequency of the cosine profile [rad/s]."""

    P_d: list[float] = dataclasses.field(default_factory=lambda: [10.0])
    """P_d0: desired contact force at t = 0 [N], positive pressing into the wall."""

    Pdot_d: list[float] = dataclasses.field(default_factory=lambda: [0.0])
    """Ṗ_d: constant rate of the desired contact force [N/s]."""

    def vectors(self, l: int, j: int) -> dict[str, np.ndarray]:
        """The fields as validated l- or j-vectors (a one-entry field is broadcast).

        Raises:
            ValueError: naming the field, for a wrong number of entries or a non-finite value.
        """
        if isinstance(l, bool) or not isinstance(l, (int, np.integer)) or l < 1:
            raise ValueError(f"l = {l!r} must be an integer ≥ 1")
        if isinstance(j, bool) or not isinstance(j, (int, np.integer)) or j < 1:
            raise ValueError(f"j = {j!r} must be an integer ≥ 1")
        out = {}
        for name, size in (("x0", l), ("A0", l), ("omega", l), ("P_d", j), ("Pdot_d", j)):
            value = getattr(self, name)
            try:
                v = np.atleast_1d(np.asarray(value, dtype=float))
            except (TypeError, ValueError):
                raise ValueError(
                    f"DesiredTrajectoryParams.{name} = {value!r} is not a list of numbers"
                ) from None
            if v.ndim != 1 or v.size not in (1, size):
                raise ValueError(
                    f"DesiredTrajectoryParams.{name} = {value!r} has {v.size} entries; expected 1 or {size}"
                )
            if not all(math.isfinite(x) for x in v):
                raise ValueError(f"DesiredTrajectoryParams.{name} = {value!r} must be finite")
            out[name] = np.broadcast_to(v, (size,)).copy()
        return out


class DesiredTrajectory(LeafSystem):
    """The desired trajectory x_d(t), ẋ_d(t), ẍ_d(t), P_d(t) (see the module docstring).

    Output ports: "x_d", "xdot_d", "xddot_d" (size l) [m, m/s, m/s²]; "P_d" (size j) [N]. No inputs, no
    state: every output depends on time only.

    Args:
        l: size of the position subspace, ≥ 1.
        j: size of the force subspace, ≥ 1.
        params: the profile; default :class:`DesiredTrajectoryParams` (Simulation 1a).
    """

    def __init__(self, l: int, j: int, params: DesiredTrajectoryParams | None = None):
        super().__init__()
        params = DesiredTrajectoryParams() if params is None else params
        v = params.vectors(l, j)
        self._x0, self._A0, self._omega = v["x0"], v["A0"], v["omega"]
        self._P_d0, self._Pdot_d = v["P_d"], v["Pdot_d"]
        self._A0w = self._A0 * self._omega
        self._A0w2 = self._A0w * self._omega
        time = {self.time_ticket()}
        self.DeclareVectorOutputPort(name="x_d", size=int(l), calc=self._CalcX, prerequisites_of_calc=time)
        self.DeclareVectorOutputPort(
            name="xdot_d", size=int(l), calc=self._CalcXdot, prerequisites_of_calc=time
        )
        self.DeclareVectorOutputPort(
            name="xddot_d", size=int(l), calc=self._CalcXddot, prerequisites_of_calc=time
        )
        self.DeclareVectorOutputPort(name="P_d", size=int(j), calc=self._CalcPd, prerequisites_of_calc=time)

    def x_d(self, t: float) -> np.ndarray:
        """x_d(t) [m]."""
        return self._x0 + self._A0 - self._A0 * np.cos(self._omega * t)

    def xdot_d(self, t: float) -> np.ndarray:
        """ẋ_d(t) [m/s]."""
        return self._A0w * np.sin(self._omega * t)

    def xddot_d(self, t: float) -> np.ndarray:
        """ẍ_d(t) [m/s²]."""
        return self._A0w2 * np.cos(self._omega * t)

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(x_d, ẋ_d, ẍ_d, P_d) at t, with one cos and one sin evaluation (the same values as the methods)."""
        wt = self._omega * t
        c = np.cos(wt)
        return self._x0 + self._A0 - self._A0 * c, self._A0w * np.sin(wt), self._A0w2 * c, self.P_d(t)

    def P_d(self, t: float) -> np.ndarray:
        """P_d(t) [N]."""
        return self._P_d0 + self._Pdot_d * t

    def _CalcX(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(self.x_d(context.get_time()))

    def _CalcXdot(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(self.xdot_d(context.get_time()))

    def _CalcXddot(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(self.xddot_d(context.get_time()))

    def _CalcPd(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(self.P_d(context.get_time()))
