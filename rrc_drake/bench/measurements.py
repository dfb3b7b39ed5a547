"""The benchmark as a list of named measurements (:data:`MEASUREMENTS`), run in order by
:func:`run_measurements`. Each is a function of the shared :class:`~rrc_drake.bench.context.Bench` that
returns {dotted bench.json path: value} for the paths it declares (``Measurement.keys``)."""

from __future__ import annotations

import subprocess
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from rrc_drake import EXAMPLES_DIR
from rrc_drake.bench.context import Bench, TimedRun, get, put
from rrc_drake.bench.jit import cold_compile_time
from rrc_drake.bench.runs import compare_runs, plant_only_wall_time, time_run, with_simulator
from rrc_drake.bench.scaling import optimal_pose, scaling_scenario
from rrc_drake.bench.settings import (
    CONFIGURATIONS,
    FAST_SIMULATOR,
    FAST_TOLERANCE,
    FIXED_STEP_MARGIN,
    INTEGRATOR_TOLERANCE,
    INTEGRATORS,
    PLANT_ONLY_RUN,
    RUN_CASES,
    SCALING_CONTROLLERS,
    UPDATE_CASES,
    conf_key,
    describe_settings,
    fast_tolerance,
)
from rrc_drake.bench.timers import update_stats, update_timers
from rrc_drake.diagrams.initial_pose import initial_configuration
from rrc_drake.scenario.loading import LoadScenario
from rrc_drake.scenario.schema import FIXED_STEP_INTEGRATORS, Scenario


@dataclass(frozen=True)
class Measurement:
    """A named measurement: ``measure(bench)`` returns values for (some of) ``keys``, the dotted bench.json
    paths it fills; ``requires`` names the measurements whose results it reads (run first)."""

    name: str
    measure: Callable[[Bench], dict[str, Any]]
    keys: tuple[str, ...]
    requires: tuple[str, ...] = ()


def _paths(prefixes: Iterable[str], names: Iterable[str]) -> tuple[str, ...]:
    names = tuple(names)
    return tuple(f"{p}.{n}" for p in prefixes for n in names)


UPDATE_KEYS = tuple(k for k, _, _ in UPDATE_CASES)
RUN_KEYS = tuple(k for k, _, _ in RUN_CASES)
SCALING_KEYS = ("n", *(f"{c}_us" for c in SCALING_CONTROLLERS))


def _rtf(sim_s: float, wall_s: float) -> float:
    """Simulated time / wall time [×]."""
    return float(sim_s / max(wall_s, 1e-12))


def measure_update_costs(bench: Bench) -> dict[str, Any]:
    """update_us of both configurations (median, p95 of the best pass); for each update the stages of the
    modular configuration (and the dominant one) and the top cProfile entries of both configurations."""
    cfg, out = bench.config, {}
    for key, scen, controller in UPDATE_CASES:
        timers = update_timers(bench.scenarios[scen], controller, bench.theta0[scen], bench.log)
        for c, timer in timers.items():
            out[conf_key(c, f"update_us.{key}")] = update_stats(
                timer.time_updates(cfg.repeats, cfg.update_samples)
            )
            out[f"profile.cprofile_top.{c}.{key}"] = timer.cprofile(cfg.profile_samples)
        stages = timers["modular"].time_stages(cfg.profile_samples)  # type: ignore[attr-defined]
        out[f"profile.stages_us.{key}"] = stages
        out[f"profile.dominant_stage.{key}"] = max(stages, key=stages.get)
    return out


def measure_realtime_factors(bench: Bench) -> dict[str, Any]:
    """Simulated / wall time of the whole runs of RUN_CASES (:func:`simulate_closed_loop`, loggers and all) at
    the fast simulator settings, both configurations, best of ``repeats``; the runs are kept for later."""
    out = {}
    for key, scen, controller in RUN_CASES:
        s = with_simulator(bench.scenarios[scen], FAST_SIMULATOR, bench.config.run_duration)
        for c in CONFIGURATIONS:
            loop, run = time_run(s, controller, bench.theta0[scen], bench.config.repeats, fused=c == "fused")
            bench.runs[c][key] = TimedRun(s, loop, run)
            out[conf_key(c, f"realtime_factor.{key}")] = _rtf(run.sim_time_s, run.wall_time_s)
    return out


def measure_plant_only(bench: Bench) -> dict[str, Any]:
    """The plant alone, with a ZeroOrderHold replaying each fast run's logged torques, same integrator
    settings (best of ``repeats``; kept for profile.runs); the real-time factor of sim1b proposed's."""
    for key, timed in bench.runs["fused"].items():  # the same torques in both configurations
        walls = [
            plant_only_wall_time(timed.loop, timed.scenario, timed.run.t, timed.run.signals["T"])
            for _ in range(max(1, bench.config.repeats))
        ]
        bench.plant_s[key] = min(walls)
    run = bench.runs["fused"][PLANT_ONLY_RUN].run
    sim_s = float(run.t[-1]) if len(run.t) else 0.0
    return {"realtime_factor.plant_only_sim1b": _rtf(sim_s, bench.plant_s[PLANT_ONLY_RUN])}


def measure_closed_loop_vs_plant(bench: Bench) -> dict[str, Any]:
    """realtime_factor.sim1b_proposed / realtime_factor.plant_only_sim1b (1: the controller costs nothing)."""
    rtf = bench.result["realtime_factor"]
    return {"closed_loop_vs_plant_sim1b": rtf["sim1b_proposed"] / rtf["plant_only_sim1b"]}


def _update_case(run_key: str) -> str | None:
    """The update case of the same scenario and controller as the run ``run_key`` (None: not timed)."""
    _, scen, controller = next(case for case in RUN_CASES if case[0] == run_key)
    return next((u for u, sc, c in UPDATE_CASES if sc == scen and c == controller), None)


def measure_run_split(bench: Bench) -> dict[str, Any]:
    """profile.runs: each timed run's wall time split into plant integration (the plant alone), controller
    updates (samples × median update) and the rest (loggers, event dispatch, the chunked stop check)."""
    out = {}
    for c in CONFIGURATIONS:
        for key, timed in bench.runs[c].items():
            run, plant_s, update = timed.run, bench.plant_s[key], _update_case(key)
            stats = None if update is None else get(bench.result, conf_key(c, f"update_us.{update}"), None)
            update_s = None if stats is None else len(run.t) * 1e-6 * stats["median"]
            entry = {
                "wall_s": float(run.wall_time_s),
                "sim_s": float(run.sim_time_s),
                "plant_integration_s": float(plant_s),
                "controller_updates_s": None if update_s is None else float(update_s),
                "other_s": None if update_s is None else float(run.wall_time_s - plant_s - update_s),
            }
            if run.terminated_early:
                entry["terminated_early"] = run.terminated_early
            out[f"profile.runs.{c}.{key}"] = entry
    return out


def measure_fused_vs_modular(bench: Bench) -> dict[str, Any]:
    """The modular configuration at the scenarios' own settings (diagram.realtime_factor_reference) and the
    fast
    runs' metrics against its (null without reference runs: ``--quick``)."""
    if not bench.config.reference_runs:
        return {"fused_vs_modular": None}
    out, comparisons = {}, {}
    for key, scen, controller in RUN_CASES:
        s = bench.scenarios[scen]
        _, run = time_run(s, controller, bench.theta0[scen], 1)
        out[f"modular.realtime_factor_reference.{key}"] = _rtf(run.sim_time_s, run.wall_time_s)
        bench.references[key] = run
        comparisons[key] = compare_runs(
            bench.runs["fused"][key].run, run, fast_tolerance(controller), settle_time=s.settle_time
        )
    worst = max(comparisons, key=lambda k: comparisons[k]["worst_rel_diff"])
    out["fused_vs_modular"] = {
        "fused": bench.result["configuration"]["fused"],
        "reference": f"modular configuration, the scenarios' own settings ({bench.reference_settings})",
        "tolerance": FAST_TOLERANCE,
        "worst_rel_diff": comparisons[worst]["worst_rel_diff"],
        "worst_run": worst,
        "agree": all(e["agree"] for e in comparisons.values()),
        "runs": comparisons,
    }
    return out


def measure_integrators(bench: Bench) -> dict[str, Any]:
    """The integrator table: for each setting of :data:`INTEGRATORS` and each run of RUN_CASES, the fast
    configuration's real-time factor (best of ``repeats``) and its worst relative metric difference against
    the reference run; ``integrators.chosen``: the fastest setting (least total wall time) within
    :data:`INTEGRATOR_TOLERANCE` on every run (null without reference runs: ``--quick``)."""
    if not bench.config.reference_runs:
        return {"integrators": None}
    table: dict[str, dict] = {}
    for name, settings in INTEGRATORS:
        rows, wall = {}, 0.0
        for key, scen, controller in RUN_CASES:
            s = with_simulator(bench.scenarios[scen], settings, bench.config.run_duration)
            _, run = time_run(s, controller, bench.theta0[scen], bench.config.repeats, fused=True)
            tolerance = fast_tolerance(controller)
            cmp = compare_runs(run, bench.references[key], tolerance, settle_time=s.settle_time)
            rows[key] = {
                "realtime_factor": _rtf(run.sim_time_s, run.wall_time_s),
                "worst_rel_diff": cmp["worst_rel_diff"],
                "worst_metric": cmp["worst_metric"],
                "within": bool(cmp["worst_rel_diff"] <= tolerance and not run.terminated_early),
            }
            wall += run.wall_time_s
        fixed = settings.integrator in FIXED_STEP_INTEGRATORS or settings.accuracy >= 1.0  # no error control
        table[name] = {
            "settings": describe_settings(settings),
            "wall_s": wall,
            "fixed_step": fixed,
            "runs": rows,
        }
    fastest, chosen = choose_integrator(table)
    return {
        "integrators": {
            "tolerance": INTEGRATOR_TOLERANCE,
            "fastest": fastest,
            "chosen": chosen,
            "settings": table,
        }
    }


def choose_integrator(table: dict[str, dict]) -> tuple[str | None, str | None]:
    """(the fastest setting within the tolerances on every run, the one to use): an error-controlled
    setting unless a fixed step is more than :data:`FIXED_STEP_MARGIN` faster in total wall time, since a
    fixed step holds only for the arms it was measured on (RK2 diverges on the xArm7)."""
    passing = [n for n, e in table.items() if all(r["within"] for r in e["runs"].values())]
    if not passing:
        return None, None
    fastest = min(passing, key=lambda n: table[n]["wall_s"])
    adaptive = [n for n in passing if not table[n]["fixed_step"]]
    if not adaptive:
        return fastest, fastest
    best = min(adaptive, key=lambda n: table[n]["wall_s"])
    keep = table[best]["wall_s"] <= (1.0 + FIXED_STEP_MARGIN) * table[fastest]["wall_s"]
    return fastest, best if keep else fastest


def _scaling_medians(bench: Bench, scenario: Scenario, controller: str) -> dict[str, float]:
    """The median update of ``controller`` on the scaling arm, per configuration (NaN where it fails)."""
    values = dict.fromkeys(CONFIGURATIONS, float("nan"))
    folded = np.asarray(scenario.theta0, dtype=float)
    try:
        q0 = optimal_pose(scenario, folded) if controller == "constrained" else folded
        for c, timer in update_timers(scenario, controller, q0, bench.log).items():
            values[c] = update_stats(timer.time_updates(bench.config.repeats, bench.config.update_samples))[
                "median"
            ]
    except Exception as e:  # a size that fails must not lose the rest of the benchmark
        bench.log(f"  scaling {scenario.name} {controller}: failed: {type(e).__name__}: {e}")
    return values


def measure_scaling(bench: Bench) -> dict[str, Any]:
    """The update cost of generated planar n-link arms (n = ``scaling_n``), both configurations."""
    table = {c: {key: [] for key in SCALING_KEYS} for c in CONFIGURATIONS}
    for n in bench.config.scaling_n:
        s = scaling_scenario(n, bench.out / "models", bench.config.scaling_duration)
        for c in CONFIGURATIONS:
            table[c]["n"].append(int(n))
        for controller in SCALING_CONTROLLERS:
            for c, median in _scaling_medians(bench, s, controller).items():
                table[c][f"{controller}_us"].append(median)
    return {conf_key(c, f"scaling.{key}"): table[c][key] for c in CONFIGURATIONS for key in SCALING_KEYS}


JIT_METHOD = (
    "a subprocess with NUMBA_CACHE_DIR a fresh temporary folder: import rrc_drake + the first fused sim1b "
    "run of one controller period, on the empty cache (cold) and again on the cache it filled (warm); "
    "jit_compile_s = cold − warm (see rrc_drake/bench/jit.py)"
)


def measure_jit_compile(bench: Bench) -> dict[str, Any]:
    """jit_compile_s: the first run's compile time from a cold numba cache (:mod:`rrc_drake.bench.jit`)."""
    try:
        times = cold_compile_time()
    except (RuntimeError, ValueError, OSError, subprocess.TimeoutExpired) as e:
        bench.log(f"  jit_compile_s: failed: {e}")
        return {"jit_compile_s": None, "profile.jit_compile": {"method": JIT_METHOD, "error": str(e)}}
    detail = {"cold_s": times["cold_s"], "warm_s": times["warm_s"], "method": JIT_METHOD}
    return {"jit_compile_s": times["compile_s"], "profile.jit_compile": detail}


def measure_hil(bench: Bench) -> dict[str, Any]:
    """hil_memq: the Panda task (``proposed_hw``) over an in-process memq LCM bus, paced at real time (10 s;
    --quick 0.3 s): the controller update's wall time (p50, p99, max), late cycles and the age of the status
    at each update (rrc_drake.hardware)."""
    from rrc_drake.hardware.hil import run_hil

    scenario = LoadScenario(filename=EXAMPLES_DIR / "panda_table.yaml")
    duration = 0.3 if bench.config.run_duration is not None else 10.0
    run = run_hil(scenario, "proposed_hw", initial_configuration(scenario), duration, realtime_rate=1.0)
    stats = run.controller.stats.summary(run.controller.control.period)
    bench.log(
        f"  hil_memq: {run.status}, {stats['cycles']} cycles, update p50 {stats['update_us_p50']:.0f} µs"
    )
    return {"hil_memq": {**stats, "status": run.status, "sim_time_s": run.sim_time_s}}


#: The benchmark, in the order it runs (later measurements reuse the runs of "realtime_factor").
MEASUREMENTS: tuple[Measurement, ...] = (
    Measurement(
        "update_us",
        measure_update_costs,
        _paths(("update_us", "modular.update_us", "profile.stages_us", "profile.dominant_stage"), UPDATE_KEYS)
        + _paths((f"profile.cprofile_top.{c}" for c in CONFIGURATIONS), UPDATE_KEYS),
    ),
    Measurement(
        "realtime_factor",
        measure_realtime_factors,
        _paths(("realtime_factor", "modular.realtime_factor"), RUN_KEYS),
    ),
    Measurement(
        "realtime_factor.plant_only_sim1b",
        measure_plant_only,
        ("realtime_factor.plant_only_sim1b",),
        requires=("realtime_factor",),
    ),
    Measurement(
        "closed_loop_vs_plant_sim1b",
        measure_closed_loop_vs_plant,
        ("closed_loop_vs_plant_sim1b",),
        requires=("realtime_factor", "realtime_factor.plant_only_sim1b"),
    ),
    Measurement(
        "profile.runs",
        measure_run_split,
        _paths((f"profile.runs.{c}" for c in CONFIGURATIONS), RUN_KEYS),
        requires=("realtime_factor", "realtime_factor.plant_only_sim1b"),
    ),
    Measurement(
        "fused_vs_modular",
        measure_fused_vs_modular,
        ("fused_vs_modular", *_paths(("modular.realtime_factor_reference",), RUN_KEYS)),
        requires=("realtime_factor",),
    ),
    Measurement("integrators", measure_integrators, ("integrators",), requires=("fused_vs_modular",)),
    Measurement("scaling", measure_scaling, _paths(("scaling", "modular.scaling"), SCALING_KEYS)),
    Measurement("jit_compile_s", measure_jit_compile, ("jit_compile_s", "profile.jit_compile")),
    Measurement("hil_memq", measure_hil, ("hil_memq",)),
)


def measurement_named(name: str) -> Measurement:
    """The measurement of :data:`MEASUREMENTS` called ``name``."""
    for m in MEASUREMENTS:
        if m.name == name:
            return m
    raise KeyError(f"no measurement {name!r}; there are {', '.join(m.name for m in MEASUREMENTS)}")


def _with_requirements(names: Sequence[str]) -> list[Measurement]:
    wanted: set[str] = set()

    def add(name: str) -> None:
        if name not in wanted:
            wanted.add(name)
            for r in measurement_named(name).requires:
                add(r)

    for name in names:
        add(name)
    return [m for m in MEASUREMENTS if m.name in wanted]


def run_measurements(bench: Bench, names: Sequence[str] | None = None) -> list[str]:
    """Runs the measurements called ``names`` (default: all) and those they require, in the order of
    :data:`MEASUREMENTS`, filling ``bench.result``; returns the names run.

    Raises:
        ValueError: a measurement returned a path it does not declare (a bug of that measurement).
    """
    chosen = list(MEASUREMENTS) if names is None else _with_requirements(names)
    for m in chosen:
        values = m.measure(bench)
        undeclared = sorted(set(values) - set(m.keys))
        if undeclared:
            raise ValueError(f"measurement {m.name!r} returned undeclared keys: {', '.join(undeclared)}")
        for path, value in values.items():
            put(bench.result, path, value)
    return [m.name for m in chosen]
