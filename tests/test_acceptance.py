"""A verdict for every scenario: the ``acceptance`` bounds (scenario-wide and per controller), checked in
metrics.json and metrics.md, and exit 4 from ``rrc-drake simulate`` when one fails."""

import dataclasses
import json
import math

import pytest

from rrc_drake import EXAMPLES_DIR
from rrc_drake.cli import main
from rrc_drake.diagrams.closed_loop import MakeClosedLoop
from rrc_drake.metrics import acceptance_verdict, compute_metrics, metric_keys
from rrc_drake.plant.arm_and_wall import MakeControllerPlant
from rrc_drake.plant.arm_model import plant_effort_limits
from rrc_drake.scenario.errors import ScenarioError
from rrc_drake.scenario.loading import LoadScenario
from rrc_drake.scenario.schema import FAST_SIMULATOR, controller_acceptance
from rrc_drake.simulation.simulate import simulate_closed_loop

SIM1B = (EXAMPLES_DIR / "sim1b.yaml").read_text()


@pytest.fixture
def no_figures(monkeypatch):
    """simulate without its figures (most of a short run's time; the verdicts do not depend on them)."""
    monkeypatch.setattr("rrc_drake.figures.writers.write_scenario_figures", lambda *args: None)


def _short(extra: str = "", duration: float = 0.2) -> str:
    """sim1b renamed (a user's scenario: no paper claims) and cut to ``duration``, plus ``extra`` YAML."""
    lines = [f"duration: {duration}" if ln.startswith("duration:") else ln for ln in SIM1B.splitlines()]
    return "\n".join(lines).replace("name: sim1b", "name: mine") + "\n" + extra


# ----------------------------------------------------------------------------------------------------------
# The verdict of one run
# ----------------------------------------------------------------------------------------------------------


def test_verdict_of_upper_and_lower_bounds():
    """value ≤ max and value ≥ min (both inclusive); not measured (None) or NaN fails."""
    metrics = {"a": 1.0, "b": 0.0, "c": None, "d": math.nan, "e": 9.6}
    passed = acceptance_verdict(metrics, {"a": 1.0, "b": 0.0}, {"e": 9.6})
    assert passed["verdict"] == "pass" and [b["pass"] for b in passed["bounds"]] == [True] * 3
    failed = acceptance_verdict(metrics, {"a": 0.999, "c": 1.0, "d": 1.0}, {"e": 9.7})
    assert failed["verdict"] == "fail" and [b["pass"] for b in failed["bounds"]] == [False] * 4
    assert failed["bounds"][0] == {"metric": "a", "kind": "max", "bound": 0.999, "value": 1.0, "pass": False}
    assert acceptance_verdict(metrics, {}, {}) == {"verdict": "no bounds", "bounds": []}


def test_controller_bounds_add_to_and_override_the_scenarios():
    scenario = LoadScenario(
        data=_short(
            "acceptance: {max: {max_abs_Ep: 1.0e-3, saturated_fraction: 0.0}, min: {min_P_after_0.1s: 5.0}}\n"
        ).replace(
            "map: weighted_pseudoinverse",
            "map: weighted_pseudoinverse\n    acceptance: {max: {max_abs_Ep: 0.02, max_torque_norm: 2000.0}}",
        )
    )
    upper, lower, note = controller_acceptance(scenario, "proposed")
    assert upper == {"max_abs_Ep": 1e-3, "saturated_fraction": 0.0} and lower == {"min_P_after_0.1s": 5.0}
    upper, lower, note = controller_acceptance(scenario, "wp")
    assert upper == {"max_abs_Ep": 0.02, "saturated_fraction": 0.0, "max_torque_norm": 2000.0}
    assert lower == {"min_P_after_0.1s": 5.0} and note == ""
    scenario.controllers["wp"].expected_status = "diverged"  # judged by its own bounds only
    upper, lower, note = controller_acceptance(scenario, "wp")
    assert upper == {"max_abs_Ep": 0.02, "max_torque_norm": 2000.0} and lower == {}
    assert "expected_status: diverged" in note


def test_the_panda_bounds_are_in_its_scenario():
    """The Panda's bounds (formerly report.py's) judge proposed and wp, not jt (expected to diverge)."""
    scenario = LoadScenario(filename=EXAMPLES_DIR / "panda_table.yaml")
    upper, lower, _ = controller_acceptance(scenario, "proposed")
    assert upper == {
        "max_abs_Ep_after_0.5s": 1e-3,
        "max_abs_Eo_after_0.5s": 0.01,
        "max_abs_Ef_after_0.5s": 1.0,
        "max_joint_excursion_rad": 0.5,
        "saturated_fraction": 0.0,
        "contact_lost_s_after_0.5s": 0.0,
    }
    assert lower == {"min_P_after_0.5s": 5.0}
    assert controller_acceptance(scenario, "wp")[:2] == (upper, lower)
    assert controller_acceptance(scenario, "jt")[:2] == ({}, {})


def test_a_short_panda_run_passes_its_bounds():
    """0.7 s of the Panda task (fused, fast simulator): proposed meets every bound of its scenario (measured
    on this run: max|E_p| after 0.5 s 0.21 mm, |E_o| 1.6 mrad, |E_f| 0.39 N, min P 9.6 N)."""
    scenario = LoadScenario(filename=EXAMPLES_DIR / "panda_table.yaml")
    simulator = dataclasses.replace(FAST_SIMULATOR, log_period=scenario.simulator.log_period)
    scenario = dataclasses.replace(scenario, duration=0.7, simulator=simulator)
    run = simulate_closed_loop(MakeClosedLoop(scenario, "proposed", fused=True), scenario)
    limits = plant_effort_limits(MakeControllerPlant(scenario.plant))
    metrics = compute_metrics(run, settle_time=scenario.settle_time, effort_limits=limits)
    verdict = acceptance_verdict(metrics, *controller_acceptance(scenario, "proposed"))
    assert verdict["verdict"] == "pass", verdict
    assert len(verdict["bounds"]) == 7 and all(b["value"] is not None for b in verdict["bounds"])


# ----------------------------------------------------------------------------------------------------------
# Bad bounds: refused before anything runs, naming the field
# ----------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "extra, match",
    [
        # The settle time is 0.1 s: an "after" key of another settle time is unknown; the keys are listed.
        (
            "acceptance: {max: {max_abs_Ep_after_0.5s: 1.0e-3}}",
            r"acceptance\.max: unknown metric 'max_abs_Ep_after_0\.5s'; .* are max_abs_Ep, rms_Ep, .*"
            r"max_abs_Ep_after_0\.1s, .*saturated_fraction, min_w_over_wmax",
        ),
        ("acceptance: {min: {max_abs_Eo: 1.0}}", r"acceptance\.min\.max_abs_Eo: the task has no orientation"),
        ("acceptance: {max: {min_w_over_wmax: 1.0}}", r"acceptance\.max\.min_w_over_wmax: measured only"),
        (
            "acceptance: {max: {max_abs_Ep: 1.0e-3}, min: {max_abs_Ep: 2.0e-3}}",
            r"controllers\.proposed: the acceptance bounds of max_abs_Ep cannot both hold: min 0\.002 > max",
        ),
        ('acceptance: {max: {max_abs_Ep: "0.001"}}', r"acceptance\.max\.max_abs_Ep must be a number"),
        ("acceptance: {upper: {max_abs_Ep: 1.0}}", r"acceptance.*upper"),
    ],
)
def test_bad_bounds_name_the_field(extra, match):
    with pytest.raises(ScenarioError, match=match):
        LoadScenario(data=_short(extra + "\n"))


def test_a_controllers_unknown_metric_names_its_block():
    text = _short().replace(
        "map: weighted_pseudoinverse", "map: weighted_pseudoinverse\n    acceptance: {max: {max_Ep: 1.0}}"
    )
    with pytest.raises(ScenarioError, match=r"controllers\.wp\.acceptance\.max: unknown metric 'max_Ep'"):
        LoadScenario(data=text)
    assert "max_Ep" not in metric_keys(0.1)


# ----------------------------------------------------------------------------------------------------------
# The command line: metrics.md, metrics.json, exit 4 (and 3 before 4)
# ----------------------------------------------------------------------------------------------------------


def test_simulate_exits_4_when_a_bound_fails(tmp_path, capsys, no_figures):
    """sim1b for 0.2 s. Scenario-wide max|E_p| ≤ 1 mm (both track within 0.5 mm: measured 0.13 and 0.29 mm)
    and max ‖T‖ after 0.1 s ≤ 100 N·m, which WP's own bound overrides to 10 N·m, which it misses. Exit 4,
    one line naming the run, the metric, the value and the bound; the outputs are written, metrics.json
    and metrics.md give every bound's value and verdict."""
    text = _short("acceptance: {max: {max_abs_Ep: 1.0e-3, max_torque_norm_after_0.1s: 100.0}}\n").replace(
        "map: weighted_pseudoinverse",
        "map: weighted_pseudoinverse\n    acceptance: {max: {max_torque_norm_after_0.1s: 10.0}}",
    )
    path = tmp_path / "mine.yaml"
    path.write_text(text)
    out = tmp_path / "out"
    assert main(["simulate", str(path), "--out", str(out)]) == 4
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert err.startswith("rrc-drake: bounds failed: mine/wp: max_torque_norm_after_0.1s = "), err
    assert err.endswith(f"> acceptance.max 10; outputs in {out}"), err
    results = json.loads((out / "metrics.json").read_text())["mine"]
    proposed, wp = results["proposed"]["acceptance"], results["wp"]["acceptance"]
    assert proposed["verdict"] == "pass" and wp["verdict"] == "fail"
    by_metric = {b["metric"]: b for b in wp["bounds"]}
    assert by_metric["max_abs_Ep"]["pass"] and by_metric["max_abs_Ep"]["value"] < 1e-3
    torque = by_metric["max_torque_norm_after_0.1s"]
    assert torque["bound"] == 10.0 and torque["value"] == results["wp"]["max_torque_norm_after_0.1s"] > 10.0
    md = (out / "metrics.md").read_text()
    assert "### mine" in md and "| verdict | **pass** | **FAIL** |" in md
    assert f"{torque['value']:.4g} (≤ 10): **FAIL**" in md


def test_a_diverged_run_exits_3_and_a_documented_one_is_not_judged(tmp_path, capsys, no_figures):
    """limits.max_torque_norm = 100 stops both runs at their first sample (‖T₀‖ ≈ 115 N·m). Undocumented:
    exit 3 (the divergence is named, not the bounds it then fails). With both runs documented as diverged
    (``expected_status``), the scenario's bounds do not judge them: exit 0, "not judged" in metrics.md."""
    bounds = "acceptance: {max: {max_abs_Ep_after_0.1s: 1.0e-3}}\nlimits: {max_torque_norm: 100.0}\n"
    path = tmp_path / "mine.yaml"
    path.write_text(_short(bounds, duration=0.05))
    assert main(["simulate", str(path), "--out", str(tmp_path / "a")]) == 3
    err = capsys.readouterr().err.strip()
    assert err.startswith("rrc-drake: diverged: mine/proposed stopped at t = 0 s: torque norm"), err
    results = json.loads((tmp_path / "a" / "metrics.json").read_text())["mine"]
    assert results["proposed"]["acceptance"]["verdict"] == "fail"  # not measured after 0.1 s
    documented = _short(bounds, duration=0.05).replace("    map:", "    expected_status: diverged\n    map:")
    path.write_text(documented)
    assert main(["simulate", str(path), "--out", str(tmp_path / "b")]) == 0
    results = json.loads((tmp_path / "b" / "metrics.json").read_text())["mine"]
    assert {r["acceptance"]["verdict"] for r in results.values()} == {"no bounds"}
    md = (tmp_path / "b" / "metrics.md").read_text()
    assert (
        "- mine: not judged: proposed (expected_status: diverged, so the scenario's bounds do not apply" in md
    )
