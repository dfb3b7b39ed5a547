"""Parameter sweeps: a scenario over a grid of overrides, each run a separate simulation, on dask.distributed.

Why: the paper's claims rest on three runs; how they hold up under a heavier payload, a stiffer wall,
sensor noise or another map or ρ needs hundreds of runs. They are independent, so they are spread over
worker processes (a laptop's cores or a cluster's nodes) and every finished run is kept: a sweep that
stops (Ctrl-C, a killed worker, a node lost) resumes where it stopped.

How::

    rrc-drake sweep SWEEP.yaml --out DIR [--workers N | --scheduler ADDRESS] [--force] [--dry-run] [--bench]
    python -m rrc_drake.sweep SWEEP.yaml --out DIR ...        # the same

A sweep file (paths relative to it)::

    name: robustness
    scenario: ../sim1b.yaml          # the scenario every run starts from
    controllers: [proposed, wp]      # of the scenario's (default: all)
    grid:                            # dotted scenario field → values; runs their Cartesian product
      plant.wall.stiffness: [5.0e3, 1.0e4, 2.0e4, 4.0e4]
      plant.payload.mass: [0.0, 2.5, 5.0]
    cases:                           # explicit override sets, run beside the grid (or instead of it)
      - {controllers.wp.rho: 0.1, plant.gravity.1: 0.0}
    overrides: {duration: 1.0}       # applied to every run, before its grid point or case
    seeds: [1, 2, 3]                 # sensors.seed; every point runs once per seed
    max_runs: 10000                  # the most runs the sweep may have (default 10 000, at most 1e6)
    scheduler_timeout_s: 30.0        # how long --scheduler may take to answer (default 30 s)

An override sets a field of the scenario's YAML document at its dotted path, creating mappings as needed
(``controllers.wp.rho``; a part that meets a list is an index: ``plant.gravity.1``); the key ``scenario``
picks another scenario file for that run. The document is loaded as ``rrc-drake simulate`` loads a file
(``LoadScenario``, ``check_scenario``, θ(0), ``check_plausible``): every run's scenario is checked before the
first run starts, and a bad override exits 2 naming it, e.g. ``rrc-drake: error: sweep grid
'plant.wall.stifness' = 5000.0: scenario: plant.wall.stifness: unknown key; plant.wall has stiffness, ...``.

Each run is (overrides, controller, seed). Workers get its scenario text, the controller's name and the seed
and run ``rrc-drake simulate``'s fused configuration (:mod:`rrc_drake.sweep.worker`); a row's ``metrics``
are the keys simulate writes to metrics.json for that scenario and controller (w/w_max included).

Outputs in DIR, written as each run finishes (:mod:`rrc_drake.sweep.store`). DIR is new, empty or this
sweep's own (:mod:`rrc_drake.sweep.folder`: ``sweep.json`` holds the spec's hash and every file the sweep
wrote; another spec, files no sweep wrote, or a second sweep at once are refused, exit 2, unless
``--force``, which still never deletes or replaces a file the sweep did not write):

- ``results.jsonl``: one JSON object per run: ``id`` (16 hex digits of the SHA-256 of the canonical JSON
  of the overrides, controller, seed and the scenario document), ``scenario`` (its name), ``overrides``,
  ``controller``, ``seed``, ``status`` ("complete", "diverged": the runtime monitor stopped it, "failed": an
  exception or its worker died twice, its one-line message in ``error``), ``metrics``, ``error``,
  ``wall_time_s`` (the task, in the worker). Rerunning the same command skips the complete and diverged
  runs and retries the failed ones; lines that are not rows (torn, edited, not UTF-8) are moved to
  ``results.rejected.jsonl`` and their runs redone.
- at the end (:mod:`rrc_drake.sweep.report`): ``results.csv`` (flat), ``summary.md`` (counts by status,
  per controller min/median/max of the main metrics, per variable the medians at each value) and
  ``figures/<variable>.png``, each written atomically.

Exit status (:mod:`rrc_drake.sweep.cli`): 0 every run as its scenario documents; 1 failed runs or no
scheduler/worker (outside the input); 2 bad input before any cluster; 3 a run diverged unexpectedly; 130
Ctrl-C or SIGTERM (finished runs kept; the same command resumes). docs/reliability.md has the guarantees.

Clusters: by default a LocalCluster of N single-threaded worker processes (N = the CPU count). To run on
SLURM, start a cluster with dask-jobqueue (not a dependency of rrc-drake) and pass its scheduler, or use
the Python API; the workers need rrc-drake installed and the scenario's model files at the same paths::

    from dask_jobqueue import SLURMCluster
    from distributed import Client
    from rrc_drake.sweep import load_sweep, run_sweep

    cluster = SLURMCluster(cores=1, processes=1, memory="2GB", walltime="02:00:00")
    cluster.scale(jobs=64)                 # 64 single-core jobs, one worker each
    client = Client(cluster)               # or: rrc-drake sweep S.yaml --out DIR --scheduler <address>
    run_sweep(load_sweep("examples/sweeps/robustness.yaml"), Path("out/robustness"), client=client)

A job: may import every layer below the jobs (hardware, figures and down); never another job.
"""

from __future__ import annotations

from pathlib import Path

from rrc_drake.sweep.cli import main
from rrc_drake.sweep.spec import Run, Sweep, SweepError, expand, load_sweep

__all__ = ["Run", "Sweep", "SweepError", "expand", "load_sweep", "main", "run_sweep"]


def run_sweep(sweep: Sweep, out: Path, **options):
    """:func:`rrc_drake.sweep.engine.run_sweep` (imported when called: it needs dask.distributed)."""
    from rrc_drake.sweep.engine import run_sweep as run

    return run(sweep, Path(out), **options)
