"""Bad inputs a new user met, each refused before the run with exit 2 and one line naming the field; and
the Python and CLI entries a user reaches for (``run_metrics``, ``simulate --controller``)."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from rrc_drake import EXAMPLES_DIR
from rrc_drake.cli import main

SIM1A = (EXAMPLES_DIR / "sim1a.yaml").read_text()
SHORT = SIM1A.replace("duration: 12.566370614359172", "duration: 0.05")
assert "\nplant:" not in SIM1A and "duration: 0.05" in SHORT


def _refused(tmp_path, capsys, text: str) -> list[str]:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    assert main(["simulate", str(path), "--out", str(tmp_path / "out")]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert lines and all(line.startswith("rrc-drake: error:") for line in lines), lines
    assert not (tmp_path / "out").exists()
    return lines


OSC = "  osc:\n    kind: osc\n"
SEEDED = "theta0: {tool_position: [2.0, 0.0, 0.0], seed: [1.0e300, 0.0, 0.0, 0.0]}"

BAD = {
    # The wall 5 cm above the tip: θ(0) puts the tip 5 cm inside it (its contact sphere: 1 cm).
    "tip inside the wall": (
        SHORT + "plant:\n  wall: {point: [0.0, 0.0, 0.05]}\n",
        "theta0: the tip at θ(0) is 0.05 m inside the wall, deeper than its contact sphere's radius",
    ),
    "seed beyond 100 rad": (
        re.sub(r"^theta0: .*$", SEEDED, SHORT, count=1, flags=re.M),
        "theta0.seed[0] = 1e+300 rad: every |θᵢ(0)| must be at most 100 rad",
    ),
    "reflected inertia": (
        SHORT + "plant:\n  reflected_inertia: [1.0e30]\n",
        "plant.reflected_inertia = [1e+30]",
    ),
    "baseline gain": (
        SHORT + OSC + "    osc: {stiffness_position: [1.0e300]}\n",
        "controllers.osc.osc.stiffness_position = 1e+300 is beyond ±1e+12",
    ),
    "baseline rate": (
        SHORT + OSC + "    osc: {nullspace_stiffness: 1.0e13}\n",
        "controllers.osc.osc.nullspace_stiffness = 1e+13 is beyond ±1e+12",
    ),
    "osc on the planar arm": (
        SHORT + OSC,
        "controllers.osc.kind: 'osc' inverts the task-space inertia of the tip's 6-D motion, but this arm "
        "moves its tip in 3 of the 6 directions",
    ),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_inputs_are_refused_naming_the_field(tmp_path, capsys, case):
    text, expected = BAD[case]
    lines = _refused(tmp_path, capsys, text)
    assert any(expected in line for line in lines), lines


def test_simulate_runs_the_named_controllers_only(tmp_path, capsys):
    path = tmp_path / "short.yaml"
    path.write_text(SHORT)
    assert main(["simulate", str(path), "--out", str(tmp_path / "one"), "--controller", "wp"]) == 0
    assert list(json.loads((tmp_path / "one" / "metrics.json").read_text())["sim1a"]) == ["wp"]
    argv = ["simulate", str(path), "--out", str(tmp_path / "two"), "--controller", "wp", "--controller", "x"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "--controller: no controller 'x'; the scenario has proposed, wp" in err
    assert not (tmp_path / "two").exists()


def test_run_metrics_from_python_equal_simulates(tmp_path):
    """The README's Python path: LoadChecked → loop → simulate_closed_loop → run_metrics gives the record
    ``simulate`` writes for the same run (same settings: the fused loop, FAST_SIMULATOR)."""
    import dataclasses

    from rrc_drake.checks import LoadChecked
    from rrc_drake.scenario.schema import FAST_SIMULATOR
    from rrc_drake.simulation import simulate_closed_loop
    from rrc_drake.simulation.results import run_metrics

    path = tmp_path / "short.yaml"
    path.write_text(SHORT)
    assert main(["simulate", str(path), "--out", str(tmp_path / "out"), "--controller", "proposed"]) == 0
    written = json.loads((tmp_path / "out" / "metrics.json").read_text())["sim1a"]["proposed"]
    checked = LoadChecked(path)
    fast = dataclasses.replace(FAST_SIMULATOR, log_period=checked.scenario.simulator.log_period)
    scenario = dataclasses.replace(checked.scenario, simulator=fast)
    metrics = run_metrics(simulate_closed_loop(checked.loop("proposed"), scenario), scenario)
    assert metrics["acceptance"] == written["acceptance"]
    for key, value in metrics.items():
        if isinstance(value, float) and "wall_time" not in key:
            np.testing.assert_allclose(value, written[key], rtol=1e-12, err_msg=key)
