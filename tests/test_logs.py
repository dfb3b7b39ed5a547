"""Streamed logs (rrc_drake.diagrams.logs): with simulator.log_decimation d every signal keeps the rows of
samples 0, d, 2d, … exactly as the full log has them, the metrics are those of every sample, and draining
the loggers in chunks does not change the run."""

import dataclasses

import numpy as np
import pytest

from rrc_drake import EXAMPLES_DIR
from rrc_drake.diagrams import logs
from rrc_drake.diagrams.closed_loop import MakeClosedLoop, SimulateClosedLoop
from rrc_drake.diagrams.scenario import FAST_SIMULATOR, LoadScenario
from rrc_drake.metrics import compute_metrics

SIGNALS = ("t", "theta", "thetadot", "T", "F", "y", "P", "E_p", "E_f", "adaptive_state")


def _scenario(name: str, fused: bool, decimation: int, duration: float):
    scenario = LoadScenario(filename=EXAMPLES_DIR / f"{name}.yaml")
    scenario.duration = duration
    settings = FAST_SIMULATOR if fused else scenario.simulator
    scenario.simulator = dataclasses.replace(settings, log_period=1e-3, log_decimation=decimation)
    return scenario


def _run(name: str, controller: str, fused: bool, decimation: int, duration: float = 0.25):
    scenario = _scenario(name, fused, decimation, duration)
    return scenario, SimulateClosedLoop(MakeClosedLoop(scenario, controller, fused=fused), scenario)


@pytest.mark.parametrize("fused", [False, True])
@pytest.mark.parametrize(
    "name, controller, duration",
    [("sim1b", "proposed", 0.25), ("sim2", "proposed", 0.25), ("panda_table", "proposed", 0.6)],
)
def test_decimation_thins_the_logs_and_keeps_the_full_rate_metrics(name, controller, fused, duration):
    scenario, full = _run(name, controller, fused, 1, duration)
    _, thin = _run(name, controller, fused, 10, duration)
    for key in SIGNALS + (("psi", "constraint_state") if name == "sim2" else ()):
        np.testing.assert_array_equal(thin.signals[key], full.signals[key][::10], err_msg=key)
    limits = MakeClosedLoop(scenario, controller, fused=fused).arm.effort_limits
    a = compute_metrics(full, settle_time=scenario.settle_time, effort_limits=limits)
    b = compute_metrics(thin, settle_time=scenario.settle_time, effort_limits=limits)
    assert a.keys() == b.keys()
    for key, value in a.items():
        if key == "wall_time_s":
            continue
        if isinstance(value, float):
            assert b[key] == pytest.approx(value, rel=1e-12), key  # RMS: sums in another order
        else:
            assert b[key] == value, key
    with pytest.raises(ValueError, match="log_decimation"):
        compute_metrics(thin, settle_time=0.2)  # another window needs the samples the run did not keep


def test_streamed_metrics_equal_the_metrics_of_the_whole_log():
    """The metrics accumulated while a run streams equal those recomputed from its (full) logs."""
    _, run = _run("sim1b", "wp", True, 1, 0.3)
    streamed = compute_metrics(run, settle_time=0.1)
    run.full_rate = None  # recompute from run.signals
    again = compute_metrics(run, settle_time=0.1)
    for key, value in streamed.items():
        assert again[key] == (pytest.approx(value, rel=1e-12) if isinstance(value, float) else value), key


def test_chunks_do_not_change_the_run(monkeypatch):
    """Draining the loggers every 37 samples gives the same logs, bit for bit, as every 10 000."""
    _, whole = _run("sim1b", "wp", True, 1, duration=0.2)
    monkeypatch.setattr("rrc_drake.diagrams.closed_loop.CHUNK_SAMPLES", 37)
    assert logs.CHUNK_SAMPLES == 10_000
    _, chunked = _run("sim1b", "wp", True, 1, duration=0.2)
    for key in SIGNALS:
        np.testing.assert_array_equal(chunked.signals[key], whole.signals[key], err_msg=key)
