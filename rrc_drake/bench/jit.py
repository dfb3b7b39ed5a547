"""The first run's compile time from a cold numba cache (``jit_compile_s`` in bench.json).

The compiled kernels (:mod:`rrc_drake.kernels`, :mod:`rrc_drake.systems.monitor`) are ``@njit(cache=True)``:
the first process compiles them and stores the machine code, later ones load it. :func:`cold_compile_time`
runs :data:`SCRIPT` twice in a subprocess with ``NUMBA_CACHE_DIR`` set to a fresh temporary folder (so the
project's own cache is neither read nor disturbed): once on the empty cache (cold), once on the cache the
first filled (warm). The script times the import of the project and the first fused sim1b run of one
controller period (building the closed loop compiles the kinematics; the step, the laws, the map and the
monitor), after importing Drake (untimed: it compiles nothing). The compile time is cold − warm.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile

#: Prints {"seconds": …}: the import of rrc_drake and the first fused sim1b run of one controller period.
SCRIPT = """
import json, time
from dataclasses import replace
import pydrake.all
t = time.perf_counter()
import rrc_drake.kernels.chain, rrc_drake.kernels.laws, rrc_drake.kernels.linalg
import rrc_drake.kernels.maps, rrc_drake.kernels.trajectory
from rrc_drake import EXAMPLES_DIR
from rrc_drake.diagrams.closed_loop import MakeClosedLoop
from rrc_drake.diagrams.initial_pose import initial_configuration
from rrc_drake.simulation.simulate import simulate_closed_loop
from rrc_drake.scenario.loading import LoadScenario
from rrc_drake.scenario.schema import FAST_SIMULATOR
s = LoadScenario(filename=EXAMPLES_DIR / "sim1b.yaml")
s.simulator = replace(FAST_SIMULATOR, log_period=s.simulator.log_period)
s.duration = s.controllers["proposed"].period
run = simulate_closed_loop(MakeClosedLoop(s, "proposed", initial_configuration(s), fused=True), s)
assert not run.terminated_early, run.terminated_early
print(json.dumps({"seconds": time.perf_counter() - t}))
"""


def _timed_script(cache_dir: str, timeout: float) -> float:
    env = {**os.environ, "NUMBA_CACHE_DIR": cache_dir}
    done = subprocess.run(
        [sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, timeout=timeout, check=False
    )
    if done.returncode != 0:
        last = (done.stderr.strip().splitlines() or ["no output"])[-1]
        raise RuntimeError(f"the compile-time subprocess failed ({done.returncode}): {last}")
    return float(json.loads(done.stdout.strip().splitlines()[-1])["seconds"])


def cold_compile_time(timeout: float = 600.0) -> dict[str, float]:
    """{"cold_s", "warm_s", "compile_s" = cold − warm} [s] of :data:`SCRIPT` (module docstring)."""
    with tempfile.TemporaryDirectory(prefix="rrc-drake-numba-cold-") as cache_dir:
        cold = _timed_script(cache_dir, timeout)
        warm = _timed_script(cache_dir, timeout)
    return {"cold_s": cold, "warm_s": warm, "compile_s": cold - warm}
