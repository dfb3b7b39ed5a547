"""Endurance: sim1b's motion for 10 minutes and an hour, default logs, bounded memory, the gains' slow drift.

``python -m rrc_drake.endurance --duration 600 3600 --out DIR`` (``make endurance``) runs sim1b's scenario
(the cosine profile keeps oscillating: x_d(t) = 2.8 − 0.8 cos(1.25 t)) with the proposed controller, in the
fused configuration with the default logs (``simulator.log_decimation`` = 1: every 1 ms sample of every signal
is stored, streamed to ``.npy`` files as the run goes, rrc_drake.simulation.logs), once with the paper's
law and once with the σ-modification (``leakage``) on laws (4) and (5) (``--leakage 0``: the paper's law
only). After the run the signals are packed into an ``.npz`` as ``reproduce`` does (``write_npz``), then
deleted (``--keep-logs`` keeps them in ``DIR/endurance-logs/``). Each case runs in its own Python process, so
its peak resident memory (``ru_maxrss``) is its own. Before the cases a warm-up process runs the same case for
:data:`WARM_UP_S` seconds: on a fresh clone numba compiles the kernels there (the compile's LLVM memory
peaks far above a run's: that is a first run's peak, reported as such), so every case measures a run that
loads them from numba's cache, as every later run does. Written to ``DIR/endurance.json`` (the warm-up, then
the cases) and printed:

- peak memory [MB] after the run and over the whole case (with the packing), wall times, the logs' size;
- per window of ``--window`` seconds: max |E_p|, max |E_f|, max ‖T‖ (growth of error would show here);
- the drift of the adaptive gains: K_I, K_pf, K_pp and d_p at the end of the first and of the last window;
- the drift of the self-motion: θ at the same phase of the motion (every period 2π/ω) across the run.

Every series is read from the files a block at a time (``iter_rows``, ``read_rows``): mapping the whole files
would make them resident and count in the peak memory.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

from rrc_drake.kernels import cache_is_cold  # (numba is not imported by it)

if TYPE_CHECKING:
    from rrc_drake.metrics import RunResult

# numpy, Drake, numba and the diagrams are imported by the case's process only (run_case): the process that
# starts the cases imported them all for nothing (261 MB resident beside every case).

#: Rows per block when a series is read from the files (25 s at 1 ms: about 1 MB per signal).
BLOCK_ROWS = 25_000
#: Simulated time [s] of the warm-up case (module docstring).
WARM_UP_S = 1.0


def _peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _windows(run: RunResult, window: float) -> list[dict]:
    """max |E_p|, max |E_f|, max ‖T‖ per window of ``window`` s (the last sample goes to the last window)."""
    import numpy as np

    from rrc_drake.simulation.logs import iter_rows, read_rows

    s = run.signals
    t_end = float(read_rows(s["t"], len(s["t"]) - 1, len(s["t"]))[0])
    count = max(1, math.ceil(t_end / window - 1e-9))
    maxima = {key: np.zeros(count) for key in ("max_abs_Ep_m", "max_abs_Ef_N", "max_torque_norm")}
    for start, t in iter_rows(s["t"], BLOCK_ROWS):  # the same rows of every signal: a few MB each
        stop = start + len(t)
        ids = np.minimum((t / window).astype(int), count - 1)
        values = {
            "max_abs_Ep_m": np.abs(read_rows(s["E_p"], start, stop)[:, 0]),
            "max_abs_Ef_N": np.abs(read_rows(s["E_f"], start, stop)[:, 0]),
            "max_torque_norm": np.linalg.norm(read_rows(s["T"], start, stop), axis=1),
        }
        for key, value in values.items():
            np.maximum.at(maxima[key], ids, value)
    return [{"t0_s": k * window, **{key: float(v[k]) for key, v in maxima.items()}} for k in range(count)]


def run_case(duration: float, leakage: float, window: float, logs: Path) -> dict:
    """One endurance run in this process (see the module docstring), its signals streamed into ``logs``."""
    import numpy as np

    from rrc_drake import EXAMPLES_DIR
    from rrc_drake.diagrams.closed_loop import MakeClosedLoop
    from rrc_drake.metrics import compute_metrics
    from rrc_drake.scenario.loading import LoadScenario
    from rrc_drake.scenario.schema import FAST_SIMULATOR
    from rrc_drake.simulation.logs import read_rows, write_npz
    from rrc_drake.simulation.simulate import simulate_closed_loop

    scenario = LoadScenario(filename=EXAMPLES_DIR / "sim1b.yaml")
    scenario.duration = duration
    scenario.simulator = dataclasses.replace(FAST_SIMULATOR, log_period=1e-3)  # log_decimation: the default
    config = scenario.controllers["proposed"]
    config.position.leakage = leakage
    config.force.leakage = leakage
    loop = MakeClosedLoop(scenario, "proposed", fused=True)
    start = time.perf_counter()
    run = simulate_closed_loop(loop, scenario, log_folder=logs / "signals")
    wall = time.perf_counter() - start
    peak_run = _peak_mb()
    s = run.signals
    h = config.period
    rows = len(s["t"])
    first = min(rows - 1, max(0, round(window / h) - 1))  # the last sample of the first window
    gains_at = np.hstack([read_rows(s["adaptive_state"], k, k + 1).T for k in (first, rows - 1)])
    gains = loop.fused.controller.unpack_adaptive_state(gains_at)
    gain_drift = {}
    for name in ("K_I", "K_pf", "K_pp", "d_p", "d_f"):
        series = gains[name][0, 0]  # l = j = 1: the scalar gain at the two samples
        gain_drift[name] = {"end_of_first_window": float(series[0]), "end": float(series[1])}
    period = 2 * math.pi / scenario.trajectory.omega[0]
    t_end = run.sim_time_s
    phases = [math.ceil(p / h - 1e-6) for p in np.arange(0.0, t_end, period)]  # θ(0), then once per period
    phases = [k for k in phases if k < rows]
    theta = np.vstack([read_rows(s["theta"], k, k + 1) for k in phases])
    full = compute_metrics(run, settle_time=scenario.settle_time, effort_limits=loop.arm.effort_limits)
    windows = _windows(run, window)
    log_bytes = sum(f.stat().st_size for f in run.log_folder.glob("*.npy"))
    start = time.perf_counter()
    write_npz(logs / "sim1b_proposed.npz", run.signals)
    npz_wall = time.perf_counter() - start
    npz_bytes = (logs / "sim1b_proposed.npz").stat().st_size
    return {
        "metrics_every_sample": {
            k: full[k] for k in ("max_abs_Ep", "max_abs_Ef_after_0.1s", "rms_Ef_after_0.1s")
        },
        "duration_s": duration,
        "leakage_per_s": leakage,
        "log_decimation": scenario.simulator.log_decimation,
        "stored_rows": rows,
        "status": run.status,
        "stopped_at_s": run.stopped_at_s,
        "wall_time_s": wall,
        "realtime_factor": run.sim_time_s / wall,
        "peak_rss_after_run_mb": peak_run,
        "peak_rss_mb": _peak_mb(),
        "log_files_mb": log_bytes / 1e6,
        "npz_mb": npz_bytes / 1e6,
        "npz_write_s": npz_wall,
        "windows": windows,
        "gains": gain_drift,
        "theta_at_phase": {
            "times_s": [k * h for k in phases],
            "first": theta[0].tolist(),
            "last": theta[-1].tolist(),
            "max_change_rad": float(np.abs(theta - theta[0]).max()),
        },
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m rrc_drake.endurance", description=__doc__.splitlines()[0]
    )
    parser.add_argument(
        "--duration", type=float, nargs="+", default=[600.0], help="simulated times [s] (default 600)"
    )
    parser.add_argument("--window", type=float, default=60.0, help="metrics window [s] (default 60)")
    parser.add_argument("--leakage", type=float, default=0.05, help="σ of the leakage case [1/s] (0: none)")
    parser.add_argument("--out", type=Path, default=Path("out"), help="output folder (default out)")
    parser.add_argument("--keep-logs", action="store_true", help="keep the runs' logs in OUT/endurance-logs")
    parser.add_argument("--case", type=float, default=None, help=argparse.SUPPRESS)  # a child process
    parser.add_argument("--logs", type=Path, default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.case is not None:
        print(json.dumps(run_case(args.duration[0], args.case, args.window, args.logs)))
        return 0
    results = []
    args.out.mkdir(parents=True, exist_ok=True)
    warm_up = _warm_up(args.out / "endurance-logs" / "warm-up", args.window)
    print(_warm_up_summary(warm_up), flush=True)
    for duration in args.duration:
        for leakage in (0.0, args.leakage) if args.leakage else (0.0,):
            logs = args.out / "endurance-logs" / f"sim1b_{duration:g}s_leakage_{leakage:g}"
            shutil.rmtree(logs, ignore_errors=True)
            cmd = [sys.executable, "-m", "rrc_drake.endurance", "--duration", str(duration)]
            cmd += ["--window", str(args.window), "--case", str(leakage), "--logs", str(logs)]
            try:
                result = _child(cmd)
            finally:
                if not args.keep_logs:
                    shutil.rmtree(logs, ignore_errors=True)
            results.append(result)
            print(_summary(result), flush=True)
    if not args.keep_logs:
        shutil.rmtree(args.out / "endurance-logs", ignore_errors=True)
    (args.out / "endurance.json").write_text(json.dumps({"warm_up": warm_up, "cases": results}, indent=2))
    return 0


def _child(cmd: list[str]) -> dict:
    """Runs one case's process; its result (the last line it prints)."""
    done = subprocess.run(cmd, check=True, capture_output=True, text=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def _warm_up(logs: Path, window: float) -> dict:
    """The warm-up case (module docstring) in its own process: whether numba's cache was cold (it compiled
    the kernels then), its peak memory and its wall time."""
    cold = cache_is_cold()
    cmd = [sys.executable, "-m", "rrc_drake.endurance", "--duration", str(WARM_UP_S)]
    cmd += ["--window", str(window), "--case", "0", "--logs", str(logs)]
    start = time.perf_counter()
    try:
        result = _child(cmd)
    finally:
        shutil.rmtree(logs, ignore_errors=True)
    return {
        "duration_s": WARM_UP_S,
        "numba_cache_was_cold": cold,
        "peak_rss_mb": result["peak_rss_mb"],
        "wall_time_s": time.perf_counter() - start,
    }


def _warm_up_summary(w: dict) -> str:
    what = "cold: numba compiled the kernels" if w["numba_cache_was_cold"] else "warm: loaded from it"
    return (
        f"warm-up, {w['duration_s']:g} s: numba's cache {what}; peak {w['peak_rss_mb']:.0f} MB "
        f"(a first run's peak if cold), {w['wall_time_s']:.0f} s wall"
    )


def _summary(r: dict) -> str:
    worst = [w["max_abs_Ep_m"] * 1e3 for w in r["windows"]]
    every, K_I = r["metrics_every_sample"], r["gains"]["K_I"]
    return (
        f"{r['duration_s']:g} s, leakage {r['leakage_per_s']:g}/s: {r['status']}, peak "
        f"{r['peak_rss_mb']:.0f} MB ({r['peak_rss_after_run_mb']:.0f} MB after the run), "
        f"{r['wall_time_s']:.0f} s wall ({r['realtime_factor']:.1f}x); {r['stored_rows']} rows of logs, "
        f"{r['log_files_mb']:.0f} MB of .npy, npz {r['npz_mb']:.0f} MB in {r['npz_write_s']:.0f} s; "
        f"max|E_p| per window {worst[0]:.3g} … {worst[-1]:.3g} mm; K_I {K_I['end_of_first_window']:.4g} → "
        f"{K_I['end']:.4g}; θ drift at equal phase {r['theta_at_phase']['max_change_rad']:.3g} rad; every "
        f"sample: max|E_p| {every['max_abs_Ep'] * 1e3:.3g} mm, max|E_f| after 0.1 s "
        f"{every['max_abs_Ef_after_0.1s']:.3g} N"
    )


if __name__ == "__main__":
    sys.exit(main())
