"""The desired position/force trajectory of the paper's scenarios, as a Drake LeafSystem.

The position subspace has size l ≥ 0, the force subspace size j ≥ 0 (units m, N, s). The desired force, per
component i of the force subspace::

    P_d,i(t)   = P_d0,i + Ṗ_d,i t

The desired position follows one of three profiles (``DesiredTrajectoryParams.profile``, PROFILE_NAMES):

``"cosine"`` (the paper's), per component i::

    x_d,i(t)   = x0_i + A0_i − A0_i cos(ω_i t)
    ẋ_d,i(t)   = A0_i ω_i sin(ω_i t)
    ẍ_d,i(t)   = A0_i ω_i² cos(ω_i t)

The paper's Simulation 1 uses x_d = 2.0 + A0 − A0 cos(ωt), Simulation 2 x0 = √3; both hold P_d = 10 N (the
paper's "Ṗ_d = 10.0" is a typo for P_d, docs/paper.md), so Ṗ_d defaults to 0. The profile starts at rest at x0
(ẋ_d(0) = 0) and, for ω > 0, reaches x0 + 2 A0 at rest at t = π/ω.

``"circle"``: a circle of radius R about the centre c in the plane of two position axes a, b (l ≥ 2; the other
components hold x0, at rest). With ω = 2π/period, the ramp time T_r and τ = t/T_r, the angle φ is ramped in so
that the profile starts at rest: φ̇ = ω σ(τ) with the smoothstep σ(τ) = 3τ² − 2τ³ for 0 ≤ τ < 1, 1 after::

    φ(t)  = φ0 + ω T_r (τ³ − τ⁴/2)             (0 ≤ t < T_r)
          = φ0 + ω (T_r/2 + t − T_r)           (t ≥ T_r)
    φ̇(t)  = ω σ(τ),   φ̈(t) = ω σ'(τ)/T_r = ω (6τ − 6τ²)/T_r  (0 after the ramp)
    (x_a, x_b)       = c + R (cos φ, sin φ)
    (ẋ_a, ẋ_b)       = R φ̇ (−sin φ, cos φ)
    (ẍ_a, ẍ_b)       = R φ̈ (−sin φ, cos φ) − R φ̇² (cos φ, sin φ)

T_r = 0 means no ramp (φ = φ0 + ω t); before t = 0 the profile rests at φ0. For T_r > 0, φ, φ̇, φ̈ are
continuous (at T_r since σ(1) = 1, σ'(1) = 0), x_d starts at rest at c + R (cos φ0, sin φ0), and after the
ramp φ advances 2π per period.

``"waypoints"``: x_d is Drake's cubic spline through the knots (t_k, p_k) with continuous second derivatives
and zero velocity at the first and last knot (``PiecewisePolynomial.CubicWithContinuousSecondDerivatives``
with zero end derivatives); ẋ_d, ẍ_d are the spline's derivatives. Before the first time x_d holds the first
position, after the last time the last one (ẋ_d = ẍ_d = 0 there; ẍ_d jumps at the ends, ẋ_d does not).

Outputs are pure functions of time.
"""

import dataclasses
import math

import numpy as np
from pydrake.systems.framework import BasicVector, Context, LeafSystem
from pydrake.trajectories import PiecewisePolynomial

from rrc_drake.kernels.trajectory import circle_angle, circle_profile, cosine_profile

__all__ = [
    "PROFILE_NAMES",
    "CircleParams",
    "DesiredTrajectory",
    "DesiredTrajectoryParams",
    "WaypointParams",
]

PROFILE_NAMES: dict[str, str] = {
    "cosine": "x_d = x0 + A0 − A0 cos(ωt) per component (the paper's profile)",
    "circle": "a circle in the plane of two position axes, the angle ramped in from rest (l ≥ 2)",
    "waypoints": "a cubic spline through timed positions, at rest at both ends, held outside them",
}
"""The position profiles of :class:`DesiredTrajectoryParams`: name → one-line description."""


def _finite(what: str, value: object, *, positive: bool = False, nonnegative: bool = False) -> float:
    """``value`` as a finite float (> 0 or ≥ 0 if asked); ValueError naming ``what`` otherwise."""
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"{what} = {value!r} is not a number") from None
    if isinstance(value, bool) or not math.isfinite(x):
        raise ValueError(f"{what} = {value!r} must be a finite number")
    if positive and not x > 0:
        raise ValueError(f"{what} = {value!r} must be > 0")
    if nonnegative and not x >= 0:
        raise ValueError(f"{what} = {value!r} must be ≥ 0")
    return x


def _numbers(what: str, value: object) -> np.ndarray:
    """``value`` as a 1-D float array (a plain number is one entry); ValueError naming ``what`` otherwise."""
    try:
        v = np.atleast_1d(np.asarray(value, dtype=float))
    except (TypeError, ValueError):
        raise ValueError(f"{what} = {value!r} is not a list of numbers") from None
    if v.ndim != 1:
        raise ValueError(f"{what} = {value!r} is not a flat list of numbers")
    return v


@dataclasses.dataclass
class CircleParams:
    """Parameters of the ``"circle"`` profile (module docstring). The defaults are placeholders: a scenario
    sets at least ``center``, ``radius`` and ``period``."""

    center: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0])
    """c: the centre [m], two numbers: its coordinates along position axes ``axes[0]``, ``axes[1]``."""

    radius: float = 0.1
    """R: the radius [m] > 0."""

    period: float = 1.0
    """The time of one revolution after the ramp [s] > 0 (ω = 2π/period; positive turns from axes[0] toward
    axes[1])."""

    axes: list[int] = dataclasses.field(default_factory=lambda: [0, 1])
    """The two distinct indices, into the l position components, of the circle's plane; the other components
    hold x0."""

    phase0: float = 0.0
    """φ0: the angle at t = 0 [rad], x_d(0) = c + R (cos φ0, sin φ0) on the plane's axes."""

    ramp_time: float = 0.2
    """T_r: the time over which φ̇ rises from 0 to ω with a smoothstep [s] ≥ 0 (0: no ramp)."""

    def validated(self, l: int) -> dict[str, float | np.ndarray | tuple[int, int]]:
        """The fields checked for l position components: center (2-vector), radius, period, axes (a tuple),
        phase0, ramp_time.

        Raises:
            ValueError: naming the field (DesiredTrajectoryParams.circle.<field>), for l < 2 or a bad value.
        """
        pre = "DesiredTrajectoryParams.circle"
        if l < 2:
            raise ValueError(
                f"DesiredTrajectoryParams.profile = 'circle' needs l ≥ 2 position components, got l = {l}"
            )
        center = _numbers(f"{pre}.center", self.center)
        if center.size != 2 or not np.all(np.isfinite(center)):
            raise ValueError(f"{pre}.center = {self.center!r} must be 2 finite numbers")
        axes = self.axes
        if (
            not isinstance(axes, (list, tuple, np.ndarray))
            or len(axes) != 2
            or not all(isinstance(a, (int, np.integer)) and not isinstance(a, bool) for a in axes)
            or not all(0 <= a < l for a in axes)
            or axes[0] == axes[1]
        ):
            raise ValueError(
                f"{pre}.axes = {axes!r} must be two distinct integers in [0, {l - 1}] (l = {l} position "
                "components)"
            )
        return {
            "center": center,
            "radius": _finite(f"{pre}.radius", self.radius, positive=True),
            "period": _finite(f"{pre}.period", self.period, positive=True),
            "axes": (int(axes[0]), int(axes[1])),
            "phase0": _finite(f"{pre}.phase0", self.phase0),
            "ramp_time": _finite(f"{pre}.ramp_time", self.ramp_time, nonnegative=True),
        }


@dataclasses.dataclass
class WaypointParams:
    """Parameters of the ``"waypoints"`` profile (module docstring): the knots (times[k], positions[k])."""

    times: list[float] = dataclasses.field(default_factory=list)
    """t_k [s]: at least 2, strictly increasing, the first ≥ 0."""

    positions: list[list[float]] = dataclasses.field(default_factory=list)
    """p_k [m]: one position (l numbers) per time."""

    def validated(self, l: int) -> tuple[np.ndarray, np.ndarray]:
        """(times (K,), positions (l, K)): the knots checked for l position components.

        Raises:
            ValueError: naming the field (DesiredTrajectoryParams.waypoints.<field>), for a bad value.
        """
        pre = "DesiredTrajectoryParams.waypoints"
        times = _numbers(f"{pre}.times", self.times)
        if times.size < 2:
            raise ValueError(f"{pre}.times = {self.times!r} needs at least 2 times")
        if not np.all(np.isfinite(times)):
            raise ValueError(f"{pre}.times = {self.times!r} must be finite")
        if times[0] < 0:
            raise ValueError(f"{pre}.times = {self.times!r} must start at t ≥ 0")
        if not np.all(np.diff(times) > 0):
            raise ValueError(f"{pre}.times = {self.times!r} must be strictly increasing")
        try:
            rows = list(self.positions)
        except TypeError:
            raise ValueError(f"{pre}.positions = {self.positions!r} is not a list of positions") from None
        if len(rows) != times.size:
            raise ValueError(
                f"{pre}.positions has {len(rows)} positions; expected one per time ({times.size})"
            )
        knots = np.empty((l, times.size))
        for k, row in enumerate(rows):
            p = _numbers(f"{pre}.positions[{k}]", row)
            if p.size != l:
                raise ValueError(f"{pre}.positions[{k}] = {row!r} has {p.size} entries; expected l = {l}")
            if not np.all(np.isfinite(p)):
                raise ValueError(f"{pre}.positions[{k}] = {row!r} must be finite")
            knots[:, k] = p
        return times, knots


@dataclasses.dataclass
class DesiredTrajectoryParams:
    """Parameters of the position profile and of P_d(t) = P_d0 + Ṗ_d t (defaults: Simulation 1a).

    Each list field is a list with one entry (used for every component) or one entry per component (l entries
    for x0, A0, omega; j for P_d, Pdot_d). From Python a plain float is accepted too. For a subspace of size 0
    (l = 0 or j = 0) its fields are ignored: ``[]``, the defaults or any list of finite numbers is accepted
    (but not a non-number). ``x0`` is used by the "cosine" and "circle" profiles, ``A0`` and ``omega`` by
    "cosine" only, ``circle`` and ``waypoints`` by their profile only; the list fields are checked whatever
    the profile.
    """

    x0: list[float] = dataclasses.field(default_factory=lambda: [2.0])
    """x0: start of the cosine profile; the off-plane components of the circle profile [m]."""

    A0: list[float] = dataclasses.field(default_factory=lambda: [0.5])
    """A0: half the travel of the cosine profile [m] (x_d goes from x0 to x0 + 2 A0)."""

    omega: list[float] = dataclasses.field(default_factory=lambda: [0.25])
    """ω: angular frequency of the cosine profile [rad/s]."""

    P_d: list[float] = dataclasses.field(default_factory=lambda: [10.0])
    """P_d0: desired contact force at t = 0 [N], positive pressing into the wall."""

    Pdot_d: list[float] = dataclasses.field(default_factory=lambda: [0.0])
    """Ṗ_d: constant rate of the desired contact force [N/s]."""

    profile: str = "cosine"
    """The position profile, one of PROFILE_NAMES: "cosine", "circle", "waypoints"."""

    circle: CircleParams = dataclasses.field(default_factory=CircleParams)
    """The circle, for ``profile: circle``."""

    waypoints: WaypointParams = dataclasses.field(default_factory=WaypointParams)
    """The knots, for ``profile: waypoints``."""

    def vectors(self, l: int, j: int) -> dict[str, np.ndarray]:
        """The list fields as validated l- or j-vectors (a one-entry field is broadcast; size 0: empty).

        Also checks ``profile`` and the chosen profile's parameters (``circle`` or ``waypoints``), so a
        scenario is validated completely by this call.

        Raises:
            ValueError: naming the field, for a wrong number of entries, a non-finite value, an unknown
                profile or a bad profile parameter.
        """
        return self.validated(l, j)[0]

    def validated(self, l: int, j: int) -> tuple[dict[str, np.ndarray], object]:
        """(:meth:`vectors`, the profile's validated parameters (:meth:`_profile_data`))."""
        if isinstance(l, bool) or not isinstance(l, (int, np.integer)) or l < 0:
            raise ValueError(f"l = {l!r} must be an integer ≥ 0")
        if isinstance(j, bool) or not isinstance(j, (int, np.integer)) or j < 0:
            raise ValueError(f"j = {j!r} must be an integer ≥ 0")
        out = {}
        for name, size in (("x0", l), ("A0", l), ("omega", l), ("P_d", j), ("Pdot_d", j)):
            value = getattr(self, name)
            v = _numbers(f"DesiredTrajectoryParams.{name}", value)
            if size != 0 and v.size not in (1, size):
                raise ValueError(
                    f"DesiredTrajectoryParams.{name} = {value!r} has {v.size} entries; expected "
                    + ("1" if size == 1 else f"1 or {size}")
                )
            if not all(math.isfinite(x) for x in v):
                raise ValueError(f"DesiredTrajectoryParams.{name} = {value!r} must be finite")
            # Size 0: nothing to use; any list of finite numbers ([], the default …) is accepted and ignored.
            out[name] = np.broadcast_to(v, (size,)).copy() if size else np.zeros(0)
        return out, self._profile_data(int(l))

    def _profile_data(self, l: int) -> object:
        """The chosen profile's validated parameters (None for "cosine"; see CircleParams.validated,
        WaypointParams.validated)."""
        if not isinstance(self.profile, str) or self.profile not in PROFILE_NAMES:
            raise ValueError(
                f"DesiredTrajectoryParams.profile = {self.profile!r} is unknown; expected one of "
                + ", ".join(repr(name) for name in PROFILE_NAMES)
            )
        if self.profile == "circle":
            return self.circle.validated(l)
        if self.profile == "waypoints":
            return self.waypoints.validated(l)
        return None


class _Profile:
    """A profile whose :meth:`sample` kernel fills (x, ẋ, ẍ); the single-quantity methods read it."""

    def x_d(self, t: float) -> np.ndarray:
        return self.sample(t)[0]

    def xdot_d(self, t: float) -> np.ndarray:
        return self.sample(t)[1]

    def xddot_d(self, t: float) -> np.ndarray:
        return self.sample(t)[2]


class _Cosine(_Profile):
    """x_d = x0 + A0 − A0 cos(ωt) per component (:func:`rrc_drake.kernels.trajectory.cosine_profile`)."""

    def __init__(self, x0: np.ndarray, A0: np.ndarray, omega: np.ndarray):
        self._args = (np.ascontiguousarray(x0), np.ascontiguousarray(A0), np.ascontiguousarray(omega))
        self._l = x0.size

    def kernel_args(self) -> tuple:
        """(x0, A0, ω): what :func:`rrc_drake.kernels.trajectory.cosine_profile` takes after t."""
        return self._args

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        x, xdot, xddot = np.empty(self._l), np.empty(self._l), np.empty(self._l)
        cosine_profile(float(t), *self._args, x, xdot, xddot)
        return x, xdot, xddot


class _Circle(_Profile):
    """The circle profile (module docstring; :func:`rrc_drake.kernels.trajectory.circle_profile`)."""

    def __init__(self, x0: np.ndarray, data: dict):
        a, b = data["axes"]
        self._args = (
            np.ascontiguousarray(x0, dtype=float),  # the off-plane components hold x0
            int(a),
            int(b),
            float(data["center"][0]),
            float(data["center"][1]),
            float(data["radius"]),
            float(data["phase0"]),
            2.0 * math.pi / float(data["period"]),
            float(data["ramp_time"]),
        )
        self._l = x0.size

    def kernel_args(self) -> tuple:
        """(x0, a, b, centre, radius, phase0, 2π/period, ramp time): what
        :func:`rrc_drake.kernels.trajectory.circle_profile` takes after t."""
        return self._args

    def _angle(self, t: float) -> tuple[float, float, float]:
        """(φ, φ̇, φ̈) at t."""
        return circle_angle(float(t), *self._args[6:])

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        x, xdot, xddot = np.empty(self._l), np.empty(self._l), np.empty(self._l)
        circle_profile(float(t), *self._args, x, xdot, xddot)
        return x, xdot, xddot


class _Waypoints(_Profile):
    """The waypoint spline (module docstring). x_d, ẋ_d, ẍ_d are the rows of one stacked Drake
    PiecewisePolynomial [spline; derivative(1); derivative(2)], so a sample is one Drake evaluation."""

    def __init__(self, times: np.ndarray, knots: np.ndarray):
        l = knots.shape[0]
        self._l = l
        self._t0, self._t1 = float(times[0]), float(times[-1])
        self._first, self._last = knots[:, 0].copy(), knots[:, -1].copy()
        self._zeros = np.zeros(l)
        if l == 0:  # Drake needs at least one row; nothing to interpolate
            self._stacked = None
            return
        zero = np.zeros((l, 1))
        spline = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(list(times), knots, zero, zero)
        d1, d2 = spline.derivative(1), spline.derivative(2)
        self._stacked = PiecewisePolynomial(
            [
                np.vstack(
                    [spline.getPolynomialMatrix(k), d1.getPolynomialMatrix(k), d2.getPolynomialMatrix(k)]
                )
                for k in range(spline.get_number_of_segments())
            ],
            spline.get_segment_times(),
        )

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if t < self._t0 or self._stacked is None:
            return self._first.copy(), self._zeros.copy(), self._zeros.copy()
        if t > self._t1:
            return self._last.copy(), self._zeros.copy(), self._zeros.copy()
        x, xdot, xddot = self._stacked.value(t).reshape(3, self._l)
        return x, xdot, xddot


class DesiredTrajectory(LeafSystem):
    """The desired trajectory x_d(t), ẋ_d(t), ẍ_d(t), P_d(t) (see the module docstring).

    Output ports: "x_d", "xdot_d", "xddot_d" (size l) [m, m/s, m/s²]; "P_d" (size j) [N]. No inputs, no
    state: every output depends on time only.

    Args:
        l: size of the position subspace, ≥ 0 (≥ 2 for the circle profile).
        j: size of the force subspace, ≥ 0.
        params: the profile; default :class:`DesiredTrajectoryParams` (Simulation 1a).

    Raises:
        ValueError: from :meth:`DesiredTrajectoryParams.vectors`, naming the bad field.
    """

    def __init__(self, l: int, j: int, params: DesiredTrajectoryParams | None = None):
        super().__init__()
        params = DesiredTrajectoryParams() if params is None else params
        v, data = params.validated(l, j)
        if params.profile == "circle":
            self._profile = _Circle(v["x0"], data)  # type: ignore[arg-type]
        elif params.profile == "waypoints":
            self._profile = _Waypoints(*data)  # type: ignore[misc]
        else:
            self._profile = _Cosine(v["x0"], v["A0"], v["omega"])
        self.profile = params.profile
        """The position profile's name (a key of PROFILE_NAMES)."""
        self._sample = self._profile.sample
        self._P_d0, self._Pdot_d = v["P_d"], v["Pdot_d"]
        # A constant force (Ṗ_d = 0, the paper's): P_d0 + 0·t = P_d0 + 0.0 for every finite t ≥ 0, so sample()
        # copies it instead of two vector operations per call.
        self._P_d_const = self._P_d0 + 0.0 if not np.any(self._Pdot_d) else None
        time = {self.time_ticket()}
        self.DeclareVectorOutputPort(name="x_d", size=int(l), calc=self._CalcX, prerequisites_of_calc=time)
        self.DeclareVectorOutputPort(
            name="xdot_d", size=int(l), calc=self._CalcXdot, prerequisites_of_calc=time
        )
        self.DeclareVectorOutputPort(
            name="xddot_d", size=int(l), calc=self._CalcXddot, prerequisites_of_calc=time
        )
        self.DeclareVectorOutputPort(name="P_d", size=int(j), calc=self._CalcPd, prerequisites_of_calc=time)

    def kernel_args(self) -> tuple[tuple, np.ndarray, np.ndarray]:
        """(the profile's kernel arguments (empty for waypoints, a spline sampled in Python), P_d(0), Ṗ_d):
        the constants the fused step packs."""
        profile = self._profile.kernel_args() if self.profile != "waypoints" else ()
        return profile, self._P_d0, self._Pdot_d

    def x_d(self, t: float) -> np.ndarray:
        """x_d(t) [m]."""
        return self._profile.x_d(t)

    def xdot_d(self, t: float) -> np.ndarray:
        """ẋ_d(t) [m/s]."""
        return self._profile.xdot_d(t)

    def xddot_d(self, t: float) -> np.ndarray:
        """ẍ_d(t) [m/s²]."""
        return self._profile.xddot_d(t)

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(x_d, ẋ_d, ẍ_d, P_d) at t in one profile evaluation (the same values as the methods; for the
        cosine profile one cos and one sin evaluation)."""
        x_d, xdot_d, xddot_d = self._sample(t)
        if self._P_d_const is not None and t >= 0.0:
            return x_d, xdot_d, xddot_d, self._P_d_const.copy()
        return x_d, xdot_d, xddot_d, self._P_d0 + self._Pdot_d * t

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
