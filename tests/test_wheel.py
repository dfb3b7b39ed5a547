"""The package as a user installs it: a wheel (not an editable install) in a fresh venv, used from a folder
outside the checkout. An editable install sees the source tree, so it hides a package missing from the wheel
(``rrc_drake.hardware`` once was) or a data file left out of it."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import venv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

#: What a user imports first (README, "Using it from Python"), all from the installed wheel.
PUBLIC_API = """
import rrc_drake
from rrc_drake import EXAMPLES_DIR, FOUR_LINK_URDF
from rrc_drake.diagrams.closed_loop import MakeClosedLoop
from rrc_drake.simulation.simulate import simulate_closed_loop
from rrc_drake.scenario import LoadScenario
from rrc_drake.cli.hardware import main
import rrc_drake.bench, rrc_drake.sweep, rrc_drake.objectives, rrc_drake.kernels
assert "site-packages" in rrc_drake.__file__, rrc_drake.__file__
assert FOUR_LINK_URDF.is_file() and (EXAMPLES_DIR / "sim1a.yaml").is_file()
assert (EXAMPLES_DIR / "sweeps" / "robustness.yaml").is_file()
scenario = LoadScenario(filename=EXAMPLES_DIR / "sim1a.yaml")
print(EXAMPLES_DIR)
"""


def _run(args: list[str], cwd: Path, **kwargs) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    result = subprocess.run(args, cwd=cwd, env=env, capture_output=True, text=True, **kwargs)
    assert result.returncode == 0, f"{args}: exit {result.returncode}\n{result.stdout}\n{result.stderr}"
    return result


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> tuple[Path, Path]:
    """(the fresh venv's bin folder, a working folder outside the checkout) with the wheel installed."""
    where = tmp_path_factory.mktemp("wheel")
    _run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(where / "dist"), str(ROOT)], where
    )
    (wheel,) = (where / "dist").glob("rrc_drake-*.whl")
    venv.create(where / "venv", with_pip=True)
    bin_dir = where / "venv" / "bin"
    _run([str(bin_dir / "python"), "-m", "pip", "install", "-q", str(wheel)], where, timeout=900)
    work = where / "user"
    work.mkdir()
    return bin_dir, work


def test_wheel_imports_the_public_api_outside_the_checkout(installed):
    bin_dir, work = installed
    result = _run([str(bin_dir / "python"), "-c", PUBLIC_API], work)
    assert "site-packages" in result.stdout


def test_wheel_runs_simulate_on_a_packaged_example(installed):
    bin_dir, work = installed
    examples = Path(_run([str(bin_dir / "python"), "-c", PUBLIC_API], work).stdout.strip().splitlines()[-1])
    # The packaged sim1a, shortened to 0.2 s (its model is the packaged four_link.urdf).
    text, count = re.subn(
        r"^duration: .*$", "duration: 0.2", (examples / "sim1a.yaml").read_text(), flags=re.M
    )
    assert count == 1
    (work / "short.yaml").write_text(text)
    _run([str(bin_dir / "rrc-drake"), "simulate", "short.yaml", "--out", "out"], work, timeout=900)
    metrics = (work / "out" / "metrics.json").read_text()
    assert '"proposed"' in metrics and '"wp"' in metrics
    assert (work / "out" / "figures").is_dir()


def test_wheel_has_the_robot_path(installed):
    bin_dir, work = installed
    result = _run([str(bin_dir / "rrc-drake"), "control", "--help"], work)
    assert "--lcm" in result.stdout
