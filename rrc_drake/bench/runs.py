"""Whole runs: a scenario at other simulator settings, the fastest of a few runs, the plant alone driven by a
run's logged torques, and the metrics of a fast run against a reference run."""

from __future__ import annotations

import copy
import math
import time
from dataclasses import replace

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import TrajectorySource, ZeroOrderHold
from pydrake.trajectories import PiecewisePolynomial

from rrc_drake.bench.settings import UNCOMPARED_METRICS
from rrc_drake.diagrams.closed_loop import MakeClosedLoop
from rrc_drake.diagrams.loop_parts import ClosedLoop
from rrc_drake.metrics import SETTLE_S, RunResult, compute_metrics
from rrc_drake.plant.arm_and_wall import AddArmAndWall
from rrc_drake.scenario.schema import Scenario, SimulatorSettings
from rrc_drake.simulation.simulate import apply_simulator_settings, simulate_closed_loop


def with_simulator(scenario: Scenario, settings: SimulatorSettings, duration: float | None) -> Scenario:
    """A copy of ``scenario`` integrated with ``settings`` (its own log period), cut to ``duration`` [s]."""
    s = copy.deepcopy(scenario)
    s.simulator = replace(settings, log_period=scenario.simulator.log_period)
    if duration is not None:
        s.duration = min(s.duration, duration)
    return s


def plant_only_wall_time(loop: ClosedLoop, scenario: Scenario, t: np.ndarray, T: np.ndarray) -> float:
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
    apply_simulator_settings(simulator, settings)
    context = simulator.get_mutable_context()
    plant_context = arm.plant.GetMyMutableContextFromRoot(context)
    arm.plant.SetPositions(plant_context, arm.model_instance, loop.theta0)
    hold.SetVectorState(hold.GetMyMutableContextFromRoot(context), T[0])
    start = time.perf_counter()
    simulator.Initialize()
    simulator.AdvanceTo(float(t[-1]) if len(t) else 0.0)
    return time.perf_counter() - start


def time_run(scenario: Scenario, controller: str, theta0: np.ndarray, repeats: int, fused: bool = False):
    """(loop, run) of the fastest of ``repeats`` runs (of the fused configuration if ``fused``)."""
    best = None
    for _ in range(max(1, repeats)):
        loop = MakeClosedLoop(scenario, controller, theta0, fused=fused)
        run = simulate_closed_loop(loop, scenario)
        if best is None or run.wall_time_s < best[1].wall_time_s:
            best = (loop, run)
    return best


def compare_runs(
    fast: RunResult, reference: RunResult, tolerance: float, settle_time: float = SETTLE_S
) -> dict:
    """The metrics of ``fast`` against those of ``reference`` (:func:`rrc_drake.metrics.compute_metrics`
    with the scenario's ``settle_time``).

    Returns the relative difference |fast − reference| / |reference| of every float metric except the wall
    and simulated times (``rel_diff``; 0 where both are 0, inf where only the reference is), the worst of
    them with both values, and ``agree``: worst ≤ ``tolerance`` and neither run terminated early.
    """
    a = compute_metrics(fast, settle_time=settle_time)
    b = compute_metrics(reference, settle_time=settle_time)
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
        "fused": a[worst],
        "modular": b[worst],
        "agree": bool(
            rel[worst] <= tolerance and not fast.terminated_early and not reference.terminated_early
        ),
        "rel_diff": rel,
    }
    if fast.terminated_early or reference.terminated_early:
        entry["terminated_early"] = {"fused": fast.terminated_early, "modular": reference.terminated_early}
    return entry
