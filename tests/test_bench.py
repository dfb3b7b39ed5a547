"""Smoke test of the benchmark (issue 6): it runs end to end with tiny sample counts and writes bench.json
with the agreed keys, for the fast (fused) configuration and the modular diagram. No timing is asserted
(wall times depend on the machine)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from rrc_drake.bench import (
    EXAMPLES,
    FAST_SIMULATOR,
    FusedUpdateTimer,
    UpdateTimer,
    compare_runs,
    describe_settings,
    folded_pose,
    format_table,
    run_benchmark,
    update_timers,
)
from rrc_drake.diagrams.closed_loop import InitialConfiguration, MakeClosedLoop, RunResult, SimulateClosedLoop
from rrc_drake.diagrams.scenario import LoadScenario

ISSUE_KEYS = {"update_us", "realtime_factor", "scaling"}


def test_folded_pose_puts_the_tip_on_the_wall() -> None:
    theta = folded_pose(4)
    np.testing.assert_allclose(theta, [np.pi / 3, -2 * np.pi / 3, 2 * np.pi / 3, -2 * np.pi / 3], atol=1e-12)
    for n in (8, 32):
        phi = np.cumsum(folded_pose(n))
        assert np.cos(phi).sum() == pytest.approx(2.0, abs=1e-12)
        assert np.sin(phi).sum() == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(ValueError):
        folded_pose(5)


def _check_issue_keys(block: dict, scaling_n: list[int]) -> None:
    assert set(block["update_us"]) == {"proposed", "wp", "constrained"}
    for stats in block["update_us"].values():
        assert set(stats) == {"median", "p95"}
        assert 0 < stats["median"] <= stats["p95"]
    assert set(block["realtime_factor"]) == {"sim1b_proposed", "sim1b_wp", "sim2_proposed"}
    assert all(v > 0 for v in block["realtime_factor"].values())
    assert set(block["scaling"]) == {"n", "proposed_us", "wp_us", "constrained_us"}
    assert block["scaling"]["n"] == scaling_n
    for key in ("proposed_us", "wp_us", "constrained_us"):
        values = block["scaling"][key]
        assert len(values) == len(scaling_n) and all(v is not None and v > 0 for v in values)


def test_run_benchmark_smoke(tmp_path: Path) -> None:
    lines: list[str] = []
    result = run_benchmark(
        tmp_path,
        repeats=1,
        update_samples=12,
        run_duration=0.02,
        scaling_n=(4,),
        scaling_duration=0.02,
        profile_samples=10,
        reference_runs=False,
        log=lines.append,
    )
    saved = json.loads((tmp_path / "bench.json").read_text())
    assert set(saved) == ISSUE_KEYS | {"profile", "configuration", "diagram", "fast_vs_reference"}
    # The issue's keys: the fast configuration; the modular diagram's under "diagram", same structure.
    _check_issue_keys(saved, [4])
    assert set(saved["diagram"]) == ISSUE_KEYS  # no reference runs: no realtime_factor_reference
    _check_issue_keys(saved["diagram"], [4])
    assert set(saved["configuration"]) == {"fast", "diagram"}
    assert saved["configuration"]["fast"] == "fused + runge_kutta3 1e-4 max_step 1e-2"
    assert saved["fast_vs_reference"] is None  # skipped with reference_runs=False
    profile = saved["profile"]
    assert set(profile["stages_us"]) == {"proposed", "wp", "constrained"}  # the modular diagram's
    assert "kinematic constraint" in profile["stages_us"]["constrained"]
    for c in ("fast", "diagram"):
        assert set(profile["runs"][c]) == {"sim1b_proposed", "sim1b_wp", "sim2_proposed"}
        assert set(profile["cprofile_top"][c]) == {"proposed", "wp", "constrained"}
        assert profile["cprofile_top"][c]["proposed"]
    assert any("fused.py" in row["function"] for row in profile["cprofile_top"]["fast"]["proposed"])
    assert result["update_us"]["proposed"]["median"] == saved["update_us"]["proposed"]["median"]
    text = "\n".join(lines)
    assert "controller update" in text and "real-time factor" in text and "scaling" in text
    assert "fused + runge_kutta3" in text and "diagram median" in text
    assert "fast vs reference accuracy: skipped" in text
    assert all(math.isfinite(v) for v in saved["scaling"]["proposed_us"])


def test_both_timers_replay_the_reference_torques_exactly() -> None:
    """What is timed is the update that computes T_k: both configurations, fed the reference run's samples,
    give its torques bit for bit (the constrained map (18), the one with the most parts)."""
    scenario = LoadScenario(filename=EXAMPLES / "sim2.yaml")
    scenario.duration = 0.02
    timers = update_timers(scenario, "proposed", InitialConfiguration(scenario), log=lambda _: None)
    assert isinstance(timers["fast"], FusedUpdateTimer) and isinstance(timers["diagram"], UpdateTimer)
    reference = SimulateClosedLoop(MakeClosedLoop(scenario, "proposed", timers["fast"].loop.theta0), scenario)
    # (The last logged row repeats the one before: the run ends on that sample, before its update.)
    for timer in timers.values():
        np.testing.assert_array_equal(timer.replay()[:-1], reference.signals["T"][:-1])


def _fake_run(scale: float = 1.0, terminated: str = "") -> RunResult:
    t = np.arange(0.0, 0.3, 1e-3)
    signals = {
        "t": t,
        "E_p": 1e-3 * np.sin(t)[:, None],
        "E_o": np.zeros((len(t), 0)),
        "E_f": np.cos(t)[:, None],
        "T": np.column_stack([np.ones_like(t), t]),
        "P": 10.0 + 0.0 * t[:, None],
        "thetadot": np.column_stack([t, -t]),
        "theta": np.column_stack([t, -t]),
    }
    signals["E_f"] = signals["E_f"] * scale
    return RunResult(
        "s", "c", np.zeros(2), signals, wall_time_s=scale, sim_time_s=0.3, terminated_early=terminated
    )


def test_compare_runs_reports_the_worst_relative_difference() -> None:
    same = compare_runs(_fake_run(), _fake_run())
    assert same["worst_rel_diff"] == 0.0 and same["agree"]
    assert "wall_time_s" not in same["rel_diff"] and "sim_time_s" not in same["rel_diff"]
    off = compare_runs(_fake_run(1.02), _fake_run())
    assert not off["agree"] and off["worst_rel_diff"] == pytest.approx(0.02)
    assert off["worst_metric"] in ("max_abs_Ef_after_0.1s", "rms_Ef_after_0.1s")
    assert not compare_runs(_fake_run(terminated="stopped"), _fake_run())["agree"]


def test_format_table_names_what_dominates_a_missed_target() -> None:
    result = {
        "configuration": {"fast": f"fused + {describe_settings(FAST_SIMULATOR)}", "diagram": "modular"},
        "update_us": {"proposed": {"median": 80.0, "p95": 90.0}},
        "realtime_factor": {"sim1b_proposed": 5.0},
        "scaling": {"n": [4, 32], "proposed_us": [80.0, 90.0], "wp_us": [1.0, 1.0], "constrained_us": [1, 1]},
        "diagram": {
            "update_us": {"proposed": {"median": 90.0, "p95": 99.0}},
            "realtime_factor": {"sim1b_proposed": 4.0},
            "scaling": {"n": [4, 32], "proposed_us": [90.0, 99.0], "wp_us": [1, 1], "constrained_us": [1, 1]},
        },
        "fast_vs_reference": None,
        "profile": {
            "stages_us": {"proposed": {"adaptive laws": 30.0, "F→T map": 10.0}},
            "cprofile_top": {
                "fast": {
                    "proposed": [
                        {
                            "function": "fused.py:1(_Update)",
                            "calls_per_update": 1.0,
                            "own_us_per_update": 40.0,
                            "cumulative_us_per_update": 80.0,
                        }
                    ]
                }
            },
        },
    }
    text = format_table(result)
    assert "NOT MET" in text and "dominated by: adaptive laws" in text
    assert "fast proposed (16) misses its target; dominated by (cProfile, own time): fused.py" in text
    assert "fused + runge_kutta3 1e-4 max_step 1e-2" in text


def test_slice_selector_cuts_exact_slices_and_keeps_narrow_prerequisites() -> None:
    """The C++ slicing used by the sensors (instead of Drake's Demultiplexer, whose outputs depend on every
    source): empty slices are allowed, and a time change does not recompute a Python system upstream."""
    from pydrake.systems.framework import DiagramBuilder, LeafSystem

    from rrc_drake.systems.sensors import SliceSelector

    class Source(LeafSystem):
        def __init__(self) -> None:
            super().__init__()
            self.calls = 0
            self.DeclareVectorOutputPort("u", 4, self._calc, prerequisites_of_calc={self.nothing_ticket()})

        def _calc(self, context, output) -> None:
            self.calls += 1
            output.SetFromVector([1.0, -2.0, 3.0, np.pi])

    builder = DiagramBuilder()
    source = builder.AddSystem(Source())
    selector = builder.AddSystem(SliceSelector(4, [("a", 1), ("empty", 0), ("b", 3)]))
    builder.Connect(source.get_output_port(), selector.get_input_port())
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    sel_context = selector.GetMyContextFromRoot(context)
    for t in (0.0, 0.5, 1.0):
        context.SetTime(t)
        np.testing.assert_array_equal(selector.GetOutputPort("b").Eval(sel_context), [-2.0, 3.0, np.pi])
    assert selector.GetOutputPort("a").Eval(sel_context).tolist() == [1.0]
    assert selector.GetOutputPort("empty").size() == 0
    assert source.calls == 1
    with pytest.raises(ValueError, match="add up"):
        SliceSelector(4, [("a", 1), ("b", 2)])
