"""Scenarios: dataclasses that say everything a closed-loop run needs, loadable from YAML.

In the style of Drake's ``LoadScenario`` (RussTedrake/manipulation): ``LoadScenario(filename=..., data=...)``
uses ``pydrake.common.yaml.yaml_load_typed``; unknown fields are errors. A scenario holds one plant, one task
and any number of named controllers (the paper compares "proposed" and "wp"), each run separately.

The paper's three scenarios (section 5, SPEC §7) are `examples/sim1a.yaml`, `sim1b.yaml`, `sim2.yaml`.
"""

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.common.yaml import yaml_load_typed
from pydrake.systems.analysis import GetIntegrationSchemes

from rrc_drake.diagrams.plant import PlantConfig
from rrc_drake.kinematics import TaskFrameConfig
from rrc_drake.objectives import NULL_SPACE_NAMES, OBJECTIVE_NAMES
from rrc_drake.systems.adaptive import (
    ConstraintLawParams,
    ForceLawParams,
    OrientationLawParams,
    PositionLawParams,
)
from rrc_drake.systems.maps import MAP_SYSTEMS
from rrc_drake.systems.monitor import RuntimeLimits
from rrc_drake.systems.trajectory import DesiredTrajectoryParams

#: F→T maps by name: the first line of each map system's docstring (its equation, model-free or not).
MAP_NAMES: dict[str, str] = {name: cls.__doc__.strip().splitlines()[0] for name, cls in MAP_SYSTEMS.items()}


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
            well defined at θ(0), else "projected".
        period: controller sampling period [s] (the paper: 1 ms).
        gravity_compensation: add the model's gravity torque G(θ) to T. Model-based, like maps (8), (15),
            (27): there for comparison, never part of the model-free controllers.
        position, orientation, force, constraint: the adaptive laws' parameters (SPEC §4 defaults;
            orientation: :class:`~rrc_drake.systems.adaptive.OrientationLawParams`).
    """

    map: str = "jacobian_transpose"
    rho: float = 0.0
    objective: str = "manipulability_absolute"
    posture: PostureParams = field(default_factory=PostureParams)
    null_space: str = "auto"
    period: float = 1e-3
    gravity_compensation: bool = False
    position: PositionLawParams = field(default_factory=PositionLawParams)
    orientation: OrientationLawParams = field(default_factory=OrientationLawParams)
    force: ForceLawParams = field(default_factory=ForceLawParams)
    constraint: ConstraintLawParams = field(default_factory=ConstraintLawParams)


@dataclass
class SimulatorSettings:
    """How the continuous plant is integrated (the controller is sampled regardless).

    Attributes:
        integrator: a Drake integrator scheme name ("runge_kutta3", "runge_kutta5", "radau3", ...).
        accuracy: the error-controlled integrator's target accuracy.
        max_step: the largest integration step [s].
        log_period: sampling period of the loggers [s] (it must equal the controller period).
        log_decimation: keep the adaptive laws' states (gains, integrals) every this many samples (≥ 1);
            the signals that the metrics use (joint state, T, F, y, P, ψ) are always kept at every sample.
            For long runs: the adaptive states are most of what a run logs.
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
        theta0: θ(0) [rad] (n numbers), or "optimal": the maximizer of the first controller's objective with
            the tip at the trajectory's start, found by integrating (29) from ``theta0_start``.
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
    ok = isinstance(value, (int, float)) and math.isfinite(value)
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


def ValidateScenario(scenario: Scenario, num_joints: int | None = None) -> None:
    """Checks the fields that the dataclasses alone cannot; raises :class:`ScenarioError` naming the field.

    Args:
        num_joints: n, if known, to check θ(0)'s size.
    """
    s = scenario
    if not isinstance(s.name, str) or not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]*", s.name):
        raise ScenarioError(f"name must be a plain file name (letters, digits, _ . -), got {s.name!r}")
    _finite("duration", s.duration, positive=True)
    if s.duration > MAX_DURATION_S:
        raise ScenarioError(
            f"duration must be at most {MAX_DURATION_S:g} s (the logs are kept in memory), got {s.duration!r}"
        )
    _finite("settle_time", s.settle_time, nonnegative=True)
    try:
        s.limits.validate()
    except ValueError as e:
        raise ScenarioError(str(e)) from e
    try:
        s.plant.__post_init__()
        s.plant.wall.__post_init__()
        s.task_frame.__post_init__()
    except ValueError as e:
        raise ScenarioError(str(e)) from e
    l_p, j = s.task_frame.l_p, s.task_frame.j
    try:
        s.trajectory.vectors(l_p, j)
    except ValueError as e:
        raise ScenarioError(f"trajectory: {e}") from e
    if isinstance(s.theta0, str):
        if s.theta0 != "optimal":
            raise ScenarioError(f"theta0 must be a list of joint angles or 'optimal', got {s.theta0!r}")
        if num_joints is not None:
            _vector("theta0_start", s.theta0_start, num_joints)
    elif num_joints is not None:
        _vector("theta0", s.theta0, num_joints)
    if not s.controllers:
        raise ScenarioError("controllers must name at least one controller")
    for name, c in s.controllers.items():
        where = f"controllers.{name}"
        if c.map not in MAP_NAMES:
            raise ScenarioError(f"{where}.map: unknown map {c.map!r}; one of {', '.join(MAP_NAMES)}")
        _finite(f"{where}.rho", c.rho, nonnegative=True)
        for law in ("position", "force", "constraint"):
            try:
                getattr(c, law).validate()
            except (ValueError, TypeError) as e:
                raise ScenarioError(f"{where}.{law}: {e}") from e
        _finite(f"{where}.period", c.period, positive=True)
        if c.map == "constrained":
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
    if frame.j == 1 and not np.allclose(frame.R_force[0], -wall.unit_normal, atol=1e-9):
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
    if filename is not None:
        path = Path(filename)
        if not path.is_file():
            raise ScenarioError(f"scenario file: no such file {str(filename)!r}")
        data = path.read_text()
    if not data or not data.strip():
        raise ScenarioError("scenario: the YAML is empty")
    try:
        scenario = yaml_load_typed(schema=Scenario, data=data)
    except (RuntimeError, ValueError, TypeError) as e:
        raise ScenarioError(f"scenario: {_first_line(e)}") from e
    except Exception as e:  # the YAML parser's own errors (malformed text)
        raise ScenarioError(f"scenario: malformed YAML: {_first_line(e)}") from e
    ValidateScenario(scenario)
    return scenario


def _first_line(e: BaseException) -> str:
    text = str(e).strip()
    return text.splitlines()[0] if text else type(e).__name__
