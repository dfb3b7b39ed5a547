"""Smoke test of the benchmark (issues 6, 10): it runs end to end in --quick mode and writes bench.json with
the agreed keys, for the fast (fused) configuration and the modular configuration; every measurement of the
registry fills its keys; the targets' verdicts. No timing is asserted (wall times depend on the machine)."""

from __future__ import annotations

import json
import math
import os
import subprocess
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pytest

from rrc_drake.bench import (
    EXAMPLES,
    FAST_SIMULATOR,
    FAST_TOLERANCE,
    MEASUREMENTS,
    QUICK,
    Bench,
    BenchConfig,
    FusedUpdateTimer,
    Measurement,
    Target,
    UpdateTimer,
    compare_runs,
    describe_settings,
    folded_pose,
    format_table,
    run_benchmark,
    run_measurements,
    scaling_ratio,
    targets,
    update_timers,
    verdict,
)
from rrc_drake.bench.context import get
from rrc_drake.bench.measurements import choose_integrator
from rrc_drake.bench.settings import fast_tolerance
from rrc_drake.bench.table import _integrator_lines
from rrc_drake.diagrams.closed_loop import MakeClosedLoop
from rrc_drake.diagrams.initial_pose import initial_configuration
from rrc_drake.metrics import RunResult
from rrc_drake.scenario.loading import LoadScenario
from rrc_drake.simulation.simulate import simulate_closed_loop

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


RUN_KEYS = {"sim1b_proposed", "sim1b_wp", "sim2_proposed", "sim2_wp", "panda_proposed", "xarm7_proposed"}
NEW_KEYS = {"closed_loop_vs_plant_sim1b", "jit_compile_s"}  # compile time, loop vs plant
HIL_KEYS = {  # the loop timing of the real-time HIL run over memq
    "cycles", "update_us_p50", "update_us_p99", "update_us_max", "late_cycles", "status_age_ms_p50",
    "status_age_ms_p99", "status_age_ms_max", "status", "sim_time_s",
}  # fmt: skip


def _check_issue_keys(block: dict, scaling_n: list[int], runs: set[str] = RUN_KEYS) -> None:
    assert set(block["update_us"]) == {"proposed", "wp", "constrained"}
    for stats in block["update_us"].values():
        assert set(stats) == {"median", "p95"}
        assert 0 < stats["median"] <= stats["p95"]
    assert set(block["realtime_factor"]) == runs
    assert all(v > 0 for v in block["realtime_factor"].values())
    assert set(block["scaling"]) == {"n", "proposed_us", "wp_us", "constrained_us"}
    assert block["scaling"]["n"] == scaling_n
    for key in ("proposed_us", "wp_us", "constrained_us"):
        values = block["scaling"][key]
        assert len(values) == len(scaling_n) and all(v is not None and v > 0 for v in values)


@pytest.fixture(scope="module")
def quick_bench(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict, dict, str]:
    """One benchmark in --quick mode (QUICK: the settings of rrc-drake bench --quick), shared by the tests
    that read its result (every measurement runs once: the cold compile alone takes seconds)."""
    out = tmp_path_factory.mktemp("bench_quick")
    lines: list[str] = []
    result = run_benchmark(out, **asdict(QUICK), log=lines.append)
    return result, json.loads((out / "bench.json").read_text()), "\n".join(lines)


def test_run_benchmark_smoke(quick_bench: tuple[dict, dict, str]) -> None:
    result, saved, text = quick_bench
    scaling_n = list(QUICK.scaling_n)
    sections = {"profile", "configuration", "modular", "fused_vs_modular", "integrators"}
    assert set(saved) == ISSUE_KEYS | NEW_KEYS | sections | {"hil_memq"}
    hil = saved["hil_memq"]
    assert set(hil) == HIL_KEYS and hil["status"] == "complete" and hil["cycles"] >= 250  # 0.3 s at 1 kHz
    # The issue's keys: the fused configuration; the modular configuration's under "modular", same structure.
    _check_issue_keys(saved, scaling_n, RUN_KEYS | {"plant_only_sim1b"})
    assert set(saved["modular"]) == ISSUE_KEYS  # no reference runs: no realtime_factor_reference
    _check_issue_keys(saved["modular"], scaling_n)
    assert set(saved["configuration"]) == {"fused", "modular"}
    assert saved["configuration"]["fused"] == "fused + runge_kutta3 1e-4 max_step 1e-2"
    assert saved["fused_vs_modular"] is None  # skipped with reference_runs=False
    assert saved["integrators"] is None  # (it compares with the reference runs)
    profile = saved["profile"]
    assert set(profile["stages_us"]) == {"proposed", "wp", "constrained"}  # the modular configuration's
    assert "kinematic constraint" in profile["stages_us"]["constrained"]
    for c in ("fused", "modular"):
        assert set(profile["runs"][c]) == RUN_KEYS
        assert set(profile["cprofile_top"][c]) == {"proposed", "wp", "constrained"}
        assert profile["cprofile_top"][c]["proposed"]
    assert any("fused.py" in row["function"] for row in profile["cprofile_top"]["fused"]["proposed"])
    assert result["update_us"]["proposed"]["median"] == saved["update_us"]["proposed"]["median"]
    assert "controller update" in text and "real-time factor" in text and "scaling" in text
    assert "fused + runge_kutta3" in text and "modular median" in text
    assert "fused vs modular at reference accuracy: skipped" in text
    assert all(math.isfinite(v) for v in saved["scaling"]["proposed_us"])


def test_both_timers_replay_the_reference_torques_exactly() -> None:
    """What is timed is the update that computes T_k: both configurations, fed the reference run's samples,
    give its torques (the constrained map (18), the one with the most parts): the modular configuration's bit
    for
    bit, the compiled step's to 1e-12 relative (its products are loops, not BLAS; P from τ_c)."""
    scenario = LoadScenario(filename=EXAMPLES / "sim2.yaml")
    scenario.duration = 0.02
    timers = update_timers(scenario, "proposed", initial_configuration(scenario), log=lambda _: None)
    assert isinstance(timers["fused"], FusedUpdateTimer) and isinstance(timers["modular"], UpdateTimer)
    reference = simulate_closed_loop(
        MakeClosedLoop(scenario, "proposed", timers["fused"].loop.theta0), scenario
    )
    # (The last logged row repeats the one before: the run ends on that sample, before its update.)
    T_ref = reference.signals["T"][:-1]
    np.testing.assert_array_equal(timers["modular"].replay()[:-1], T_ref)
    scale = max(1.0, float(np.abs(T_ref).max()))
    np.testing.assert_allclose(timers["fused"].replay()[:-1], T_ref, rtol=0, atol=1e-12 * scale)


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
    same = compare_runs(_fake_run(), _fake_run(), 1e-3)
    assert same["worst_rel_diff"] == 0.0 and same["agree"]
    assert "wall_time_s" not in same["rel_diff"] and "sim_time_s" not in same["rel_diff"]
    off = compare_runs(_fake_run(1.02), _fake_run(), 1e-3)
    assert not off["agree"] and off["worst_rel_diff"] == pytest.approx(0.02)
    assert off["worst_metric"] in ("max_abs_Ef_after_0.1s", "rms_Ef_after_0.1s")
    assert not compare_runs(_fake_run(terminated="stopped"), _fake_run(), 1e-3)["agree"]


def test_format_table_names_what_dominates_a_missed_target() -> None:
    result = {
        "configuration": {"fused": f"fused + {describe_settings(FAST_SIMULATOR)}", "modular": "modular"},
        "update_us": {"proposed": {"median": 80.0, "p95": 90.0}},
        "realtime_factor": {"sim1b_proposed": 5.0},
        "scaling": {"n": [4, 32], "proposed_us": [80.0, 90.0], "wp_us": [1.0, 1.0], "constrained_us": [1, 1]},
        "modular": {
            "update_us": {"proposed": {"median": 90.0, "p95": 99.0}},
            "realtime_factor": {"sim1b_proposed": 4.0},
            "scaling": {"n": [4, 32], "proposed_us": [90.0, 99.0], "wp_us": [1, 1], "constrained_us": [1, 1]},
        },
        "fused_vs_modular": None,
        "profile": {
            "stages_us": {"proposed": {"adaptive laws": 30.0, "F→T map": 10.0}},
            "cprofile_top": {
                "fused": {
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
    assert "fused proposed (16) misses its target; dominated by (cProfile, own time): fused.py" in text
    assert "fused + runge_kutta3 1e-4 max_step 1e-2" in text


def test_every_measurement_fills_its_keys_in_quick_mode(quick_bench: tuple[dict, dict, str]) -> None:
    """The registry is the benchmark: names are unique, each measurement's keys are filled (in --quick
    mode the reference runs are skipped: fused_vs_modular is null, there is no realtime_factor_reference)."""
    _, saved, _ = quick_bench
    names = [m.name for m in MEASUREMENTS]
    assert len(set(names)) == len(names)
    assert {"update_us", "realtime_factor", "realtime_factor.plant_only_sim1b", "scaling"} <= set(names)
    assert {"closed_loop_vs_plant_sim1b", "fused_vs_modular", "jit_compile_s", "profile.runs"} <= set(names)
    for m in MEASUREMENTS:
        assert any(k == m.name or k.startswith(f"{m.name}.") for k in m.keys), m.name  # named by its key
        assert all(names.index(r) < names.index(m.name) for r in m.requires), m.name
        for path in m.keys:
            if m.name in ("fused_vs_modular", "integrators"):
                continue  # below, with reference runs
            assert get(saved, path, None) is not None, f"{m.name}: {path}"
    assert saved["fused_vs_modular"] is None and saved["integrators"] is None


def test_new_keys_of_issue_10(quick_bench: tuple[dict, dict, str]) -> None:
    _, saved, text = quick_bench
    rtf = saved["realtime_factor"]
    assert list(rtf)[-1] == "plant_only_sim1b"
    assert rtf["plant_only_sim1b"] > 0 and rtf["panda_proposed"] > 0 and rtf["sim2_wp"] > 0
    assert saved["modular"]["realtime_factor"]["panda_proposed"] > 0
    # The plant alone has no control configuration: its real-time factor is the fast block's only.
    assert "plant_only_sim1b" not in saved["modular"]["realtime_factor"]
    assert saved["closed_loop_vs_plant_sim1b"] == pytest.approx(
        rtf["sim1b_proposed"] / rtf["plant_only_sim1b"]
    )
    jit = saved["profile"]["jit_compile"]
    assert saved["jit_compile_s"] == pytest.approx(jit["cold_s"] - jit["warm_s"])
    assert jit["cold_s"] > 0 and jit["warm_s"] > 0 and "NUMBA_CACHE_DIR" in jit["method"]
    # The Panda's runs are cut to the quick duration too.
    assert saved["profile"]["runs"]["fused"]["panda_proposed"]["sim_s"] == pytest.approx(QUICK.run_duration)
    assert "closed loop / plant alone" in text and "jit_compile_s" in text and "plant_only_sim1b" in text
    assert "targets (docs/performance.md; fused configuration):" in text


def test_fused_vs_modular_on_short_runs(tmp_path: Path) -> None:
    """With reference runs (runs just past the paper scenarios' 0.1 s settle time): every run compared at
    its tolerance (0.5 % proposed, 3 % WP), the diagram's real-time factors at the scenarios' own settings.
    The measurement pulls in the runs it needs (realtime_factor) and nothing else."""
    config = BenchConfig(repeats=1, run_duration=0.12, reference_runs=True)
    bench = Bench.create(tmp_path, config, log=lambda _: None)
    assert run_measurements(bench, ["fused_vs_modular"]) == ["realtime_factor", "fused_vs_modular"]
    fvr = bench.result["fused_vs_modular"]
    assert fvr["tolerance"] == FAST_TOLERANCE == {"proposed": 5e-3, "wp": 3e-2}
    assert set(fvr["runs"]) == RUN_KEYS and fvr["worst_run"] in RUN_KEYS
    assert set(bench.result["modular"]["realtime_factor_reference"]) == RUN_KEYS
    assert bench.result["update_us"] == {}  # not run
    for key in ("sim1b_proposed", "sim2_wp"):
        assert fvr["runs"][key]["worst_rel_diff"] < 1e-2, key  # the fast settings agree closely
    text = format_table(bench.result)
    assert "(tolerance 0.5 % proposed, 3 % WP)" in text and "all within 0.5 % proposed, 3 % WP:" in text
    assert "pass: " in text


def test_run_measurements_checks_declared_keys(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    from rrc_drake.bench import measurements

    calls: list[str] = []

    def first(bench: Bench) -> dict:
        calls.append("first")
        return {"a.b": 1}

    def second(bench: Bench) -> dict:
        calls.append("second")
        return {"a.c": bench.result["a"]["b"] + 1, "oops": 0}

    registry = (
        Measurement("first", first, ("a.b",)),
        Measurement("second", second, ("a.c",), requires=("first",)),
    )
    monkeypatch.setattr(measurements, "MEASUREMENTS", registry)
    bench = Bench(tmp_path, BenchConfig(), lambda _: None, {}, {})
    with pytest.raises(ValueError, match="undeclared keys: oops"):
        run_measurements(bench, ["second"])
    assert calls == ["first", "second"] and bench.result == {"a": {"b": 1}}
    with pytest.raises(KeyError, match="no measurement 'third'"):
        run_measurements(bench, ["third"])


def test_cold_compile_time_uses_a_fresh_numba_cache(monkeypatch: pytest.MonkeyPatch) -> None:
    """Both subprocesses get the same fresh NUMBA_CACHE_DIR (not the project's), deleted afterwards."""
    from rrc_drake.bench import jit

    seen: list[str] = []

    def fake_run(cmd, env, **kwargs):
        seen.append(env["NUMBA_CACHE_DIR"])
        assert Path(env["NUMBA_CACHE_DIR"]).is_dir() and cmd[1:3] == ["-c", jit.SCRIPT]
        seconds = 7.5 if len(seen) == 1 else 0.5
        return subprocess.CompletedProcess(cmd, 0, stdout=f'noise\n{{"seconds": {seconds}}}\n', stderr="")

    monkeypatch.setattr(jit.subprocess, "run", fake_run)
    assert jit.cold_compile_time() == {"cold_s": 7.5, "warm_s": 0.5, "compile_s": 7.0}
    assert len(seen) == 2 and seen[0] == seen[1] and not Path(seen[0]).exists()
    assert os.environ.get("NUMBA_CACHE_DIR") != seen[0]

    def failing_run(cmd, env, **kwargs):
        return subprocess.CompletedProcess(cmd, 1, stdout="", stderr="Traceback\nImportError: no numba\n")

    monkeypatch.setattr(jit.subprocess, "run", failing_run)
    with pytest.raises(RuntimeError, match="ImportError: no numba"):
        jit.cold_compile_time()


def test_verdicts_of_the_targets() -> None:
    assert (verdict(True), verdict(False), verdict(None)) == ("met", "NOT MET", "n/a")
    at_most, at_least = Target("update", 20.0, True), Target("rtf", 25.0, False)
    assert at_most.cell(19.9) == "≤  20  met" and at_most.cell(20.1) == "≤  20  NOT MET"
    assert at_least.cell(25.0) == "≥  25  met" and at_least.cell(3.0) == "≥  25  NOT MET"
    assert at_most.cell(None) == "≤  20  n/a" and at_most.met(float("nan")) is None
    assert Target("ratio", 0.6, False).cell(0.7) == "≥ 0.6  met"
    result = {
        "update_us": {k: {"median": m, "p95": m} for k, m in (("proposed", 15.0), ("wp", 35.0))},
        "realtime_factor": {"sim1b_proposed": 30.0, "sim1b_wp": 10.0, "plant_only_sim1b": 40.0},
        "closed_loop_vs_plant_sim1b": 0.75,
        "scaling": {"n": [4, 32], "proposed_us": [10, 30], "wp_us": [1, 1], "constrained_us": [40.0, 100.0]},
        "jit_compile_s": 4.0,
        "profile": {"jit_compile": {"cold_s": 5.0, "warm_s": 1.0}},
        "fused_vs_modular": {
            "tolerance": {"proposed": 5e-3, "wp": 3e-2},
            "agree": False,
            "runs": {
                "sim1b_proposed": {
                    "worst_rel_diff": 2e-4,
                    "worst_metric": "m",
                    "fused": 1,
                    "modular": 1,
                    "agree": True,
                },
                "panda_proposed": {
                    "worst_rel_diff": 3e-3,
                    "worst_metric": "m",
                    "fused": 1,
                    "modular": 1,
                    "agree": False,
                },
            },
        },
    }
    rows = {t.label: (t, v) for t, v in targets(result)}
    assert len(rows) == 9  # 3 updates, 3 real-time factors, closed loop vs plant, scaling, compile time
    assert rows["update proposed (16) [µs]"][1] == 15.0 and rows["update constrained (18) [µs]"][1] is None
    assert rows["constrained update, n = 32 / n = 4 [×]"][1] == pytest.approx(2.5)
    assert scaling_ratio(result["scaling"], "proposed") == 3.0 and scaling_ratio({"n": [4]}, "wp") is None
    met = {label: t.met(v) for label, (t, v) in rows.items()}
    assert met["update proposed (16) [µs]"] and not met["update WP (27) [µs]"]
    assert met["update constrained (18) [µs]"] is None and met["real-time factor sim2_proposed [×]"] is None
    assert met["real-time factor sim1b_proposed [×]"] and not met["real-time factor sim1b_wp [×]"]
    assert met["closed loop vs plant alone, sim1b"] and met["cold numba compile [s]"]
    assert not met["constrained update, n = 32 / n = 4 [×]"]
    text = format_table(result)
    assert "targets (docs/performance.md; fused configuration): 4 of 9 met" in text
    assert "≤  15  met" in text and "≤  20  NOT MET" in text and "≥  25  met" in text
    assert "closed loop / plant alone        0.75" in text and "≥ 0.7  met" in text
    assert "fused constrained n = 32 / n = 4: 2.50× (target ≤ 2×: NOT MET)" in text
    assert "fused proposed n = 32 / n = 4: 3.00×" in text  # no target for the proposed map
    assert "4.00 s (cold 5.00 s − warm 1.00 s)   ≤  10  met" in text
    assert "(tolerance 0.5 % proposed, 3 % WP)" in text
    assert "all within 0.5 % proposed, 3 % WP: NOT MET (pass: sim1b_proposed; fail: panda_proposed)" in text


def test_compare_runs_judges_the_worst_metric_by_the_tolerance() -> None:
    assert compare_runs(_fake_run(1.0005), _fake_run(), 1e-3)["agree"]
    off = compare_runs(_fake_run(1.002), _fake_run(), 1e-3)
    assert not off["agree"] and off["worst_rel_diff"] == pytest.approx(0.002)
    assert compare_runs(_fake_run(1.002), _fake_run(), tolerance=0.01)["agree"]
    assert fast_tolerance("proposed") == 5e-3 and fast_tolerance("wp") == 3e-2


def test_slice_selector_cuts_exact_slices_and_keeps_narrow_prerequisites() -> None:
    """The C++ slicing used by the sensors (instead of Drake's Demultiplexer, whose outputs depend on every
    source): empty slices are allowed, and a time change does not recompute a Python system upstream."""
    from pydrake.systems.framework import DiagramBuilder, LeafSystem

    from rrc_drake.systems.sensors import MakeSliceSelector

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
    selector = builder.AddSystem(MakeSliceSelector(4, [("a", 1), ("empty", 0), ("b", 3)]))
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
        MakeSliceSelector(4, [("a", 1), ("b", 2)])


def test_the_integrator_table_picks_the_fastest_setting_within_the_tolerances() -> None:
    def row(rtf: float, diff: float, within: bool) -> dict:
        return {"realtime_factor": rtf, "worst_rel_diff": diff, "worst_metric": "m", "within": within}

    table = {
        "tolerance": {"proposed": 5e-3, "wp": 3e-2},
        "chosen": "b",
        "settings": {
            "a": {"settings": "fused", "wall_s": 1.0, "runs": {"x_proposed": row(30.0, 2e-2, False)}},
            "b": {"settings": "slow", "wall_s": 2.0, "runs": {"x_proposed": row(15.0, 1e-4, True)}},
        },
    }
    text = "\n".join(_integrator_lines({"integrators": table}))
    assert "fastest within the tolerances: b; chosen: b" in text
    assert "15.00 / 1.00e-04*" in text and "30.00 / 2.00e-02 " in text


def test_the_integrator_choice_prefers_error_control_unless_a_fixed_step_is_much_faster() -> None:
    def setting(wall: float, fixed: bool, within: bool = True) -> dict:
        return {"wall_s": wall, "fixed_step": fixed, "runs": {"x": {"within": within}}}

    close = {
        "rk3_1ms": setting(7.5, True),
        "rk3_1e-4": setting(7.9, False),
        "rk2_1ms": setting(1.0, True, False),
    }
    assert choose_integrator(close) == ("rk3_1ms", "rk3_1e-4")  # 5 % apart: error control kept
    far = {"rk2_1ms": setting(5.0, True), "rk3_1e-4": setting(7.9, False)}
    assert choose_integrator(far) == ("rk2_1ms", "rk2_1ms")
    assert choose_integrator({"a": setting(1.0, True, False)}) == (None, None)
    assert choose_integrator({"a": setting(2.0, True)}) == ("a", "a")
