"""How the controller side stops: the zero-torque command (repeated, stamped with the driver's clock) and
SIGTERM, which stops the loop as Ctrl-C does (zero torque, then exit 130)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from drake import lcmt_panda_command
from pydrake.lcm import DrakeLcm
from pydrake.systems.framework import EventStatus

import rrc_drake.hardware.controller_side as controller_side
from rrc_drake import EXAMPLES_DIR
from rrc_drake.console import Terminated, sigterm_as_interrupt
from rrc_drake.diagrams.initial_pose import initial_configuration
from rrc_drake.hardware.hil import run_hil
from rrc_drake.scenario.loading import LoadScenario

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def panda():
    return LoadScenario(filename=EXAMPLES_DIR / "panda_table.yaml")


def test_zero_torque_is_sent_ten_times_stamped_with_the_wall_clock(panda):
    lcm = DrakeLcm("memq://")
    theta0 = initial_configuration(panda)
    side = controller_side.MakeControllerSide(panda, "proposed_hw", theta0, lcm)
    assert side.clock == "wall_clock"
    got = []
    lcm.Subscribe(panda.hardware.command_channel, lambda data: got.append(lcmt_panda_command.decode(data)))
    before = time.time_ns() // 1000
    controller_side.command_zero_torque(side)
    after = time.time_ns() // 1000
    lcm.HandleSubscriptions(0)
    assert len(got) == controller_side.ZERO_TORQUE_REPEATS == 10
    assert all(list(m.joint_torque) == [0.0] * 7 for m in got)
    assert all(before <= m.utime <= after for m in got)
    assert after - before >= 9 * controller_side.ZERO_TORQUE_SPACING * 1e6 * 0.9  # spread over ~10 ms


def test_sigterm_stops_the_loop_with_zero_torque(panda, monkeypatch):
    """SIGTERM in the middle of a run (sent by the process to itself from the Simulator's monitor) raises
    Terminated out of the loop, after the zero-torque command."""
    sent = []
    real = controller_side.command_zero_torque
    monkeypatch.setattr(controller_side, "command_zero_torque", lambda *a: (sent.append(a), real(*a)))
    theta0 = initial_configuration(panda)

    def monitor(context):
        if context.get_time() >= 0.02 and not sent:
            os.kill(os.getpid(), signal.SIGTERM)
        return EventStatus.Succeeded()

    with pytest.raises(Terminated), sigterm_as_interrupt():
        run_hil(panda, "proposed_hw", theta0, duration=0.5, monitor=monitor)
    assert len(sent) == 1


def test_sigterm_exits_130_from_a_real_process(tmp_path):
    """``rrc-drake hil --realtime`` in its own process, SIGTERM once it runs: one line, exit 130."""
    cmd = [sys.executable, "-m", "rrc_drake.cli", "hil", str(EXAMPLES_DIR / "panda_table.yaml")]
    cmd += ["--controller", "proposed_hw", "--realtime", "--duration", "60"]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(15)  # imports, the checks, the build: then the paced loop runs for up to 60 s
    assert proc.poll() is None, proc.communicate()
    proc.send_signal(signal.SIGTERM)
    _out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, (proc.returncode, err[-2000:])
    assert err.strip().splitlines()[-1] == "rrc-drake: interrupted", err


def test_control_is_ready_before_it_listens_and_no_robot_is_one_line(tmp_path, capsys):
    """``control`` warms its update up on a resting status first (its "ready" line), then waits for the
    robot; with none on the bus it commands zero torque and exits 3 with one line, not a traceback."""
    from rrc_drake.cli import main

    path = tmp_path / "panda.yaml"
    text = (EXAMPLES_DIR / "panda_table.yaml").read_text()
    path.write_text(text.replace("hardware:\n", "hardware:\n  wait_for_status: 0.3\n", 1))
    assert main(["control", str(path), "--controller", "proposed_hw", "--lcm", "memq://"]) == 3
    out, err = capsys.readouterr()
    assert "rrc-drake control: ready in" in out and "waiting up to 0.3 s for PANDA_STATUS" in out
    assert err.strip().splitlines()[-1] == (
        "rrc-drake: stopped at t = 0.000 s: no status on PANDA_STATUS within 0.3 s; zero torque commanded"
    )
