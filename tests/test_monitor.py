"""The runtime monitor (rrc_drake.systems.monitor): every limit, NaN anywhere, and a run that passes a
limit stops at that sample, in both configurations, keeping what was logged."""

import dataclasses

import numpy as np
import pytest

from rrc_drake import EXAMPLES_DIR
from rrc_drake.diagrams.closed_loop import MakeClosedLoop
from rrc_drake.kernels.monitor import CHATTER_FLIPPING, CHATTER_NONE, CHATTER_SATURATED, chatter_step
from rrc_drake.metrics import compute_metrics
from rrc_drake.scenario.errors import ScenarioError
from rrc_drake.scenario.loading import LoadScenario
from rrc_drake.scenario.schema import FAST_SIMULATOR
from rrc_drake.scenario.validation import validate_scenario
from rrc_drake.simulation.simulate import simulate_closed_loop
from rrc_drake.systems.monitor import ChatterCheck, RuntimeLimits, limit_violation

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
    modular configuration's monitor publishes before the update at t_k and so sees T_k at t_{k+1} (t = 1 ms);
    with 120 it runs to its end."""
    scenario = LoadScenario(filename=EXAMPLES_DIR / "sim1b.yaml")
    scenario.duration = 0.05
    scenario.simulator = dataclasses.replace(FAST_SIMULATOR, log_period=1e-3)
    scenario.limits = RuntimeLimits(max_torque_norm=100.0)
    run = simulate_closed_loop(MakeClosedLoop(scenario, "proposed", fused=fused), scenario)
    assert run.status == "diverged" and run.stopped_at_s == pytest.approx(0.0 if fused else 1e-3, abs=1e-12)
    assert "torque norm 115" in run.terminated_early
    metrics = compute_metrics(run)
    assert metrics["status"] == "diverged" and metrics["stopped_at_s"] == run.stopped_at_s
    scenario.limits = RuntimeLimits(max_torque_norm=120.0)
    run = simulate_closed_loop(MakeClosedLoop(scenario, "proposed", fused=fused), scenario)
    assert run.status == "complete" and run.stopped_at_s is None
    assert run.t[-1] == pytest.approx(0.05) and np.linalg.norm(run.signals["T"], axis=1).max() < 120.0


def test_bad_limits_name_the_field():
    scenario = LoadScenario(filename=EXAMPLES_DIR / "sim1b.yaml")
    scenario.limits = RuntimeLimits(max_joint_speed=0.0)
    with pytest.raises(ScenarioError, match=r"limits\.max_joint_speed"):
        validate_scenario(scenario)


# ----------------------------------------------------------------------------------------------------------
# Chatter: a torque held at an effort limit, or flipping sign at every sample, over limits.chatter_window
# ----------------------------------------------------------------------------------------------------------


def _longest_runs(mask: np.ndarray) -> np.ndarray:
    """Per column, the length of the run of True that ends at each row (an independent count)."""
    out = np.zeros(mask.shape)
    for k in range(len(mask)):
        out[k] = np.where(mask[k], (out[k - 1] if k else 0) + 1, 0)
    return out


def test_chatter_kernel_counts_consecutive_samples():
    """chatter_step's counters against run lengths counted from the whole sequence, on random torques
    (signs alternating with random breaks, some samples at the limit, exact zeros); the first sample at
    which a counter reaches W is where the kernel reports it, with its joint and kind."""
    rng = np.random.default_rng(3)
    n, K, W = 3, 400, 7
    effort = np.array([1.8, np.inf, 2.0])  # joint 1 reaches its limit now and then, joint 3 only at 100-111
    signs = np.where(rng.random((K, n)) < 0.9, -1.0, 1.0).cumprod(axis=0)  # mostly alternating
    T = signs * rng.uniform(0.5, 1.9, (K, n))
    T[rng.random((K, n)) < 0.02] = 0.0
    T[100:112, 2] = 2.0  # 12 samples at joint 3's limit
    T_prev = np.vstack([np.zeros(n), T[:-1]])
    sat = _longest_runs(np.abs(T) >= effort)
    flip = _longest_runs(T * T_prev < 0)
    counts = np.zeros(2 * n)
    first = None
    for k in range(K):
        kind, joint = chatter_step(T[k], T_prev[k], effort, counts, counts, float(W), True, True)
        np.testing.assert_array_equal(counts, np.concatenate([sat[k], flip[k]]))
        if kind != CHATTER_NONE and first is None:
            first = (k, kind, joint)
    expected = None  # the first sample at which a counter reaches W; there the lowest joint, saturated first
    for k in range(K):
        hit = [(k, CHATTER_SATURATED if sat[k, i] >= W else CHATTER_FLIPPING, i) for i in range(n)]
        hit = [h for h, i in zip(hit, range(n), strict=True) if max(sat[k, i], flip[k, i]) >= W]
        if hit:
            expected = hit[0]
            break
    assert expected is not None and first == expected
    assert sat[111, 2] == 12 and sat[:, 2].max() == 12 and sat[:, 0].max() >= 1


def test_chatter_switches_and_window():
    """A switch that is off never stops a run (its counter still counts); W = the window in samples."""
    limits = RuntimeLimits(chatter_window=0.004, check_saturation=False)
    check = ChatterCheck(limits, 1e-3, 1, np.array([1.0]))
    assert check.window == 4
    counts = np.zeros(2)
    reasons = [check(np.array([1.0]), np.array([0.0]), counts, counts) for _ in range(6)]
    assert reasons == [""] * 6 and counts[0] == 6  # saturated 6 samples, switched off
    T = np.array([0.5])
    reasons = [check(T * (-1) ** k, T * (-1) ** (k + 1), counts, counts) for k in range(4)]
    assert reasons[:3] == [""] * 3 and "joint 1 flipped sign at every sample for 4 samples" in reasons[3]
    assert ChatterCheck(RuntimeLimits(chatter_window=1e-4), 1e-3, 1, None).window == 1


def _with_effort_limit(tmp_path, effort: float):
    """sim1b on the four-link arm with every joint's effort limit set to ``effort`` [N·m]."""
    text = (EXAMPLES_DIR.parent / "models" / "four_link.urdf").read_text()
    urdf = tmp_path / "four_link_limited.urdf"
    urdf.write_text(text.replace('<limit effort="1e6"', f'<limit effort="{effort:g}"'))
    data = (EXAMPLES_DIR / "sim1b.yaml").read_text() + f"plant: {{model_file: '{urdf}'}}\n"
    scenario = LoadScenario(data=data)
    scenario.duration = 0.1
    scenario.simulator = dataclasses.replace(FAST_SIMULATOR, log_period=1e-3)
    return scenario


@pytest.mark.parametrize("fused", [False, True])
def test_a_torque_held_at_its_effort_limit_stops_the_run(tmp_path, fused):
    """Effort limits of 10 N·m: pressing 10 N on the wall alone needs ‖J_fᵀ‖·10 ≈ 27 N·m, so sim1b's
    torque sits at the limit from the first sample on. The run stops when a joint has been saturated for
    50 samples (t = 49 ms in the fused update, 50 ms in the modular monitor, which sees T one sample later);
    with check_saturation off it runs to its end, saturated at every sample, with bounded joint speeds."""
    scenario = _with_effort_limit(tmp_path, 10.0)
    run = simulate_closed_loop(MakeClosedLoop(scenario, "proposed", fused=fused), scenario)
    assert run.status == "diverged"
    assert run.stopped_at_s == pytest.approx(0.049 if fused else 0.050, abs=1e-12)
    assert "at its effort limit 10 N·m for 50 samples in a row" in run.terminated_early
    assert np.abs(run.signals["thetadot"]).max() < 10.0  # no other limit would have stopped it
    scenario.limits = RuntimeLimits(check_saturation=False)
    run = simulate_closed_loop(MakeClosedLoop(scenario, "proposed", fused=fused), scenario)
    assert run.status == "complete"
    limits = np.full(4, 10.0)
    assert compute_metrics(run, effort_limits=limits)["saturated_fraction"] == 1.0


@pytest.mark.parametrize("fused", [False, True])
def test_an_unstable_orientation_gain_chatters_and_is_stopped(fused):
    """The Panda with the orientation law's K_vp = 50 (the scenario's 5 is stable): at 1 ms the loop has a
    pole beyond −1, every joint torque flips sign at every sample from the second sample on, growing into
    the effort limits, while the joint speeds stay under 3 rad/s (far inside max_joint_speed): the old
    checks let such a run end "complete". The monitor stops it after 50 flips in a row (t = 50 ms fused,
    51 ms modular)."""
    scenario = LoadScenario(filename=EXAMPLES_DIR / "panda_table.yaml")
    scenario.duration = 0.1
    scenario.simulator = dataclasses.replace(FAST_SIMULATOR, log_period=1e-3)
    scenario.controllers["proposed"].orientation.K_vp.initial = 50.0
    run = simulate_closed_loop(MakeClosedLoop(scenario, "proposed", fused=fused), scenario)
    assert run.status == "diverged"
    assert run.stopped_at_s == pytest.approx(0.050 if fused else 0.051, abs=1e-12)
    assert "joint 1 flipped sign at every sample for 50 samples in a row" in run.terminated_early
    # From the logs, rows 0…49 (T_0 = 1.6e-13: ±0 at rest): flips 1…49; the 50th is T_50, computed in the
    # update that stopped the fused run (the modular monitor sees it at t = 51 ms).
    T = run.signals["T"][:50]
    assert np.all(T[1:, 0] * T[:-1, 0] < 0)
    assert np.abs(run.signals["thetadot"]).max() < 3.0
    if fused:  # without the chatter checks the same run "completes"
        scenario.limits = RuntimeLimits(check_saturation=False, check_sign_flips=False)
        run = simulate_closed_loop(MakeClosedLoop(scenario, "proposed", fused=True), scenario)
        assert run.status == "complete" and np.abs(run.signals["thetadot"]).max() < 100.0
        T = run.signals["T"][:-1]  # the last row repeats the one before (no update at the end time)
        assert np.all(T[1:, 0] * T[:-1, 0] < 0)


def test_the_paper_runs_do_not_chatter():
    """sim1b's first second, both controllers: the 115 N·m first sample and WP's 1460 N·m are far from a
    chatter (the four-link arm's effort limits are 1e6 N·m): both complete, and no joint's torque flips sign
    twice in a row (measured over the whole runs of sim1a, sim1b, sim2 and the Panda's proposed and wp: the
    longest run of flips is 1 sample, of saturated samples 0; the window is 50)."""
    scenario = LoadScenario(filename=EXAMPLES_DIR / "sim1b.yaml")
    scenario.duration = 1.0
    scenario.simulator = dataclasses.replace(FAST_SIMULATOR, log_period=1e-3)
    for name in ("proposed", "wp"):
        run = simulate_closed_loop(MakeClosedLoop(scenario, name, fused=True), scenario)
        assert run.status == "complete", run.terminated_early
        T = run.signals["T"]
        assert np.linalg.norm(T[0]) == pytest.approx(115.0, abs=1.0)
        assert _longest_runs(T[1:] * T[:-1] < 0).max() <= 1


@pytest.mark.parametrize(
    "limits, match",
    [
        (RuntimeLimits(chatter_window=0.0), r"limits\.chatter_window must be a positive number"),
        (RuntimeLimits(check_sign_flips=1), r"limits\.check_sign_flips must be true or false"),
    ],
)
def test_bad_chatter_limits_name_the_field(limits, match):
    scenario = LoadScenario(filename=EXAMPLES_DIR / "sim1b.yaml")
    scenario.limits = limits
    with pytest.raises(ScenarioError, match=match):
        validate_scenario(scenario)
