"""Plausibility of a valid scenario, before it runs: set-ups that cannot work are refused with their reason.

Why: every field of a scenario can be valid on its own and the whole still impossible. Such runs used to
start and exit 0 after minutes: θ(0) at a singular pose (the arm stretched, torques of 7e11 N·m), a
trajectory beyond the arm's reach, a pulling force set-point against a wall that can only push, a 1e-7 s
period (84 s and 541 MB for 0.05 s simulated), a wall stiffness of 1e30 N/m (88 s to reach 10 ms), gains of
1e30. :func:`check_plausible` refuses them, each with a :class:`~rrc_drake.scenario.errors.ScenarioError`
whose message names the field and gives the reason (the number that fails and the bound it fails):

- **Sampling and cost**: the controller period is at least :data:`MIN_PERIOD_S`; a run has at most
  :data:`MAX_SAMPLES` controller samples and at most :data:`MAX_STEPS` integration steps of the scenario's
  own settings (``max_step``, a discrete plant's ``time_step``); the accuracy is not below
  :data:`MIN_ACCURACY`; the logs of all controllers fit where they go (:func:`log_place`, as
  ``simulate_closed_loop`` places them): a run streamed to ``.npy`` files (every run of more than
  ``logs.IN_MEMORY_ROWS`` stored rows, and every run of ``reproduce``/``simulate``) needs their size and the
  ``.npz`` packed beside them in the free space of the folder's disk; a short run kept in memory needs at
  most half of this machine's memory; the sensors' delay is shorter than the run and their seed fits the
  random generator.
- **Stiffness**: the wall's contact period 2π√(m/k), with m the arm's whole mass (an upper bound of the
  tip's effective mass, so the estimate is lenient), is at least two controller periods: a sampled force
  controller cannot act on a contact that oscillates faster than it samples, and the integrator would need
  steps far below the contact period.
- **Gains**: no parameter of an adaptive law in use, and not ρ, beyond :data:`MAX_GAIN` in magnitude (the
  paper's largest is 3.6e6): such gains make the closed loop impossibly stiff.
- **Trajectory**: at least :data:`MIN_SAMPLES_PER_CYCLE` controller samples per cycle of the position
  profile; a positive force set-point over the whole run (a wall pushes, it cannot pull) and below
  ``limits.max_contact_force``; every sampled x_d(t) (with the tip on the wall) inside the arm's reach.
- **θ(0)**: the task Jacobian has full rank m there (σ_min/σ_max ≥ :data:`MIN_SINGULAR_RATIO`), and the arm
  has at least m joints; θ(0) lies within the model's joint limits; the tip at θ(0) is within
  ``start_tolerance`` of x_d(0) in the translational rows of the position subspace (a controller started
  metres away from its set-point saturates and diverges); with force rows, the tip is no farther from the
  wall than ``max_approach_speed × settle_time`` (it must be in contact when the "after" metrics begin).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable, RevoluteJoint

from rrc_drake.diagrams.closed_loop import MakeClosedLoop
from rrc_drake.diagrams.initial_pose import LIMIT_TOLERANCE, scenario_kinematics
from rrc_drake.diagrams.loop_parts import ClosedLoop
from rrc_drake.plant.arm_and_wall import MakeControllerPlant
from rrc_drake.plant.arm_model import TIP_FRAME_NAME
from rrc_drake.scenario.errors import ErrorCollector, ScenarioError
from rrc_drake.scenario.schema import Scenario, ToolPose, wall_surface_coordinates
from rrc_drake.simulation.logs import IN_MEMORY_ROWS, count_stored_rows
from rrc_drake.systems.trajectory import DesiredTrajectory

__all__ = ["arm_reach", "check_plausible", "log_place", "log_sizes"]

#: The shortest controller period [s] (100 kHz): no arm controller samples faster, and each sample costs
#: tens of µs of wall time (the paper's period is 1 ms).
MIN_PERIOD_S = 1e-5
#: Controller samples of one run: each is one Python update (~0.1 ms of wall time) and one row of logs.
MAX_SAMPLES = 20_000_000
#: Integration steps of one run at the scenario's largest step (max_step, or a discrete plant's time_step).
MAX_STEPS = 20_000_000
#: The smallest error-controlled accuracy: below it, double-precision round-off of the state dominates.
MIN_ACCURACY = 1e-14
#: The largest |gain| (and |ρ|): beyond it the closed loop is impossibly stiff to integrate.
MAX_GAIN = 1e12
#: The fewest controller samples per cycle of the desired position (the Nyquist rate is 2).
MIN_SAMPLES_PER_CYCLE = 20
#: σ_min/σ_max of J at θ(0) below this is a singular pose.
MIN_SINGULAR_RATIO = 1e-6
#: The sampled times of x_d(t) for the reach check.
REACH_SAMPLES = 201
#: The logs' memory over their raw size, for a run kept in memory: the log buffers, their copy into arrays,
#: the derived signals.
LOG_MEMORY_FACTOR = 3.0
#: The share of the machine's memory the logs kept in memory may take.
MEMORY_SHARE = 0.5
#: The disk a run streamed to files takes over its loggers' raw size (8 bytes a number): the ``.npy`` rows
#: (the loggers' numbers and the derived signals E_p, E_o, E_f, θ, θ̇: 1.09 times, 428 bytes per sample for
#: sim1b's 49 logged numbers) and the ``.npz`` packed from them (0.84 of the files, measured over 3600 s),
#: which sit side by side until ``reproduce`` has drawn the figures.
LOG_DISK_FACTOR = 2.0


def check_plausible(
    scenario: Scenario,
    theta0: np.ndarray,
    log_folder: Path | str | None = None,
    built: dict[str, ClosedLoop] | None = None,
) -> None:
    """Refuses a validated scenario (``check_scenario``) that cannot run sensibly (module docstring).

    Every problem is reported (:class:`~rrc_drake.scenario.errors.ErrorCollector`); a check that depends
    on another (θ(0)'s tip against x_d(0) needs a regular θ(0) and a reachable x_d) runs only if that one
    passed, and the memory estimate (which builds the closed loops) only if all others passed.

    Args:
        theta0: θ(0) (``initial_configuration(scenario)``).
        log_folder: where the runs' logs will be streamed (``simulate_closed_loop``'s ``log_folder``; it need
            not exist yet), or None: ``simulate_closed_loop``'s default (:func:`log_place`).
        built: if given, receives the fused closed loops that the memory estimate built (by controller),
            for the runs to reuse (:class:`~rrc_drake.checks.input.CheckedScenario`).

    Raises:
        ScenarioError: naming the field and the reason, one message per problem.
    """
    errors = ErrorCollector()
    for check in (_check_sampling, _check_gains, _check_force_setpoints, _check_trajectory_rate):
        with errors.check():
            check(scenario)
    plant = MakeControllerPlant(scenario.plant)
    context = plant.CreateDefaultContext()
    theta0 = np.asarray(theta0, dtype=float)
    plant.SetPositions(context, theta0)
    with errors.check():
        _check_stiffness(scenario, plant, context)
    with errors.check():
        _check_limits(scenario, plant, theta0)
    before = len(errors.messages)
    with errors.check():
        _check_rank(scenario, plant, theta0)
    with errors.check():
        _check_reach(scenario, plant, context)
    if len(errors.messages) == before:  # θ(0) regular and x_d reachable: compare the two
        with errors.check():
            _check_start(scenario, theta0)
        with errors.check():
            _check_approach(scenario, plant, context)
        with errors.check():
            _check_osc_rank(scenario, plant, context)
    if errors.ok:
        with errors.check():
            _check_memory(scenario, theta0, log_folder, built)
    errors.raise_if_any()


# ----------------------------------------------------------------------------------------------------------
# Sampling, integration cost, memory
# ----------------------------------------------------------------------------------------------------------


def _check_sampling(s: Scenario) -> None:
    for name, c in s.controllers.items():
        if s.duration < c.period:
            raise ScenarioError(
                f"duration = {s.duration:g} s is shorter than controllers.{name}.period = {c.period:g} s: "
                "the run would end before the controller's first sample after t = 0"
            )
        if c.period < MIN_PERIOD_S:
            raise ScenarioError(
                f"controllers.{name}.period = {c.period:g} s is below {MIN_PERIOD_S:g} s: no arm controller "
                "samples faster than 100 kHz, and each sample costs tens of µs of wall time (the paper's "
                "period is 1 ms)"
            )
        samples = s.duration / c.period
        if samples > MAX_SAMPLES:
            raise ScenarioError(
                f"duration / controllers.{name}.period = {s.duration:g} s / {c.period:g} s = {samples:.3g} "
                f"samples, more than {MAX_SAMPLES:.3g}: each is a controller update (~0.1 ms of wall time) "
                "and a row of logs; shorten the duration or lengthen the period"
            )
    sensors = getattr(s, "sensors", None)
    delay = getattr(sensors, "delay_samples", 0)
    samples = min(s.duration / c.period for c in s.controllers.values())
    if isinstance(delay, int) and delay > samples:
        raise ScenarioError(
            f"sensors.delay_samples = {delay} is more than the run's {samples:.0f} controller samples: the "
            "controller would never see a measurement (and the delay line would hold them all)"
        )
    seed = getattr(sensors, "seed", 0)
    if isinstance(seed, int) and not 0 <= seed < 2**32:
        raise ScenarioError(f"sensors.seed = {seed} must be below 2^32 (the random generator's seed)")
    sim = s.simulator
    if sim.accuracy < MIN_ACCURACY:
        raise ScenarioError(
            f"simulator.accuracy = {sim.accuracy:g} is below {MIN_ACCURACY:g}: double-precision round-off "
            "of the state is larger, so the error-controlled integrator cannot reach it"
        )
    for field, step in (("simulator.max_step", sim.max_step), ("plant.time_step", s.plant.time_step)):
        if step > 0 and s.duration / step > MAX_STEPS:
            raise ScenarioError(
                f"{field} = {step:g} s makes {s.duration / step:.3g} integration steps over duration = "
                f"{s.duration:g} s, more than {MAX_STEPS:.3g}"
            )


def _physical_memory() -> int | None:
    """This machine's memory [bytes], or None where the system does not say."""
    try:
        return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, ValueError, OSError):
        return None


def log_sizes(
    scenario: Scenario, theta0: np.ndarray, built: dict[str, ClosedLoop] | None = None
) -> dict[str, tuple[int, int]]:
    """(stored rows, logged numbers per row) of each controller's run, by controller.

    The numbers per row are those of the loggers of the controller's fast closed loop (built, not run) and the
    time; the rows those a complete run stores (``logs.count_stored_rows``: one per controller sample, one in
    ``simulator.log_decimation`` kept). ``built``, if given, receives the loops (by controller).
    """
    sizes = {}
    for name, c in scenario.controllers.items():
        try:
            loop = MakeClosedLoop(scenario, name, theta0, fused=True)
        except ScenarioError:
            raise
        except (ValueError, RuntimeError, ArithmeticError, np.linalg.LinAlgError) as e:
            text = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
            raise ScenarioError(f"controllers.{name}: cannot be built at θ(0): {text}") from e
        if built is not None:
            built[name] = loop
        width = sum(sink.get_input_port().size() for sink in loop.loggers.values()) + 1  # + the time
        rows = count_stored_rows(scenario.duration, c.period, scenario.simulator.log_decimation)
        sizes[name] = (rows, width)
    return sizes


def log_place(rows: int, log_folder: Path | str | None) -> Path | None:
    """The folder a run of ``rows`` stored rows streams its logs into, or None: they stay in memory, as
    ``simulate_closed_loop`` decides without ``in_memory``: ``log_folder`` if given, else memory for at most
    ``logs.IN_MEMORY_ROWS`` rows and the temporary folder for more."""
    if log_folder is not None:
        return Path(os.fspath(log_folder))
    return None if rows <= IN_MEMORY_ROWS else Path(tempfile.gettempdir())


def _free_disk(folder: Path) -> tuple[Path, int] | None:
    """(the nearest existing folder of ``folder``, its disk's free bytes), or None where it cannot be told
    (a file system of no size, such as /proc, does not count its space: writing there fails on its own)."""
    for existing in [folder, *folder.parents]:
        if existing.is_dir():
            try:
                usage = shutil.disk_usage(existing)
            except OSError:
                return None
            return (existing, usage.free) if usage.total > 0 else None
    return None


def _check_memory(
    s: Scenario, theta0: np.ndarray, log_folder: Path | str | None = None, built: dict | None = None
) -> None:
    in_memory, on_disk = [], {}  # (controller, rows, width); by folder
    for name, (rows, width) in log_sizes(s, theta0, built).items():
        folder = log_place(rows, log_folder)
        if folder is None:
            in_memory.append((name, rows, width))
        else:
            on_disk.setdefault(folder, []).append((name, rows, width))
    for folder, runs in on_disk.items():
        need = sum(rows * width * 8 * LOG_DISK_FACTOR for _, rows, width in runs)
        free = _free_disk(folder)
        if free is not None and need > free[1]:
            raise ScenarioError(
                f"duration = {s.duration:g} s: the logs of {len(runs)} controller(s) would take about "
                f"{need / 1e9:.3g} GB on disk ({_sizes(runs)}, their .npy files and the .npz packed from "
                f"them), more than the {free[1] / 1e9:.3g} GB free in {str(free[0])!r}; free some space "
                "there, write the outputs to another disk, shorten the duration or thin the logs "
                "(simulator.log_decimation)"
            )
    need = sum(rows * width * 8 * LOG_MEMORY_FACTOR for _, rows, width in in_memory)
    have = _physical_memory()
    if in_memory and have is not None and need > MEMORY_SHARE * have:
        raise ScenarioError(
            f"duration = {s.duration:g} s: the logs of {len(in_memory)} controller(s), kept in memory, would "
            f"take about {need / 1e9:.3g} GB ({_sizes(in_memory)}), more than half of this machine's "
            f"{have / 1e9:.3g} GB; shorten the duration or thin the logs (simulator.log_decimation)"
        )


def _sizes(runs: list[tuple[str, int, int]]) -> str:
    return "; ".join(f"{name}: {rows} rows of {width} numbers" for name, rows, width in runs)


# ----------------------------------------------------------------------------------------------------------
# Stiffness and gains
# ----------------------------------------------------------------------------------------------------------


def _check_stiffness(s: Scenario, plant: MultibodyPlant, context) -> None:
    mass = float(plant.CalcTotalMass(context))
    if not mass > 0:
        return  # a massless model: no natural period to compare
    k = s.plant.wall.stiffness
    contact_period = 2 * math.pi * math.sqrt(mass / k)
    period = min(c.period for c in s.controllers.values())
    if contact_period < 2 * period:
        k_max = mass * (math.pi / period) ** 2
        raise ScenarioError(
            f"plant.wall.stiffness = {k:g} N/m: the contact's natural period 2π√(m/k) = "
            f"{contact_period:.3g} s (m = {mass:.3g} kg, the arm's mass) is shorter than two controller "
            f"periods ({2 * period:g} s), "
            f"so the sampled force control cannot act on it and the integration becomes impossibly stiff; "
            f"at this period k must stay below {k_max:.3g} N/m (the paper's wall: 1e4 N/m)"
        )


def _numbers(prefix: str, params: object) -> list[tuple[str, float]]:
    """(dotted name, value) of every number in a parameter dataclass, nested ones and lists included."""
    out: list[tuple[str, float]] = []
    for f in dataclasses.fields(params):
        value = getattr(params, f.name)
        name = f"{prefix}.{f.name}"
        if dataclasses.is_dataclass(value):
            out += _numbers(name, value)
        elif isinstance(value, (list, tuple)):
            out += [(f"{name}[{i}]", float(v)) for i, v in enumerate(value) if isinstance(v, (int, float))]
        elif isinstance(value, (int, float)) and not isinstance(value, bool):
            out.append((name, float(value)))
    return out


def _laws_in_use(s: Scenario, map_name: str) -> list[str]:
    """The adaptive laws a controller runs: none for an empty subspace; the constraint law for (18) only."""
    frame = s.task_frame
    used = {
        "position": frame.l_p,
        "orientation": frame.l_o,
        "force": frame.j,
        "constraint": map_name == "constrained",
    }
    return [law for law, size in used.items() if size]


def _check_gains(s: Scenario) -> None:
    for name, c in s.controllers.items():
        where = f"controllers.{name}"
        numbers = [(f"{where}.rho", float(c.rho))]
        for law in _laws_in_use(s, c.map):
            numbers += _numbers(f"{where}.{law}", getattr(c, law))
        for field, value in numbers:
            if abs(value) > MAX_GAIN:
                raise ScenarioError(
                    f"{field} = {value:g} is beyond ±{MAX_GAIN:g}: a gain this large makes the closed loop "
                    "impossibly stiff to integrate (the paper's largest adaptation rate is 3.6e6)"
                )


# ----------------------------------------------------------------------------------------------------------
# The trajectory
# ----------------------------------------------------------------------------------------------------------


def _check_force_setpoints(s: Scenario) -> None:
    frame = s.task_frame
    if frame.j == 0:
        return
    v = s.trajectory.vectors(frame.l_p, frame.j)
    end = v["P_d"] + v["Pdot_d"] * s.duration
    for i in range(frame.j):
        for when, value, field in ((0.0, v["P_d"][i], "P_d"), (s.duration, end[i], "Pdot_d")):
            if not value > 0:
                raise ScenarioError(
                    f"trajectory.{field}: the desired force P_d[{i}](t = {when:g} s) = {value:g} N is not "
                    "positive; the wall can only push (unilateral contact), so the force set-point must stay "
                    "> 0 over the whole run"
                )
            if value > s.limits.max_contact_force:
                raise ScenarioError(
                    f"trajectory.{field}: the desired force P_d[{i}](t = {when:g} s) = {value:g} N is beyond "
                    f"limits.max_contact_force = {s.limits.max_contact_force:g} N, which stops the run"
                )


def _check_trajectory_rate(s: Scenario) -> None:
    frame, traj = s.task_frame, s.trajectory
    if frame.l_p == 0:
        return
    period = min(c.period for c in s.controllers.values())
    cycle_min = MIN_SAMPLES_PER_CYCLE * period
    if traj.profile == "cosine":
        v = traj.vectors(frame.l_p, frame.j)
        for i, (A0, omega) in enumerate(zip(v["A0"], v["omega"], strict=True)):
            cycle = 2 * math.pi / abs(omega) if omega != 0 else math.inf
            if A0 != 0 and cycle < cycle_min:
                raise ScenarioError(
                    f"trajectory.omega[{i}] = {omega:g} rad/s: one cycle lasts {cycle:.3g} s, fewer than "
                    f"{MIN_SAMPLES_PER_CYCLE} controller samples ({cycle_min:g} s); the controller cannot "
                    f"follow it (|ω| must stay below {2 * math.pi / cycle_min:.3g} rad/s)"
                )
    elif traj.profile == "circle" and traj.circle.period < cycle_min:
        raise ScenarioError(
            f"trajectory.circle.period = {traj.circle.period:g} s is shorter than {MIN_SAMPLES_PER_CYCLE} "
            f"controller samples ({cycle_min:g} s); the controller cannot follow it"
        )
    elif traj.profile == "waypoints":
        gaps = np.diff(np.asarray(traj.waypoints.times, dtype=float))
        if gaps.size and gaps.min() < period:
            raise ScenarioError(
                f"trajectory.waypoints.times: two knots are {gaps.min():g} s apart, less than one controller "
                f"period ({period:g} s); the controller cannot follow them"
            )


def arm_reach(plant: MultibodyPlant, context) -> tuple[np.ndarray, float] | None:
    """(the first joint's origin in world, the arm's reach) at the context's θ; None for non-revolute arms.

    The reach is the sum of the distances between consecutive revolute-joint origins along the chain to the
    tip point, and from the last to the tip: each is fixed in one body, so the sum bounds the distance from
    the first joint's origin (fixed in world) to the tip at every θ (triangle inequality).
    """
    tip = plant.GetFrameByName(TIP_FRAME_NAME)
    parent_joint = {}
    for index in plant.GetJointIndices():
        joint = plant.get_joint(index)
        parent_joint[int(joint.child_body().index())] = joint
    points = [tip.CalcPoseInWorld(context).translation()]
    body = tip.body()
    world = int(plant.world_body().index())
    while int(body.index()) != world:
        joint = parent_joint.get(int(body.index()))
        if joint is None:
            return None  # a floating body: no fixed base
        if joint.num_velocities() > 0:
            if not isinstance(joint, RevoluteJoint):
                return None  # a prismatic (or other) joint: the reach depends on its travel
            points.append(joint.frame_on_child().CalcPoseInWorld(context).translation())
        body = joint.parent_body()
    if len(points) < 2:
        return None
    reach = float(sum(np.linalg.norm(a - b) for a, b in itertools.pairwise(points)))
    return points[-1], reach


def _check_reach(s: Scenario, plant: MultibodyPlant, context) -> None:
    frame = s.task_frame
    l_p, j = frame.l_p, frame.j
    if l_p + j == 0:
        return  # an orientation-only task: no point to reach
    found = arm_reach(plant, context)
    if found is None:
        return
    base, reach = found
    R = np.vstack([frame.R_CW[:l_p], frame.R_force])  # the task's translational rows
    b = R @ (base - frame.p_WCo)  # the base in task coordinates
    z = wall_surface_coordinates(s)  # the tip on the wall surface
    trajectory = DesiredTrajectory(l_p, j, s.trajectory)
    times = np.linspace(0.0, s.duration, REACH_SAMPLES)
    if s.trajectory.profile == "waypoints":
        knots = np.asarray(s.trajectory.waypoints.times, dtype=float)
        times = np.union1d(times, knots[knots <= s.duration])
    for t in times:
        y = np.concatenate([trajectory.x_d(float(t)), z])
        distance = float(np.linalg.norm(y - b))  # ≤ the distance of any point with these task coordinates
        if distance >= reach * (1 - 1e-3):
            what = "x_d(t) with the tip on the wall" if j else "x_d(t)"
            raise ScenarioError(
                f"trajectory: {what} at t = {t:.4g} s is {distance:.4g} m from the arm's first joint, at or "
                f"beyond its reach of {reach:.4g} m (the sum of its link lengths; at full stretch the arm is "
                "singular): move x0/A0 (or the circle, the waypoints) inside the workspace"
            )


# ----------------------------------------------------------------------------------------------------------
# θ(0)
# ----------------------------------------------------------------------------------------------------------


def _check_rank(s: Scenario, plant: MultibodyPlant, theta0: np.ndarray) -> None:
    m, n = s.task_frame.m, plant.num_velocities()
    if m > n:
        raise ScenarioError(
            f"task_frame: the task has m = {m} coordinates but the arm only n = {n} joints; it needs m ≤ n"
        )
    J = scenario_kinematics(s, theta0).evaluate(np.asarray(theta0, dtype=float)).J
    sigma = np.linalg.svd(J, compute_uv=False)
    ratio = float(sigma[-1] / sigma[0]) if sigma[0] > 0 else 0.0
    if not ratio >= MIN_SINGULAR_RATIO:
        where = _theta0_name(s)
        raise ScenarioError(
            f"{where}: θ(0) is a singular pose of the task Jacobian (σ_min/σ_max = {ratio:.3g} < "
            f"{MIN_SINGULAR_RATIO:g}, rank < m = {m}): the arm is stretched or folded; choose another theta0"
        )


def _theta0_name(s: Scenario) -> str:
    if isinstance(s.theta0, str):
        return "theta0 ('optimal' from theta0_start)"
    return "theta0 (from the tool pose)" if isinstance(s.theta0, ToolPose) else "theta0"


def _check_limits(s: Scenario, plant: MultibodyPlant, theta0: np.ndarray) -> None:
    """θ(0) inside the model's joint limits (to :data:`LIMIT_TOLERANCE`); every joint outside is named."""
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    outside = np.flatnonzero((theta0 < lower - LIMIT_TOLERANCE) | (theta0 > upper + LIMIT_TOLERANCE))
    if not outside.size:
        return
    names = {plant.get_joint(i).position_start(): plant.get_joint(i).name() for i in plant.GetJointIndices()}
    what = "; ".join(
        f"θ{i + 1} = {theta0[i]:.4g} rad ({names.get(i, f'joint {i + 1}')}) not in [{lower[i]:.4g}, "
        f"{upper[i]:.4g}]"
        for i in outside
    )
    raise ScenarioError(f"{_theta0_name(s)}: outside the model's joint limits: {what}")


def _check_start(s: Scenario, theta0: np.ndarray) -> None:
    """The tip at θ(0) within ``start_tolerance`` of x_d(0) in the translational position rows."""
    frame = s.task_frame
    if frame.l_p == 0:
        return
    y = scenario_kinematics(s, theta0).evaluate(theta0).y[: frame.l_p]
    x_d0 = DesiredTrajectory(frame.l_p, frame.j, s.trajectory).x_d(0.0)
    gap = float(np.linalg.norm(y - x_d0))
    if gap > s.start_tolerance:
        raise ScenarioError(
            f"{_theta0_name(s)}: the tip at θ(0) is {gap:.4g} m from x_d(0) in the position subspace (tip "
            f"{_shown(y)}, x_d(0) {_shown(x_d0)} m), more than start_tolerance = {s.start_tolerance:g} m: "
            "start the tip at x_d(0) (trajectory.x0, or theta0 as a tool pose: rrc-drake pose)"
        )


def _check_approach(s: Scenario, plant: MultibodyPlant, context) -> None:
    """The tip at θ(0) not inside the wall (deeper than its contact sphere's radius); with force rows, its
    gap to the wall closes in the settle time at the assumed speed."""
    wall = s.plant.wall
    p_E = plant.GetFrameByName(TIP_FRAME_NAME).CalcPoseInWorld(context).translation()
    gap = float(wall.unit_normal @ (p_E - np.asarray(wall.point, dtype=float)))  # > 0: off the wall
    radius = float(s.plant.tip.radius)
    if gap < -radius:
        raise ScenarioError(
            f"{_theta0_name(s)}: the tip at θ(0) is {-gap:.4g} m inside the wall, deeper than its contact "
            f"sphere's radius ({radius:g} m, plant.tip.radius): the first sample would meet a contact force "
            f"of about {s.plant.wall.stiffness * -gap:.3g} N; start the tip on the wall's surface (rrc-drake "
            "pose gives θ for a tool position)"
        )
    if s.task_frame.j == 0:
        return
    allowed = s.max_approach_speed * s.settle_time
    if gap > allowed + 1e-12:
        raise ScenarioError(
            f"{_theta0_name(s)}: the tip at θ(0) is {gap:.4g} m from the wall, farther than it closes in "
            f"settle_time = {s.settle_time:g} s at max_approach_speed = {s.max_approach_speed:g} m/s "
            f"({allowed:.4g} m): start it nearer the wall (or lengthen settle_time)"
        )


def _check_osc_rank(s: Scenario, plant: MultibodyPlant, context) -> None:
    """A controller of kind ``osc`` inverts the task-space inertia of the tip's whole 6-D motion (Isaac
    Lab's operational_space.py): the arm must move its tip in all six directions at θ(0)."""
    osc = [name for name, c in s.controllers.items() if c.kind == "osc"]
    if not osc:
        return
    tip = plant.GetFrameByName(TIP_FRAME_NAME)
    W = plant.world_frame()
    J = plant.CalcJacobianSpatialVelocity(context, JacobianWrtVariable.kV, tip, np.zeros(3), W, W)
    sigma = np.linalg.svd(J, compute_uv=False)
    rank = int(np.sum(sigma > MIN_SINGULAR_RATIO * sigma[0])) if sigma.size and sigma[0] > 0 else 0
    if rank < 6:
        raise ScenarioError(
            *(
                f"controllers.{name}.kind: 'osc' inverts the task-space inertia of the tip's 6-D motion, "
                f"but this arm moves its tip in {rank} of the 6 directions at θ(0) (rank of the spatial "
                "Jacobian); use kind 'paper' (any task rows) or an arm that moves its tip in all six"
                for name in osc
            )
        )


def _shown(v: np.ndarray) -> str:
    return "[" + ", ".join(f"{float(x):.4g}" for x in v) + "]"
