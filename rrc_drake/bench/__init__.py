"""Benchmark: the cost of one controller update, real-time factors of whole runs, and where the time goes.

``rrc-drake bench --out DIR`` (or ``python -m rrc_drake.bench --out DIR``) writes ``DIR/bench.json`` and
prints a table. Every number is wall time on this machine (the targets, docs/performance.md, are for 2 cores;
:func:`~rrc_drake.bench.table.targets` lists them, and the table prints each verdict next to its value).

Two configurations of the closed loop are measured (``configuration`` in bench.json):

- **fused** — what ``rrc-drake reproduce`` runs by default: the plant and one
  :class:`~rrc_drake.systems.fused.FusedControlSystem` (``MakeClosedLoop(..., fused=True)``: sensing,
  trajectory, adaptive laws, constraint and map in one periodic discrete update), integrated with
  :data:`FAST_SIMULATOR`. The top-level ``update_us``, ``realtime_factor`` and ``scaling`` (with the
  targets of docs/performance.md) are this configuration's.
- **modular** — the modular configuration (one Drake system per signal, ``MakeClosedLoop(...)``), what
  ``reproduce --modular`` runs with the scenarios' own simulator settings. Its numbers are under
  ``modular`` with the same sub-structure: ``update_us``, ``realtime_factor`` (with :data:`FAST_SIMULATOR`,
  so that the difference to the fused configuration is the fusion alone), ``scaling``, and
  ``realtime_factor_reference`` (the scenarios' own settings, as ``--modular`` runs it).

Both give bit-identical signals at the same simulator settings.

**update_us** — one controller update on the accurate continuous plant, for the proposed map (16) (sim1b),
WP (27) (sim1b) and the constrained map (18) with the absolute-angle manipulability objective (sim2). One
update is everything the control subsystem does at a sample t_k. In the fused configuration: the fused
system's discrete update (reading the plant state and contact results, the trajectory, the adaptive laws,
the constraint, the map) and its held output T. In the modular configuration: the periodic discrete update of
every adaptive controller (which pulls its inputs through the ports: the desired trajectory, the task-space
and force sensors, the kinematic constraint, and so the plant's contact results), the zero-order holds'
sampling of the joint state (and of ∂g/∂θ), and the F→T map's output T that the plant then reads. Method:

1. simulate the scenario once with the modular configuration and its own (reference-accuracy) simulator
   settings, logging the plant state x(t_k) at every sample;
2. on a fresh context of the diagram of each configuration, for every sample k in order: set t_k and x(t_k)
   (this invalidates every cache, as an integration step does), then time
   ``diagram.CalcForcedDiscreteVariableUpdate`` (the control systems declare their periodic update also as
   a forced update: the same callback) [+ the ∂g/∂θ hold's sampling (modular, map (18))] +
   ``context.SetDiscreteState`` + ``T.Eval`` (the fused system's "T", or the modular F→T map's). In the
   modular configuration the joint-state hold is set to x(t_k) with the sample, untimed (the simulator's
   ZeroOrderHold update is a C++ copy of that same vector). The discrete state is carried from sample to
   sample, so the controllers' adaptive states follow the reference run exactly (both configurations
   compute the same T_k from the same x(t_k)).
3. median and 95th percentile over the samples (the first ``WARMUP`` are dropped); the pass with the smallest
   median of ``repeats`` passes is reported (the others were disturbed by other load).

Python drives the state application here (and, modular, the ∂g/∂θ hold's sampling), which the simulator does
in C++, so the numbers slightly overstate the cost inside a simulation.

**realtime_factor** — simulated time / wall time of whole runs (:func:`simulate_closed_loop`, as ``reproduce``
runs them, loggers and all) of sim1b proposed and WP, sim2 proposed and WP, and the Panda on the table
(``examples/panda_table.yaml``, "proposed"; best of ``repeats``). ``realtime_factor.plant_only_sim1b``: the
plant alone, with a ZeroOrderHold at the controller period replaying the logged torques of the fused sim1b
proposed run, same integrator settings (no Python system; best of ``repeats``), and
**closed_loop_vs_plant_sim1b** = realtime_factor.sim1b_proposed / realtime_factor.plant_only_sim1b (the
wall time of the plant alone over that of the closed loop: 1 if the controller cost nothing).

**jit_compile_s** — the first run's compile time from a cold numba cache: the first fused sim1b run (one
controller period, with the import of the project) in a subprocess with ``NUMBA_CACHE_DIR`` a fresh
temporary folder, minus the same on the cache it filled (:mod:`rrc_drake.bench.jit`; both under
``profile.jit_compile``). The project's own cache is not touched.

**scaling** — the update cost of generated planar n-link arms (:func:`~rrc_drake.models.write_planar_arm_urdf`
with the paper's link parameters: 1 m, 10 kg, damping 40 N·m·s) on sim1b's tip-tracking task (x_d from 2 m,
A0 = 0.8 m, ω = 1.25 rad/s, P_d = 10 N) for ``scaling_duration`` seconds, from the folded pose
θ(0) = [α, −2α, 2α, −2α, …] with cos α = 2/n (absolute link angles ±α, tip at (2, 0) on the wall; for n = 4
the paper's pose). The constrained controller (ρ = 0.1, absolute-angle manipulability, basis (24)) starts at
the optimal configuration (29) at the start of the task, found from the folded pose (as Simulation 2 does),
or at the folded pose where that search does not get ‖g‖ below 1e-6.

**fused_vs_modular** — for each timed run, the metrics of :func:`rrc_drake.metrics.compute_metrics` of
the fused run (:data:`FAST_SIMULATOR`) against those of the modular configuration at the scenario's own
settings: the relative difference |fused − modular| / |modular| of every float metric except the wall
and simulated times (the "after" metrics from each scenario's settle time), the worst of them, and whether
it is within ``FAST_TOLERANCE`` (0.5 % on proposed runs, 3 % on WP runs); the table says which runs pass.
Skipped (null) with ``reference_runs=False`` (``--quick``: the runs are too short for the metrics after the
settle time).

**profile** — for each of the three updates of the modular configuration: the median cost of each stage, timed
separately on the same samples (reference signals, task-space sensing, force sensing, kinematic constraint,
adaptive laws, holds, map) and the stage that dominates (stages exist only there); the top cProfile entries
per update of both configurations (``cprofile_top.fused``, ``cprofile_top.modular``); for each timed run of
both configurations, the split of its wall time into plant integration (a C++-only diagram: the same plant
driven by the run's logged torques through a ZeroOrderHold at the controller period, same integrator
settings), controller updates (samples × median update) and the rest (loggers, event dispatch, the chunked
stop check).

Structure: :data:`~rrc_drake.bench.measurements.MEASUREMENTS` is the benchmark, a list of named
measurements (update_us, realtime_factor, realtime_factor.plant_only_sim1b, closed_loop_vs_plant_sim1b,
profile.runs, fused_vs_modular, scaling, jit_compile_s), each a short function of the shared
:class:`~rrc_drake.bench.context.Bench` returning the bench.json paths it declares; :func:`run_benchmark`
runs them in order. Modules: ``settings`` (cases, targets), ``timers`` (one update), ``runs`` (whole runs,
the plant alone, run comparison), ``scaling``, ``jit``, ``context`` (the shared state, bench.json's layout),
``measurements``, ``table`` (the printed report), ``runner`` (:func:`run_benchmark`, :func:`main`).

A job: may import every layer below the jobs (hardware, figures and down); never another job.
"""

from rrc_drake.bench.context import QUICK, Bench, BenchConfig
from rrc_drake.bench.measurements import MEASUREMENTS, Measurement, measurement_named, run_measurements
from rrc_drake.bench.runner import finite_json, main, run_benchmark
from rrc_drake.bench.runs import compare_runs, plant_only_wall_time, time_run, with_simulator
from rrc_drake.bench.scaling import folded_pose, optimal_pose, scaling_scenario
from rrc_drake.bench.settings import (
    CLOSED_LOOP_VS_PLANT_TARGET,
    CONFIGURATIONS,
    EXAMPLES,
    FAST_SIMULATOR,
    FAST_TOLERANCE,
    JIT_COMPILE_TARGET_S,
    RTF_TARGET,
    RUN_CASES,
    SCALING_CONTROLLERS,
    SCALING_N,
    SCALING_TARGET,
    SCALING_TARGET_CONTROLLER,
    UNCOMPARED_METRICS,
    UPDATE_CASES,
    UPDATE_TARGET_US,
    WARMUP,
    describe_settings,
)
from rrc_drake.bench.table import Target, format_table, scaling_ratio, targets, verdict
from rrc_drake.bench.timers import FusedUpdateTimer, UpdateTimer, update_stats, update_timers

__all__ = [
    "CLOSED_LOOP_VS_PLANT_TARGET",
    "CONFIGURATIONS",
    "EXAMPLES",
    "FAST_SIMULATOR",
    "FAST_TOLERANCE",
    "JIT_COMPILE_TARGET_S",
    "MEASUREMENTS",
    "QUICK",
    "RTF_TARGET",
    "RUN_CASES",
    "SCALING_CONTROLLERS",
    "SCALING_N",
    "SCALING_TARGET",
    "SCALING_TARGET_CONTROLLER",
    "UNCOMPARED_METRICS",
    "UPDATE_CASES",
    "UPDATE_TARGET_US",
    "WARMUP",
    "Bench",
    "BenchConfig",
    "FusedUpdateTimer",
    "Measurement",
    "Target",
    "UpdateTimer",
    "compare_runs",
    "describe_settings",
    "finite_json",
    "folded_pose",
    "format_table",
    "main",
    "measurement_named",
    "optimal_pose",
    "plant_only_wall_time",
    "run_benchmark",
    "run_measurements",
    "scaling_ratio",
    "scaling_scenario",
    "targets",
    "time_run",
    "update_stats",
    "update_timers",
    "verdict",
    "with_simulator",
]
