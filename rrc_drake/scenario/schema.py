"""Scenarios: dataclasses that say everything a closed-loop run needs, loadable from YAML.

In the style of Drake's ``LoadScenario`` (RussTedrake/manipulation): ``LoadScenario(filename=..., data=...)``
uses ``pydrake.common.yaml.yaml_load_typed``; unknown fields are errors. A scenario holds one plant, one task
and any number of named controllers (the paper compares "proposed" and "wp"), each run separately.

The text is first checked strictly against the dataclasses (:mod:`rrc_drake.scenario.strict_yaml`): Drake's
loader cannot see a duplicated key, reads the string "0.05" as a number, and words a value of the wrong kind
in Python's terms. Every problem is a :class:`ScenarioError` whose one-line message names the field by its
dotted path (``controllers.proposed.position.K_pp.k1``) and says what is expected. The named controllers are
exactly those of the file (Drake's default would merge them with the default "proposed" controller).

The paper's three scenarios (section 5, docs/paper.md) are `examples/sim1a.yaml`, `sim1b.yaml`, `sim2.yaml`.
"""

import math
import re
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.common.yaml import yaml_load_typed
from pydrake.systems.analysis import GetIntegrationSchemes, SimulatorConfig

from rrc_drake.console import first_line
from rrc_drake.kinematics import TaskFrameConfig
from rrc_drake.metrics import metric_keys
from rrc_drake.objectives import NULL_SPACE_NAMES, OBJECTIVE_NAMES
from rrc_drake.plant.arm_and_wall import PlantConfig
from rrc_drake.plant.measurement import SensorConfig
from rrc_drake.scenario.hardware import HardwareConfig
from rrc_drake.scenario.strict_yaml import StrictYamlError, check_document, read_yaml_text, tag_mapping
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
#: diverges on the xArm7 at 1 ms and at 0.5 ms (its wrist has 1.4e-4 kg·m² about the tool axis), see the
#: README.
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


#: The most input errors reported at once.
MAX_ERRORS = 20


class ScenarioError(ValueError):
    """A scenario that cannot be run; each message names the field.

    ``messages``: one line per problem (validation collects several, :class:`ErrorCollector`); ``str()``
    joins them with "; ".
    """

    def __init__(self, *messages: str) -> None:
        self.messages = [str(m) for m in messages] or ["bad scenario"]
        super().__init__("; ".join(self.messages))


class ErrorCollector:
    """The problems of a scenario, collected so that all of them are reported at once (up to
    :data:`MAX_ERRORS`, each once).

    ``with errors.check(): ...`` records a :class:`ScenarioError` raised in the block and goes on after
    it: the statements of one block depend on each other, the blocks do not.
    """

    def __init__(self) -> None:
        self.messages: list[str] = []

    def add(self, *messages: str) -> None:
        self.messages += [m for m in messages if m not in self.messages]

    @contextmanager
    def check(self):
        try:
            yield
        except ScenarioError as e:
            self.add(*e.messages)

    @property
    def ok(self) -> bool:
        return not self.messages

    def raise_if_any(self) -> None:
        """Raises one :class:`ScenarioError` with every message (the first :data:`MAX_ERRORS`)."""
        if not self.messages:
            return
        shown = self.messages[:MAX_ERRORS]
        if len(self.messages) > MAX_ERRORS:
            shown[-1] += f" (and {len(self.messages) - MAX_ERRORS} more problems)"
        raise ScenarioError(*shown)


def wall_surface_coordinates(scenario: Scenario) -> np.ndarray:
    """z_C of the wall surface (j): the force-subspace coordinates, in C, of a point on the wall.

    A tip on the surface has y_C = [x; wall_surface_coordinates(scenario)] (for the paper's wall, z_C = 0).
    """
    frame = scenario.task_frame
    return frame.R_force @ (np.asarray(scenario.plant.wall.point, dtype=float) - frame.p_WCo)


def _finite(name: str, value, *, positive: bool = False, nonnegative: bool = False) -> None:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if ok and positive:
        ok = value > 0
    if ok and nonnegative:
        ok = value >= 0
    if not ok:
        need = "a positive number" if positive else "a non-negative number" if nonnegative else "a number"
        raise ScenarioError(f"{name} must be {need}, got {value!r}")


def _vector(name: str, value, size: int) -> np.ndarray:
    v = np.asarray(value, dtype=float)
    if v.shape != (size,) or not np.all(np.isfinite(v)):
        raise ScenarioError(f"{name} must be {size} finite numbers, got {value!r}")
    return v


#: A name that becomes part of output file names: no path separators, no leading dot.
PLAIN_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")

#: The parameter classes whose own messages start with their class name, and the section they sit in.
_CLASS_PREFIX = re.compile(
    r"\b(PositionLawParams|ConstraintLawParams|OrientationLawParams|ForceLawParams|DesiredTrajectoryParams"
    r"|WallConfig)\."
)


def _in_section(where: str, e: BaseException) -> str:
    """``e``'s first line with its parameter class's name replaced by the dotted section ``where``.

    E.g. ("controllers.wp.position", "PositionLawParams.K_pp.k1 = -3.0 must be ≥ 0.0") →
    "controllers.wp.position.K_pp.k1 = -3.0 must be ≥ 0.0".
    """
    return _CLASS_PREFIX.sub(f"{where}.", first_line(e), count=1)


def _check_trajectory_sizes(trajectory: DesiredTrajectoryParams, l_p: int, j: int) -> None:
    """The list fields' sizes: one entry for every axis, or one per axis (a clear "expected" for each)."""
    for name, size, axes in (
        ("x0", l_p, "position"),
        ("A0", l_p, "position"),
        ("omega", l_p, "position"),
        ("P_d", j, "force"),
        ("Pdot_d", j, "force"),
    ):
        value = getattr(trajectory, name)
        count = len(value) if isinstance(value, (list, tuple)) else 1
        if size == 0 or count in (1, size):
            continue
        one_per = f" or {size} (one per {axes} axis)" if size > 1 else ""
        raise ScenarioError(
            f"trajectory.{name} has {count} entries; expected 1 (for every {axes} axis){one_per}: the task "
            f"has {size} {axes} axis{'es' if size > 1 else ''}"
        )


#: The adaptive laws of a controller and the task size each acts on (the constraint law: r = n − m).
_LAWS = ("position", "orientation", "force", "constraint")


def _law_sizes(frame: TaskFrameConfig, num_joints: int | None) -> dict[str, int | None]:
    r = num_joints - frame.m if num_joints is not None else None
    return {"position": frame.l_p, "orientation": frame.l_o, "force": frame.j, "constraint": r}


def _check_initial_values(where: str, law: str, params, size: int) -> None:
    """Each gain's ``initial_values``: none, ``size`` (diagonal; d: the vector) or size² (full, row-major)."""
    for name, gain in vars(params).items():
        values = getattr(gain, "initial_values", None)
        if values is None or size == 0:
            continue
        allowed = [0, size] if name in ("d_p", "d_f") else sorted({0, size, size * size})
        if len(values) not in allowed:
            counts = ", ".join(str(a) for a in allowed[:-1]) + f" or {allowed[-1]}"
            raise ScenarioError(
                f"{where}.{law}.{name}.initial_values has {len(values)} entries; expected {counts} "
                f"(the {law} law acts on {size} coordinate{'s' if size > 1 else ''})"
            )


def _check_posture(where: str, posture: PostureParams, n: int) -> None:
    """The posture objective's θ_nom and weights: none (θ(0), ones) or n finite numbers; weights > 0."""
    for name in ("nominal", "weights"):
        values = getattr(posture, name)
        if len(values) not in (0, n):
            raise ScenarioError(
                f"{where}.posture.{name} has {len(values)} entries; expected 0 (the default) or n = {n}, one "
                "per joint"
            )
        if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in values):
            raise ScenarioError(f"{where}.posture.{name} must be finite numbers, got {values!r}")
    if any(w <= 0 for w in posture.weights):
        raise ScenarioError(f"{where}.posture.weights must be > 0, got {posture.weights!r}")


def _check_kind(where: str, c: ControllerConfig, frame: TaskFrameConfig, n: int | None) -> None:
    """The controller's kind and, for a baseline, its parameter section (the sizes need the task frame)."""
    if c.kind not in CONTROLLER_KINDS:
        raise ScenarioError(f"{where}.kind: unknown kind {c.kind!r}; one of {', '.join(CONTROLLER_KINDS)}")
    if c.kind == "paper":
        return
    try:
        getattr(c, c.kind).validate(frame.l_p, frame.l_o, frame.j, n)
    except (ValueError, TypeError) as e:
        raise ScenarioError(f"{where}.{c.kind}.{first_line(e)}") from e


def validate_scenario(scenario: Scenario, num_joints: int | None = None) -> None:
    """Checks the fields that the dataclasses alone cannot; raises :class:`ScenarioError` naming the field.

    Every problem is reported (:class:`ErrorCollector`): the checks of independent fields all run.

    Args:
        num_joints: n, if known, to check θ(0)'s size.
    """
    s = scenario
    errors = ErrorCollector()
    with errors.check():
        if not isinstance(s.name, str) or not PLAIN_NAME.fullmatch(s.name):
            raise ScenarioError(f"name must be a plain file name (letters, digits, _ . -), got {s.name!r}")
    with errors.check():
        _finite("duration", s.duration, positive=True)
        if s.duration > MAX_DURATION_S:
            raise ScenarioError(
                f"duration must be at most {MAX_DURATION_S:g} s (the logs are kept in memory), got "
                f"{s.duration!r}"
            )
    with errors.check():
        _finite("settle_time", s.settle_time, nonnegative=True)
    with errors.check():
        _finite("start_tolerance", s.start_tolerance, positive=True)
    with errors.check():
        _finite("max_approach_speed", s.max_approach_speed, positive=True)
    for section in (s.limits, s.sensors):
        with errors.check():
            try:
                section.validate()
            except ValueError as e:
                raise ScenarioError(str(e)) from e
    before = len(errors.messages)
    for section in (s.plant, s.plant.wall, s.task_frame):
        with errors.check():
            try:
                section.__post_init__()
            except ValueError as e:
                raise ScenarioError(_in_section("plant.wall", e)) from e
    frame_ok = len(errors.messages) == before
    if frame_ok:  # the trajectory's sizes need a valid task frame
        l_p, j = s.task_frame.l_p, s.task_frame.j
        with errors.check():
            _check_trajectory_sizes(s.trajectory, l_p, j)
            try:
                s.trajectory.vectors(l_p, j)
            except ValueError as e:
                message = _in_section("trajectory", e)
                raise ScenarioError(
                    message if message.startswith("trajectory") else f"trajectory: {message}"
                ) from e
    with errors.check():
        _check_theta0(s, num_joints)
    with errors.check():
        if not s.controllers:
            raise ScenarioError(
                "controllers must name at least one controller, e.g. "
                "controllers: {proposed: {map: jacobian_transpose}}"
            )
    sizes = _law_sizes(s.task_frame, num_joints) if frame_ok else None
    for name, c in s.controllers.items():
        _check_controller(errors, name, c, s.task_frame, sizes, num_joints)
    with errors.check():
        maps = [c.map for c in s.controllers.values()]
        if s.theta0 == "optimal" and all(m in MAP_NAMES for m in maps) and "constrained" not in maps:
            # Without an objective "optimal" has no meaning; the scenario must say which objective.
            raise ScenarioError("theta0: 'optimal' needs a controller with map 'constrained' (its objective)")
    _check_simulator(errors, s)
    errors.add(*s.hardware.validate())  # unused by simulate, but a bad value is bad input everywhere
    with errors.check():
        _finite("unknown_wall_tilt_deg", s.unknown_wall_tilt_deg, nonnegative=True)
        if frame_ok:
            _check_wall_axis(s)
    with errors.check():
        _check_acceptance(s)
    errors.raise_if_any()


def _check_wall_axis(s: Scenario) -> None:
    """The force axis points into the wall: equal to −normal, or within ``unknown_wall_tilt_deg`` of it (a
    wall tilted in a way the controllers are not told)."""
    frame, wall = s.task_frame, s.plant.wall
    if frame.j != 1:
        return
    if s.unknown_wall_tilt_deg > 0:
        cos = float(np.clip(frame.R_force[0] @ -wall.unit_normal, -1.0, 1.0))
        tilt = math.degrees(math.acos(cos))
        if tilt > s.unknown_wall_tilt_deg + 1e-9:
            raise ScenarioError(
                f"plant.wall.normal is tilted {tilt:.6g}° from the task frame's force axis, more than "
                f"unknown_wall_tilt_deg = {s.unknown_wall_tilt_deg!r}"
            )
    elif not np.allclose(frame.R_force[0], -wall.unit_normal, atol=1e-9):
        raise ScenarioError(
            f"task_frame.axes: the force axis {frame.axes[frame.l_p]!r} must point into the wall, "
            f"i.e. equal −plant.wall.normal = {(-wall.unit_normal).tolist()!r}"
        )


def _check_theta0(s: Scenario, num_joints: int | None) -> None:
    """θ(0)'s kind and size; no |θᵢ(0)| beyond :data:`MAX_ABS_THETA0` (a tool pose: its fields' sizes)."""
    if isinstance(s.theta0, ToolPose):
        pose = s.theta0
        _vector("theta0.tool_position", pose.tool_position, 3)
        if len(pose.tool_rpy):
            _vector("theta0.tool_rpy", pose.tool_rpy, 3)
        if len(pose.seed) and num_joints is not None:
            _vector("theta0.seed", pose.seed, num_joints)
        return
    if isinstance(s.theta0, str):
        if s.theta0 != "optimal":
            raise ScenarioError(
                "theta0 must be a list of joint angles, 'optimal' or a tool pose {tool_position: [x, y, z]}, "
                f"got {s.theta0!r}"
            )
        name, values = "theta0_start", s.theta0_start
    else:
        name, values = "theta0", s.theta0
    if num_joints is not None:
        _vector(name, values, num_joints)
    big = [
        (i, v) for i, v in enumerate(values) if isinstance(v, (int, float)) and not abs(v) <= MAX_ABS_THETA0
    ]
    if big:
        i, v = big[0]
        raise ScenarioError(
            f"{name}[{i}] = {v:g} rad: every |θᵢ(0)| must be at most {MAX_ABS_THETA0:g} rad (a joint angle, "
            "not a number of turns)"
        )


def _check_controller(
    errors: ErrorCollector,
    name: str,
    c: ControllerConfig,
    frame: TaskFrameConfig,
    sizes: dict | None,
    num_joints: int | None,
) -> None:
    """One controller's fields (each law's problems are its own)."""
    where = f"controllers.{name}"
    with errors.check():
        if c.expected_status not in ("complete", "diverged"):
            raise ScenarioError(
                f"{where}.expected_status must be 'complete' or 'diverged', got {c.expected_status!r}"
            )
    with errors.check():
        if not isinstance(name, str) or not PLAIN_NAME.fullmatch(name):
            raise ScenarioError(
                f"controllers: the name {name!r} must be a plain file name (letters, digits, _ . -): it "
                "names the output files"
            )
    with errors.check():
        if c.map not in MAP_NAMES:
            raise ScenarioError(f"{where}.map: unknown map {c.map!r}; one of {', '.join(MAP_NAMES)}")
    with errors.check():
        _finite(f"{where}.rho", c.rho, nonnegative=True)
    for law in _LAWS:
        with errors.check():
            try:
                getattr(c, law).validate()
            except (ValueError, TypeError) as e:
                raise ScenarioError(_in_section(f"{where}.{law}", e)) from e
            if (
                sizes is not None
                and sizes[law] is not None
                and (law != "constraint" or c.map == "constrained")
            ):
                _check_initial_values(where, law, getattr(c, law), sizes[law])
    with errors.check():
        _finite(f"{where}.period", c.period, positive=True)
    with errors.check():
        _check_kind(where, c, frame, num_joints)
    if c.map == "constrained":
        with errors.check():
            if c.objective == "posture" and num_joints is not None:
                _check_posture(where, c.posture, num_joints)
        with errors.check():
            if c.objective not in OBJECTIVE_NAMES:
                raise ScenarioError(
                    f"{where}.objective: unknown objective {c.objective!r}; "
                    f"one of {', '.join(OBJECTIVE_NAMES)}"
                )
        with errors.check():
            if c.null_space not in NULL_SPACE_NAMES:
                raise ScenarioError(
                    f"{where}.null_space: unknown {c.null_space!r}; one of {', '.join(NULL_SPACE_NAMES)}"
                )


def _check_simulator(errors: ErrorCollector, s: Scenario) -> None:
    """The simulator settings, and the log period against every controller's period."""
    for name in ("accuracy", "max_step", "log_period"):
        with errors.check():
            _finite(f"simulator.{name}", getattr(s.simulator, name), positive=True)
    with errors.check():
        d = s.simulator.log_decimation
        if isinstance(d, bool) or not isinstance(d, int) or d < 1:
            raise ScenarioError(f"simulator.log_decimation must be an integer ≥ 1, got {d!r}")
    with errors.check():
        if s.simulator.integrator not in GetIntegrationSchemes():
            raise ScenarioError(
                f"simulator.integrator: unknown scheme {s.simulator.integrator!r}; "
                f"one of {', '.join(GetIntegrationSchemes())}"
            )
    periods = [c.period for c in s.controllers.values()] + [s.simulator.log_period]
    if not all(isinstance(p, (int, float)) and math.isfinite(p) and p > 0 for p in periods):
        return  # a bad period is reported above, not once more as a mismatch
    with errors.check():  # one mistake (the log period), one line: the first controller it disagrees with
        for name, c in s.controllers.items():
            # The logs are aligned sample by sample (closed_loop's module docstring).
            if not math.isclose(c.period, s.simulator.log_period, rel_tol=1e-12):
                raise ScenarioError(
                    f"simulator.log_period ({s.simulator.log_period!r} s) must equal "
                    f"controllers.{name}.period ({c.period!r} s): the held signals are aligned to their "
                    "samples"
                )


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


def _metric_subspace(key: str) -> str | None:
    """The task subspace a metric needs ("position", "orientation", "force"), or None."""
    if "_Ep" in key:
        return "position"
    if "_Eo" in key:
        return "orientation"
    if "_Ef" in key or key.startswith(("min_P", "contact_lost")):
        return "force"
    return None


def _check_acceptance(s: Scenario) -> None:
    """Every bound names a metric the runs measure, with a finite number; no lower bound above its upper."""
    keys = metric_keys(s.settle_time)
    sizes = {"position": s.task_frame.l_p, "orientation": s.task_frame.l_o, "force": s.task_frame.j}
    manipulability = any(
        c.map == "constrained" and c.objective.startswith("manipulability") for c in s.controllers.values()
    )
    blocks = [("acceptance", s.acceptance)]
    blocks += [(f"controllers.{name}.acceptance", c.acceptance) for name, c in s.controllers.items()]
    for where, block in blocks:
        for kind in ("max", "min"):
            for key, bound in getattr(block, kind).items():
                if key not in keys:
                    raise ScenarioError(
                        f"{where}.{kind}: unknown metric {key!r}; the metrics (the 'after' ones for "
                        f"settle_time = {s.settle_time:g} s) are {', '.join(keys)}"
                    )
                _finite(f"{where}.{kind}.{key}", bound)
                subspace = _metric_subspace(key)
                if subspace is not None and not sizes[subspace]:
                    raise ScenarioError(
                        f"{where}.{kind}.{key}: the task has no {subspace} rows (task_frame), so no run "
                        "measures this metric"
                    )
                if key == "min_w_over_wmax" and not manipulability:
                    raise ScenarioError(
                        f"{where}.{kind}.{key}: measured only with a controller of map 'constrained' and a "
                        "manipulability objective"
                    )
    for name in s.controllers:
        upper, lower, _ = controller_acceptance(s, name)
        for key in sorted(set(upper) & set(lower)):
            if lower[key] > upper[key]:
                raise ScenarioError(
                    f"controllers.{name}: the acceptance bounds of {key} cannot both hold: "
                    f"min {lower[key]:g} > max {upper[key]:g}"
                )


def ReadScenario(*, filename: str | Path | None = None, data: str | None = None) -> Scenario:
    """A :class:`Scenario` from a YAML file or string, checked against the schema only (strict YAML, then
    Drake's ``yaml_load_typed``); its values are not validated (:func:`LoadScenario` does that).

    Raises:
        ScenarioError: a missing file, malformed YAML, an unknown field or a value of the wrong kind.
    """
    if (filename is None) == (data is None):
        raise ScenarioError("LoadScenario needs exactly one of filename= or data=")
    try:
        if filename is not None:
            data = read_yaml_text(Path(filename))
        if not data or not data.strip():
            raise StrictYamlError("the YAML is empty")
        check_document(data, Scenario)  # what Drake's loader cannot see (module docstring)
        data = tag_mapping(data, "theta0", "!ToolPose")  # Drake's loader needs the Union's tag
    except StrictYamlError as e:
        problems = e.problems or [str(e)]
        raise ScenarioError(*(p if p.startswith("scenario") else f"scenario: {p}" for p in problems)) from e
    try:
        # The controllers are exactly the file's (by default Drake would keep the default "proposed" too).
        return yaml_load_typed(schema=Scenario, data=data, retain_map_defaults=False)
    except (RuntimeError, ValueError, TypeError) as e:
        raise ScenarioError(f"scenario: {first_line(e)}") from e
    except Exception as e:  # the YAML parser's own errors (malformed text)
        raise ScenarioError(f"scenario: malformed YAML: {first_line(e)}") from e


def LoadScenario(*, filename: str | Path | None = None, data: str | None = None) -> Scenario:
    """Loads a :class:`Scenario` from a YAML file or string (:func:`ReadScenario`) and validates its fields
    (:func:`validate_scenario`). It reads text only and builds no plant: the checks that need the model are
    :func:`rrc_drake.checks.LoadChecked`'s.

    Raises:
        ScenarioError: a missing file, malformed YAML, an unknown field or a bad value, naming it.
    """
    scenario = ReadScenario(filename=filename, data=data)
    validate_scenario(scenario)
    return scenario
