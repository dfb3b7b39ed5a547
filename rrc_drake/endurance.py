"""Endurance: sim1b's motion for 10 minutes, in bounded memory, with the adaptive gains' slow drift measured.

``python -m rrc_drake.endurance --duration 600 --out DIR`` (``make endurance``) runs sim1b's scenario (the
cosine profile keeps oscillating: x_d(t) = 2.8 − 0.8 cos(1.25 t)) with the proposed controller, in the fast
configuration with ``simulator.log_decimation`` = 100 (the run's metrics come from every sample; the stored
logs, and so the per-window maxima and the gain and pose series below, from every 100th: 0.1 s), once with
the paper's law and once with the σ-modification (``leakage``)
on laws (4) and (5). Each case runs in its own Python process, so its peak
resident memory (``ru_maxrss``) is its own. Written to ``DIR/endurance.json`` and printed:

- peak memory [MB] and wall time;
- per window of ``--window`` seconds: max |E_p|, max |E_f|, max ‖T‖ (growth of error would show here);
- the drift of the adaptive gains: K_I, K_pf, K_pp and d_p at the end of the first and of the last window;
- the drift of the self-motion: θ at the same phase of the motion (every period 2π/ω) across the run.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from rrc_drake import EXAMPLES_DIR
from rrc_drake.diagrams.closed_loop import MakeClosedLoop, SimulateClosedLoop
from rrc_drake.diagrams.scenario import FAST_SIMULATOR, LoadScenario
from rrc_drake.metrics import compute_metrics


def _windows(t: np.ndarray, values: dict[str, np.ndarray], window: float) -> list[dict]:
    out = []
    for start in np.arange(0.0, t[-1], window):
        sel = (t >= start) & (t < start + window)
        row = {"t0_s": float(start)}
        row.update({key: float(np.abs(v[sel]).max()) for key, v in values.items()})
        out.append(row)
    return out


def run_case(duration: float, leakage: float, window: float) -> dict:
    """One endurance run in this process (see the module docstring)."""
    scenario = LoadScenario(filename=EXAMPLES_DIR / "sim1b.yaml")
    scenario.duration = duration
    scenario.simulator = dataclasses.replace(FAST_SIMULATOR, log_period=1e-3, log_decimation=100)
    config = scenario.controllers["proposed"]
    config.position.leakage = leakage
    config.force.leakage = leakage
    loop = MakeClosedLoop(scenario, "proposed", fused=True)
    start = time.perf_counter()
    run = SimulateClosedLoop(loop, scenario)
    wall = time.perf_counter() - start
    s = run.signals
    gains = loop.fused.controller.UnpackAdaptiveState(s["adaptive_state"].T)
    first = int(np.searchsorted(s["t"], window)) - 1
    gain_drift = {}
    for name in ("K_I", "K_pf", "K_pp", "d_p", "d_f"):
        series = gains[name][0, 0]  # l = j = 1: the scalar gain per logged sample
        gain_drift[name] = {"end_of_first_window": float(series[first]), "end": float(series[-1])}
    omega = scenario.trajectory.omega[0]
    period = 2 * math.pi / omega
    phases = np.searchsorted(run.t, np.arange(0.0, run.t[-1], period))  # θ(0), then once per period
    theta = s["theta"][phases]
    full = compute_metrics(run, settle_time=scenario.settle_time, effort_limits=loop.arm.effort_limits)
    return {
        "metrics_every_sample": {
            k: full[k] for k in ("max_abs_Ep", "max_abs_Ef_after_0.1s", "rms_Ef_after_0.1s")
        },
        "duration_s": duration,
        "leakage_per_s": leakage,
        "status": run.status,
        "stopped_at_s": run.stopped_at_s,
        "wall_time_s": wall,
        "realtime_factor": run.sim_time_s / wall,
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
        "windows": _windows(
            run.t,
            {
                "max_abs_Ep_m": s["E_p"][:, 0],
                "max_abs_Ef_N": s["E_f"][:, 0],
                "max_torque_norm": np.linalg.norm(s["T"], axis=1),
            },
            window,
        ),
        "gains": gain_drift,
        "theta_at_phase": {
            "times_s": run.t[phases].tolist(),
            "first": theta[0].tolist(),
            "last": theta[-1].tolist(),
            "max_change_rad": float(np.abs(theta - theta[0]).max()),
        },
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m rrc_drake.endurance", description=__doc__.splitlines()[0]
    )

    parser.add_argument("--duration", type=float, default=600.0, help="simulated time [s] (default 600)")
    parser.add_argument("--window", type=float, default=60.0, help="metrics window [s] (default 60)")
    parser.add_argument("--leakage", type=float, default=0.05, help="σ of the leakage case [1/s]")
    parser.add_argument("--out", type=Path, default=Path("out"), help="output folder (default out)")
    parser.add_argument("--case", type=float, default=None, help=argparse.SUPPRESS)  # a child process
    args = parser.parse_args(argv)
    if args.case is not None:
        print(json.dumps(run_case(args.duration, args.case, args.window)))
        return 0
    results = []
    for leakage in (0.0, args.leakage):
        cmd = [sys.executable, "-m", "rrc_drake.endurance", "--duration", str(args.duration)]
        cmd += ["--window", str(args.window), "--case", str(leakage)]
        done = subprocess.run(cmd, check=True, capture_output=True, text=True)
        result = json.loads(done.stdout.strip().splitlines()[-1])
        results.append(result)
        worst = [w["max_abs_Ep_m"] * 1e3 for w in result["windows"]]
        print(
            f"leakage {leakage:g}/s: {result['status']}, peak {result['peak_rss_mb']:.0f} MB, "
            f"{result['wall_time_s']:.0f} s wall ({result['realtime_factor']:.1f}x); max|E_p| per window "
            f"{worst[0]:.3g} … {worst[-1]:.3g} mm; K_I {result['gains']['K_I']['end_of_first_window']:.4g} → "
            f"{result['gains']['K_I']['end']:.4g}; θ drift at equal phase "
            f"{result['theta_at_phase']['max_change_rad']:.3g} rad; every sample: max|E_p| "
            f"{result['metrics_every_sample']['max_abs_Ep'] * 1e3:.3g} mm, max|E_f| after 0.1 s "
            f"{result['metrics_every_sample']['max_abs_Ef_after_0.1s']:.3g} N",
            flush=True,
        )
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "endurance.json").write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
