"""The task a worker runs: one scenario (YAML text) and one controller, in ``rrc-drake simulate``'s fast
configuration, to the metrics that ``simulate`` writes to metrics.json.

Workers get plain parameters and build everything themselves (no Drake object crosses a process). The
steps are those of :func:`rrc_drake.reproduce.run_scenario` without its files (logs, diagrams, figures):
the fast integration with the scenario's log period, θ(0), the fused closed loop, the simulation, w/w_max
for a scenario with a manipulability objective, :func:`~rrc_drake.metrics.compute_metrics` with the
controller plant's effort limits, ``"configuration": "fused"`` and the controller's ``expected_status``
(tests/test_sweep.py checks that a row equals simulate's metrics.json).

w_max(x_d(t)) (101 optimizations along the trajectory, several times a run's cost) depends only on the
plant, the task frame, the objective, θ(0) and x_d(t), not on the controller's gains: each worker keeps the
last few (:data:`WMAX_CACHE_SIZE`), so a sweep over gains computes it once per worker. Each run samples it on
its own log times; ``simulate`` samples every controller on the first controller's, which is the same for
runs that complete (both reach the duration) and differs only where the first controller diverged.
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import signal
import sys
import time
import warnings
from collections import OrderedDict

import numpy as np
from distributed.diagnostics.plugin import WorkerPlugin

__all__ = ["WMAX_CACHE_SIZE", "WarmUp", "prepare_worker", "run_one", "simulate_metrics"]

#: w_max profiles kept per worker process.
WMAX_CACHE_SIZE = 8
_WMAX: OrderedDict[str, tuple[np.ndarray, np.ndarray]] = OrderedDict()


def prepare_worker(ignore_sigint: bool = False) -> int:
    """Imports what a run needs (so the first run's time is its own). With ``ignore_sigint`` (a worker of
    the sweep's own LocalCluster, whose stderr is the sweep's), it ignores SIGINT, so that Ctrl-C reaches
    only the sweep's process, which then closes the cluster, and Python warnings, as ``rrc-drake`` does
    unless asked for (``-W``, ``PYTHONWARNINGS``). Returns the worker's pid."""
    import rrc_drake.diagrams.closed_loop
    import rrc_drake.metrics
    import rrc_drake.simulation.manipulability
    import rrc_drake.simulation.simulate  # noqa: F401

    if ignore_sigint:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        if not sys.warnoptions:
            warnings.simplefilter("ignore")
    return os.getpid()


class WarmUp(WorkerPlugin):
    """:func:`prepare_worker` on every worker, also on those that join later (a nanny restarting a killed
    one)."""

    def __init__(self, ignore_sigint: bool = False) -> None:
        self.ignore_sigint = ignore_sigint

    def setup(self, worker) -> None:
        import threading

        prepare_worker(self.ignore_sigint and threading.current_thread() is threading.main_thread())


def _wmax_key(scenario, run, theta0: np.ndarray, objective_name: str) -> str:
    parts = [
        repr(dataclasses.asdict(scenario.plant)),
        repr(dataclasses.asdict(scenario.task_frame)),
        objective_name,
        np.ascontiguousarray(run.signals["x_d"]).tobytes().hex(),
        np.asarray(theta0, dtype=float).tobytes().hex(),
        str(len(run.t)),
    ]
    return hashlib.sha256("\n".join(parts).encode()).hexdigest()


def _manipulability(scenario, run, theta0: np.ndarray) -> tuple[np.ndarray | None, np.ndarray | None]:
    """(w, w_max) at the w_max samples, as ``run_scenario`` computes them; (None, None) without objective."""
    from rrc_drake.simulation.manipulability import (
        manipulability_objective,
        manipulability_series,
        wmax_series,
    )

    found = manipulability_objective(scenario)
    if found is None:
        return None, None
    kin, objective = found
    name = next(
        c.objective
        for c in scenario.controllers.values()
        if c.map == "constrained" and c.objective.startswith("manipulability")
    )
    key = _wmax_key(scenario, run, theta0, name)
    if key not in _WMAX:
        _WMAX[key] = wmax_series(scenario, kin, objective, run, theta0)
        while len(_WMAX) > WMAX_CACHE_SIZE:
            _WMAX.popitem(last=False)
    _WMAX.move_to_end(key)
    idx, wmax = _WMAX[key]
    w = manipulability_series(kin, objective, run.signals["theta"])
    return w[idx], wmax


def simulate_metrics(text: str, controller: str) -> dict:
    """The metrics of one controller of the scenario YAML ``text``, as ``rrc-drake simulate`` writes them."""
    from rrc_drake.checks.input import check_model
    from rrc_drake.diagrams.closed_loop import MakeClosedLoop
    from rrc_drake.diagrams.initial_pose import initial_configuration
    from rrc_drake.scenario.loading import ReadScenario
    from rrc_drake.scenario.schema import FAST_SIMULATOR
    from rrc_drake.simulation.results import run_metrics
    from rrc_drake.simulation.simulate import simulate_closed_loop

    # The sweep checked this text (LoadChecked, in sweep.validate) before any worker ran it.
    scenario, _ = check_model(ReadScenario(data=text))
    theta0 = initial_configuration(scenario)
    fast = dataclasses.replace(FAST_SIMULATOR, log_period=scenario.simulator.log_period)
    scenario = dataclasses.replace(scenario, simulator=fast)
    loop = MakeClosedLoop(scenario, controller, theta0, fused=True)
    run = simulate_closed_loop(loop, scenario)
    w, wmax = _manipulability(scenario, run, theta0)
    return run_metrics(run, scenario, "fused", w, wmax)


def _one_line(e: BaseException) -> str:
    lines = str(e).strip().splitlines()
    return f"{type(e).__name__}: {lines[0]}" if lines else type(e).__name__


def run_one(job: dict) -> dict:
    """The task: ``job`` = {id, yaml, controller, seed}. Never raises: an exception becomes status
    "failed" with its one-line message in ``error``. ``wall_time_s``: the whole task in the worker."""
    start = time.perf_counter()
    try:
        metrics = simulate_metrics(job["yaml"], job["controller"])
        status, error = str(metrics.get("status", "complete")), None
    except Exception as e:
        metrics, status, error = None, "failed", _one_line(e)
    return {
        "id": job["id"],
        "status": status,
        "metrics": metrics,
        "error": error,
        "wall_time_s": time.perf_counter() - start,
        "worker_pid": os.getpid(),
    }
