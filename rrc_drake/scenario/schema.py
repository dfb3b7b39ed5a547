"""The scenario schema: dataclasses that say everything a closed-loop run needs, loadable from YAML.

In the style of Drake's ``LoadScenario`` (RussTedrake/manipulation): a scenario holds one plant, one task and
any number of named controllers (the paper compares "proposed" and "wp"), each run separately; every field
is documented here with its unit (docs/scenario-schema.md lists them). Loading is
:mod:`rrc_drake.scenario.loading` (the strict YAML check, then ``yaml_load_typed``); the checks of the values,
:mod:`rrc_drake.scenario.validation`; both report a one-line
:class:`~rrc_drake.scenario.errors.ScenarioError` per problem, naming the field by its dotted path
(``controllers.proposed.position.K_pp.k1``).

The paper's three scenarios (section 5, docs/paper.md) are `examples/sim1a.yaml`, `sim1b.yaml`, `sim2.yaml`.
"""

import math
from dataclasses import dataclass, field

import numpy as np
from pydrake.systems.analysis import SimulatorConfig

from rrc_drake.kinematics import TaskFrameConfig
from rrc_drake.plant.arm_and_wall import PlantConfig
from rrc_drake.plant.measurement import SensorConfig
from rrc_drake.scenario.hardware import HardwareConfig
from rrc_drake.systems.adaptive import (
    ConstraintLawParams,
    ForceLawParams,
    OrientationLawParams,
    PositionLawParams,
)
from rrc_drake.systems.baselines.impedance import ImpedanceParams
from rrc_drake.systems.baselines.osc import OscParams
from rrc_drake.systems.maps import MAP_SYSTEMS
from rrc_drake.systems.monitor import RuntimeLimits
from rrc_drake.systems.trajectory import DesiredTrajectoryParams

#: F→T maps by name: the first line of each map system's docstring (its equation, model-free or not).
MAP_NAMES: dict[str, str] = {name: cls.__doc__.strip().splitlines()[0] for name, cls in MAP_SYSTEMS.items()}

#: Controller kinds: the paper's two-step controller (the default) and the two baselines (docs/baselines.md).
CONTROLLER_KINDS: dict[str, str] = {
    "paper": "the paper's adaptive Cartesian controller (4)-(6) and an F→T map (model-free unless the map)",
    "osc": "Isaac Lab's hybrid operational-space controller (model-based: M, g)",
    "impedance": "franka_ros's Cartesian impedance controller with a force PI (model-based: C·v, g)",
}


@dataclass
class PostureParams:
    """Parameters of the ``posture`` objective, G = −½ Σ w_i (θ_i − θ_nom,i)².

    Attributes:
        nominal: θ_nom [rad] (n numbers), or empty for θ(0).
        weights: w_i > 0 (n numbers), or empty for ones.
    """

    nominal: list[float] = field(default_factory=list)
    weights: list[float] = field(default_factory=list)


@dataclass
class AcceptanceConfig:
    """Bounds on the metrics of a run (``metrics.json``'s keys, :func:`rrc_drake.metrics.metric_keys`), its
    verdict: metrics.md shows each bound, the value and pass/fail, and ``rrc-drake simulate``/``reproduce``
    exit 4 when one fails.

    Attributes:
        max: metric key → its upper bound (the run passes if value ≤ bound), e.g.
            ``{max_abs_Ep_after_0.5s: 1.0e-3, saturated_fraction: 0.0}``.
        min: metric key → its lower bound (value ≥ bound), e.g. ``{min_P_after_0.5s: 5.0}`` (never off the
            table). The "after" keys name the scenario's ``settle_time``.
    """

    max: dict[str, float] = field(default_factory=dict)
    min: dict[str, float] = field(default_factory=dict)


@dataclass
class ControllerConfig:
    """Step 1 (adaptive Cartesian controller) and step 2 (the F→T map) of one controller.

    Attributes:
        map: the F→T map, one of :data:`MAP_NAMES`.
        rho: ρ ≥ 0 of map (18); 0 reduces (18) to (16).
        objective: the kinematic objective G(θ) for map (18), one of :data:`OBJECTIVE_NAMES`.
        posture: the ``posture`` objective's parameters.
        null_space: how A of (23) is built: "partitioned" (eq (24)), "projected" (smooth orthonormal-at-
            θ(0) basis, for poses where J₁ is singular), or "auto" (the default): "partitioned" where (24) is
            well defined at θ(0) and its A is of moderate size (‖A‖₂ ≤ 3), else "projected".
        period: controller sampling period [s] (the paper: 1 ms).
        gravity_compensation: add the model's gravity torque G(θ) to T. Model-based, like maps (8), (15),
            (27): there for comparison, never part of the model-free controllers.
        expected_status: the outcome the scenario documents for this controller, "complete" (default) or
            "diverged" (a comparison controller shown failing, e.g. JᵀF alone on the Panda): a run whose
            status differs makes ``rrc-drake simulate``/``reproduce`` exit 3.
        position, orientation, force, constraint: the adaptive laws' parameters (docs/adaptation-law.md
        defaults;     orientation: :class:`~rrc_drake.systems.adaptive.OrientationLawParams`).
        acceptance: this controller's bounds, added to the scenario's ``acceptance`` (a metric in both
            takes this one's bound). A controller with ``expected_status: diverged`` is judged by these
            only: the scenario's bounds are for runs that complete.
        kind: one of :data:`CONTROLLER_KINDS`: "paper" (the default: the adaptive laws and ``map``), "osc"
            (Isaac Lab's operational-space controller, its gains in ``osc``) or "impedance" (franka_ros's
            Cartesian impedance controller, its gains in ``impedance``). The baselines use the controller
            model (``controller_model``) and ignore map, rho, objective, the laws and gravity_compensation.
        osc: :class:`~rrc_drake.systems.baselines.osc.OscParams` (kind "osc").
        impedance: :class:`~rrc_drake.systems.baselines.impedance.ImpedanceParams` (kind "impedance").
    """

    map: str = "jacobian_transpose"
    rho: float = 0.0
    objective: str = "manipulability_absolute"
    posture: PostureParams = field(default_factory=PostureParams)
    null_space: str = "auto"
    period: float = 1e-3
    gravity_compensation: bool = False
    expected_status: str = "complete"
    position: PositionLawParams = field(default_factory=PositionLawParams)
    orientation: OrientationLawParams = field(default_factory=OrientationLawParams)
    force: ForceLawParams = field(default_factory=ForceLawParams)
    constraint: ConstraintLawParams = field(default_factory=ConstraintLawParams)
    acceptance: AcceptanceConfig = field(default_factory=AcceptanceConfig)
    kind: str = "paper"
    osc: OscParams = field(default_factory=OscParams)
    impedance: ImpedanceParams = field(default_factory=ImpedanceParams)


#: Drake's integrators without error control: ``max_step`` is their step, ``accuracy`` is not used.
FIXED_STEP_INTEGRATORS = ("explicit_euler", "runge_kutta2", "semi_explicit_euler")


@dataclass
class SimulatorSettings:
    """How the continuous plant is integrated (the controller is sampled regardless).

    Attributes:
        integrator: a Drake integrator scheme name ("runge_kutta3", "runge_kutta5", "radau3", ...).
        accuracy: the error-controlled integrator's target accuracy.
        max_step: the largest integration step [s].
        log_period: sampling period of the loggers [s] (it must equal the controller period).
        log_decimation: keep one sample in this many (≥ 1) of every logged signal, for long runs; the
            metrics are accumulated from every sample while the run streams (rrc_drake.simulation.logs).
    """

    integrator: str = "runge_kutta3"
    accuracy: float = 1e-6
    max_step: float = 1e-3
    log_period: float = 1e-3
    log_decimation: int = 1

    def drake_config(self) -> SimulatorConfig:
        """The integration part as Drake's ``SimulatorConfig`` (applied by ``ApplySimulatorConfig``): the
        scheme, its max step and, for the error-controlled schemes, the target accuracy."""
        return SimulatorConfig(
            integration_scheme=self.integrator,
            max_step_size=self.max_step,
            accuracy=self.accuracy,
            use_error_control=self.integrator not in FIXED_STEP_INTEGRATORS,
        )


#: The fused configuration's integration: RK3 with error control loose enough that every 1 ms controller
#: period is one step on the paper's arm and the Panda, which shrinks its step where an arm is stiffer.
#: Chosen by ``rrc-drake bench``'s integrator table (rrc_drake.bench.settings.INTEGRATORS: the fastest
#: setting whose run metrics stay within 0.5 % on proposed runs and 3 % on WP runs of the reference
#: settings, :class:`SimulatorSettings` defaults, RK3 at 1e-6): fixed-step RK2, faster on the paper's arm,
#: diverges on the xArm7 at 1 ms and at 0.5 ms (its wrist has 1.4e-4 kg·m² about the tool axis), see
#: docs/performance.md, "The integrator table".
FAST_SIMULATOR = SimulatorSettings(integrator="runge_kutta3", accuracy=1e-4, max_step=1e-2)


@dataclass
class ToolPose:
    """θ(0) given as a pose of the tool, solved by inverse kinematics (``initial_pose.solve_tool_pose``).

    Attributes:
        tool_position: the tip point E (``plant.tip``: its frame's origin plus the offset) in world [m], 3
            numbers.
        tool_rpy: the tip frame's orientation in world as roll, pitch, yaw [rad] (Drake's RollPitchYaw), or
            empty (the default) for any orientation.
        seed: the θ [rad] (n numbers) that the solution is nearest to (least squares), or empty for the
            centres of the joint ranges.
    """

    tool_position: list[float] = field(default_factory=list)
    tool_rpy: list[float] = field(default_factory=list)
    seed: list[float] = field(default_factory=list)


#: |θᵢ(0)| beyond this [rad] is no joint angle (16 turns): a typo or an overflow, refused before the run.
MAX_ABS_THETA0 = 100.0


@dataclass
class Scenario:
    """One plant, one task, named controllers.

    Attributes:
        name: scenario name (used for output files).
        duration: simulated time [s].
        theta0: θ(0) [rad] (n numbers), or "optimal": the maximizer of the objective of the first controller
            with map "constrained", with the tip at the trajectory's start, found by integrating (29) from
            ``theta0_start``, or a tool pose ``{tool_position, tool_rpy, seed}`` (:class:`ToolPose`), solved
            by inverse kinematics within the joint limits. Each |θᵢ(0)| ≤ :data:`MAX_ABS_THETA0`, and θ(0)
            within the model's joint limits.
        theta0_start: the starting pose [rad] of that integration.
        plant: the arm and the wall.
        task_frame: the constraint frame C.
        trajectory: x_d(t) and P_d(t) (:class:`DesiredTrajectoryParams`).
        controllers: controller name → configuration (the paper's "proposed" and "wp").
        simulator: integration and logging settings.
        settle_time: the start-up window [s] that the "after" metrics leave out (their keys name it, e.g.
            ``max_abs_Ef_after_0.1s``).
        limits: the runtime monitor's limits (:class:`~rrc_drake.systems.monitor.RuntimeLimits`): a run
            that passes one stops there and is reported as diverged.
        sensors: sensor noise and delay (:class:`~rrc_drake.plant.measurement.SensorConfig`).
        hardware: the LCM robot protocol of ``rrc-drake control`` / ``sim-robot`` / ``hil``
            (:class:`~rrc_drake.scenario.hardware.HardwareConfig`); unused by ``simulate``.
        controller_model: the plant that the model-based maps (8), (15), (27) and gravity compensation
            believe in; by default the nominal model of ``plant`` (no payload, unit mass and damping
            scales), so perturbing the simulated plant does not perturb their model.
        acceptance: the bounds every controller's run must meet (:class:`AcceptanceConfig`; each
            controller's own ``acceptance`` adds to or overrides them).
        start_tolerance: the largest distance [m] between x_d(0) and the tip at θ(0) in the translational
            rows of the position subspace; beyond it the run is refused (the controller would start with a
            step of that size).
        max_approach_speed: where the task has force rows (j > 0): the speed [m/s] at which the tip is
            assumed to close the gap to the wall; a tip farther from the wall at θ(0) than
            ``max_approach_speed × settle_time`` is refused (it would not be in contact when the "after"
            metrics begin).
        unknown_wall_tilt_deg: the largest angle [deg] between the task frame's force axis and
            −plant.wall.normal that the scenario accepts: a wall tilted in a way the controllers are not told
            (their task frame keeps the nominal wall). 0 (the default): the force axis must be −normal.
    """

    name: str = "scenario"
    duration: float = 1.0
    theta0: list[float] | str | ToolPose = field(
        default_factory=lambda: [math.pi / 3, -2 * math.pi / 3, 2 * math.pi / 3, -2 * math.pi / 3]
    )
    theta0_start: list[float] = field(
        default_factory=lambda: [math.pi / 3, -2 * math.pi / 3, 2 * math.pi / 3, -2 * math.pi / 3]
    )
    plant: PlantConfig = field(default_factory=PlantConfig)
    task_frame: TaskFrameConfig = field(default_factory=TaskFrameConfig)
    trajectory: DesiredTrajectoryParams = field(default_factory=DesiredTrajectoryParams)
    controllers: dict[str, ControllerConfig] = field(default_factory=lambda: {"proposed": ControllerConfig()})
    simulator: SimulatorSettings = field(default_factory=SimulatorSettings)
    settle_time: float = 0.1
    limits: RuntimeLimits = field(default_factory=RuntimeLimits)
    sensors: SensorConfig = field(default_factory=SensorConfig)
    controller_model: PlantConfig | None = None
    acceptance: AcceptanceConfig = field(default_factory=AcceptanceConfig)
    start_tolerance: float = 5e-3
    max_approach_speed: float = 0.1
    hardware: HardwareConfig = field(default_factory=HardwareConfig)
    unknown_wall_tilt_deg: float = 0.0


#: The longest run a scenario may ask for [s]: at a 1 ms log period its logs take about 1 GB.
MAX_DURATION_S = 3600.0


def wall_surface_coordinates(scenario: Scenario) -> np.ndarray:
    """z_C of the wall surface (j): the force-subspace coordinates, in C, of a point on the wall.

    A tip on the surface has y_C = [x; wall_surface_coordinates(scenario)] (for the paper's wall, z_C = 0).
    """
    frame = scenario.task_frame
    return frame.R_force @ (np.asarray(scenario.plant.wall.point, dtype=float) - frame.p_WCo)


def controller_acceptance(scenario: Scenario, controller: str) -> tuple[dict, dict, str]:
    """(upper bounds, lower bounds, note) that judge ``controller``'s run: the scenario's ``acceptance``
    with the controller's own added (and overriding); for a controller whose ``expected_status`` documents
    a divergence, its own bounds only (the note says so)."""
    own = scenario.controllers[controller].acceptance
    if scenario.controllers[controller].expected_status == "diverged":
        note = ""
        if scenario.acceptance.max or scenario.acceptance.min:
            own_too = own.max or own.min
            note = "expected_status: diverged, so the scenario's bounds do not apply" + (
                "; its own do" if own_too else ", and it has none of its own"
            )
        return dict(own.max), dict(own.min), note
    return {**scenario.acceptance.max, **own.max}, {**scenario.acceptance.min, **own.min}, ""
