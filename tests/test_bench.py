"""Smoke test of the benchmark (issue 6): it runs end to end with tiny sample counts and writes bench.json
with the agreed keys. No timing is asserted (wall times depend on the machine)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from rrc_drake.bench import folded_pose, format_table, run_benchmark


def test_folded_pose_puts_the_tip_on_the_wall() -> None:
    theta = folded_pose(4)
    np.testing.assert_allclose(theta, [np.pi / 3, -2 * np.pi / 3, 2 * np.pi / 3, -2 * np.pi / 3], atol=1e-12)
    for n in (8, 32):
        phi = np.cumsum(folded_pose(n))
        assert np.cos(phi).sum() == pytest.approx(2.0, abs=1e-12)
        assert np.sin(phi).sum() == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(ValueError):
        folded_pose(5)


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
    assert set(saved) == {"update_us", "realtime_factor", "scaling", "profile"}
    assert set(saved["update_us"]) == {"proposed", "wp", "constrained"}
    for stats in saved["update_us"].values():
        assert set(stats) == {"median", "p95"}
        assert 0 < stats["median"] <= stats["p95"]
    assert set(saved["realtime_factor"]) == {"sim1b_proposed", "sim1b_wp", "sim2_proposed"}
    assert all(v > 0 for v in saved["realtime_factor"].values())
    assert set(saved["scaling"]) == {"n", "proposed_us", "wp_us", "constrained_us"}
    assert saved["scaling"]["n"] == [4]
    for key in ("proposed_us", "wp_us", "constrained_us"):
        assert len(saved["scaling"][key]) == 1 and saved["scaling"][key][0] > 0
    profile = saved["profile"]
    assert set(profile["stages_us"]) == {"proposed", "wp", "constrained"}
    assert "kinematic constraint" in profile["stages_us"]["constrained"]
    assert set(profile["runs"]) == {"sim1b_proposed", "sim1b_wp", "sim2_proposed"}
    assert profile["cprofile_top"]["proposed"]
    assert result["update_us"]["proposed"]["median"] == saved["update_us"]["proposed"]["median"]
    text = "\n".join(lines)
    assert "controller update" in text and "real-time factor" in text and "scaling" in text
    assert all(math.isfinite(v) for v in saved["scaling"]["proposed_us"])


def test_format_table_names_what_dominates_a_missed_target() -> None:
    result = {
        "update_us": {"proposed": {"median": 80.0, "p95": 90.0}},
        "realtime_factor": {"sim1b_proposed": 5.0},
        "scaling": {"n": [4, 32], "proposed_us": [80.0, 90.0], "wp_us": [1.0, 1.0], "constrained_us": [1, 1]},
        "profile": {"stages_us": {"proposed": {"adaptive laws": 30.0, "F→T map": 10.0}}},
    }
    text = format_table(result)
    assert "NOT MET" in text and "dominated by: adaptive laws" in text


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
