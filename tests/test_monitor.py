"""The runtime monitor (rrc_drake.systems.monitor): every limit, NaN anywhere, and a run that passes a
limit stops at that sample, in both configurations, keeping what was logged."""

import dataclasses

import numpy as np
import pytest

from rrc_drake import EXAMPLES_DIR
from rrc_drake.diagrams.closed_loop import MakeClosedLoop, SimulateClosedLoop
from rrc_drake.diagrams.scenario import FAST_SIMULATOR, LoadScenario, ScenarioError, ValidateScenario
from rrc_drake.metrics import compute_metrics
from rrc_drake.systems.monitor import RuntimeLimits, limit_violation

LIMITS = RuntimeLimits(max_joint_speed=10.0, max_torque_norm=100.0, max_contact_force=50.0)


@pytest.mark.parametrize(
    "v, T, P, match",
    [
        ([1.0, -9.9], [60.0, 79.0], [49.0], ""),  # ‖T‖ = 99.2: inside every limit
        ([1.0, -10.1], [0.0, 0.0], [0.0], "joint speed 10.1"),
        ([0.0, 0.0], [60.0, 81.0], [0.0], "torque norm 100.8"),
        ([0.0, 0.0], [0.0, 0.0], [-50.5], "contact force 50.5"),
        ([np.nan, 0.0], [0.0, 0.0], [0.0], "joint speed nan"),
        ([0.0, 0.0], [np.inf, 0.0], [0.0], "torque norm inf"),
        ([0.0, 0.0], [0.0, 0.0], [0.0, np.nan], "contact force nan"),
        ([0.0, 0.0], [0.0, 0.0], [], ""),  # no force subspace
    ],
)
def test_limit_violation(v, T, P, match):
    reason = limit_violation(LIMITS, np.array(v), np.array(T), np.array(P, dtype=float))
    assert (reason == "") == (match == "")
    assert match in reason


@pytest.mark.parametrize("fused", [False, True])
def test_a_run_past_a_limit_stops_at_that_sample(fused):
    """sim1b's first torque is ‖T₀‖ ≈ 115 N·m (the 10 N force error); with max_torque_norm = 100 the run
    stops with status diverged — the fused system checks T_k in the update that computes it (t = 0), the
    modular diagram's monitor publishes before the update at t_k and so sees T_k at t_{k+1} (t = 1 ms);
    with 120 it runs to its end."""
    scenario = LoadScenario(filename=EXAMPLES_DIR / "sim1b.yaml")
    scenario.duration = 0.05
    scenario.simulator = dataclasses.replace(FAST_SIMULATOR, log_period=1e-3)
    scenario.limits = RuntimeLimits(max_torque_norm=100.0)
    run = SimulateClosedLoop(MakeClosedLoop(scenario, "proposed", fused=fused), scenario)
    assert run.status == "diverged" and run.stopped_at_s == pytest.approx(0.0 if fused else 1e-3, abs=1e-12)
    assert "torque norm 115" in run.terminated_early
    metrics = compute_metrics(run)
    assert metrics["status"] == "diverged" and metrics["stopped_at_s"] == run.stopped_at_s
    scenario.limits = RuntimeLimits(max_torque_norm=120.0)
    run = SimulateClosedLoop(MakeClosedLoop(scenario, "proposed", fused=fused), scenario)
    assert run.status == "complete" and run.stopped_at_s is None
    assert run.t[-1] == pytest.approx(0.05) and np.linalg.norm(run.signals["T"], axis=1).max() < 120.0


def test_bad_limits_name_the_field():
    scenario = LoadScenario(filename=EXAMPLES_DIR / "sim1b.yaml")
    scenario.limits = RuntimeLimits(max_joint_speed=0.0)
    with pytest.raises(ScenarioError, match=r"limits\.max_joint_speed"):
        ValidateScenario(scenario)
