"""Benchmark: the cost of one controller update, real-time factors of whole runs, and where the time goes.

``rrc-drake bench --out DIR`` (or ``python -m rrc_drake.bench --out DIR``) writes ``DIR/bench.json`` and
prints a table. Every number is wall time on this machine (the targets of issue 6 are for 2 cores).

Two configurations of the closed loop are measured (``configuration`` in bench.json):

- **fast** — what ``rrc-drake reproduce`` runs by default: the plant and one
  :class:`~rrc_drake.systems.fused.FusedControlSystem` (``MakeClosedLoop(..., fused=True)``: sensing,
  trajectory, adaptive laws, constraint and map in one periodic discrete update), integrated with
  :data:`FAST_SIMULATOR`. The top-level ``update_us``, ``realtime_factor`` and ``scaling`` (the keys of the
  issue, with its targets) are this configuration's.
- **diagram** — the modular diagram (one Drake system per signal, ``MakeClosedLoop(...)``), what
  ``reproduce --reference-accuracy`` runs with the scenarios' own simulator settings. Its numbers are under
  ``diagram`` with the same sub-structure: ``update_us``, ``realtime_factor`` (with :data:`FAST_SIMULATOR`,
  so that the difference to the fast configuration is the fusion alone), ``scaling``, and
  ``realtime_factor_reference`` (the scenarios' own settings, as ``--reference-accuracy`` runs it).

Both give bit-identical signals at the same simulator settings.

**update_us** — one controller update on the accurate continuous plant, for the proposed map (16) (sim1b),
WP (27) (sim1b) and the constrained map (18) with the absolute-angle manipulability objective (sim2). One
update is everything the control subsystem does at a sample t_k. In the fused configuration: the fused
system's discrete update (reading the plant state and contact results, the trajectory, the adaptive laws,
the constraint, the map) and its held output T. In the modular diagram: the periodic discrete update of
every adaptive controller (which pulls its inputs through the ports: the desired trajectory, the task-space
and force sensors, the kinematic constraint, and so the plant's contact results), the zero-order holds'
sampling of the joint state (and of ∂g/∂θ), and the F→T map's output T that the plant then reads. Method:

1. simulate the scenario once with the modular diagram and its own (reference-accuracy) simulator settings,
   logging the plant state x(t_k) at every sample;
2. on a fresh context of the diagram of each configuration, for every sample k in order: set t_k and x(t_k)
   (this invalidates every cache, as an integration step does), then time
   ``diagram.CalcForcedDiscreteVariableUpdate`` (the control systems declare their periodic update also as
   a forced update: the same callback) [+ the ∂g/∂θ hold's sampling (modular, map (18))] +
   ``context.SetDiscreteState`` + ``T.Eval`` (the fused system's "T", or the modular F→T map's). In the
   modular diagram the joint-state hold is set to x(t_k) with the sample, untimed (the simulator's
   ZeroOrderHold update is a C++ copy of that same vector). The discrete state is carried from sample to
   sample, so the controllers' adaptive states follow the reference run exactly (both configurations
   compute the same T_k from the same x(t_k)).
3. median and 95th percentile over the samples (the first ``WARMUP`` are dropped); the pass with the smallest
   median of ``repeats`` passes is reported (the others were disturbed by other load).

Python drives the state application here (and, modular, the ∂g/∂θ hold's sampling), which the simulator does
in C++, so the numbers slightly overstate the cost inside a simulation.

**realtime_factor** — simulated time / wall time of whole runs (:func:`SimulateClosedLoop`, as ``reproduce``
runs them, loggers and all) of sim1b proposed, sim1b WP and sim2 proposed (best of ``repeats``).

**scaling** — the update cost of generated planar n-link arms (:func:`~rrc_drake.models.write_planar_arm_urdf`
with the paper's link parameters: 1 m, 10 kg, damping 40 N·m·s) on sim1b's tip-tracking task (x_d from 2 m,
A0 = 0.8 m, ω = 1.25 rad/s, P_d = 10 N) for ``scaling_duration`` seconds, from the folded pose
θ(0) = [α, −2α, 2α, −2α, …] with cos α = 2/n (absolute link angles ±α, tip at (2, 0) on the wall; for n = 4
the paper's pose). The constrained controller (ρ = 0.1, absolute-angle manipulability, basis (24)) starts at
the optimal configuration (29) at the start of the task, found from the folded pose (as Simulation 2 does),
or at the folded pose where that search does not get ‖g‖ below 1e-6.

**fast_vs_reference** — for each timed run, the metrics of :func:`rrc_drake.metrics.compute_metrics` of
the fast run (fused, :data:`FAST_SIMULATOR`) against those of the modular diagram at the scenario's own
settings: the relative difference |fast − reference| / |reference| of every float metric except the wall
and simulated times, the worst of them, and whether it is within ``FAST_TOLERANCE`` (1 %). Skipped (null)
with ``reference_runs=False`` (``--quick``: the runs are too short for the metrics after 0.1 s).

**profile** — for each of the three updates of the modular diagram: the median cost of each stage, timed
separately on the same samples (reference signals, task-space sensing, force sensing, kinematic constraint,
adaptive laws, holds, map) and the stage that dominates (stages exist only there); the top cProfile entries
per update of both configurations (``cprofile_top.fast``, ``cprofile_top.diagram``); for each timed run of
both configurations, the split of its wall time into plant integration (a C++-only diagram: the same plant
driven by the run's logged torques through a ZeroOrderHold at the controller period, same integrator
settings), controller updates (samples × median update) and the rest (loggers, event dispatch, the chunked
stop check).
"""

from __future__ import annotations

import argparse
import copy
import cProfile
import importlib.metadata
import io
import json
import math
import os
import platform
import pstats
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import TrajectorySource, ZeroOrderHold
from pydrake.trajectories import PiecewisePolynomial

from rrc_drake import EXAMPLES_DIR
from rrc_drake.diagrams.closed_loop import (
    ClosedLoop,
    InitialConfiguration,
    MakeClosedLoop,
    MakeObjective,
    RunResult,
    ScenarioKinematics,
    SimulateClosedLoop,
    TaskStart,
)
from rrc_drake.diagrams.plant import AddArmAndWall, PlantConfig
from rrc_drake.diagrams.scenario import FAST_SIMULATOR as _FAST_SIMULATOR
from rrc_drake.diagrams.scenario import (
    ControllerConfig,
    LoadScenario,
    Scenario,
    SimulatorSettings,
)
from rrc_drake.metrics import compute_metrics
from rrc_drake.models import write_planar_arm_urdf
from rrc_drake.objectives import optimal_configuration
from rrc_drake.systems.trajectory import DesiredTrajectoryParams

EXAMPLES = EXAMPLES_DIR

#: The fast simulator settings: RK3 with error control loose enough that every controller period is one
#: integration step (3 derivative evaluations per ms); the metrics of the six paper runs stay within 0.02 %
#: of the reference-accuracy runs (runge_kutta3, 1e-6 or 1e-8; see the report of issue 6).
FAST_SIMULATOR = _FAST_SIMULATOR  # the fast configuration (rrc_drake.diagrams.scenario)

#: The issue's targets (2-core machine), for the fast configuration: update medians [µs], real-time factors.
UPDATE_TARGET_US = {"proposed": 50.0, "wp": 100.0, "constrained": 150.0}
RTF_TARGET = {"sim1b_proposed": 10.0, "sim2_proposed": 5.0}
SCALING_TARGET = 2.0  # proposed update at n = 32 ≤ 2× its cost at n = 4
#: The fast configuration's metrics agree with the reference-accuracy runs within this relative difference.
FAST_TOLERANCE = 0.01
#: Metrics of compute_metrics that are not compared (they are timings).
UNCOMPARED_METRICS = ("wall_time_s", "sim_time_s")

#: (name in bench.json, scenario file, controller) of the timed updates.
UPDATE_CASES = (("proposed", "sim1b", "proposed"), ("wp", "sim1b", "wp"), ("constrained", "sim2", "proposed"))
#: (name in bench.json, scenario file, controller) of the timed runs.
RUN_CASES = (
    ("sim1b_proposed", "sim1b", "proposed"),
    ("sim1b_wp", "sim1b", "wp"),
    ("sim2_proposed", "sim2", "proposed"),
)
SCALING_N = (4, 8, 16, 32)
SCALING_CONTROLLERS = ("proposed", "wp", "constrained")
WARMUP = 5
#: The two configurations, in the order they are reported.
CONFIGURATIONS = ("fast", "diagram")

#: Stages of one update of the modular diagram: the input ports of the controllers that belong to each.
STAGES: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("reference signals", ("x_d", "xdot_d", "xddot_d", "P_d", "psi_d", "psidot_d", "psiddot_d")),
    ("task-space sensing", ("x", "xdot", "zdot")),
    ("force sensing", ("P",)),
    ("kinematic constraint", ("psi", "psidot")),
)
CONTROLLERS = ("cartesian_controller", "constraint_controller")
HOLDS = ("sample_and_hold", "sample_and_hold_dg")
FUSED = "fused_control"


def _sci(x: float) -> str:
    """1e-4, 2.5e-3 (short scientific notation for the configuration strings)."""
    return np.format_float_scientific(x, trim="-", exp_digits=1)


def describe_settings(settings: SimulatorSettings) -> str:
    """E.g. "runge_kutta3 1e-4 max_step 1e-2"."""
    return f"{settings.integrator} {_sci(settings.accuracy)} max_step {_sci(settings.max_step)}"


# ----------------------------------------------------------------------------------------------------------
# Timing one update.
# ----------------------------------------------------------------------------------------------------------


class _ReplayTimer:
    """Replays a reference run's plant states through a fresh context of a closed loop (module docstring).

    Subclasses set ``self._T`` (the port whose value the plant reads) and its context ``self._T_ctx`` and may
    extend :meth:`_set_sample` and :meth:`_update`.

    Args:
        loop: the closed loop.
        times: the sample instants t_k [s].
        states: the plant state x(t_k) at each (N × 2n).
    """

    def __init__(self, loop: ClosedLoop, times: np.ndarray, states: np.ndarray) -> None:
        self.loop = loop
        self.times = np.asarray(times, dtype=float)
        self.states = np.asarray(states, dtype=float)
        self._diagram = loop.diagram
        self._plant = loop.arm.plant
        self._ctx = self._diagram.CreateDefaultContext()
        self._plant_ctx = self._plant.GetMyMutableContextFromRoot(self._ctx)
        self._dv = self._diagram.AllocateDiscreteVariables()
        self._T = None
        self._T_ctx = None

    def _reset(self) -> None:
        self._ctx.SetDiscreteState(self._diagram.CreateDefaultContext().get_discrete_state())

    def _count(self, samples: int | None) -> int:
        return len(self.times) if samples is None else min(samples, len(self.times))

    def _set_sample(self, k: int) -> None:
        self._ctx.SetTime(self.times[k])
        self._plant.SetPositionsAndVelocities(self._plant_ctx, self.states[k])

    def _update(self) -> np.ndarray:
        """One whole update: the discrete update, apply, T (returned)."""
        self._diagram.CalcForcedDiscreteVariableUpdate(self._ctx, self._dv)
        self._ctx.SetDiscreteState(self._dv)
        return self._T.Eval(self._T_ctx)

    def replay(self, samples: int | None = None) -> np.ndarray:
        """T_k [N·m] computed at each of the first ``samples`` samples (untimed; rows: samples)."""
        self._reset()
        out = []
        for k in range(self._count(samples)):
            self._set_sample(k)
            out.append(np.array(self._update(), copy=True))
        return np.array(out)

    def time_updates(self, repeats: int = 3, samples: int | None = None) -> np.ndarray:
        """Per-sample wall times [µs] of the pass with the smallest median (after WARMUP samples)."""
        best: np.ndarray | None = None
        count = self._count(samples)
        clock = time.perf_counter_ns
        for _ in range(max(1, repeats)):
            self._reset()
            out = np.empty(count)
            for k in range(count):
                self._set_sample(k)
                t0 = clock()
                self._update()
                out[k] = clock() - t0
            us = out[min(WARMUP, count - 1) :] * 1e-3
            if best is None or np.median(us) < np.median(best):
                best = us
        return best  # type: ignore[return-value]

    def cprofile(self, samples: int = 500, top: int = 12) -> list[dict]:
        """The top ``top`` functions by own time over ``samples`` updates, per update [µs]."""
        count = self._count(samples)
        self._reset()
        profiler = cProfile.Profile()
        for k in range(count):
            self._set_sample(k)
            profiler.enable()
            self._update()
            profiler.disable()
        stats = pstats.Stats(profiler, stream=io.StringIO())
        rows = []
        for (filename, line, func), (_, nc, tt, ct, _) in stats.stats.items():  # type: ignore[attr-defined]
            where = func if filename == "~" else f"{Path(filename).name}:{line}({func})"
            rows.append(
                {
                    "function": where,
                    "calls_per_update": nc / count,
                    "own_us_per_update": 1e6 * tt / count,
                    "cumulative_us_per_update": 1e6 * ct / count,
                }
            )
        rows.sort(key=lambda r: -r["own_us_per_update"])
        return rows[:top]


class FusedUpdateTimer(_ReplayTimer):
    """One update of the fused configuration: ``CalcForcedDiscreteVariableUpdate`` of the diagram (the
    fused system's update is its only discrete update), ``SetDiscreteState``, and the held T that the
    plant reads."""

    def __init__(self, loop: ClosedLoop, times: np.ndarray, states: np.ndarray) -> None:
        if loop.fused is None:
            raise ValueError("FusedUpdateTimer needs a fused closed loop (MakeClosedLoop(..., fused=True))")
        super().__init__(loop, times, states)
        # What the plant reads: its actuation input (fed from the fused state by a C++ Selector).
        plant = loop.arm.plant
        self._T = plant.get_actuation_input_port(loop.arm.model_instance)
        self._T_ctx = plant.GetMyContextFromRoot(self._ctx)


class UpdateTimer(_ReplayTimer):
    """One update of the modular diagram (module docstring), and its stages."""

    def __init__(self, loop: ClosedLoop, times: np.ndarray, states: np.ndarray) -> None:
        if loop.fused is not None:
            raise ValueError("UpdateTimer times the modular diagram; use FusedUpdateTimer for a fused loop")
        super().__init__(loop, times, states)
        d = self._diagram
        # The joint-state hold samples the plant state x(t_k), which is set with the sample (untimed: the
        # simulator's ZeroOrderHold update is a C++ copy); the other holds (∂g/∂θ) are sampled in the timed
        # update, since what they sample is computed there.
        hold = d.GetSubsystemByName(HOLDS[0])
        self._joint_hold_ctx = hold.GetMyMutableContextFromRoot(self._ctx)
        self._holds = []
        for name in HOLDS[1:]:
            if d.HasSubsystemNamed(name):
                hold = d.GetSubsystemByName(name)
                hctx = hold.GetMyMutableContextFromRoot(self._ctx)
                self._holds.append((hold.get_input_port(), hctx))
        ftot = d.GetSubsystemByName("ftot_map")
        self._T = ftot.GetOutputPort("T")
        self._T_ctx = ftot.GetMyContextFromRoot(self._ctx)
        # The controllers' input ports, per stage (for the breakdown).
        self._stage_ports: list[tuple[str, list]] = []
        for stage, names in STAGES:
            ports = []
            for cname in CONTROLLERS:
                if not d.HasSubsystemNamed(cname):
                    continue
                c = d.GetSubsystemByName(cname)
                cctx = c.GetMyContextFromRoot(self._ctx)
                ports += [(c.GetInputPort(n), cctx) for n in names if c.HasInputPort(n)]
            if ports:
                self._stage_ports.append((stage, ports))

    def _set_sample(self, k: int) -> None:
        super()._set_sample(k)
        self._joint_hold_ctx.SetDiscreteState(self.states[k])

    def _update(self) -> np.ndarray:
        """One whole update: controllers (pulling their inputs), holds, apply, T."""
        self._diagram.CalcForcedDiscreteVariableUpdate(self._ctx, self._dv)
        sampled = [(port.Eval(hctx), hctx) for port, hctx in self._holds]
        self._ctx.SetDiscreteState(self._dv)
        for value, hctx in sampled:
            hctx.SetDiscreteState(value)
        return self._T.Eval(self._T_ctx)

    def time_stages(self, samples: int | None = None) -> dict[str, float]:
        """Median wall time [µs] of each stage of the update, timed separately in the update's order."""
        count = self._count(samples)
        names = [s for s, _ in self._stage_ports] + ["adaptive laws", "holds + apply", "F→T map"]
        out = np.empty((count, len(names)))
        clock = time.perf_counter_ns
        self._reset()
        d, ctx, dv = self._diagram, self._ctx, self._dv
        for k in range(count):
            self._set_sample(k)
            marks = [clock()]
            for _, ports in self._stage_ports:
                for port, cctx in ports:
                    port.Eval(cctx)
                marks.append(clock())
            d.CalcForcedDiscreteVariableUpdate(ctx, dv)  # its inputs are cached now: the laws alone
            marks.append(clock())
            sampled = [(port.Eval(hctx), hctx) for port, hctx in self._holds]
            ctx.SetDiscreteState(dv)
            for value, hctx in sampled:
                hctx.SetDiscreteState(value)
            marks.append(clock())
            self._T.Eval(self._T_ctx)
            marks.append(clock())
            out[k] = np.diff(marks)
        med = np.median(out[min(WARMUP, count - 1) :], axis=0) * 1e-3
        return {name: float(v) for name, v in zip(names, med, strict=True)}


def _drake_version() -> str:
    try:
        return importlib.metadata.version("drake")
    except importlib.metadata.PackageNotFoundError:  # pragma: no cover (a source build)
        return "unknown"


def _stats(us: np.ndarray) -> dict[str, float]:
    return {"median": float(np.median(us)), "p95": float(np.percentile(us, 95))}


# ----------------------------------------------------------------------------------------------------------
# Runs.
# ----------------------------------------------------------------------------------------------------------


def _with_simulator(scenario: Scenario, settings: SimulatorSettings, duration: float | None) -> Scenario:
    s = copy.deepcopy(scenario)
    s.simulator = replace(settings, log_period=scenario.simulator.log_period)
    if duration is not None:
        s.duration = min(s.duration, duration)
    return s


def _plant_only_wall_time(loop: ClosedLoop, scenario: Scenario, t: np.ndarray, T: np.ndarray) -> float:
    """Wall time [s] of integrating the same plant, driven by the logged torques, with no Python system.

    The torques are held over [t_k, t_{k+1}) by a ZeroOrderHold at the controller period (so the integrator
    meets the same 1 ms event grid as the closed loop); same integrator settings as ``scenario``.
    """
    config = next(iter(scenario.controllers.values()))
    builder = DiagramBuilder()
    arm = AddArmAndWall(builder, scenario.plant)
    if len(t) > 1:
        source = builder.AddSystem(TrajectorySource(PiecewisePolynomial.ZeroOrderHold(t, T.T)))
    else:
        source = builder.AddSystem(TrajectorySource(PiecewisePolynomial(T.T[:, :1])))
    hold = builder.AddSystem(ZeroOrderHold(config.period, T.shape[1]))
    builder.Connect(source.get_output_port(), hold.get_input_port())
    builder.Connect(hold.get_output_port(), arm.plant.get_actuation_input_port(arm.model_instance))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    settings = scenario.simulator
    ResetIntegratorFromFlags(simulator, settings.integrator, settings.max_step)
    if settings.integrator not in ("explicit_euler", "runge_kutta2", "semi_explicit_euler"):
        simulator.get_mutable_integrator().set_target_accuracy(settings.accuracy)
    context = simulator.get_mutable_context()
    plant_context = arm.plant.GetMyMutableContextFromRoot(context)
    arm.plant.SetPositions(plant_context, arm.model_instance, loop.theta0)
    hold.SetVectorState(hold.GetMyMutableContextFromRoot(context), T[0])
    start = time.perf_counter()
    simulator.Initialize()
    simulator.AdvanceTo(float(t[-1]) if len(t) else 0.0)
    return time.perf_counter() - start


def _timed_run(scenario: Scenario, controller: str, theta0: np.ndarray, repeats: int, fused: bool = False):
    """(loop, run) of the fastest of ``repeats`` runs (of the fused configuration if ``fused``)."""
    best = None
    for _ in range(max(1, repeats)):
        loop = MakeClosedLoop(scenario, controller, theta0, fused=fused)
        run = SimulateClosedLoop(loop, scenario)
        if best is None or run.wall_time_s < best[1].wall_time_s:
            best = (loop, run)
    return best


def compare_runs(fast: RunResult, reference: RunResult, tolerance: float = FAST_TOLERANCE) -> dict:
    """The metrics of ``fast`` against those of ``reference`` (:func:`rrc_drake.metrics.compute_metrics`).

    Returns the relative difference |fast − reference| / |reference| of every float metric except the wall
    and simulated times (``rel_diff``; 0 where both are 0, inf where only the reference is), the worst of
    them with both values, and ``agree``: worst ≤ ``tolerance`` and neither run terminated early.
    """
    a, b = compute_metrics(fast), compute_metrics(reference)
    rel: dict[str, float] = {}
    for key, ref in b.items():
        if key in UNCOMPARED_METRICS or not isinstance(ref, float) or not isinstance(a.get(key), float):
            continue
        diff = abs(a[key] - ref)
        if not math.isfinite(diff):
            rel[key] = math.inf
        else:
            rel[key] = diff / abs(ref) if ref != 0 else (0.0 if diff == 0 else math.inf)
    worst = max(rel, key=rel.get)  # type: ignore[arg-type]
    entry = {
        "worst_metric": worst,
        "worst_rel_diff": rel[worst],
        "fast": a[worst],
        "reference": b[worst],
        "agree": bool(
            rel[worst] <= tolerance and not fast.terminated_early and not reference.terminated_early
        ),
        "rel_diff": rel,
    }
    if fast.terminated_early or reference.terminated_early:
        entry["terminated_early"] = {"fast": fast.terminated_early, "reference": reference.terminated_early}
    return entry


# ----------------------------------------------------------------------------------------------------------
# Scaling.
# ----------------------------------------------------------------------------------------------------------


def folded_pose(n: int, x0: float = 2.0, link_length: float = 1.0) -> np.ndarray:
    """θ = [α, −2α, 2α, −2α, …] with cos α = x0/(n l): for even n the tip is at (x0, 0) [rad]."""
    if n % 2 or not 0 < x0 < n * link_length:
        raise ValueError(f"the folded pose needs an even n and 0 < x0 < n·l, got n = {n}, x0 = {x0}")
    alpha = math.acos(x0 / (n * link_length))
    return np.array([alpha] + [(-2.0 if i % 2 else 2.0) * alpha for i in range(1, n)])


def scaling_scenario(n: int, model_dir: Path, duration: float) -> Scenario:
    """The tip-tracking task of the scaling row on a generated planar n-link arm (module docstring)."""
    urdf = write_planar_arm_urdf(n, model_dir / f"planar_{n}_link.urdf")
    theta0 = [float(v) for v in folded_pose(n)]
    return Scenario(
        name=f"planar_{n}",
        duration=duration,
        theta0=theta0,
        theta0_start=theta0,
        plant=PlantConfig(model_file=str(urdf)),
        trajectory=DesiredTrajectoryParams(x0=[2.0], A0=[0.8], omega=[1.25], P_d=[10.0]),
        controllers={
            "proposed": ControllerConfig(map="jacobian_transpose"),
            "wp": ControllerConfig(map="weighted_pseudoinverse"),
            "constrained": ControllerConfig(
                map="constrained", rho=0.1, objective="manipulability_absolute", null_space="partitioned"
            ),
        },
    )


def optimal_pose(scenario: Scenario, start: np.ndarray) -> np.ndarray:
    """θ*(0) of (29) for the scenario's constrained controller at the task's start, from ``start``; ``start``
    itself if the search does not get ‖g‖ below 1e-6."""
    kin = ScenarioKinematics(scenario, start)
    config = next(c for c in scenario.controllers.values() if c.map == "constrained")
    objective = MakeObjective(config, kin, start)
    y0 = TaskStart(scenario)
    try:
        result = optimal_configuration(kin, objective, y0, start, raise_on_failure=False)
    except ValueError:  # a singular pose on the way
        return start
    return result.theta if result.g_norm < 1e-6 and result.tip_error < 1e-6 else start


# ----------------------------------------------------------------------------------------------------------
# The benchmark.
# ----------------------------------------------------------------------------------------------------------


def update_timers(
    scenario: Scenario, controller: str, theta0: np.ndarray, log: Callable[[str], None] = print
) -> dict[str, _ReplayTimer]:
    """The reference run (the modular diagram, the scenario's own settings) and, per configuration, a timer
    replaying its samples on a fresh context of that configuration's diagram: {"fast": …, "diagram": …}."""
    loop = MakeClosedLoop(scenario, controller, theta0)
    run = SimulateClosedLoop(loop, scenario)
    if run.terminated_early:
        log(f"  note: the reference run of {scenario.name} {controller} stopped: {run.terminated_early}")
    states = run.signals["state"]
    return {
        "fast": FusedUpdateTimer(MakeClosedLoop(scenario, controller, theta0, fused=True), run.t, states),
        "diagram": UpdateTimer(loop, run.t, states),
    }


def run_benchmark(
    out: Path,
    *,
    repeats: int = 3,
    update_samples: int | None = None,
    run_duration: float | None = None,
    scaling_n: Sequence[int] = SCALING_N,
    scaling_duration: float = 0.3,
    profile_samples: int = 500,
    reference_runs: bool = True,
    log: Callable[[str], None] = print,
) -> dict:
    """Runs the benchmark (module docstring), writes ``out/bench.json``, prints the table; returns the dict.

    Args:
        out: output folder (created).
        repeats: passes per update timing and runs per real-time factor (the best is kept).
        update_samples: samples per update timing (default: every sample of the scenario, 2514).
        run_duration: cut every simulated scenario (reference, timed runs) to this many seconds.
        scaling_n: the arm sizes of the scaling row.
        scaling_duration: simulated seconds of each scaling arm's reference run.
        profile_samples: samples of the stage breakdown and of cProfile.
        reference_runs: also run the modular diagram at the scenarios' own settings: its real-time factors
            and ``fast_vs_reference`` (which needs runs longer than 0.1 s).
        log: where the table goes.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    scenarios = {name: LoadScenario(filename=EXAMPLES / f"{name}.yaml") for name in ("sim1b", "sim2")}
    if run_duration is not None:
        for s in scenarios.values():
            s.duration = min(s.duration, run_duration)
    theta0 = {name: InitialConfiguration(s) for name, s in scenarios.items()}
    reference_settings = "; ".join(
        f"{name}: {describe_settings(s.simulator)}" for name, s in scenarios.items()
    )

    result: dict = {
        "configuration": {
            "fast": f"fused + {describe_settings(FAST_SIMULATOR)}",
            "diagram": (
                f"modular diagram; realtime_factor with {describe_settings(FAST_SIMULATOR)} (as fast), "
                f"realtime_factor_reference with the scenarios' own settings ({reference_settings}), "
                "as reproduce --reference-accuracy runs it"
            ),
        },
        "update_us": {},
        "realtime_factor": {},
        "scaling": {},
        "diagram": {"update_us": {}, "realtime_factor": {}, "scaling": {}},
        "fast_vs_reference": None,
        "profile": {},
    }
    conf = {"fast": result, "diagram": result["diagram"]}
    profile = result["profile"]
    profile["method"] = {
        "fast": (
            "update: diagram.CalcForcedDiscreteVariableUpdate (the fused system's) + SetDiscreteState + "
            "fused_control T.Eval on a fresh context replaying the reference run's plant states"
        ),
        "diagram": (
            "update: diagram.CalcForcedDiscreteVariableUpdate + hold sampling + SetDiscreteState + T.Eval on "
            "a fresh context replaying the reference run's plant states (see rrc_drake/bench.py)"
        ),
    }
    profile["machine"] = {
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
        "drake": _drake_version(),
    }
    profile["fast_simulator"] = {
        "integrator": FAST_SIMULATOR.integrator,
        "accuracy": FAST_SIMULATOR.accuracy,
        "max_step": FAST_SIMULATOR.max_step,
    }
    profile["stages_us"] = {}  # the modular diagram's (stages exist only there)
    profile["dominant_stage"] = {}
    profile["cprofile_top"] = {c: {} for c in CONFIGURATIONS}

    # 1. One update.
    for key, scen, controller in UPDATE_CASES:
        timers = update_timers(scenarios[scen], controller, theta0[scen], log)
        for c, timer in timers.items():
            conf[c]["update_us"][key] = _stats(timer.time_updates(repeats, update_samples))
            profile["cprofile_top"][c][key] = timer.cprofile(profile_samples)
        stages = timers["diagram"].time_stages(profile_samples)  # type: ignore[attr-defined]
        profile["stages_us"][key] = stages
        profile["dominant_stage"][key] = max(stages, key=stages.get)  # type: ignore[arg-type]

    # 2. Whole runs, fast settings, both configurations; the split of their wall time.
    profile["runs"] = {c: {} for c in CONFIGURATIONS}
    fast_runs: dict[str, RunResult] = {}
    for key, scen, controller in RUN_CASES:
        s = _with_simulator(scenarios[scen], FAST_SIMULATOR, run_duration)
        update_key = next((u for u, sc, c in UPDATE_CASES if sc == scen and c == controller), None)
        plant_s = None
        for c in CONFIGURATIONS:
            loop, run = _timed_run(s, controller, theta0[scen], repeats, fused=c == "fast")
            if c == "fast":
                fast_runs[key] = run
            conf[c]["realtime_factor"][key] = float(run.sim_time_s / max(run.wall_time_s, 1e-12))
            if plant_s is None:  # the same torques in both configurations
                plant_s = _plant_only_wall_time(loop, s, run.t, run.signals["T"])
            update_s = None
            if update_key is not None:
                update_s = len(run.t) * 1e-6 * conf[c]["update_us"][update_key]["median"]
            entry = {
                "wall_s": float(run.wall_time_s),
                "sim_s": float(run.sim_time_s),
                "plant_integration_s": float(plant_s),
                "controller_updates_s": None if update_s is None else float(update_s),
                "other_s": None if update_s is None else float(run.wall_time_s - plant_s - update_s),
            }
            if run.terminated_early:
                entry["terminated_early"] = run.terminated_early
            profile["runs"][c][key] = entry

    # 3. The modular diagram at the scenarios' own settings; the fast runs' metrics against its.
    if reference_runs:
        rtf_ref = result["diagram"]["realtime_factor_reference"] = {}
        comparisons = {}
        for key, scen, controller in RUN_CASES:
            _, run = _timed_run(scenarios[scen], controller, theta0[scen], 1)
            rtf_ref[key] = float(run.sim_time_s / max(run.wall_time_s, 1e-12))
            comparisons[key] = compare_runs(fast_runs[key], run)
        worst = max(comparisons, key=lambda k: comparisons[k]["worst_rel_diff"])
        result["fast_vs_reference"] = {
            "fast": result["configuration"]["fast"],
            "reference": f"modular diagram, the scenarios' own settings ({reference_settings})",
            "tolerance": FAST_TOLERANCE,
            "worst_rel_diff": comparisons[worst]["worst_rel_diff"],
            "worst_run": worst,
            "agree": all(e["agree"] for e in comparisons.values()),
            "runs": comparisons,
        }

    # 4. Scaling with n.
    for c in CONFIGURATIONS:
        conf[c]["scaling"] = {"n": [], **{f"{controller}_us": [] for controller in SCALING_CONTROLLERS}}
    for n in scaling_n:
        s = scaling_scenario(n, out / "models", scaling_duration)
        folded = np.asarray(s.theta0, dtype=float)
        for c in CONFIGURATIONS:
            conf[c]["scaling"]["n"].append(int(n))
        for controller in SCALING_CONTROLLERS:
            values = dict.fromkeys(CONFIGURATIONS, float("nan"))
            try:
                q0 = optimal_pose(s, folded) if controller == "constrained" else folded
                for c, timer in update_timers(s, controller, q0, log).items():
                    values[c] = _stats(timer.time_updates(repeats, update_samples))["median"]
            except Exception as e:  # a size that fails must not lose the rest of the benchmark
                log(f"  scaling n = {n} {controller}: failed: {type(e).__name__}: {e}")
            for c in CONFIGURATIONS:
                conf[c]["scaling"][f"{controller}_us"].append(values[c])
    profile["scaling_pose"] = (
        "folded: θ = [α, −2α, 2α, …], cos α = 2/n, tip at (2, 0) (all three controllers)"
    )
    profile["bench_wall_s"] = time.perf_counter() - start

    (out / "bench.json").write_text(json.dumps(_finite_json(result), indent=2))
    log(format_table(result))
    return result


def _finite_json(x):
    """NaN/inf → None, so the file is strict JSON."""
    if isinstance(x, dict):
        return {k: _finite_json(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_finite_json(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


LABELS = {"proposed": "proposed (16)", "wp": "WP (27)", "constrained": "constrained (18)"}


def _num(x: float | None, width: int, digits: int = 1) -> str:
    if x is None or not math.isfinite(x):
        return f"{'n/a':>{width}s}"
    return f"{x:{width}.{digits}f}"


def _verdict(ok: bool) -> str:
    return "met" if ok else "NOT MET"


def format_table(result: dict) -> str:
    """The printed report: both configurations' updates, real-time factors and scaling, with the targets and
    verdicts of the fast configuration; fast vs reference accuracy; the profile, and what dominates where a
    target is not met."""
    diagram = result.get("diagram", {})
    profile = result.get("profile", {})
    lines = []
    configuration = result.get("configuration", {})
    if configuration:
        lines += ["", "configurations (the targets are the fast configuration's):"]
        lines += [f"  {name:<8s} {text}" for name, text in configuration.items()]

    # Updates.
    d_updates = diagram.get("update_us", {})
    lines += [
        "",
        f"  {'controller update [µs]':<24s}{'fast median':>12s}{'p95':>8s}{'diagram median':>16s}{'p95':>8s}"
        "   target (fast)",
    ]
    for key, stats in result["update_us"].items():
        target = UPDATE_TARGET_US[key]
        d = d_updates.get(key, {})
        lines.append(
            f"  {LABELS[key]:<24s}{_num(stats['median'], 12)}{_num(stats['p95'], 8)}"
            f"{_num(d.get('median'), 16)}{_num(d.get('p95'), 8)}   ≤ {target:>3.0f}  "
            + _verdict(stats["median"] <= target)
        )

    # Real-time factors.
    d_rtf, d_ref = diagram.get("realtime_factor", {}), diagram.get("realtime_factor_reference", {})
    lines += [
        "",
        f"  {'real-time factor [×]':<24s}{'fast':>12s}{'diagram':>10s}{'diagram, ref.':>15s}   target (fast)",
    ]
    for key, rtf in result["realtime_factor"].items():
        target = RTF_TARGET.get(key)
        verdict = "" if target is None else f"≥ {target:>2.0f}  " + _verdict(rtf >= target)
        lines.append(
            f"  {key:<24s}{_num(rtf, 12, 2)}{_num(d_rtf.get(key), 10, 2)}{_num(d_ref.get(key), 15, 2)}   "
            + verdict
        )
    lines.append(
        "  (fast and diagram at the fast simulator settings; diagram, ref.: the scenarios' own settings, as "
        "reproduce --reference-accuracy runs it)"
    )

    # Scaling.
    blocks = [("fast", result.get("scaling", {})), ("diagram", diagram.get("scaling", {}))]
    blocks = [(c, sc) for c, sc in blocks if sc.get("n")]
    if blocks:
        lines += ["", "scaling: update median [µs] on planar n-link arms"]
        lines.append(f"  {'n':<24s}" + "".join(f"{n:>9d}" for n in blocks[0][1]["n"]))
        for c, sc in blocks:
            for key in SCALING_CONTROLLERS:
                lines.append(f"  {c + ' ' + key:<24s}" + "".join(_num(v, 9) for v in sc[f"{key}_us"]))
        ratios = {}
        for c, sc in blocks:
            prop = sc["proposed_us"]
            if len(prop) > 1 and math.isfinite(prop[0]) and math.isfinite(prop[-1]) and prop[0] > 0:
                ratios[c] = prop[-1] / prop[0]
        if "fast" in ratios:
            sc = blocks[0][1]
            line = (
                f"  fast proposed n = {sc['n'][-1]} / n = {sc['n'][0]}: {ratios['fast']:.2f}× "
                f"(target ≤ {SCALING_TARGET:.0f}×: {_verdict(ratios['fast'] <= SCALING_TARGET)})"
            )
            if "diagram" in ratios:
                line += f"; diagram {ratios['diagram']:.2f}×"
            lines.append(line)

    # Fast vs reference accuracy.
    if "fast_vs_reference" in result:
        fvr = result["fast_vs_reference"]
        lines.append("")
        if fvr is None:
            lines.append("fast vs reference accuracy: skipped (no reference runs)")
        else:
            lines.append(
                f"fast vs reference accuracy: worst relative difference of the run metrics "
                f"(tolerance {fvr['tolerance']:.0%})"
            )
            for key, e in fvr["runs"].items():
                lines.append(
                    f"  {key:<24s}{_num(100 * e['worst_rel_diff'], 10, 4)} %  ({e['worst_metric']}: "
                    f"{e['fast']:.6g} vs {e['reference']:.6g})  "
                    + ("agree" if e["agree"] else "DISAGREE")
                    + (f"  terminated: {e['terminated_early']}" if "terminated_early" in e else "")
                )
            lines.append(f"  all within {fvr['tolerance']:.0%}: {_verdict(fvr['agree'])}")

    # Profile: stages of the modular diagram, what dominates a missed target.
    stages = profile.get("stages_us", {})
    if stages:
        lines.append("")
        lines.append("profile (diagram): median cost of each stage of one update [µs]")
        names = list(dict.fromkeys(n for st in stages.values() for n in st))
        lines.append("  stage                    " + "".join(f"{k:>13s}" for k in stages))
        for name in names:
            cells = "".join(f"{stages[k][name]:13.1f}" if name in stages[k] else f"{'':>13s}" for k in stages)
            lines.append(f"  {name:<24s} {cells}")
    top = profile.get("cprofile_top", {})
    for key, stats in result["update_us"].items():
        target = UPDATE_TARGET_US[key]
        rows = top.get("fast", {}).get(key)
        if stats["median"] > target and rows:
            lines.append(
                f"  fast {LABELS[key]} misses its target; dominated by (cProfile, own time): "
                + ", ".join(f"{r['function']} {r['own_us_per_update']:.1f} µs" for r in rows[:3])
            )
        d = d_updates.get(key)
        if d is not None and d["median"] > target and key in stages:
            st = stages[key]
            order = sorted(st, key=st.get, reverse=True)  # type: ignore[arg-type]
            lines.append(
                f"  diagram {LABELS[key]} is over the target; dominated by: "
                + ", ".join(f"{n} {st[n]:.1f} µs" for n in order[:3])
            )

    # Profile: whole runs.
    runs = profile.get("runs", {})
    if any(runs.values()):
        lines.append("")
        lines.append("profile: where a whole run's wall time goes [s] (fast simulator settings)")
        lines.append(
            f"  {'':<24s}{'wall':>10s}{'plant':>10s}{'updates':>10s}{'other':>10s} (loggers, events)"
        )
        for c in CONFIGURATIONS:
            for key, r in runs.get(c, {}).items():
                lines.append(
                    f"  {c + ' ' + key:<24s}"
                    + "".join(
                        _num(r[k], 10, 3)
                        for k in ("wall_s", "plant_integration_s", "controller_updates_s", "other_s")
                    )
                )
        for key, target in RTF_TARGET.items():
            rtf = result["realtime_factor"].get(key)
            r = runs.get("fast", {}).get(key)
            if rtf is not None and rtf < target and r and r["controller_updates_s"] is not None:
                parts = {
                    "plant integration": r["plant_integration_s"],
                    "controller updates": r["controller_updates_s"],
                    "loggers/events": r["other_s"],
                }
                worst = max(parts, key=parts.get)  # type: ignore[arg-type]
                lines.append(
                    f"  fast {key} misses ≥ {target:.0f}×; dominated by {worst} "
                    f"({parts[worst] / r['wall_s']:.0%} of the wall time)"
                )

    # cProfile.
    for c in CONFIGURATIONS:
        for key, rows in top.get(c, {}).items():
            lines.append("")
            lines.append(f"cProfile, {c} {LABELS[key]}: top functions by own time [µs per update]")
            for row in rows[:8]:
                lines.append(
                    f"  {row['own_us_per_update']:7.2f} own {row['cumulative_us_per_update']:8.2f} cum "
                    f"{row['calls_per_update']:5.1f}×  {row['function']}"
                )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="rrc-drake bench", description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out"), help="output folder (default: out)")
    parser.add_argument("--repeats", type=int, default=3, help="passes per timing (best kept)")
    parser.add_argument("--quick", action="store_true", help="tiny sample counts (a smoke test)")
    args = parser.parse_args(argv)
    if args.quick:
        run_benchmark(
            args.out,
            repeats=1,
            update_samples=30,
            run_duration=0.05,
            scaling_n=(4, 8),
            scaling_duration=0.03,
            profile_samples=20,
            reference_runs=False,
        )
    else:
        run_benchmark(args.out, repeats=args.repeats)
    sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
