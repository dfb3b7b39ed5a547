"""The command line: outputs of ``simulate``, and clean exits on bad input."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rrc_drake.cli import main

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
SIM2 = (EXAMPLES / "sim2.yaml").read_text()


def _short(text: str, duration: float = 0.2) -> str:
    lines = [f"duration: {duration}" if ln.startswith("duration:") else ln for ln in text.splitlines()]
    return "\n".join(lines) + "\n"


def test_simulate_writes_metrics_figures_diagrams_logs(tmp_path, capsys):
    scenario = tmp_path / "short.yaml"
    scenario.write_text(_short(SIM2).replace("name: sim2", "name: short"))
    out = tmp_path / "out"
    assert main(["simulate", str(scenario), "--out", str(out)]) == 0
    progress = capsys.readouterr().out
    assert "short" in progress and "proposed" in progress and "wp" in progress and "real time" in progress
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(metrics) == {"short"} and set(metrics["short"]) == {"proposed", "wp"}
    keys = {
        "max_abs_Ep",
        "rms_Ep",
        "max_abs_Ef_after_0.1s",
        "rms_Ef_after_0.1s",
        "max_torque_norm",
        "max_torque_norm_after_0.1s",
        "min_P_after_0.1s",
        "max_abs_thetadot",
        "min_w_over_wmax",
        "theta0",
        "sim_time_s",
        "wall_time_s",
    }
    for m in metrics["short"].values():
        assert keys <= set(m)
        assert m["sim_time_s"] == pytest.approx(0.2)
        assert 0.99 < m["min_w_over_wmax"] <= 1.0 + 1e-6  # the first 0.2 s: w ≈ w_max = 2 for both
    assert "| max ‖T‖ [N·m] |" in (out / "metrics.md").read_text()
    for kind in ("configurations", "force_error", "torque_norm", "position_error", "manipulability"):
        png = out / "figures" / f"short_{kind}.png"
        assert png.stat().st_size > 10_000, png
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for controller in ("proposed", "wp"):
        dot = (out / "diagrams" / f"short_{controller}.dot").read_text()
        assert "digraph" in dot and "ftot_map" in dot
        log = np.load(out / "logs" / f"short_{controller}.npz")
        assert log["T"].shape == (201, 4) and log["theta"].shape == (201, 4)
        # The logged metrics are those of the logs: max ‖T‖ recomputed from the saved torque.
        assert metrics["short"][controller]["max_torque_norm"] == pytest.approx(
            np.linalg.norm(log["T"], axis=1).max()
        )


BAD = {
    "missing file": (None, "no such file"),
    "unknown map": (SIM2.replace("map: weighted_pseudoinverse", "map: magic"), "controllers.wp.map"),
    "unknown field": (SIM2 + "speed: 3\n", "speed"),
    "malformed yaml": (SIM2 + "controllers: [unclosed\n", "scenario"),
    "theta0 size": (SIM2.replace("theta0: optimal", "theta0: [0.1, 0.2, 0.3]"), "theta0"),
    "duration": (_short(SIM2, duration=0.0), "duration"),
    "stiffness": (SIM2 + "plant:\n  wall: {stiffness: -5.0}\n", "stiffness"),
    "adaptation rate": (
        SIM2 + "    position: {K_pp: {k1: -3.0}}\n",
        "controllers.wp.position.K_pp.k1 = -3.0 must be ≥ 0",
    ),
    "model file": (SIM2 + "plant: {model_file: /no/such/arm.urdf}\n", "model_file"),
    "empty file": ("\n", "empty"),
    "name as a path": (SIM2.replace("name: sim2", "name: ../../escape"), "name"),
    "integrator": (SIM2 + "simulator: {integrator: warp_drive}\n", "simulator.integrator"),
    "log period": (SIM2 + "simulator: {log_period: 0.002}\n", "simulator.log_period"),
    "gain size": (SIM2 + "    position: {K_pp: {initial_values: [1.0, 2.0, 3.0]}}\n", "initial_values"),
    "optimal from a singular pose": (
        SIM2.replace("theta0_start: [", "theta0_start: [0.0, 0.0, 0.0, 0.0]  # [").replace(
            '  # the "arch"', "  #"
        ),
        "theta0: 'optimal'",
    ),
    "too long": (_short(SIM2, duration=1e9), "duration"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_input_exits_2_with_one_line(tmp_path, capsys, case):
    text, field = BAD[case]
    path = tmp_path / "bad.yaml"
    if text is not None:
        path.write_text(text)
    out = tmp_path / "out"
    assert main(["simulate", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert err.startswith("rrc-drake: error:") and field in err, err
    assert "Traceback" not in err
    assert not out.exists()  # no partial outputs


def test_bad_input_from_a_real_process(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(SIM2.replace("map: constrained", "map: telepathy"))
    proc = subprocess.run(
        [sys.executable, "-m", "rrc_drake.cli", "simulate", str(path), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert (
        proc.stderr.strip().splitlines() == [proc.stderr.strip()]
        and "controllers.proposed.map: unknown map 'telepathy'" in proc.stderr
    )
    assert not (tmp_path / "o").exists()


def test_animate_writes_a_self_contained_html_per_run(tmp_path):
    """--animate: a Meshcat recording per run (Meshcat serves on localhost only), saved with StaticHtml."""
    scenario = tmp_path / "anim.yaml"
    text = _short((EXAMPLES / "sim1b.yaml").read_text(), duration=0.05).replace("name: sim1b", "name: anim")
    scenario.write_text(text)
    out = tmp_path / "out"
    assert main(["simulate", str(scenario), "--out", str(out), "--animate"]) == 0
    for controller in ("proposed", "wp"):
        html = (out / "animations" / f"anim_{controller}.html").read_text()
        assert html.lstrip().lower().startswith("<!doctype html") or "<html" in html[:500].lower()
        assert "animation" in html and len(html) > 100_000  # the recorded frames are embedded
        assert 'src="http' not in html  # self-contained: nothing fetched from the network
    # A run shorter than 0.1 s has no "after 0.1 s" metrics: null in JSON, "n/a" in the table.
    metrics = json.loads((out / "metrics.json").read_text())["anim"]["proposed"]
    assert metrics["max_abs_Ef_after_0.1s"] is None and metrics["max_abs_Ep"] > 0
    assert "n/a" in (out / "metrics.md").read_text()


@pytest.mark.parametrize("command", [["reproduce"], ["simulate", "examples/sim1a.yaml"]])
def test_modular_flag_and_its_former_name(command):
    """``--modular`` selects the modular configuration; ``--reference-accuracy`` (its former name) too."""
    from rrc_drake.cli.main import _parser

    parser = _parser()
    assert parser.parse_args([*command, "--modular"]).modular
    assert parser.parse_args([*command, "--reference-accuracy"]).modular
    assert not parser.parse_args(command).modular
    assert "modular configuration" in parser._subparsers._group_actions[0].choices[command[0]].format_help()
