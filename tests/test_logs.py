"""Chunked, decimated logs (rrc_drake.diagrams.logs): the metrics' signals are the same at any decimation,
the adaptive states keep one row in d with the time of the sample that computed them, and chunking does not
change the integration."""

import dataclasses

import numpy as np
import pytest

from rrc_drake import EXAMPLES_DIR
from rrc_drake.diagrams import logs
from rrc_drake.diagrams.closed_loop import MakeClosedLoop, SimulateClosedLoop
from rrc_drake.diagrams.scenario import FAST_SIMULATOR, LoadScenario

FULL_RATE = ("t", "theta", "thetadot", "T", "F", "y", "P", "E_p", "E_f")


def _run(name: str, controller: str, fused: bool, decimation: int, duration: float = 0.25):
    scenario = LoadScenario(filename=EXAMPLES_DIR / f"{name}.yaml")
    scenario.duration = duration
    settings = FAST_SIMULATOR if fused else scenario.simulator
    scenario.simulator = dataclasses.replace(settings, log_period=1e-3, log_decimation=decimation)
    return SimulateClosedLoop(MakeClosedLoop(scenario, controller, fused=fused), scenario)


@pytest.mark.parametrize("fused", [False, True])
@pytest.mark.parametrize("name, controller", [("sim1b", "proposed"), ("sim2", "proposed")])
def test_decimation_keeps_the_metrics_signals_and_thins_the_adaptive_states(name, controller, fused):
    full = _run(name, controller, fused, 1)
    thin = _run(name, controller, fused, 10)
    for key in FULL_RATE:
        np.testing.assert_array_equal(thin.signals[key], full.signals[key], err_msg=key)
    states = ["adaptive_state"] + (["constraint_state"] if name == "sim2" else [])
    for key in states:
        t_dec = thin.signals[f"t_{key}"]
        # Raw rows i = 10, 20, … hold what sample i − 1 computed: stamped t_{i−1}, the full log's row.
        np.testing.assert_allclose(t_dec, full.t[9::10][: len(t_dec)], atol=1e-12)
        rows = np.searchsorted(full.t, t_dec - 1e-9)
        np.testing.assert_array_equal(thin.signals[key], full.signals[key][rows], err_msg=key)
        assert len(t_dec) == len(full.t) // 10


def test_chunks_do_not_change_the_run(monkeypatch):
    """Draining the loggers every 37 samples gives the same logs, bit for bit, as every 10 000."""
    whole = _run("sim1b", "wp", True, 1, duration=0.2)
    monkeypatch.setattr("rrc_drake.diagrams.closed_loop.CHUNK_SAMPLES", 37)
    assert logs.CHUNK_SAMPLES == 10_000
    chunked = _run("sim1b", "wp", True, 1, duration=0.2)
    for key in (*FULL_RATE, "adaptive_state"):
        np.testing.assert_array_equal(chunked.signals[key], whole.signals[key], err_msg=key)
