"""The closed loop of the paper: plant + wall + sensors + trajectory + adaptive controller + one F→T map.

The entry points: :func:`MakeClosedLoop` builds the named Diagram of one controller of a scenario, either
the modular diagram (:mod:`rrc_drake.diagrams.modular_loop`: one Drake system per signal, the readable
reference) or the fast configuration (``fused=True``, :mod:`rrc_drake.diagrams.fused_loop`: the plant and one
:class:`~rrc_drake.systems.fused.FusedControlSystem`, one compiled call per sample; the two agree to 1e-12,
tested); :func:`SimulateClosedLoop` runs it. The parts both builders use are in
:mod:`rrc_drake.diagrams.loop_parts`.

Loggers: Drake publishes a logger at t_k *before* the discrete updates at t_k, so a held signal logged at
t_k is the value held over [t_{k−1}, t_k). :func:`SimulateClosedLoop` aligns the held signals (T, F, F_c)
to the sample at which they were computed: row k is the value applied over [t_k, t_{k+1}).
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import tempfile
import time
import weakref
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import DiagramBuilder

from rrc_drake.diagrams.arm_model import TIP_FRAME_NAME, SetArmParameters
from rrc_drake.diagrams.baseline_loop import MakeBaselineClosedLoop
from rrc_drake.diagrams.fused_loop import MakeFusedClosedLoop
from rrc_drake.diagrams.initial_pose import SolveToolPose
from rrc_drake.diagrams.logs import CHUNK_SAMPLES, IN_MEMORY_ROWS, LogCollector, LogStore, StoredRows
from rrc_drake.diagrams.loop_parts import (  # noqa: F401 (re-exported: the entry points' names)
    MODEL_BASED_MAPS,
    CartesianController,
    ClosedLoop,
    ControllerModelConfig,
    MakeObjective,
)
from rrc_drake.diagrams.measurement import FillDelays, InitializeMeasurements
from rrc_drake.diagrams.modular_loop import MakeModularClosedLoop
from rrc_drake.diagrams.plant import AddArmAndWall, MakeControllerPlant
from rrc_drake.diagrams.scenario import (
    FIXED_STEP_INTEGRATORS,
    Scenario,
    ScenarioError,
    SimulatorSettings,
    ToolPose,
    ValidateScenario,
    WallSurfaceCoordinates,
)
from rrc_drake.kinematics import TaskKinematics
from rrc_drake.metrics import FullRateMetrics
from rrc_drake.objectives import DidNotConvergeError, optimal_configuration
from rrc_drake.systems.adaptive import AdaptiveConstraintController
from rrc_drake.systems.trajectory import DesiredTrajectory


@dataclass
class RunResult:
    """Logged signals of one run, as arrays with one row per logged sample (time in ``t``)."""

    scenario: str
    controller: str
    theta0: np.ndarray
    signals: dict[str, np.ndarray] = field(default_factory=dict)
    wall_time_s: float = 0.0
    sim_time_s: float = 0.0
    terminated_early: str = ""
    stopped_at_s: float | None = None
    full_rate: FullRateMetrics | None = None
    """The metrics' sums over every sample, accumulated while the run streamed (rrc_drake.metrics)."""
    decimated: bool = False
    """Whether ``signals`` keep one sample in ``simulator.log_decimation`` (> 1)."""
    log_folder: Path | None = None
    """The folder of the signals' ``.npy`` files (``signals`` are their memory maps); None: in memory."""
    view_stride: int = 1
    """:meth:`view` keeps one row in this many (1: the view is the run itself)."""
    view_signals: dict[str, np.ndarray] | None = field(default=None, repr=False)
    """The view's rows, kept in memory while a run on disk streamed (None: sliced from ``signals``)."""

    @property
    def status(self) -> str:
        """ "complete" (ran to the scenario's duration) or "diverged" (stopped: :attr:`terminated_early`)."""
        return "diverged" if self.terminated_early else "complete"

    @property
    def t(self) -> np.ndarray:
        return self.signals["t"]

    def view(self) -> RunResult:
        """This run thinned to at most about ``logs.VIEW_ROWS`` rows per signal, in memory: what a figure of
        a long run plots (reading every row of a run on disk would make its files resident). The metrics
        stay those of every sample (``full_rate``); a short run is its own view."""
        if self.view_stride == 1 and self.view_signals is None:
            return self
        rows = self.view_signals
        if rows is None:
            rows = {name: value[:: self.view_stride] for name, value in self.signals.items()}
        return dataclasses.replace(
            self, signals=dict(rows), decimated=True, log_folder=None, view_stride=1, view_signals=None
        )


def InitialConfiguration(scenario: Scenario) -> np.ndarray:
    """θ(0): the scenario's vector, or (for "optimal") the maximizer of (29) at the trajectory's start, or
    (for a :class:`~rrc_drake.diagrams.scenario.ToolPose`) the inverse kinematics of the tool pose.

    Raises:
        ScenarioError: if (29) cannot be solved from ``theta0_start`` (singular pose, no convergence), or
            no θ within the joint limits reaches the tool pose.
    """
    if isinstance(scenario.theta0, ToolPose):  # inverse kinematics within the joint limits
        return SolveToolPose(MakeControllerPlant(scenario.plant), scenario.theta0)
    try:
        return _initial_configuration(scenario)
    except (ValueError, np.linalg.LinAlgError, DidNotConvergeError) as e:
        raise ScenarioError(f"theta0: 'optimal' from theta0_start: {str(e).strip().splitlines()[0]}") from e


def ScenarioKinematics(scenario: Scenario, theta_reference: np.ndarray | None = None) -> TaskKinematics:
    """The task kinematics of ``scenario`` on its own controller plant (kinematics only: positions)."""
    plant = MakeControllerPlant(scenario.plant)
    return TaskKinematics(plant, TIP_FRAME_NAME, scenario.task_frame, theta_reference)


def _initial_configuration(scenario: Scenario) -> np.ndarray:
    if not isinstance(scenario.theta0, str):
        return np.asarray(scenario.theta0, dtype=float)
    start = np.asarray(scenario.theta0_start, dtype=float)
    kin = ScenarioKinematics(scenario, start)
    config = next(c for c in scenario.controllers.values() if c.map == "constrained")
    objective = MakeObjective(config, kin, start)
    result = optimal_configuration(kin, objective, TaskStart(scenario), start)
    return result.theta


def TaskStart(scenario: Scenario) -> np.ndarray:
    """y at t = 0 (m): the trajectory's start x_d(0), the held orientation (x_o = 0), the tip on the wall
    surface (the force-subspace coordinates of a point of the wall, in C)."""
    frame = scenario.task_frame
    x_d0 = DesiredTrajectory(frame.l_p, frame.j, scenario.trajectory).x_d(0.0)
    return np.concatenate([x_d0, np.zeros(frame.l_o), WallSurfaceCoordinates(scenario)])


def CheckScenario(scenario: Scenario) -> int:
    """Validates ``scenario`` completely, including sizes that need the model (θ(0) has n entries).

    Returns:
        n, the number of joints.

    Raises:
        ScenarioError: naming the field.
    """
    ValidateScenario(scenario)
    try:
        plant = MakeControllerPlant(scenario.plant)
        builder = DiagramBuilder()
        AddArmAndWall(builder, scenario.plant)  # the full model checks (tip frame, actuators, wall)
    except ValueError as e:
        raise ScenarioError(f"plant: {e}") from e
    n = plant.num_velocities()
    ValidateScenario(scenario, num_joints=n)
    frame = scenario.task_frame
    for name, c in scenario.controllers.items():  # sizes of the gains (e.g. initial_values) need l, j, r
        try:
            CartesianController(frame, c)
            if c.map == "constrained":
                AdaptiveConstraintController(n - frame.m, c.constraint, c.period)
        except (ValueError, TypeError) as e:
            raise ScenarioError(f"controllers.{name}: {e}") from e
    return n


def MakeClosedLoop(
    scenario: Scenario,
    controller_name: str,
    theta0: np.ndarray | None = None,
    meshcat: Meshcat | None = None,
    fused: bool = False,
) -> ClosedLoop:
    """Builds the named Diagram for one controller of ``scenario``.

    Args:
        theta0: θ(0), if already known (saves recomputing "optimal" for each controller).
        meshcat: if given, a MeshcatVisualizer of the arm and the wall is added.
        fused: the fast configuration: the whole control subsystem as one
            :class:`~rrc_drake.systems.fused.FusedControlSystem` (the same objects and math, one Python
            callback per sample) instead of one system per signal.

    Raises:
        ScenarioError: naming the field, for anything the scenario gets wrong.
    """
    CheckScenario(scenario)
    if controller_name not in scenario.controllers:
        raise ScenarioError(
            f"controllers: no controller {controller_name!r}; "
            f"the scenario has {', '.join(scenario.controllers)}"
        )
    builder = DiagramBuilder()
    arm = AddArmAndWall(builder, scenario.plant)
    theta0 = InitialConfiguration(scenario) if theta0 is None else np.asarray(theta0, dtype=float)
    if scenario.controllers[controller_name].kind != "paper":  # OSC, impedance (docs/baselines.md)
        return MakeBaselineClosedLoop(scenario, controller_name, builder, arm, theta0, meshcat, fused)
    if fused:
        return MakeFusedClosedLoop(scenario, controller_name, builder, arm, theta0, meshcat)
    return MakeModularClosedLoop(scenario, controller_name, builder, arm, theta0, meshcat)


def ConfigureIntegrator(simulator: Simulator, settings: SimulatorSettings) -> None:
    """The integrator of ``settings``: the scheme, its max step and, for the error-controlled schemes, the
    target accuracy.

    Raises:
        ScenarioError: an integrator Drake does not know.
    """
    try:
        ResetIntegratorFromFlags(simulator, settings.integrator, settings.max_step)
    except Exception as e:
        raise ScenarioError(f"simulator.integrator: {settings.integrator!r}: {e}") from e
    if settings.integrator not in FIXED_STEP_INTEGRATORS:
        simulator.get_mutable_integrator().set_target_accuracy(settings.accuracy)


def SimulateClosedLoop(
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
            (``rrc_drake.diagrams.logs``); the RunResult's signals are then their memory maps.
        in_memory: keep the stored signals in memory (True), or on disk (False: in ``log_folder``, or a
            temporary folder deleted with the RunResult). None: on disk in ``log_folder`` if given, else in
            memory for a run of at most ``logs.IN_MEMORY_ROWS`` stored rows and in a temporary folder for a
            longer one, so memory does not grow with the duration.
        meshcat, recording_fps: ``loop.visualizer``'s Meshcat and the frame rate of its recording (the
            visualizer records at 1/publish_period, 64 frames per second; a viewer needs about 30).
    """
    simulator = Simulator(loop.diagram)
    settings = scenario.simulator
    ConfigureIntegrator(simulator, settings)
    context = simulator.get_mutable_context()
    if loop.measurements is not None:  # first: seeding the noise randomizes the whole context
        InitializeMeasurements(loop.diagram, context, loop.measurements, scenario.sensors)
    plant = loop.arm.plant
    plant_context = plant.GetMyContextFromRoot(context)
    SetArmParameters(plant, plant_context, scenario.plant)  # mass_scale (context parameters)
    plant.SetPositions(plant_context, loop.arm.model_instance, loop.theta0)
    plant.SetVelocities(plant_context, loop.arm.model_instance, np.zeros(len(loop.theta0)))
    if loop.measurements is not None:
        FillDelays(loop.measurements, context, np.concatenate([loop.theta0, np.zeros(len(loop.theta0))]))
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
    rows = StoredRows(scenario.duration, period, settings.log_decimation)
    folder, temporary = _LogFolder(log_folder, in_memory, rows)
    thin = LogStore(settings.log_decimation, rows, folder)

    def consume(t: np.ndarray, rows: dict, final: dict | None = None) -> None:
        """Names one aligned chunk's signals, adds every sample to the metrics, keeps 1 in d."""
        if len(t):
            named = _NamedSignals(loop, scenario, t, rows, final)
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
        final = loop.fused.Measure(loop.fused.GetMyContextFromRoot(context))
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


def _LogFolder(log_folder: Path | str | None, in_memory: bool | None, rows: int) -> tuple[Path | None, bool]:
    """(the folder of a run's signal files or None: in memory, whether it is a temporary one)."""
    if in_memory or (in_memory is None and log_folder is None and rows <= IN_MEMORY_ROWS):
        return None, False
    if log_folder is not None:
        return Path(os.fspath(log_folder)), False
    return Path(tempfile.mkdtemp(prefix="rrc-drake-logs-")), True


def _NamedSignals(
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
        signals.update(loop.fused.Unpack(signals.pop("control_state")))
        for key, value in (final or {}).items():
            signals[key] = signals[key].copy()
            signals[key][-1] = value
        traj = loop.fused.trajectory
        signals["x_d"] = SampledAt(traj.x_d, t, frame.l_p)
        signals["P_d"] = SampledAt(traj.P_d, t, frame.j)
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


def SampledAt(fn, t: np.ndarray, size: int) -> np.ndarray:
    """fn(t_i) for every log time, into one (len(t), size) array (no list of small arrays)."""
    out = np.empty((len(t), size))
    for i, ti in enumerate(t):
        out[i] = fn(ti)
    return out


def RunScenario(scenario: Scenario, controller_name: str, theta0: np.ndarray | None = None) -> RunResult:
    """Builds and simulates one controller of ``scenario``."""
    return SimulateClosedLoop(MakeClosedLoop(scenario, controller_name, theta0), scenario)
