"""Tests of the desired-trajectory LeafSystem (rrc_drake.systems.trajectory)."""

import math

import numpy as np
import pytest
from pydrake.common.yaml import yaml_load_typed

from rrc_drake.systems.trajectory import DesiredTrajectory, DesiredTrajectoryParams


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
        (DesiredTrajectoryParams(P_d=[1.0, 2.0]), r"P_d = .* expected 1 or 1"),
        (DesiredTrajectoryParams(omega=[float("nan")]), r"omega = \[nan\] must be finite"),
        (DesiredTrajectoryParams(A0=["a"]), r"A0 = \['a'\] is not a list of numbers"),
    ],
)
def test_bad_params_raise(params, match):
    with pytest.raises(ValueError, match=match):
        DesiredTrajectory(2, 1, params)


def test_bad_sizes_raise():
    with pytest.raises(ValueError, match="l = 0"):
        DesiredTrajectory(0, 1)
    with pytest.raises(ValueError, match="j = 0"):
        DesiredTrajectory(1, 0)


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
