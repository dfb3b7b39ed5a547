"""Scenarios: dataclasses that say everything a closed-loop run needs, loadable from YAML.

In the style of Drake's ``LoadScenario`` (RussTedrake/manipulation): ``LoadScenario(filename=..., data=...)``
uses ``pydrake.common.yaml.yaml_load_typed``; unknown fields are errors. A scenario holds one plant, one task
and any number of named controllers (the paper compares "proposed" and "wp"), each run separately.

The text is first checked strictly against the dataclasses (:mod:`rrc_drake.diagrams.strict_yaml`): Drake's
loader cannot see a duplicated key, reads the string "0.05" as a number, and words a value of the wrong kind
in Python's terms. Every problem is a :class:`ScenarioError` whose one-line message names the field by its
dotted path (``controllers.proposed.position.K_pp.k1``) and says what is expected. The named controllers are
exactly those of the file (Drake's default would merge them with the default "proposed" controller).

The paper's three scenarios (section 5, SPEC §7) are `examples/sim1a.yaml`, `sim1b.yaml`, `sim2.yaml`.
"""

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.common.yaml import yaml_load_typed
from pydrake.systems.analysis import GetIntegrationSchemes

from rrc_drake.diagrams.measurement import SensorConfig
from rrc_drake.diagrams.plant import PlantConfig
from rrc_drake.diagrams.strict_yaml import StrictYamlError, check_document, read_yaml_text
from rrc_drake.kinematics import TaskFrameConfig
from rrc_drake.objectives import NULL_SPACE_NAMES, OBJECTIVE_NAMES
from rrc_drake.systems.adaptive import (
    ConstraintLawParams,
    ForceLawParams,
    OrientationLawParams,
    PositionLawParams,
)
from rrc_drake.systems.impedance import ImpedanceParams
from rrc_drake.systems.maps import MAP_SYSTEMS
from rrc_drake.systems.monitor import RuntimeLimits
from rrc_drake.systems.osc import OscParams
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
        position, orientation, force, constraint: the adaptive laws' parameters (SPEC §4 defaults;
            orientation: :class:`~rrc_drake.systems.adaptive.OrientationLawParams`).
        kind: one of :data:`CONTROLLER_KINDS`: "paper" (the default: the adaptive laws and ``map``), "osc"
            (Isaac Lab's operational-space controller, its gains in ``osc``) or "impedance" (franka_ros's
            Cartesian impedance controller, its gains in ``impedance``). The baselines use the controller
            model (``controller_model``) and ignore map, rho, objective, the laws and gravity_compensation.
        osc: :class:`~rrc_drake.systems.osc.OscParams` (kind "osc").
        impedance: :class:`~rrc_drake.systems.impedance.ImpedanceParams` (kind "impedance").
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
    kind: str = "paper"
    osc: OscParams = field(default_factory=OscParams)
    impedance: ImpedanceParams = field(default_factory=ImpedanceParams)


@dataclass
class SimulatorSettings:
    """How the continuous plant is integrated (the controller is sampled regardless).

    Attributes:
        integrator: a Drake integrator scheme name ("runge_kutta3", "runge_kutta5", "radau3", ...).
        accuracy: the error-controlled integrator's target accuracy.
        max_step: the largest integration step [s].
        log_period: sampling period of the loggers [s] (it must equal the controller period).
        log_decimation: keep one sample in this many (≥ 1) of every logged signal, for long runs; the
            metrics are accumulated from every sample while the run streams (rrc_drake.diagrams.logs).
    """

    integrator: str = "runge_kutta3"
    accuracy: float = 1e-6
    max_step: float = 1e-3
    log_period: float = 1e-3
    log_decimation: int = 1


#: The fast configuration's integration: RK3 with error control loose enough that every 1 ms controller
#: period is one step. The metrics of the six paper runs stay within 0.02 % of the reference settings
#: (:class:`SimulatorSettings` defaults; which in turn are within 1e-4 of RK5 at 1e-10), see the README.
FAST_SIMULATOR = SimulatorSettings(integrator="runge_kutta3", accuracy=1e-4, max_step=1e-2)


@dataclass
class Scenario:
    """One plant, one task, named controllers.

    Attributes:
        name: scenario name (used for output files).
        duration: simulated time [s].
        theta0: θ(0) [rad] (n numbers), or "optimal": the maximizer of the objective of the first controller
            with map "constrained", with the tip at the trajectory's start, found by integrating (29) from
            ``theta0_start``.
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
        sensors: sensor noise and delay (:class:`~rrc_drake.diagrams.measurement.SensorConfig`).
        controller_model: the plant that the model-based maps (8), (15), (27) and gravity compensation
            believe in; by default the nominal model of ``plant`` (no payload, unit mass and damping
            scales), so perturbing the simulated plant does not perturb their model.
        unknown_wall_tilt_deg: the largest angle [deg] between the task frame's force axis and
            −plant.wall.normal that the scenario accepts: a wall tilted in a way the controllers are not told
            (their task frame keeps the nominal wall). 0 (the default): the force axis must be −normal.
    """

    name: str = "scenario"
    duration: float = 1.0
    theta0: list[float] | str = field(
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
    unknown_wall_tilt_deg: float = 0.0


#: The longest run a scenario may ask for [s]: at a 1 ms log period its logs take about 1 GB.
MAX_DURATION_S = 3600.0


class ScenarioError(ValueError):
    """A scenario that cannot be run; the message names the field."""


def WallSurfaceCoordinates(scenario: Scenario) -> np.ndarray:
    """z_C of the wall surface (j): the force-subspace coordinates, in C, of a point on the wall.

    A tip on the surface has y_C = [x; WallSurfaceCoordinates(scenario)] (for the paper's wall, z_C = 0).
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
    return _CLASS_PREFIX.sub(f"{where}.", _first_line(e), count=1)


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
        raise ScenarioError(f"{where}.{c.kind}.{_first_line(e)}") from e


def ValidateScenario(scenario: Scenario, num_joints: int | None = None) -> None:
    """Checks the fields that the dataclasses alone cannot; raises :class:`ScenarioError` naming the field.

    Args:
        num_joints: n, if known, to check θ(0)'s size.
    """
    s = scenario
    if not isinstance(s.name, str) or not PLAIN_NAME.fullmatch(s.name):
        raise ScenarioError(f"name must be a plain file name (letters, digits, _ . -), got {s.name!r}")
    _finite("duration", s.duration, positive=True)
    if s.duration > MAX_DURATION_S:
        raise ScenarioError(
            f"duration must be at most {MAX_DURATION_S:g} s (the logs are kept in memory), got {s.duration!r}"
        )
    _finite("settle_time", s.settle_time, nonnegative=True)
    try:
        s.limits.validate()
        s.sensors.validate()
    except ValueError as e:
        raise ScenarioError(str(e)) from e
    try:
        s.plant.__post_init__()
        s.plant.wall.__post_init__()
        s.task_frame.__post_init__()
    except ValueError as e:
        raise ScenarioError(_in_section("plant.wall", e)) from e
    l_p, j = s.task_frame.l_p, s.task_frame.j
    _check_trajectory_sizes(s.trajectory, l_p, j)
    try:
        s.trajectory.vectors(l_p, j)
    except ValueError as e:
        message = _in_section("trajectory", e)
        raise ScenarioError(message if message.startswith("trajectory") else f"trajectory: {message}") from e
    if isinstance(s.theta0, str):
        if s.theta0 != "optimal":
            raise ScenarioError(f"theta0 must be a list of joint angles or 'optimal', got {s.theta0!r}")
        if num_joints is not None:
            _vector("theta0_start", s.theta0_start, num_joints)
    elif num_joints is not None:
        _vector("theta0", s.theta0, num_joints)
    if not s.controllers:
        raise ScenarioError(
            "controllers must name at least one controller, e.g. "
            "controllers: {proposed: {map: jacobian_transpose}}"
        )
    sizes = _law_sizes(s.task_frame, num_joints)
    for name, c in s.controllers.items():
        where = f"controllers.{name}"
        if c.expected_status not in ("complete", "diverged"):
            raise ScenarioError(
                f"{where}.expected_status must be 'complete' or 'diverged', got {c.expected_status!r}"
            )
        if not isinstance(name, str) or not PLAIN_NAME.fullmatch(name):
            raise ScenarioError(
                f"controllers: the name {name!r} must be a plain file name (letters, digits, _ . -): it "
                "names the output files"
            )
        if c.map not in MAP_NAMES:
            raise ScenarioError(f"{where}.map: unknown map {c.map!r}; one of {', '.join(MAP_NAMES)}")
        _finite(f"{where}.rho", c.rho, nonnegative=True)
        for law in _LAWS:
            try:
                getattr(c, law).validate()
            except (ValueError, TypeError) as e:
                raise ScenarioError(_in_section(f"{where}.{law}", e)) from e
            if sizes[law] is not None and (law != "constraint" or c.map == "constrained"):
                _check_initial_values(where, law, getattr(c, law), sizes[law])
        _finite(f"{where}.period", c.period, positive=True)
        _check_kind(where, c, s.task_frame, num_joints)
        if c.map == "constrained":
            if c.objective == "posture" and num_joints is not None:
                _check_posture(where, c.posture, num_joints)
            if c.objective not in OBJECTIVE_NAMES:
                raise ScenarioError(
                    f"{where}.objective: unknown objective {c.objective!r}; "
                    f"one of {', '.join(OBJECTIVE_NAMES)}"
                )
            if c.null_space not in NULL_SPACE_NAMES:
                raise ScenarioError(
                    f"{where}.null_space: unknown {c.null_space!r}; one of {', '.join(NULL_SPACE_NAMES)}"
                )
    if s.theta0 == "optimal" and not any(c.map == "constrained" for c in s.controllers.values()):
        # Without an objective "optimal" has no meaning; the scenario must say which objective.
        raise ScenarioError("theta0: 'optimal' needs a controller with map 'constrained' (its objective)")
    _finite("simulator.accuracy", s.simulator.accuracy, positive=True)
    _finite("simulator.max_step", s.simulator.max_step, positive=True)
    _finite("simulator.log_period", s.simulator.log_period, positive=True)
    d = s.simulator.log_decimation
    if isinstance(d, bool) or not isinstance(d, int) or d < 1:
        raise ScenarioError(f"simulator.log_decimation must be an integer ≥ 1, got {d!r}")
    if s.simulator.integrator not in GetIntegrationSchemes():
        raise ScenarioError(
            f"simulator.integrator: unknown scheme {s.simulator.integrator!r}; "
            f"one of {', '.join(GetIntegrationSchemes())}"
        )
    for name, c in s.controllers.items():
        # The logs are aligned sample by sample (closed_loop's module docstring).
        if not math.isclose(c.period, s.simulator.log_period, rel_tol=1e-12):
            raise ScenarioError(
                f"simulator.log_period ({s.simulator.log_period!r} s) must equal controllers.{name}.period "
                f"({c.period!r} s): the held signals are aligned to their samples"
            )
    frame, wall = s.task_frame, s.plant.wall
    _finite("unknown_wall_tilt_deg", s.unknown_wall_tilt_deg, nonnegative=True)
    if s.unknown_wall_tilt_deg > 0 and frame.j == 1:
        cos = float(np.clip(frame.R_force[0] @ -wall.unit_normal, -1.0, 1.0))
        tilt = math.degrees(math.acos(cos))
        if tilt > s.unknown_wall_tilt_deg + 1e-9:
            raise ScenarioError(
                f"plant.wall.normal is tilted {tilt:.6g}° from the task frame's force axis, more than "
                f"unknown_wall_tilt_deg = {s.unknown_wall_tilt_deg!r}"
            )
    elif frame.j == 1 and not np.allclose(frame.R_force[0], -wall.unit_normal, atol=1e-9):
        raise ScenarioError(
            f"task_frame.axes: the force axis {frame.axes[frame.l_p]!r} must point into the wall, "
            f"i.e. equal −plant.wall.normal = {(-wall.unit_normal).tolist()!r}"
        )


def LoadScenario(*, filename: str | Path | None = None, data: str | None = None) -> Scenario:
    """Loads a :class:`Scenario` from a YAML file or string (Drake's yaml_load_typed); validates it.

    Raises:
        ScenarioError: a missing file, malformed YAML, an unknown field or a bad value, naming it.
    """
    if (filename is None) == (data is None):
        raise ScenarioError("LoadScenario needs exactly one of filename= or data=")
    try:
        if filename is not None:
            data = read_yaml_text(Path(filename))
        if not data or not data.strip():
            raise StrictYamlError("the YAML is empty")
        check_document(data, Scenario)  # what Drake's loader cannot see (module docstring)
    except StrictYamlError as e:
        message = str(e)
        raise ScenarioError(message if message.startswith("scenario") else f"scenario: {message}") from e
    try:
        # The controllers are exactly the file's (by default Drake would keep the default "proposed" too).
        scenario = yaml_load_typed(schema=Scenario, data=data, retain_map_defaults=False)
    except (RuntimeError, ValueError, TypeError) as e:
        raise ScenarioError(f"scenario: {_first_line(e)}") from e
    except Exception as e:  # the YAML parser's own errors (malformed text)
        raise ScenarioError(f"scenario: malformed YAML: {_first_line(e)}") from e
    ValidateScenario(scenario)
    return scenario


def _first_line(e: BaseException) -> str:
    text = str(e).strip()
    return text.splitlines()[0] if text else type(e).__name__
