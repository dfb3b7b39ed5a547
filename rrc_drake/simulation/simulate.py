"""Running a closed loop: Drake's Simulator with the scenario's integrator, from rest at θ(0), the logs
streamed and aligned, the metrics' full-rate sums accumulated as the run goes.

Loggers: Drake publishes a logger at t_k *before* the discrete updates at t_k, so a held signal logged at
t_k is the value held over [t_{k−1}, t_k). :func:`simulate_closed_loop` aligns the held signals (T, F, F_c)
to the sample at which they were computed: row k is the value applied over [t_k, t_{k+1})
(docs/sampling-and-logs.md).
"""

from __future__ import annotations

import os
import shutil
import tempfile
import time
import weakref
from pathlib import Path

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

from rrc_drake.diagrams.closed_loop import MakeClosedLoop
from rrc_drake.diagrams.loop_parts import (
    ClosedLoop,
)
from rrc_drake.metrics import FullRateMetrics, RunResult
from rrc_drake.plant.arm_model import set_arm_parameters
from rrc_drake.plant.measurement import fill_delays, initialize_measurements
from rrc_drake.scenario.errors import ScenarioError
from rrc_drake.scenario.schema import Scenario, SimulatorSettings
from rrc_drake.simulation.logs import CHUNK_SAMPLES, IN_MEMORY_ROWS, LogCollector, LogStore, count_stored_rows


def apply_simulator_settings(simulator: Simulator, settings: SimulatorSettings) -> None:
    """The scenario's integrator on ``simulator``: Drake's ``ApplySimulatorConfig`` with
    ``settings.drake_config()``.

    Raises:
        ScenarioError: an integrator Drake does not know.
    """
    try:
        ApplySimulatorConfig(settings.drake_config(), simulator)
    except Exception as e:
        raise ScenarioError(f"simulator.integrator: {settings.integrator!r}: {e}") from e


def simulate_closed_loop(
    loop: ClosedLoop,
    scenario: Scenario,
    log_folder: Path | str | None = None,
    in_memory: bool | None = None,
    meshcat: Meshcat | None = None,
    recording_fps: float | None = None,
) -> RunResult:
    """Runs ``loop`` for ``scenario.duration`` from rest at θ(0); returns the aligned logs.

    Args:
        log_folder: stream every stored signal into ``<log_folder>/<name>.npy`` as the run goes
            (``rrc_drake.simulation.logs``); the RunResult's signals are then their memory maps.
        in_memory: keep the stored signals in memory (True), or on disk (False: in ``log_folder``, or a
            temporary folder deleted with the RunResult). None: on disk in ``log_folder`` if given, else in
            memory for a run of at most ``logs.IN_MEMORY_ROWS`` stored rows and in a temporary folder for a
            longer one, so memory does not grow with the duration.
        meshcat, recording_fps: ``loop.visualizer``'s Meshcat and the frame rate of its recording (the
            visualizer records at 1/publish_period, 64 frames per second; a viewer needs about 30).
    """
    simulator = Simulator(loop.diagram)
    settings = scenario.simulator
    apply_simulator_settings(simulator, settings)
    context = simulator.get_mutable_context()
    if loop.measurements is not None:  # first: seeding the noise randomizes the whole context
        initialize_measurements(loop.diagram, context, loop.measurements, scenario.sensors)
    plant = loop.arm.plant
    plant_context = plant.GetMyContextFromRoot(context)
    set_arm_parameters(plant, plant_context, scenario.plant)  # mass_scale (context parameters)
    plant.SetPositions(plant_context, loop.arm.model_instance, loop.theta0)
    plant.SetVelocities(plant_context, loop.arm.model_instance, np.zeros(len(loop.theta0)))
    if loop.measurements is not None:
        fill_delays(loop.measurements, context, np.concatenate([loop.theta0, np.zeros(len(loop.theta0))]))
    # The joint-state hold starts at the initial state (its default, θ = 0, is a singular pose).
    if loop.fused is None and loop.diagram.HasSubsystemNamed("sample_and_hold"):  # (baselines: none)
        hold = loop.diagram.GetSubsystemByName("sample_and_hold")
        hold.SetVectorState(
            hold.GetMyMutableContextFromRoot(context),
            np.concatenate([loop.theta0, np.zeros(len(loop.theta0))]),
        )
    if loop.visualizer is not None:
        loop.visualizer.StartRecording()  # the visualizer then sends its poses with their times…
        if meshcat is not None and recording_fps:  # …into a fresh animation at this rate (later poses of
            meshcat.StartRecording(recording_fps, True)  # one frame overwrite the earlier ones)
    terminated, stopped_at = "", None
    period = scenario.controllers[loop.controller_name].period
    collector = LogCollector(loop.loggers)
    full = FullRateMetrics(loop.theta0, scenario.settle_time, loop.arm.effort_limits)
    rows = count_stored_rows(scenario.duration, period, settings.log_decimation)
    folder, temporary = _log_folder(log_folder, in_memory, rows)
    thin = LogStore(settings.log_decimation, rows, folder)

    def consume(t: np.ndarray, rows: dict, final: dict | None = None) -> None:
        """Names one aligned chunk's signals, adds every sample to the metrics, keeps 1 in d."""
        if len(t):
            named = _named_signals(loop, scenario, t, rows, final)
            full.add(named)
            thin.add(named)

    start = time.perf_counter()
    try:  # the runtime monitor ends a run that went bad at its first bad sample (systems.monitor)
        simulator.Initialize()
        chunk = 0
        while context.get_time() < scenario.duration:  # chunks end on sample instants (diagrams.logs)
            chunk += CHUNK_SAMPLES
            status = simulator.AdvanceTo(min(chunk * period, scenario.duration))
            consume(*collector.drain(context))
            if status.reason() != status.ReturnReason.kReachedBoundaryTime:
                terminated = status.message()
                break
    except (RuntimeError, ValueError) as e:  # e.g. a map refusing a singular Jacobian, Drake's integrator
        terminated = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        consume(*collector.drain(context))
    if terminated:
        stopped_at = context.get_time()
    wall = time.perf_counter() - start
    if loop.visualizer is not None:
        loop.visualizer.PublishRecording()
    t, rows, repeated = collector.finish(context)
    final = None
    if repeated and loop.fused is not None and full.samples:
        # The run ended on this sample, whose update did not happen: the held rows repeat the one before;
        # the measured y, P, ψ are those of the final state, as a sensor on the plant would log them.
        final = loop.fused.measure_now(loop.fused.GetMyContextFromRoot(context))
    consume(t, rows, final)
    result = RunResult(
        scenario.name,
        loop.controller_name,
        loop.theta0.copy(),
        wall_time_s=wall,
        sim_time_s=context.get_time(),
        terminated_early=terminated,
        stopped_at_s=stopped_at,
        full_rate=full,
        decimated=settings.log_decimation > 1,
        log_folder=folder,
        view_stride=thin.view_stride,
    )
    signals, result.view_signals = thin.signals()
    result.signals.update(signals)
    if temporary:  # the files go with the result (open memory maps of them stay valid)
        weakref.finalize(result, shutil.rmtree, str(folder), True)
    return result


def _log_folder(log_folder: Path | str | None, in_memory: bool | None, rows: int) -> tuple[Path | None, bool]:
    """(the folder of a run's signal files or None: in memory, whether it is a temporary one)."""
    if in_memory or (in_memory is None and log_folder is None and rows <= IN_MEMORY_ROWS):
        return None, False
    if log_folder is not None:
        return Path(os.fspath(log_folder)), False
    return Path(tempfile.mkdtemp(prefix="rrc-drake-logs-")), True


def _named_signals(
    loop: ClosedLoop, scenario: Scenario, t: np.ndarray, rows: dict[str, np.ndarray], final: dict | None
) -> dict[str, np.ndarray]:
    """The named signals of aligned log rows (the diagram's logger names, E_p, E_o, E_f, θ, θ̇).

    Args:
        final: y, P (ψ) to put in the last row (the fused system's measurement of the final state).
    """
    signals = {"t": t, **rows}
    frame = scenario.task_frame
    if loop.fused is not None:
        # The fused system logs its samples (y_k, P_k, F_k, T_k …) in one state vector; x_d, P_d are the
        # trajectory's functions of time, evaluated at the log times.
        signals.update(loop.fused.unpack_signals(signals.pop("control_state")))
        for key, value in (final or {}).items():
            signals[key] = signals[key].copy()
            signals[key][-1] = value
        traj = loop.fused.trajectory
        signals["x_d"] = sampled_at(traj.x_d, t, frame.l_p)
        signals["P_d"] = sampled_at(traj.P_d, t, frame.j)
    for name in ("P", "P_d", "x_d"):  # a subspace of size 0 has no sensor, no set-point and no logger
        signals.setdefault(name, np.zeros((len(t), 0)))
    # Tracking errors E_p = x_d − x, E_f = P_d − P from the logged signals (the same numbers as Adder/Gain
    # signals in the diagram, x_d + (−x) = x_d − x exactly, without two more systems and loggers per sample).
    y = signals["y"]
    signals["E_p"] = signals["x_d"] - y[:, : frame.l_p]
    signals["E_o"] = -y[:, frame.l_p : frame.l]  # the orientation rows track x_o = 0 (rrc_drake.kinematics)
    signals["E_f"] = signals["P_d"] - signals["P"]
    n = len(loop.theta0)
    signals["theta"] = signals["state"][:, :n]
    signals["thetadot"] = signals["state"][:, n:]
    return signals


def sampled_at(fn, t: np.ndarray, size: int) -> np.ndarray:
    """fn(t_i) for every log time, into one (len(t), size) array (no list of small arrays)."""
    out = np.empty((len(t), size))
    for i, ti in enumerate(t):
        out[i] = fn(ti)
    return out


def simulate_controller(
    scenario: Scenario, controller_name: str, theta0: np.ndarray | None = None
) -> RunResult:
    """Builds and simulates one controller of ``scenario``."""
    return simulate_closed_loop(MakeClosedLoop(scenario, controller_name, theta0), scenario)
