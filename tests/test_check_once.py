"""Check once, build once (docs/architecture.md): every command refuses a bad scenario with the lines
``simulate`` prints, and a run reuses what the checks built (the model is parsed a bounded number of
times)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from rrc_drake import EXAMPLES_DIR
from rrc_drake.cli import main
from rrc_drake.plant import arm_and_wall, model_geometry

#: The Panda task with three independent mistakes (a locked joint, the tip frame, the wall's stiffness). The
#: misspelt one is the leading finger: a free mimic finger (panda_finger_joint2) would be refused first, alone
#: (checks.input.check_couplers).
BAD_PANDA = (
    (EXAMPLES_DIR / "panda_table.yaml")
    .read_text()
    .replace("[panda_finger_joint1,", "[panda_finger_jointX,")
    .replace("frame: panda_hand_tcp", "frame: panda_hand_tpc")
    .replace("stiffness: 1.0e4 ", "stiffness: -1.0e4 ")
)


def _error_lines(capsys, argv: list[str]) -> list[str]:
    assert main(argv) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert lines and all(line.startswith("rrc-drake: error:") for line in lines), lines
    return lines


def test_every_command_refuses_a_bad_scenario_with_the_same_lines(tmp_path, capsys):
    assert BAD_PANDA.count("jointX") == BAD_PANDA.count("tpc") == BAD_PANDA.count("-1.0e4") == 1
    path = tmp_path / "bad.yaml"
    path.write_text(BAD_PANDA)
    expected = _error_lines(capsys, ["simulate", str(path), "--out", str(tmp_path / "out")])
    assert len(expected) == 3
    assert any("plant.locked_joints[0]: 'panda_finger_jointX'" in line for line in expected)
    for argv in (
        ["pose", str(path), "--tool-position", "0.4", "0", "0.3"],
        ["control", str(path), "--lcm", "memq://"],
        ["sim-robot", str(path), "--lcm", "memq://"],
        ["hil", str(path)],
    ):
        assert _error_lines(capsys, argv) == expected, argv
    assert not (tmp_path / "out").exists()


def test_the_python_entry_refuses_it_with_the_same_messages(tmp_path, capsys):
    from rrc_drake.checks import LoadChecked
    from rrc_drake.scenario import ScenarioError

    path = tmp_path / "bad.yaml"
    path.write_text(BAD_PANDA)
    expected = _error_lines(capsys, ["simulate", str(path), "--out", str(tmp_path / "out")])
    with pytest.raises(ScenarioError) as e:
        LoadChecked(path)
    assert [f"rrc-drake: error: {m}" for m in e.value.messages] == expected


def test_simulate_of_sim1b_parses_the_model_at_most_8_times(tmp_path, monkeypatch, capsys):
    """Two controllers, both configurations' diagrams written: 8 parses (it was 50 before the checks kept
    what they built), counted from empty caches."""
    arm_and_wall._VALIDATED.clear()
    arm_and_wall._CONTROLLER_PLANTS.clear()
    parses = []
    real = model_geometry.parse_model

    def counted(*args, **kwargs):
        parses.append(args[1])
        return real(*args, **kwargs)

    import rrc_drake.checks.input
    import rrc_drake.plant.arm_model

    monkeypatch.setattr(model_geometry, "parse_model", counted)
    monkeypatch.setattr(rrc_drake.plant.arm_model, "parse_model", counted)
    monkeypatch.setattr(rrc_drake.checks.input, "parse_model", counted)
    text = re.sub(r"^duration: .*$", "duration: 0.05", (EXAMPLES_DIR / "sim1b.yaml").read_text(), flags=re.M)
    path = tmp_path / "sim1b_short.yaml"
    path.write_text(text)
    assert main(["simulate", str(path), "--out", str(tmp_path / "out")]) == 0
    assert 1 <= len(parses) <= 8, len(parses)
    assert {Path(p).name for p in parses} == {"four_link.urdf"}
    assert len(list((tmp_path / "out" / "diagrams").glob("*.dot"))) == 4  # modular + fused, per controller
