"""How well the sweep engine scales: the same sweep with 1 and with N workers.

Each pass runs the whole sweep into a fresh temporary folder on a new LocalCluster; the worker counts take
turns, several times, and the fastest pass of each is reported (all of them are in bench.json). Timed is
the run phase (from submitting the runs to the last row written); the cluster's start and the scenario
checks are reported beside it, and so is the machine's load average (other processes take cores from the
workers: on a busy machine the runs themselves get slower, which the speedup shows). The engine overhead
per run is the worker time not spent in runs, (workers × run phase − Σ task times) / runs: for one worker
exactly the run phase minus the runs' own times, per run; it covers scheduling, transfers, writing rows
and workers idle at the end of the sweep. As a reference, the same runs also go through a plain process
pool of as many processes (no scheduler, no rows): its speedup is what the machine's free cores allow.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from rrc_drake.sweep.engine import SweepOutcome, run_sweep
from rrc_drake.sweep.folder import SweepFolder, spec_sha256
from rrc_drake.sweep.spec import Sweep, expand
from rrc_drake.sweep.worker import prepare_worker, run_one

__all__ = ["bench_sweep", "format_bench"]


def _pass(sweep: Sweep, workers: int) -> SweepOutcome:
    with tempfile.TemporaryDirectory(prefix="rrc-drake-sweep-bench-") as tmp:
        return run_sweep(sweep, Path(tmp) / "out", workers=workers, progress=False)


def _numbers(outcome: SweepOutcome) -> dict:
    runs = max(outcome.ran, 1)
    overhead = (outcome.workers * outcome.run_phase_s - outcome.run_time_s) / runs
    mean_run = outcome.run_time_s / runs
    return {
        "workers": outcome.workers,
        "runs": outcome.ran,
        "startup_s": outcome.startup_s,
        "validation_s": outcome.validation_s,
        "run_phase_s": outcome.run_phase_s,
        "sum_run_time_s": outcome.run_time_s,
        "mean_run_s": mean_run,
        "overhead_per_run_s": overhead,
        "overhead_fraction": overhead / mean_run if mean_run > 0 else None,
        "counts": outcome.counts,
        # The machine's 1-minute load average after the pass: other processes take cores from the workers.
        "load_average": os.getloadavg()[0],
    }


def _pool_pass(jobs: list[dict], workers: int) -> tuple[float, float]:
    """Wall time of the same runs in a plain process pool (no scheduler), its processes started and warm:
    what this machine's cores give at that moment, the reference for the engine's speedup."""
    with ProcessPoolExecutor(
        workers, mp_context=multiprocessing.get_context("spawn"), initializer=prepare_worker
    ) as pool:
        list(pool.map(time.sleep, [0.5] * workers))  # every process started (and warmed up) first
        start = time.perf_counter()
        results = list(pool.map(run_one, jobs))
        return time.perf_counter() - start, sum(r["wall_time_s"] for r in results)


def bench_sweep(
    sweep: Sweep,
    workers: tuple[int, ...] = (1, 2),
    out: Path | str | None = None,
    repeats: int = 3,
    force: bool = False,
) -> dict:
    """Runs ``sweep`` ``repeats`` times per worker count on the engine, each followed by the same runs in a
    plain pool of as many processes, the worker counts interleaved; keeps the fastest pass of each (on a
    shared machine the others measure its other users). Returns (and writes ``out``/bench.json) the numbers,
    every pass included."""
    runs = expand(sweep)
    folder = None
    if out is not None:  # checked first: bench.json is written only where a sweep may write it
        folder = SweepFolder(out, force)
        folder.check(spec_sha256(sweep, runs), ["bench.json"])
    jobs = [{"id": r.id, "yaml": r.yaml, "controller": r.controller, "seed": r.seed} for r in runs]
    every: list[dict] = []
    for _ in range(repeats):
        for n in workers:
            every.append(_numbers(_pass(sweep, n)))
            every[-1]["pool_s"], every[-1]["pool_sum_run_time_s"] = _pool_pass(jobs, n)
    passes = []
    for n in workers:
        mine = [p for p in every if p["workers"] == n]
        best = dict(min(mine, key=lambda p: p["run_phase_s"]))
        best_pool = min(mine, key=lambda p: p["pool_s"])
        best["pool_s"], best["pool_sum_run_time_s"] = best_pool["pool_s"], best_pool["pool_sum_run_time_s"]
        passes.append(best)
    base, pool_base = passes[0]["run_phase_s"], passes[0]["pool_s"]
    for p in passes:
        p["speedup"] = base / p["run_phase_s"] if p["run_phase_s"] > 0 else None
        p["pool_speedup"] = pool_base / p["pool_s"] if p["pool_s"] > 0 else None
    result = {
        "sweep": sweep.name,
        "file": str(sweep.path),
        "repeats": repeats,
        "passes": passes,
        "every": every,
    }
    if folder is not None:
        with folder:
            folder.write_text("bench.json", json.dumps(result, indent=2) + "\n")
    return result


def format_bench(result: dict) -> str:
    lines = [
        f"sweep {result['sweep']}: engine bench, fastest of {result['repeats']} passes each",
        "workers  runs  start [s]  check [s]  run phase [s]  Σ runs [s]  speedup  overhead/run [ms]"
        "  (% of a run) | plain pool [s]  Σ runs [s]  speedup | load",
    ]
    for p in result["passes"]:
        frac = p["overhead_fraction"]
        lines.append(
            f"{p['workers']:7d}  {p['runs']:4d}  {p['startup_s']:9.2f}  {p['validation_s']:9.2f}  "
            f"{p['run_phase_s']:13.2f}  {p['sum_run_time_s']:10.2f}  {p['speedup']:6.2f}×  "
            f"{1e3 * p['overhead_per_run_s']:17.1f}  ({'n/a' if frac is None else f'{100 * frac:.1f} %'})"
            f" | {p['pool_s']:14.2f}  {p['pool_sum_run_time_s']:10.2f}  {p['pool_speedup']:6.2f}× |"
            f" {p['load_average']:.1f}"
        )
    return "\n".join(lines)
