"""Tests of the desired-trajectory LeafSystem (rrc_drake.systems.trajectory)."""

import itertools
import math

import numpy as np
import pytest
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed

from rrc_drake.systems.trajectory import (
    PROFILE_NAMES,
    CircleParams,
    DesiredTrajectory,
    DesiredTrajectoryParams,
    WaypointParams,
)


def _eval(system: DesiredTrajectory, t: float) -> dict[str, np.ndarray]:
    context = system.CreateDefaultContext()
    context.SetTime(t)
    return {n: system.GetOutputPort(n).Eval(context) for n in ("x_d", "xdot_d", "xddot_d", "P_d")}


def test_paper_profile_sim1b():
    """x_d = 2.0 + 0.8 − 0.8 cos(1.25 t): at rest at 2.0 at t = 0, at rest at 3.6 at t = π/1.25."""
    system = DesiredTrajectory(1, 1, DesiredTrajectoryParams(x0=[2.0], A0=[0.8], omega=[1.25]))
    start, end = _eval(system, 0.0), _eval(system, math.pi / 1.25)
    assert start["x_d"][0] == pytest.approx(2.0, abs=1e-15)
    assert start["xdot_d"][0] == 0.0
    assert start["xddot_d"][0] == pytest.approx(0.8 * 1.25**2)
    assert end["x_d"][0] == pytest.approx(3.6, abs=1e-14)
    assert end["xdot_d"][0] == pytest.approx(0.0, abs=1e-14)
    assert start["P_d"][0] == end["P_d"][0] == 10.0
    t = 0.7
    assert _eval(system, t)["x_d"][0] == pytest.approx(2.0 + 0.8 - 0.8 * math.cos(1.25 * t), rel=1e-15)


def test_derivatives_are_consistent():
    """Central differences of x_d and ẋ_d match ẋ_d and ẍ_d; P_d grows at Ṗ_d (per component, l = 2)."""
    params = DesiredTrajectoryParams(
        x0=[1.0, -0.5], A0=[0.3, 0.8], omega=[2.0, 1.25], P_d=[10.0], Pdot_d=[3.0]
    )
    system = DesiredTrajectory(2, 1, params)
    dt = 1e-5
    for t in (0.1, 0.9, 2.3):
        minus, mid, plus = _eval(system, t - dt), _eval(system, t), _eval(system, t + dt)
        np.testing.assert_allclose((plus["x_d"] - minus["x_d"]) / (2 * dt), mid["xdot_d"], rtol=1e-8)
        np.testing.assert_allclose((plus["xdot_d"] - minus["xdot_d"]) / (2 * dt), mid["xddot_d"], rtol=1e-7)
        np.testing.assert_allclose(mid["P_d"], [10.0 + 3.0 * t], rtol=1e-15)
        assert mid["x_d"].shape == (2,) and mid["P_d"].shape == (1,)


def test_sizes_and_broadcast():
    system = DesiredTrajectory(3, 2, DesiredTrajectoryParams(x0=1.5, A0=[0.1], omega=[1.0, 2.0, 3.0]))
    assert [system.GetOutputPort(n).size() for n in ("x_d", "xdot_d", "xddot_d", "P_d")] == [3, 3, 3, 2]
    assert system.num_input_ports() == 0
    out = _eval(system, 0.5)
    np.testing.assert_allclose(out["x_d"], 1.6 - 0.1 * np.cos(np.array([1.0, 2.0, 3.0]) * 0.5))
    np.testing.assert_array_equal(out["P_d"], [10.0, 10.0])


@pytest.mark.parametrize(
    "params, match",
    [
        (
            DesiredTrajectoryParams(x0=[1.0, 2.0, 3.0]),
            r"x0 = \[1.0, 2.0, 3.0\] has 3 entries; expected 1 or 2",
        ),
        (DesiredTrajectoryParams(P_d=[1.0, 2.0]), r"P_d = .* expected 1$"),
        (DesiredTrajectoryParams(omega=[float("nan")]), r"omega = \[nan\] must be finite"),
        (DesiredTrajectoryParams(A0=["a"]), r"A0 = \['a'\] is not a list of numbers"),
    ],
)
def test_bad_params_raise(params, match):
    with pytest.raises(ValueError, match=match):
        DesiredTrajectory(2, 1, params)


def test_bad_sizes_raise():
    for l, j, match in ((-1, 1, "l = -1"), (1, -1, "j = -1"), (1.0, 1, "l = 1.0"), (1, True, "j = True")):
        with pytest.raises(ValueError, match=match):
            DesiredTrajectory(l, j)  # type: ignore[arg-type]


def test_yaml_load():
    params = yaml_load_typed(
        schema=DesiredTrajectoryParams, data="x0: [1.7320508]\nA0: [0.8]\nomega: [1.25]\n"
    )
    assert params.x0 == [1.7320508] and params.P_d == [10.0] and params.Pdot_d == [0.0]


def test_sample_equals_the_separate_profiles():
    """DesiredTrajectory.sample (one cos, one sin) gives bit-identical values to the four methods."""
    traj = DesiredTrajectory(2, 1, DesiredTrajectoryParams(x0=[1.0, 2.0], A0=[0.5, 0.8], omega=[0.25, 1.25]))
    for t in (0.0, 0.37, 1.9, 12.0):
        x_d, xdot_d, xddot_d, P_d = traj.sample(t)
        np.testing.assert_array_equal(x_d, traj.x_d(t))
        np.testing.assert_array_equal(xdot_d, traj.xdot_d(t))
        np.testing.assert_array_equal(xddot_d, traj.xddot_d(t))
        np.testing.assert_array_equal(P_d, traj.P_d(t))


def _circle(l: int = 2, **kwargs) -> DesiredTrajectory:
    circle = {"center": [2.0, 0.5], "radius": 0.3, "period": 1.5, "phase0": 0.4, "ramp_time": 0.5}
    circle.update(kwargs)
    return DesiredTrajectory(
        l,
        1,
        DesiredTrajectoryParams(x0=[1.0, -2.0, 3.0][:l], profile="circle", circle=CircleParams(**circle)),
    )


_KNOT_TIMES = [0.5, 1.0, 2.2, 3.0]
_KNOTS = [[2.0, 0.0, 1.0], [2.3, 0.2, 1.0], [2.1, 0.5, 0.9], [1.9, 0.4, 1.2]]


def _waypoints(times=_KNOT_TIMES, positions=_KNOTS, l: int = 3) -> DesiredTrajectory:
    params = DesiredTrajectoryParams(
        profile="waypoints", waypoints=WaypointParams(times=times, positions=positions)
    )
    return DesiredTrajectory(l, 1, params)


def _check_derivatives(system: DesiredTrajectory, times, dt: float = 1e-6) -> None:
    """Central differences of x_d and ẋ_d (ports and methods) match ẋ_d and ẍ_d; sample() equals the ports."""
    for t in times:
        minus, mid, plus = _eval(system, t - dt), _eval(system, t), _eval(system, t + dt)
        np.testing.assert_allclose(
            (plus["x_d"] - minus["x_d"]) / (2 * dt), mid["xdot_d"], rtol=1e-7, atol=1e-8
        )
        np.testing.assert_allclose(
            (plus["xdot_d"] - minus["xdot_d"]) / (2 * dt), mid["xddot_d"], rtol=1e-6, atol=1e-7
        )
        for value, port in zip(system.sample(t), ("x_d", "xdot_d", "xddot_d", "P_d"), strict=True):
            np.testing.assert_array_equal(value, mid[port])
        np.testing.assert_array_equal(system.x_d(t), mid["x_d"])
        np.testing.assert_array_equal(system.xdot_d(t), mid["xdot_d"])
        np.testing.assert_array_equal(system.xddot_d(t), mid["xddot_d"])


def test_profile_names():
    assert list(PROFILE_NAMES) == ["cosine", "circle", "waypoints"]
    assert DesiredTrajectoryParams().profile == "cosine"


def test_circle_derivatives_during_and_after_the_ramp():
    _check_derivatives(_circle(), (0.05, 0.2, 0.37, 0.5 + 1e-3, 0.8, 2.9, 11.3))
    _check_derivatives(_circle(ramp_time=0.0), (0.05, 0.8, 2.9))


def test_circle_starts_at_rest_on_phase0_and_keeps_its_radius():
    system = _circle(l=3, axes=[2, 0])
    start = _eval(system, 0.0)
    # axes [2, 0]: component 2 is the circle's first coordinate, component 0 its second; component 1 holds x0.
    np.testing.assert_allclose(start["x_d"], [0.5 + 0.3 * math.sin(0.4), -2.0, 2.0 + 0.3 * math.cos(0.4)])
    np.testing.assert_array_equal(np.abs(start["xdot_d"]), 0.0)
    np.testing.assert_array_equal(np.abs(start["xddot_d"]), 0.0)
    for t in np.linspace(0.0, 5.0, 101):
        out = _eval(system, t)
        assert math.hypot(out["x_d"][2] - 2.0, out["x_d"][0] - 0.5) == pytest.approx(0.3, rel=1e-14)
        assert out["x_d"][1] == -2.0 and out["xdot_d"][1] == out["xddot_d"][1] == 0.0
        # Tangential velocity, at full speed R ω after the ramp.
        v = np.array([out["xdot_d"][2], out["xdot_d"][0]])
        assert v @ (np.array([out["x_d"][2], out["x_d"][0]]) - [2.0, 0.5]) == pytest.approx(0.0, abs=1e-14)
        if t >= 0.5:
            assert np.linalg.norm(v) == pytest.approx(0.3 * 2 * math.pi / 1.5, rel=1e-14)


def test_circle_ramp_and_period():
    """φ(T_r) = φ0 + ω T_r/2; after the ramp φ advances 2π per period (the position repeats), quarter periods
    turn a quarter circle counter-clockwise from axes[0] toward axes[1]."""
    period, ramp = 1.5, 0.5
    system = _circle()
    w = 2 * math.pi / period
    phi = 0.4 + w * ramp / 2
    np.testing.assert_allclose(system.x_d(ramp), [2.0 + 0.3 * math.cos(phi), 0.5 + 0.3 * math.sin(phi)])
    for t in (ramp, 0.9, 3.1):
        np.testing.assert_allclose(system.x_d(t + period), system.x_d(t), atol=1e-14)
        np.testing.assert_allclose(system.xdot_d(t + 7 * period), system.xdot_d(t), atol=1e-13)
        quarter = system.x_d(t + period / 4) - [2.0, 0.5]
        radial = system.x_d(t) - [2.0, 0.5]
        np.testing.assert_allclose(quarter, [-radial[1], radial[0]], atol=1e-14)
    # During the ramp it lags a circle at full speed from t = 0; φ̇ rises monotonically to ω.
    speeds = [np.linalg.norm(system.xdot_d(t)) for t in np.linspace(0.0, ramp, 11)]
    assert speeds[0] == 0.0 and all(a < b for a, b in itertools.pairwise(speeds))
    assert speeds[-1] == pytest.approx(0.3 * w, rel=1e-14)


def test_waypoints_derivatives_inside_the_spline():
    _check_derivatives(_waypoints(), (0.6, 0.99, 1.5, 2.2 + 1e-3, 2.9))


def test_waypoints_pass_through_the_knots_and_hold_outside():
    system = _waypoints()
    for t, p in zip(_KNOT_TIMES, _KNOTS, strict=True):
        np.testing.assert_allclose(system.x_d(t), p, rtol=1e-14, atol=1e-14)
    # At rest at both ends of the spline (zero end velocities), held before the first and after the last time.
    np.testing.assert_allclose(system.xdot_d(_KNOT_TIMES[0]), 0.0, atol=1e-14)
    np.testing.assert_allclose(system.xdot_d(_KNOT_TIMES[-1]), 0.0, atol=1e-14)
    for t, p in ((0.0, _KNOTS[0]), (0.4999, _KNOTS[0]), (3.0001, _KNOTS[-1]), (100.0, _KNOTS[-1])):
        out = _eval(system, t)
        np.testing.assert_array_equal(out["x_d"], p)
        np.testing.assert_array_equal(out["xdot_d"], [0.0] * 3)
        np.testing.assert_array_equal(out["xddot_d"], [0.0] * 3)
        for value, port in zip(system.sample(t), ("x_d", "xdot_d", "xddot_d", "P_d"), strict=True):
            np.testing.assert_array_equal(value, out[port])
    # Two knots give one cubic at rest at both ends: the midpoint halfway.
    two = _waypoints(times=[0.0, 2.0], positions=[[1.0], [3.0]], l=1)
    assert two.x_d(1.0)[0] == pytest.approx(2.0, rel=1e-15)
    assert two.xdot_d(0.0)[0] == pytest.approx(0.0, abs=1e-15)


def test_waypoints_match_drake_spline():
    from pydrake.trajectories import PiecewisePolynomial

    zero = np.zeros((3, 1))
    spline = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(
        _KNOT_TIMES, np.array(_KNOTS).T, zero, zero
    )
    system = _waypoints()
    for t in np.linspace(0.5, 3.0, 37):
        x_d, xdot_d, xddot_d, _ = system.sample(t)
        np.testing.assert_array_equal(x_d, spline.value(t)[:, 0])
        np.testing.assert_array_equal(xdot_d, spline.derivative(1).value(t)[:, 0])
        np.testing.assert_array_equal(xddot_d, spline.derivative(2).value(t)[:, 0])


@pytest.mark.parametrize("profile", ["cosine", "circle", "waypoints"])
def test_zero_sized_subspaces(profile):
    """l = 0 or j = 0: ports of size 0; the fields of an empty subspace may be [] or left at the defaults."""
    # j = 0 with P_d: [] or the default [10.0] (ignored).
    l = 1 if profile == "cosine" else 2
    kwargs = {
        "cosine": {},
        "circle": {"circle": CircleParams(center=[1.0, 0.0], radius=0.5, period=2.0)},
        "waypoints": {"waypoints": WaypointParams(times=[0.0, 1.0], positions=[[1.0, 0.0], [1.5, 0.5]])},
    }[profile]
    for P_d, Pdot_d in (([], []), ([10.0], [0.0]), ([1.0, 2.0, 3.0], [4.0])):
        system = DesiredTrajectory(
            l, 0, DesiredTrajectoryParams(P_d=P_d, Pdot_d=Pdot_d, profile=profile, **kwargs)
        )
        assert [system.GetOutputPort(n).size() for n in ("x_d", "xdot_d", "xddot_d", "P_d")] == [l, l, l, 0]
        out = _eval(system, 0.3)
        assert out["P_d"].shape == (0,) and out["x_d"].shape == (l,)
        sample = system.sample(0.3)
        assert [v.shape for v in sample] == [(l,), (l,), (l,), (0,)]
        np.testing.assert_array_equal(system.P_d(0.3), np.zeros(0))


def test_zero_sized_position_subspace():
    for params in (
        DesiredTrajectoryParams(x0=[], A0=[], omega=[], P_d=[5.0], Pdot_d=[1.0]),
        DesiredTrajectoryParams(P_d=[5.0], Pdot_d=[1.0]),  # x0, A0, omega at their defaults: ignored
        DesiredTrajectoryParams(
            P_d=[5.0], Pdot_d=[1.0], profile="waypoints", waypoints=WaypointParams([0.0, 1.0], [[], []])
        ),
    ):
        system = DesiredTrajectory(0, 1, params)
        assert [system.GetOutputPort(n).size() for n in ("x_d", "xdot_d", "xddot_d", "P_d")] == [0, 0, 0, 1]
        for t in (0.0, 0.5, 2.0):
            x_d, xdot_d, xddot_d, P_d = system.sample(t)
            assert x_d.shape == xdot_d.shape == xddot_d.shape == (0,)
            np.testing.assert_allclose(P_d, [5.0 + t])
            np.testing.assert_allclose(_eval(system, t)["P_d"], [5.0 + t])
    empty = DesiredTrajectory(0, 0, DesiredTrajectoryParams(x0=[], P_d=[]))
    assert [v.shape for v in empty.sample(1.0)] == [(0,)] * 4
    vectors = DesiredTrajectoryParams(x0=[], P_d=[]).vectors(0, 0)
    assert sorted(vectors) == ["A0", "P_d", "Pdot_d", "omega", "x0"]
    assert all(v.shape == (0,) for v in vectors.values())
    # A field of an empty subspace must still be numbers.
    with pytest.raises(ValueError, match=r"DesiredTrajectoryParams\.P_d = \['a'\] is not a list of numbers"):
        DesiredTrajectory(1, 0, DesiredTrajectoryParams(P_d=["a"]))
    with pytest.raises(
        ValueError, match=r"DesiredTrajectoryParams\.x0 = \['b', 1\.0\] is not a list of numbers"
    ):
        DesiredTrajectory(0, 1, DesiredTrajectoryParams(x0=["b", 1.0]))
    with pytest.raises(ValueError, match=r"DesiredTrajectoryParams\.A0 = \[None\] must be finite"):
        DesiredTrajectory(0, 1, DesiredTrajectoryParams(A0=[None]))
    with pytest.raises(
        ValueError, match=r"DesiredTrajectoryParams\.Pdot_d = \[\[1\.0\]\] is not a flat list"
    ):
        DesiredTrajectory(1, 0, DesiredTrajectoryParams(Pdot_d=[[1.0]]))


def _circle_params(**kwargs) -> DesiredTrajectoryParams:
    circle = {"center": [2.0, 0.5], "radius": 0.3, "period": 1.5}
    circle.update(kwargs)
    return DesiredTrajectoryParams(profile="circle", circle=CircleParams(**circle))


def _waypoint_params(times, positions) -> DesiredTrajectoryParams:
    return DesiredTrajectoryParams(
        profile="waypoints", waypoints=WaypointParams(times=times, positions=positions)
    )


@pytest.mark.parametrize(
    "l, params, match",
    [
        (
            2,
            DesiredTrajectoryParams(profile="spiral"),
            r"DesiredTrajectoryParams\.profile = 'spiral' is unknown; expected one of 'cosine', 'circle', "
            r"'waypoints'",
        ),
        (1, _circle_params(), r"DesiredTrajectoryParams\.profile = 'circle' needs l ≥ 2 .* got l = 1"),
        (0, _circle_params(), r"DesiredTrajectoryParams\.profile = 'circle' needs l ≥ 2 .* got l = 0"),
        (2, _circle_params(radius=0.0), r"DesiredTrajectoryParams\.circle\.radius = 0\.0 must be > 0"),
        (2, _circle_params(radius=-1.0), r"DesiredTrajectoryParams\.circle\.radius = -1\.0 must be > 0"),
        (2, _circle_params(radius=float("inf")), r"circle\.radius = inf must be a finite number"),
        (2, _circle_params(period=0.0), r"DesiredTrajectoryParams\.circle\.period = 0\.0 must be > 0"),
        (
            2,
            _circle_params(ramp_time=-0.1),
            r"DesiredTrajectoryParams\.circle\.ramp_time = -0\.1 must be ≥ 0",
        ),
        (2, _circle_params(phase0="a"), r"DesiredTrajectoryParams\.circle\.phase0 = 'a' is not a number"),
        (
            2,
            _circle_params(center=[1.0]),
            r"DesiredTrajectoryParams\.circle\.center = \[1\.0\] must be 2 finite",
        ),
        (
            2,
            _circle_params(axes=[0, 2]),
            r"DesiredTrajectoryParams\.circle\.axes = \[0, 2\] must be two distinct",
        ),
        (
            3,
            _circle_params(axes=[1, 1]),
            r"DesiredTrajectoryParams\.circle\.axes = \[1, 1\] must be two distinct",
        ),
        (3, _circle_params(axes=[0]), r"DesiredTrajectoryParams\.circle\.axes = \[0\] must be two distinct"),
        (3, _circle_params(axes=[0.0, 1.0]), r"DesiredTrajectoryParams\.circle\.axes = .* integers"),
        (
            1,
            _waypoint_params([0.0], [[1.0]]),
            r"DesiredTrajectoryParams\.waypoints\.times = \[0\.0\] needs at",
        ),
        (1, _waypoint_params([], []), r"DesiredTrajectoryParams\.waypoints\.times = \[\] needs at least 2"),
        (
            1,
            _waypoint_params([0.0, 1.0, 1.0], [[1.0], [2.0], [3.0]]),
            r"DesiredTrajectoryParams\.waypoints\.times = \[0\.0, 1\.0, 1\.0\] must be strictly increasing",
        ),
        (
            1,
            _waypoint_params([0.0, 2.0, 1.0], [[1.0], [2.0], [3.0]]),
            r"DesiredTrajectoryParams\.waypoints\.times = .* must be strictly increasing",
        ),
        (1, _waypoint_params([-1.0, 1.0], [[1.0], [2.0]]), r"waypoints\.times = .* must start at t ≥ 0"),
        (1, _waypoint_params([0.0, float("nan")], [[1.0], [2.0]]), r"waypoints\.times = .* must be finite"),
        (
            1,
            _waypoint_params([0.0, 1.0], [[1.0]]),
            r"DesiredTrajectoryParams\.waypoints\.positions has 1 positions; expected one per time \(2\)",
        ),
        (
            2,
            _waypoint_params([0.0, 1.0], [[1.0, 2.0], [3.0]]),
            r"DesiredTrajectoryParams\.waypoints\.positions\[1\] = \[3\.0\] has 1 entries; expected l = 2",
        ),
        (
            1,
            _waypoint_params([0.0, 1.0], [[1.0], [float("inf")]]),
            r"DesiredTrajectoryParams\.waypoints\.positions\[1\] = \[inf\] must be finite",
        ),
        (
            1,
            _waypoint_params([0.0, 1.0], [[1.0], ["x"]]),
            r"waypoints\.positions\[1\] = \['x'\] is not a list",
        ),
    ],
)
def test_bad_profiles_raise(l, params, match):
    with pytest.raises(ValueError, match=match):
        params.vectors(l, 1)
    with pytest.raises(ValueError, match=match):
        DesiredTrajectory(l, 1, params)


def test_yaml_circle_round_trip():
    params = yaml_load_typed(
        schema=DesiredTrajectoryParams,
        data="profile: circle\nx0: [1.0, 2.0, 3.0]\n"
        "circle: {center: [2.0, 0.5], radius: 0.25, period: 4.0, axes: [0, 2], phase0: 1.5}\n",
    )
    assert params.profile == "circle"
    assert params.circle == CircleParams(
        center=[2.0, 0.5], radius=0.25, period=4.0, axes=[0, 2], phase0=1.5, ramp_time=0.2
    )
    again = yaml_load_typed(schema=DesiredTrajectoryParams, data=yaml_dump_typed(params))
    assert again == params
    x = DesiredTrajectory(3, 1, again).x_d(0.0)
    np.testing.assert_allclose(x, [2.0 + 0.25 * math.cos(1.5), 2.0, 0.5 + 0.25 * math.sin(1.5)])


def test_yaml_waypoints_round_trip():
    params = yaml_load_typed(
        schema=DesiredTrajectoryParams,
        data="profile: waypoints\nP_d: []\nwaypoints:\n  times: [0.0, 1.0, 2.5]\n"
        "  positions: [[2.0, 0.0], [2.2, 0.1], [2.0, 0.3]]\n",
    )
    assert params.waypoints == WaypointParams(
        times=[0.0, 1.0, 2.5], positions=[[2.0, 0.0], [2.2, 0.1], [2.0, 0.3]]
    )
    again = yaml_load_typed(schema=DesiredTrajectoryParams, data=yaml_dump_typed(params))
    assert again == params
    system = DesiredTrajectory(2, 0, again)
    np.testing.assert_allclose(system.x_d(1.0), [2.2, 0.1], rtol=1e-14)
    # The paper's cosine scenarios load unchanged: profile defaults to "cosine".
    old = yaml_load_typed(schema=DesiredTrajectoryParams, data="x0: [2.0]\nA0: [0.5]\nomega: [0.25]\n")
    assert old.profile == "cosine" and old.circle == CircleParams() and old.waypoints == WaypointParams()
