"""The fields of a :class:`~rrc_drake.scenario.schema.Scenario` checked (:func:`validate_scenario`): values,
sizes, ranges and the combinations that cannot work; with the model's number of joints once it is known. Every
problem is a one-line :class:`~rrc_drake.scenario.errors.ScenarioError` naming the field."""

from __future__ import annotations

import math
import re

import numpy as np
from pydrake.systems.analysis import GetIntegrationSchemes

from rrc_drake.console import first_line
from rrc_drake.kinematics import TaskFrameConfig
from rrc_drake.metrics import metric_keys
from rrc_drake.objectives import NULL_SPACE_NAMES, OBJECTIVE_NAMES
from rrc_drake.scenario.errors import ErrorCollector, ScenarioError
from rrc_drake.scenario.schema import (
    CONTROLLER_KINDS,
    MAP_NAMES,
    MAX_ABS_THETA0,
    MAX_DURATION_S,
    ControllerConfig,
    PostureParams,
    Scenario,
    ToolPose,
    controller_acceptance,
)
from rrc_drake.systems.trajectory import DesiredTrajectoryParams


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
        _check_angles("theta0.seed", pose.seed)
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
    _check_angles(name, values)


def _check_angles(name: str, values) -> None:
    """No joint angle of θ(0) (or of a tool pose's seed) beyond :data:`MAX_ABS_THETA0` in magnitude."""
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
