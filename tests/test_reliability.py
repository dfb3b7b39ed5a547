"""Reliability of the command line: every kind of bad input, bad --out, impossible set-up and
interruption found by the issue's hostile-but-fair user, as regression tests, and a property-based test that
feeds ``simulate`` scenario documents with random bad values (each either runs or exits 2, never a
traceback)."""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import typing
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import rrc_drake.reproduce
from rrc_drake.checks import plausibility
from rrc_drake.cli import main
from rrc_drake.scenario.errors import ScenarioError
from rrc_drake.scenario.loading import LoadScenario
from rrc_drake.scenario.schema import Scenario

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
SIM1B = (EXAMPLES / "sim1b.yaml").read_text()
THETA0 = "theta0: [1.0471975511965976, -2.0943951023931953, 2.0943951023931953, -2.0943951023931953]"


def _short(text: str, duration: float = 0.05) -> str:
    """sim1b renamed (its paper name would add the paper's claims table) and cut to ``duration``."""
    lines = [f"duration: {duration}" if ln.startswith("duration:") else ln for ln in text.splitlines()]
    return "\n".join(lines).replace("name: sim1b", "name: fuzz") + "\n"


SHORT = _short(SIM1B)


def _bad_exit(capsys, argv: list[str], field: str, lines: int = 1) -> str:
    """Runs ``argv``; asserts exit 2 with ``lines`` stderr lines (one per mistake), one of them naming
    ``field``; returns stderr."""
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == lines, err
    assert all(line.startswith("rrc-drake: error:") for line in err.splitlines()), err
    assert field in err, err
    return err


def _simulate_bad(tmp_path: Path, capsys, text: str, field: str, lines: int = 1) -> str:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    out = tmp_path / "out"
    err = _bad_exit(capsys, ["simulate", str(path), "--out", str(out)], field, lines)
    assert not out.exists() and not list(tmp_path.glob(".out.*"))  # nothing written, not even staged
    return err


# ----------------------------------------------------------------------------------------------------------
# Files
# ----------------------------------------------------------------------------------------------------------

FILES = {
    "binary": (b"\x00\x01\x02\xff binary", "not UTF-8 text"),
    "UTF-16": (SHORT.encode("utf-16"), "not UTF-8 text"),
    "Latin-1": ("name: caf\xe9\n".encode("latin-1"), "not UTF-8 text"),
}


@pytest.mark.parametrize("case", list(FILES))
def test_a_scenario_file_that_is_not_utf8_text(tmp_path, capsys, case):
    data, field = FILES[case]
    path = tmp_path / "bad.yaml"
    path.write_bytes(data)
    _bad_exit(capsys, ["simulate", str(path), "--out", str(tmp_path / "out")], field)
    assert not (tmp_path / "out").exists()


def test_a_folder_as_the_scenario_is_named_a_folder(tmp_path, capsys):
    err = _bad_exit(capsys, ["simulate", str(tmp_path), "--out", str(tmp_path / "out")], "is a folder")
    assert "no such file" not in err


@pytest.mark.parametrize("device", ["/dev/zero", "/dev/null"])
def test_a_device_is_not_read_forever(tmp_path, capsys, device):
    _bad_exit(capsys, ["simulate", device, "--out", str(tmp_path / "out")], "not a regular file")


def test_a_huge_file_is_not_a_scenario(tmp_path, capsys):
    path = tmp_path / "huge.yaml"
    path.write_text(SHORT + "#" * 11_000_000 + "\n")
    _bad_exit(capsys, ["simulate", str(path), "--out", str(tmp_path / "out")], "has 11 MB")


def test_a_utf8_file_with_a_byte_order_mark_is_read(tmp_path):
    path = tmp_path / "bom.yaml"
    path.write_bytes(b"\xef\xbb\xbf" + SHORT.encode())
    assert LoadScenario(filename=path).name == "fuzz"


# ----------------------------------------------------------------------------------------------------------
# --out
# ----------------------------------------------------------------------------------------------------------


def _scenario_file(tmp_path: Path) -> str:
    path = tmp_path / "ok.yaml"
    path.write_text(SHORT)
    return str(path)


def test_out_problems_exit_2_before_anything_runs(tmp_path, capsys, monkeypatch):
    scenario = _scenario_file(tmp_path)
    (tmp_path / "afile").write_text("x")
    (tmp_path / "earlier").mkdir()
    (tmp_path / "earlier" / "metrics.json").write_text("{}")
    (tmp_path / "thesis").mkdir()
    (tmp_path / "thesis" / "thesis.tex").write_text("x")
    ran = []
    monkeypatch.setattr(rrc_drake.reproduce, "run_scenario", lambda *a, **k: ran.append(a))
    cases = [
        ([""], "empty"),
        ([str(tmp_path / "afile")], "is a file"),
        ([str(tmp_path / "afile" / "below")], "which is a file"),
        (["/proc/no/such/place"], "cannot create"),
        ([str(tmp_path / "earlier")], "holds earlier results; give --force"),
        ([str(tmp_path / "thesis"), "--force"], "does not write ('thesis.tex')"),
        (["."], "current folder"),
    ]
    for out, field in cases:
        _bad_exit(capsys, ["simulate", scenario, "--out", *out], field)
        _bad_exit(capsys, ["reproduce", "--out", *out], field)
    assert not ran
    assert (tmp_path / "earlier" / "metrics.json").read_text() == "{}"  # untouched
    assert (tmp_path / "thesis" / "thesis.tex").exists()


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write anywhere")
def test_an_unwritable_parent(tmp_path, capsys):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        _bad_exit(capsys, ["simulate", _scenario_file(tmp_path), "--out", str(locked / "out")], "permission")
    finally:
        locked.chmod(0o700)


def test_option_errors_are_one_line(capsys):
    _bad_exit(capsys, ["simulate"], "required: scenario")
    _bad_exit(capsys, ["reproduce", "--bogus"], "unrecognized arguments: --bogus")
    _bad_exit(capsys, ["bench", "--repeats", "0"], "--repeats")
    _bad_exit(capsys, ["bench", "--repeats", "many"], "--repeats")
    _bad_exit(capsys, ["bench", "--out", ""], "empty")


def test_force_replaces_earlier_results_whole(tmp_path, capsys):
    scenario = _scenario_file(tmp_path)
    out = tmp_path / "out"
    assert main(["simulate", scenario, "--out", str(out)]) == 0
    stale = out / "logs" / "stale_run.npz"
    stale.write_bytes(b"old")
    _bad_exit(capsys, ["simulate", scenario, "--out", str(out)], "holds earlier results")
    assert stale.exists()
    assert main(["simulate", scenario, "--out", str(out), "--force"]) == 0
    assert not stale.exists()  # replaced whole: no stale file mixed with the new ones
    assert set(json.loads((out / "metrics.json").read_text())) == {"fuzz"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ok.yaml", "out"]  # no staging or old folder
    assert (out.stat().st_mode & 0o777) == 0o777 & ~_umask()  # a normal folder, not mkdtemp's 0700


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def test_an_empty_existing_folder_is_used(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    assert main(["simulate", _scenario_file(tmp_path), "--out", str(out)]) == 0
    assert (out / "metrics.json").exists()


def test_missing_parents_are_created(tmp_path):
    out = tmp_path / "a" / "b" / "out"
    assert main(["simulate", _scenario_file(tmp_path), "--out", str(out)]) == 0
    assert (out / "metrics.json").exists()


# ----------------------------------------------------------------------------------------------------------
# Failure and interruption: nothing half-written
# ----------------------------------------------------------------------------------------------------------


def _half_run(exception: BaseException):
    """A run_scenario that writes some files into the staging folder, then fails with ``exception``."""

    def run(scenario, out, *args, **kwargs):
        (out / "logs").mkdir()
        (out / "logs" / "half.npz").write_bytes(b"half")
        raise exception

    return run


@pytest.mark.parametrize("force", [False, True])
def test_ctrl_c_exits_130_and_leaves_nothing(tmp_path, capsys, monkeypatch, force):
    scenario = _scenario_file(tmp_path)
    out = tmp_path / "a" / "out"
    if force:
        out.mkdir(parents=True)
        (out / "metrics.json").write_text('{"earlier": {}}')
    monkeypatch.setattr(rrc_drake.reproduce, "run_scenario", _half_run(KeyboardInterrupt()))
    argv = ["simulate", scenario, "--out", str(out)] + (["--force"] if force else [])
    assert main(argv) == 130
    assert capsys.readouterr().err.strip() == "rrc-drake: interrupted"
    if force:  # the earlier results are intact, nothing else beside them
        assert sorted(p.name for p in out.iterdir()) == ["metrics.json"]
        assert sorted(p.name for p in out.parent.iterdir()) == ["out"]
    else:  # not even the parents it created
        assert sorted(p.name for p in tmp_path.iterdir()) == ["ok.yaml"]


def test_a_failed_run_leaves_nothing(tmp_path, monkeypatch):
    monkeypatch.setattr(rrc_drake.reproduce, "run_scenario", _half_run(RuntimeError("disk on fire")))
    with pytest.raises(RuntimeError, match="disk on fire"):
        main(["simulate", _scenario_file(tmp_path), "--out", str(tmp_path / "out")])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ok.yaml"]


def test_a_full_disk_exits_1_with_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(
        rrc_drake.reproduce, "run_scenario", _half_run(OSError(28, "No space left on device"))
    )
    assert main(["simulate", _scenario_file(tmp_path), "--out", str(tmp_path / "out")]) == 1
    assert capsys.readouterr().err.strip() == "rrc-drake: failed: [Errno 28] No space left on device"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ok.yaml"]


def test_ctrl_c_in_a_real_process(tmp_path):
    """SIGINT to a running ``simulate``: exit 130, one line, no traceback, no partial folder."""
    scenario = tmp_path / "long.yaml"
    scenario.write_text(_short(SIM1B, duration=30.0))
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(
        [sys.executable, "-m", "rrc_drake.cli", "simulate", str(scenario), "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    deadline = time.monotonic() + 60
    while not list(tmp_path.glob(".out.partial-*")) and time.monotonic() < deadline:  # the run has begun
        time.sleep(0.05)
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert err.strip() == "rrc-drake: interrupted"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["long.yaml"]


# ----------------------------------------------------------------------------------------------------------
# YAML and messages
# ----------------------------------------------------------------------------------------------------------

CONTROLLERS = (
    "controllers:\n  proposed:\n    map: jacobian_transpose      # (16) = (18) with rho = 0, model-free\n"
    "  wp:\n    map: weighted_pseudoinverse   # (27), model-based comparison controller\n"
)
assert CONTROLLERS in SHORT

YAML = {
    "duplicate section": (
        SHORT + "controllers:\n  proposed: {map: weighted_pseudoinverse}\n",
        "controllers is given twice (lines 12 and 17)",
    ),
    "duplicate controller": (
        SHORT.replace("  wp:\n", "  proposed:\n"),
        "controllers.proposed is given twice",
    ),
    "duplicate field": (
        SHORT.replace("  P_d: [10.0]", "  P_d: [10.0]\n  P_d: [5.0]"),
        "trajectory.P_d is given twice",
    ),
    "empty controllers": (
        SHORT.replace(CONTROLLERS, "controllers: {}\n"),
        "controllers must name at least one",
    ),
    "quoted number": (
        SHORT.replace("P_d: [10.0]", "P_d: ['0.05']"),
        "trajectory.P_d[0] must be a number, got the string '0.05'",
    ),
    "quoted scalar": (SHORT + "settle_time: '0.05'\n", "settle_time must be a number"),
    "NaN origin": (
        SHORT + "task_frame: {origin: [0.0, .nan, 0.0]}\n",
        "task_frame.origin[1] must be a number, got .nan: it must be finite",
    ),
    "inf": (SHORT + "plant: {wall: {stiffness: .inf}}\n", "plant.wall.stiffness must be a number, got .inf"),
    "overflow": (
        SHORT + "plant: {wall: {stiffness: 1e999}}\n",
        "plant.wall.stiffness must be a number, got 1e999",
    ),
    "bare number for a list": (
        SHORT.replace("x0: [2.0]", "x0: 2.0"),
        "trajectory.x0 must be a list of numbers, e.g. [2.0], got 2.0",
    ),
    "bare number for a gain": (
        SHORT + "    position: {K_pp: 444.0}\n",
        "controllers.wp.position.K_pp must be a mapping {initial, k1, k2",
    ),
    "unknown nested key": (
        SHORT + "plant: {wall: {stifness: 3.0}}\n",
        "plant.wall.stifness: unknown key (line 17); plant.wall has stiffness",
    ),
    "unknown gain key": (
        SHORT + "    position: {K_pp: {k3: 1.0}}\n",
        "controllers.wp.position.K_pp.k3: unknown key",
    ),
    "bool for a number": (SHORT + "settle_time: true\n", "settle_time must be a number, got true"),
    "fraction for an integer": (
        SHORT + "task_frame: {num_position: 1.5}\n",
        "task_frame.num_position must be an integer",
    ),
    "number for a string": (
        SHORT.replace("map: weighted_pseudoinverse", "map: 27"),
        "controllers.wp.map must be a string",
    ),
    "null": (
        SHORT.replace("P_d: [10.0]", "P_d:"),
        "trajectory.P_d has no value (line 11); expected a list of numbers",
    ),
    "null controller": (
        SHORT.replace("    map: weighted_pseudoinverse   # (27), model-based comparison controller\n", ""),
        "controllers.wp has no value",
    ),
    "list for a mapping": (SHORT + "plant: [1, 2]\n", "plant must be a mapping {model_file"),
    "tag": (SHORT + "plant: !Arm {}\n", "plant: the YAML tag '!Arm'"),
    "two documents": (SHORT + "---\nname: other\n", "expected a single document"),
    "theta0 as a number": (
        SHORT.replace(THETA0, "theta0: 2.0"),
        "theta0 must be a list of numbers, e.g. [2.0] or a string",
    ),
    "size of x0": (
        SHORT.replace("x0: [2.0]", "x0: [2.0, 1.0]"),
        "trajectory.x0 has 2 entries; expected 1 (for every position axis)",
    ),
    "size of P_d": (
        SHORT.replace("P_d: [10.0]", "P_d: [10.0, 5.0]"),
        "trajectory.P_d has 2 entries; expected 1",
    ),
    "controller name": (
        SHORT.replace("  wp:\n", "  ../wp:\n"),
        "controllers: the name '../wp' must be a plain file name",
    ),
    "numeric controller name": (
        SHORT.replace("  wp:\n", "  7:\n"),
        "controllers: the name '7' must be a string",
    ),
    "orientation law": (
        SHORT + "    orientation: {K_pp: {k2: -1.0}}\n",
        "controllers.wp.orientation.K_pp.k2 = -1.0 must be ≥ 0",
    ),
    "initial values": (
        SHORT + "    position: {K_pp: {initial_values: [1.0, 2.0, 3.0]}}\n",
        "controllers.wp.position.K_pp.initial_values has 3 entries; expected 0 or 1",
    ),
    "nested too deeply": ("x: " + "[" * 100_000, "nested too deeply"),
    "posture size": (
        SHORT.replace(
            "map: jacobian_transpose",
            "map: constrained\n    objective: posture\n    posture: {nominal: [1.0]}",
        ),
        "controllers.proposed.posture.nominal has 1 entries; expected 0 (the default) or n = 4",
    ),
    "wall section": (
        SHORT + "plant: {wall: {stiffness: -5.0}}\n",
        "plant.wall.stiffness must be a positive number",
    ),
}


@pytest.mark.parametrize("case", list(YAML))
def test_yaml_problems_name_the_field(tmp_path, capsys, case):
    text, field = YAML[case]
    _simulate_bad(tmp_path, capsys, text, field)


def test_no_message_says_expected_1_or_1(tmp_path, capsys):
    err = _simulate_bad(
        tmp_path, capsys, SHORT.replace("omega: [1.25]", "omega: [1.25, 1.0]"), "trajectory.omega"
    )
    assert "1 or 1" not in err


def test_the_controllers_are_exactly_the_files():
    """Drake's loader merges a dict with its default: ``controllers: {wp: …}`` also ran "proposed"."""
    scenario = LoadScenario(data="controllers: {wp: {map: weighted_pseudoinverse}}")
    assert list(scenario.controllers) == ["wp"]
    assert list(LoadScenario(data="name: defaults").controllers) == ["proposed"]  # no key: the default


def test_merge_keys_are_allowed_and_overridden(tmp_path):
    text = SHORT.replace(
        CONTROLLERS,
        "controllers:\n  proposed: &base {map: jacobian_transpose, rho: 0.5}\n"
        "  wp: {<<: *base, map: weighted_pseudoinverse}\n",
    )
    scenario = LoadScenario(data=text)
    assert (
        scenario.controllers["wp"].map == "weighted_pseudoinverse" and scenario.controllers["wp"].rho == 0.5
    )


# ----------------------------------------------------------------------------------------------------------
# Impossible set-ups
# ----------------------------------------------------------------------------------------------------------

PERIOD_1E_7 = "    period: 1.0e-7\n"
IMPOSSIBLE = {
    "singular θ(0)": (
        SHORT.replace(THETA0, "theta0: [0.0, 0.0, 0.0, 0.0]"),
        "theta0: θ(0) is a singular pose",
    ),
    "beyond the reach": (SHORT.replace("x0: [2.0]", "x0: [5.0]"), "beyond its reach of 4 m"),
    "negative P_d": (
        SHORT.replace("P_d: [10.0]", "P_d: [-5.0]"),
        "trajectory.P_d: the desired force P_d[0](t = 0 s) = -5 N is not positive",
    ),
    "P_d falls below 0": (
        SHORT.replace("P_d: [10.0]", "P_d: [10.0]\n  Pdot_d: [-1000.0]"),
        "trajectory.Pdot_d: the desired force P_d[0](t = 0.05 s) = -40 N",
    ),
    "P_d beyond the monitor": (
        SHORT + "limits: {max_contact_force: 5.0}\n",
        "beyond limits.max_contact_force",
    ),
    "period 1e-7": (
        SHORT.replace(
            CONTROLLERS, CONTROLLERS.replace("model-free\n", "model-free\n" + PERIOD_1E_7) + PERIOD_1E_7
        )
        + "simulator: {log_period: 1.0e-7}\n",
        "controllers.proposed.period = 1e-07 s is below 1e-05 s",
    ),
    "too many samples": (
        _short(SIM1B, duration=3000.0).replace(
            CONTROLLERS,
            CONTROLLERS.replace("model-free\n", "model-free\n    period: 1.0e-4\n") + "    period: 1.0e-4\n",
        )
        + "simulator: {log_period: 1.0e-4}\n",
        "samples, more than 2e+07",
    ),
    "wall stiffness 1e30": (
        SHORT + "plant: {wall: {stiffness: 1.0e30}}\n",
        "plant.wall.stiffness = 1e+30 N/m: the contact's natural period",
    ),
    "gain 1e30": (
        SHORT + "    position: {K_pp: {k1: 1.0e30}}\n",
        "controllers.wp.position.K_pp.k1 = 1e+30 is beyond ±1e+12",
    ),
    "rho 1e30": (SHORT + "    rho: 1.0e30\n", "controllers.wp.rho = 1e+30"),
    "ω too fast": (SHORT.replace("omega: [1.25]", "omega: [1.0e4]"), "trajectory.omega[0] = 10000 rad/s"),
    "accuracy 1e-300": (SHORT + "simulator: {accuracy: 1.0e-300}\n", "simulator.accuracy = 1e-300"),
    "max_step 1e-12": (
        SHORT + "simulator: {max_step: 1.0e-12}\n",
        "simulator.max_step = 1e-12 s makes 5e+10",
    ),
    "discrete step 1e-12": (SHORT + "plant: {time_step: 1.0e-12}\n", "plant.time_step = 1e-12 s"),
    "shorter than a period": (_short(SIM1B, duration=0.0005), "duration = 0.0005 s is shorter than"),
    "delay beyond the run": (
        SHORT + "sensors: {delay_samples: 1000000000}\n",
        "sensors.delay_samples = 1000000000",
    ),
    "seed beyond 32 bits": (SHORT + "sensors: {seed: 100000000000}\n", "sensors.seed"),
    "every joint locked": (
        SHORT + "plant: {locked_joints: [joint1, joint2, joint3, joint4]}\n",
        "has no moving joint left",
    ),
    "more task rows than joints": (
        SHORT + "task_frame: {axes: [[1, 0, 0], [0, 1, 0], [0, 0, -1]], num_position: 2, "
        "orientation_axes: [[1, 0, 0], [0, 1, 0]]}\n",
        "m = 5 coordinates but the arm only n = 4 joints",
    ),
}


@pytest.mark.parametrize("case", list(IMPOSSIBLE))
def test_impossible_setups_are_refused_with_their_reason(tmp_path, capsys, case):
    text, field = IMPOSSIBLE[case]
    _simulate_bad(tmp_path, capsys, text, field)


def test_three_independent_mistakes_are_three_lines_in_one_run(tmp_path, capsys):
    """A bad locked joint, a bad tip frame and a negative stiffness: all three at once, before the run."""
    panda = (EXAMPLES / "panda_table.yaml").read_text()
    text = (
        panda.replace("panda_finger_joint1,", "panda_finger_jointX,")
        .replace("frame: panda_hand_tcp", "frame: panda_hand_tpc")
        .replace("stiffness: 1.0e4 ", "stiffness: -1.0e4 ")
    )
    assert text.count("jointX") == text.count("tpc") == text.count("-1.0e4") == 1
    err = _simulate_bad(tmp_path, capsys, text, "plant.locked_joints[0]: 'panda_finger_jointX'", lines=3)
    assert "plant.tip.frame: 'panda_hand_tpc' is not a frame" in err
    assert "plant.wall.stiffness must be a positive number" in err


def test_schema_problems_are_all_reported_up_to_20(tmp_path, capsys):
    two = SHORT + "settle_time: '0.05'\nplant: {wall: {stifness: 3.0}}\n"
    err = _simulate_bad(tmp_path, capsys, two, "settle_time must be a number", lines=2)
    assert "plant.wall.stifness: unknown key" in err
    many = SHORT + "".join(f"typo{i}: 1.0\n" for i in range(30))
    err = _simulate_bad(tmp_path, capsys, many, "typo0: unknown key", lines=20)
    assert "typo19" in err and "typo20" not in err


def test_field_problems_are_all_reported(tmp_path, capsys):
    text = SHORT.replace("P_d: [10.0]", "P_d: [10.0, 5.0]") + "    rho: -2.0\nsettle_time: -1.0\n"
    err = _simulate_bad(tmp_path, capsys, text, "trajectory.P_d has 2 entries", lines=3)
    assert "settle_time must be a non-negative number" in err and "controllers.wp.rho must be" in err


def test_plausibility_problems_are_all_reported(tmp_path, capsys):
    text = SHORT.replace("P_d: [10.0]", "P_d: [-5.0]") + "    rho: 1.0e30\nsimulator: {accuracy: 1.0e-300}\n"
    err = _simulate_bad(tmp_path, capsys, text, "trajectory.P_d: the desired force", lines=3)
    assert "controllers.wp.rho = 1e+30" in err and "simulator.accuracy = 1e-300" in err


def test_a_huge_theta0_is_refused_not_diverged(tmp_path, capsys):
    """``theta0: [1e300, …]`` used to end as a diverged run (exit 3)."""
    text = SHORT.replace(
        THETA0, "theta0: [1.0e300, -2.0943951023931953, 2.0943951023931953, -2.0943951023931953]"
    )
    _simulate_bad(tmp_path, capsys, text, "theta0[0] = 1e+300 rad: every |θᵢ(0)| must be at most 100 rad")


def _free_disk_of(free: int, seen: list[Path]):
    """A stand-in for shutil.disk_usage that reports ``free`` bytes and records the folders asked about."""

    def disk_usage(path):
        seen.append(Path(path))
        return shutil._ntuple_diskusage(10**13, 10**13 - free, free)

    return disk_usage


def test_logs_beyond_the_free_disk_are_refused(tmp_path, capsys, monkeypatch):
    """``simulate`` streams the logs beside --out: 100 s of sim1b's two controllers take about
    2 × 100 001 rows × 49 numbers × 8 bytes × LOG_DISK_FACTOR ≈ 157 MB there (the .npy files and the .npz)."""
    seen: list[Path] = []
    monkeypatch.setattr(plausibility.shutil, "disk_usage", _free_disk_of(100_000_000, seen))  # 100 MB free
    err = _simulate_bad(tmp_path, capsys, _short(SIM1B, duration=100.0), "on disk")
    assert "duration = 100 s" in err and "about 0.157 GB on disk" in err, err
    assert "100001 rows of 49 numbers" in err and "more than the 0.1 GB free in" in err, err
    assert str(tmp_path) in err and seen and all(p == tmp_path for p in seen), (err, seen)


def test_logs_within_the_free_disk_run(tmp_path, monkeypatch):
    """The same check passes with room for the logs (the estimate is not a blanket refusal), and a run kept
    in memory does not ask the disk."""
    from rrc_drake.checks.input import check_scenario
    from rrc_drake.diagrams.initial_pose import initial_configuration

    scenario = LoadScenario(data=_short(SIM1B, duration=100.0))
    check_scenario(scenario)
    theta0 = initial_configuration(scenario)
    seen: list[Path] = []
    monkeypatch.setattr(plausibility.shutil, "disk_usage", _free_disk_of(200_000_000, seen))
    plausibility.check_plausible(scenario, theta0, log_folder=tmp_path / "not" / "yet")  # 157 MB < 200 MB
    assert seen == [tmp_path]  # the nearest folder that exists
    sizes = plausibility.log_sizes(scenario, theta0)
    assert sizes == {"proposed": (100_001, 49), "wp": (100_001, 49)}
    short = LoadScenario(data=SHORT)  # 51 rows: in memory without a folder, as simulate_closed_loop keeps it
    seen.clear()
    plausibility.check_plausible(short, theta0)
    assert seen == [] and plausibility.log_place(51, None) is None
    assert plausibility.log_place(20_001, None) == Path(tempfile.gettempdir())


def test_a_long_run_without_a_folder_needs_the_temporary_disk(monkeypatch):
    """Without a folder a run of more than IN_MEMORY_ROWS rows streams to the temporary folder
    (simulate_closed_loop), so that disk is checked; the in-memory check does not apply to it."""
    from rrc_drake.checks.input import check_scenario
    from rrc_drake.diagrams.initial_pose import initial_configuration

    scenario = LoadScenario(data=_short(SIM1B, duration=100.0))
    check_scenario(scenario)
    seen: list[Path] = []
    monkeypatch.setattr(plausibility.shutil, "disk_usage", _free_disk_of(10_000_000, seen))
    monkeypatch.setattr(plausibility, "_physical_memory", lambda: 10**15)
    with pytest.raises(ScenarioError, match=r"about 0\.157 GB on disk .* more than the 0\.01 GB free"):
        plausibility.check_plausible(scenario, initial_configuration(scenario))
    assert seen == [Path(tempfile.gettempdir())]


def test_logs_kept_in_memory_beyond_the_machines_memory_are_refused(monkeypatch):
    """A short run without a folder keeps its logs in memory (at most IN_MEMORY_ROWS rows): that is checked
    against the machine's memory, and the disk is not asked."""
    from rrc_drake.checks.input import check_scenario
    from rrc_drake.diagrams.initial_pose import initial_configuration

    scenario = LoadScenario(data=_short(SIM1B, duration=10.0))  # 10 001 rows per controller
    check_scenario(scenario)
    seen: list[Path] = []
    monkeypatch.setattr(plausibility.shutil, "disk_usage", _free_disk_of(0, seen))
    monkeypatch.setattr(plausibility, "_physical_memory", lambda: 10_000_000)  # 10 MB
    # 2 × 10 001 rows × 49 numbers × 8 bytes × LOG_MEMORY_FACTOR 3 ≈ 23.5 MB > 5 MB
    with pytest.raises(ScenarioError, match=r"kept in memory, would take about 0\.0235 GB .* half of"):
        plausibility.check_plausible(scenario, initial_configuration(scenario))
    assert seen == []


def test_the_paper_scenarios_are_plausible():
    from rrc_drake.checks.input import check_scenario
    from rrc_drake.diagrams.initial_pose import initial_configuration

    for name in ("sim1a", "sim1b", "sim2", "panda_table"):
        scenario = LoadScenario(filename=EXAMPLES / f"{name}.yaml")
        check_scenario(scenario)
        plausibility.check_plausible(scenario, initial_configuration(scenario))


def test_the_reach_of_the_paper_arm_is_its_link_lengths():
    from rrc_drake.plant.arm_and_wall import MakeControllerPlant

    plant = MakeControllerPlant()
    context = plant.CreateDefaultContext()
    base, reach = plausibility.arm_reach(plant, context)
    assert reach == pytest.approx(4.0) and base == pytest.approx([0.0, 0.0, 0.0])


def test_a_diverged_run_exits_3_with_its_outputs(tmp_path, capsys):
    """A run the runtime monitor stops is written, says "diverged" in its metrics, and exits 3."""
    path = tmp_path / "diverge.yaml"
    path.write_text(SHORT + "limits: {max_joint_speed: 0.05}\n")  # sim1b's arm passes 0.05 rad/s at 0.028 s
    out = tmp_path / "out"
    assert main(["simulate", str(path), "--out", str(out)]) == 3
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("rrc-drake: diverged: fuzz/"), err
    metrics = json.loads((out / "metrics.json").read_text())["fuzz"]
    assert {m["status"] for m in metrics.values()} == {"diverged"}


def test_a_run_stopped_at_its_first_sample_is_one_line(tmp_path, capsys):
    """NumPy and Matplotlib warnings (a NaN torque, a plot of one sample) do not add lines to stderr."""
    path = tmp_path / "noise.yaml"
    path.write_text(SHORT + "sensors: {force_noise_std: 1.0e300}\n")
    assert main(["simulate", str(path), "--out", str(tmp_path / "out")]) == 3
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "stopped at t = 0 s" in err, err


def test_wmax_that_cannot_be_computed_costs_only_its_metric(tmp_path, capsys, monkeypatch):
    """The w_max analysis after the runs (an optimization along x_d(t)) may fail; the runs are kept."""
    from rrc_drake.objectives import DidNotConvergeError

    def fails(*args, **kwargs):
        raise DidNotConvergeError("(29) did not converge from the start pose")

    monkeypatch.setattr("rrc_drake.simulation.manipulability.max_manipulability_along", fails)
    arch = "theta0: [1.5707963267948966, -1.5707963267948966, 0.0, -1.5707963267948966]"
    text = SHORT.replace("map: jacobian_transpose", "map: constrained\n    null_space: partitioned")
    path = tmp_path / "arch.yaml"
    path.write_text(text.replace(THETA0, arch))
    out = tmp_path / "out"
    assert main(["simulate", str(path), "--out", str(out)]) == 0
    assert "w_max(x_d(t)) not computed" in capsys.readouterr().out
    metrics = json.loads((out / "metrics.json").read_text())["fuzz"]
    assert "min_w_over_wmax" not in metrics["proposed"]


@pytest.mark.parametrize("name", ["sim1a", "sim1b"])
def test_a_paper_scenario_cut_short(tmp_path, name):
    path = tmp_path / f"{name}.yaml"
    path.write_text(_short((EXAMPLES / f"{name}.yaml").read_text()).replace("name: fuzz", f"name: {name}"))
    assert main(["simulate", str(path), "--out", str(tmp_path / "out")]) == 0


# ----------------------------------------------------------------------------------------------------------
# Property: random bad values anywhere in the schema either run or exit 2, never a traceback
# ----------------------------------------------------------------------------------------------------------


def _schema_paths(tp: type, prefix: tuple[str, ...] = ()) -> list[tuple[str, ...]]:
    """Every field's dotted path in the schema (the controllers as sim1b names them)."""
    hints = typing.get_type_hints(tp)
    paths = []
    for f in dataclasses.fields(tp):
        path, hint = (*prefix, f.name), hints[f.name]
        paths.append(path)
        if dataclasses.is_dataclass(hint):
            paths += _schema_paths(hint, path)
        elif typing.get_origin(hint) is dict and dataclasses.is_dataclass(typing.get_args(hint)[1]):
            for name in ("proposed", "wp"):
                paths += [(*path, name), *_schema_paths(typing.get_args(hint)[1], (*path, name))]
    return paths


PATHS = _schema_paths(Scenario)
BASE = yaml.safe_load(SHORT)

BAD_VALUES = st.one_of(
    st.text(max_size=6),
    st.sampled_from(["0.05", "1e4", "optimal", "nan", "", "../x", "yes"]),
    st.sampled_from([math.nan, math.inf, -math.inf, 1e30, -1e30, 1e-30, -1.0, 0.0, -1e-9, 1e12, 1e11]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(2**40), max_value=2**40),
    st.booleans(),
    st.none(),
    st.lists(st.floats(allow_nan=True, allow_infinity=True, width=32), max_size=5),
    st.lists(st.lists(st.floats(-2, 2), max_size=4), max_size=4),
    st.dictionaries(
        st.sampled_from(["initial", "k1", "map", "x", "stiffness"]), st.floats(-10, 10), max_size=2
    ),
    st.just({}),
    st.just([]),
    # Plausible-looking numbers reach the deeper checks (plausibility, the runs themselves).
    st.floats(-1e7, 1e7),
    st.sampled_from([1e-6, 1e-3, 0.5, 2.0, 1e5, 1e9]),
    st.integers(-3, 10),
    st.lists(st.floats(-5, 5), min_size=1, max_size=4),
)


def _set(doc: dict, path: tuple[str, ...], value, element: bool) -> None:
    node = doc
    for key in path[:-1]:
        if not isinstance(node.get(key), dict):
            node[key] = {}
        node = node[key]
    current = node.get(path[-1])
    if element and isinstance(current, list) and current:
        current[len(current) // 2] = value  # one element of a list
    else:
        node[path[-1]] = value


def _document(mutations) -> str:
    doc = copy.deepcopy(BASE)
    for path, value, element in mutations:
        _set(doc, path, value, element)
    d = doc.get("duration")
    if isinstance(d, (int, float)) and not isinstance(d, bool) and math.isfinite(d) and 0.05 < d <= 3600:
        doc["duration"] = 0.05  # a valid duration stays short: the suite stays fast
    return yaml.safe_dump(doc, sort_keys=False, allow_unicode=True)


MUTATIONS = st.lists(st.tuples(st.sampled_from(PATHS), BAD_VALUES, st.booleans()), min_size=1, max_size=2)


@settings(
    max_examples=40,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(mutations=MUTATIONS)
def test_random_bad_values_run_or_exit_2_never_a_traceback(capsys, mutations):
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "fuzz.yaml"
        path.write_text(_document(mutations))
        out = Path(folder) / "out"
        code = main(["simulate", str(path), "--out", str(out)])  # an exception here fails the test
        err = capsys.readouterr().err.strip()
        assert code in (0, 2, 3), (code, err)
        if code == 2:  # one line per mistake found
            assert 1 <= len(err.splitlines()) <= 20, err
            assert all(line.startswith("rrc-drake: error:") for line in err.splitlines()), err
            assert not out.exists()
        else:
            assert (out / "metrics.json").exists()
            if code == 3:
                assert err.startswith("rrc-drake: diverged:"), err
        assert not list(Path(folder).glob(".out.*"))  # no staging folder left behind
