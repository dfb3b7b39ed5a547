"""The robot path's commands refuse bad input before any connection, exit 2, one line per problem naming
the option or the field (docs/hardware.md); ``simulate`` refuses the scenario's part alike."""

from __future__ import annotations

import pytest

from rrc_drake import EXAMPLES_DIR
from rrc_drake.cli import main

PANDA = (EXAMPLES_DIR / "panda_table.yaml").read_text()


def _refused(capsys, argv: list[str]) -> list[str]:
    assert main(argv) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert lines and all(line.startswith("rrc-drake: error:") for line in lines), lines
    return lines


@pytest.fixture
def panda(tmp_path):
    path = tmp_path / "panda.yaml"
    path.write_text(PANDA)
    return str(path)


OPTIONS = {
    "lcm not multicast": (["control", "--lcm", "udpm://10.1.2.3:7667"], "--lcm: memq:// or udpm://"),
    "lcm empty": (["sim-robot", "--lcm", ""], "--lcm: memq:// or udpm://"),
    "lcm port": (["control", "--lcm", "udpm://239.255.76.67:70000?ttl=0"], "port 70000 is not in 1–65535"),
    "duration too long": (["hil", "--duration", "1e9"], "--duration: a number of seconds in (0, 3600]"),
    "duration negative": (["control", "--duration", "-1"], "--duration: a number of seconds in (0, 3600]"),
    "unknown controller": (["hil", "--controller", "nope"], "--controller: no controller 'nope'"),
    "osc on the robot path": (["hil", "--controller", "osc"], "controllers.osc.kind: the robot path runs"),
    "impedance": (["control", "--controller", "impedance"], "controllers.impedance.kind: the robot path"),
    "out not npz": (["sim-robot", "--out", "logs.txt"], "--out: a .npz file path"),
}


@pytest.mark.parametrize("case", list(OPTIONS))
def test_bad_options_are_refused_before_any_connection(panda, capsys, case):
    argv, expected = OPTIONS[case]
    lines = _refused(capsys, [argv[0], panda, *argv[1:]])
    assert any(expected in line for line in lines), lines


def test_the_status_period_must_be_the_controllers(tmp_path, capsys):
    path = tmp_path / "slow.yaml"
    path.write_text(
        PANDA.replace("hardware:\n", "hardware:\n  status_period: 0.002\n  status_timeout: 0.005\n", 1)
    )
    lines = _refused(capsys, ["hil", str(path)])
    assert any("hardware.status_period = 0.002 s must equal controllers.proposed.period" in x for x in lines)


def test_out_in_a_missing_folder(panda, capsys, tmp_path):
    lines = _refused(capsys, ["sim-robot", panda, "--out", str(tmp_path / "no" / "such" / "logs.npz")])
    assert any("does not exist or is not writable" in line for line in lines), lines


SECTION = {
    "same channels": (
        PANDA.replace("hardware:\n", "hardware:\n  command_channel: PANDA_STATUS\n", 1),
        "hardware: status_channel, command_channel and ft_channel must be distinct",
    ),
    "ft frame": (
        PANDA.replace("hardware:\n", "hardware:\n  ft_sensor_frame: panda_link99\n", 1),
        "hardware.ft_sensor_frame: 'panda_link99' is not a frame of the model",
    ),
    "lcm url": (
        PANDA.replace("hardware:\n", "hardware:\n  lcm_url: udpm://192.168.0.1:7667\n", 1),
        "hardware.lcm_url: memq:// or udpm://",
    ),
}


@pytest.mark.parametrize("case", list(SECTION))
@pytest.mark.parametrize("command", ["simulate", "control"])
def test_the_hardware_section_is_checked_by_every_command(tmp_path, capsys, case, command):
    text, expected = SECTION[case]
    assert "hardware:\n" in PANDA and text != PANDA
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    argv = [command, str(path)] + (["--out", str(tmp_path / "out")] if command == "simulate" else [])
    lines = _refused(capsys, argv)
    assert any(expected in line for line in lines), lines
