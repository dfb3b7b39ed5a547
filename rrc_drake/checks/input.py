"""Every input error at once: the checks a scenario passes before anything runs, each reporting all it finds.

A user bringing up a new arm used to learn its mistakes one run at a time (a wrong locked joint, then a
wrong tip frame, then ...). :func:`LoadChecked` runs the checks in stages, once, and keeps what they built
(θ(0), the controller plant, the fused closed loops) in a :class:`CheckedScenario` for the run; every command
goes through it, so every command refuses the same bad input with the same lines. Each stage reports every
problem it finds (up to :data:`~rrc_drake.scenario.errors.MAX_ERRORS`, one line each, naming the dotted
field), and a stage runs only if the ones it needs passed:

1. the YAML against the schema (:mod:`~rrc_drake.scenario.strict_yaml`, in ``ReadScenario``): without a
   document that fits, no scenario exists to check further;
2. the model's mimic joints (couplers), first (:func:`check_couplers`: lock them, or a discrete plant); then
   the names the scenario gives the model (:func:`check_model_names`: ``plant.locked_joints``,
   ``plant.tip.frame``, and the same in ``controller_model``), then the model itself (its joints and
   actuators), together with the fields (``validate_scenario``, with θ(0)'s size when the model is known);
3. θ(0) (a list, "optimal", or a tool pose solved by inverse kinematics) and the plausibility of the whole
   (:func:`~rrc_drake.checks.plausibility.check_plausible`: joint limits, the tip against x_d(0) and the
   wall, sampling, stiffness, gains, reach, rank, memory);
4. the stability check of the sampled loop (:mod:`~rrc_drake.checks.stability`), unless skipped.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.multibody.plant import MultibodyPlant

from rrc_drake.checks.plausibility import check_plausible
from rrc_drake.checks.stability import check_stability
from rrc_drake.console import first_line, shown
from rrc_drake.diagrams.closed_loop import MakeClosedLoop, check_scenario
from rrc_drake.diagrams.initial_pose import initial_configuration
from rrc_drake.diagrams.loop_parts import ClosedLoop
from rrc_drake.plant.arm_and_wall import MakeControllerPlant, PlantConfig, validate_arm_and_wall
from rrc_drake.plant.arm_model import MakeParser, resolve_model_file
from rrc_drake.plant.model_geometry import mimic_joints, parse_model
from rrc_drake.plant.model_notes import parse_once
from rrc_drake.scenario.errors import ErrorCollector, ScenarioError
from rrc_drake.scenario.loading import ReadScenario
from rrc_drake.scenario.schema import Scenario, ToolPose
from rrc_drake.scenario.validation import validate_scenario

__all__ = [
    "CheckedScenario",
    "LoadChecked",
    "check_couplers",
    "check_model",
    "check_model_names",
    "model_plant",
]


def _names_of(config: PlantConfig, where: str, errors: ErrorCollector) -> list[str] | None:
    """The joint and frame names of one plant section against its model file (parsed, not built); returns
    the model's frames (None: the model did not parse)."""
    plant = MultibodyPlant(0.0)  # no SceneGraph: the model's geometry is not registered, only its tree
    parser = MakeParser(plant)
    try:
        path = resolve_model_file(config.model_file, parser)
        # As the run parses it: Drake's warnings captured (summarized once per file), no collision geometry.
        models = parse_once(path, lambda: parse_model(parser, path, link_collisions=False))
    except Exception:  # a model that does not parse: the build in stage 2 words it, with its remedy
        return None
    if len(models) != 1:
        return None
    instance = models[0]
    joints = [plant.get_joint(i).name() for i in plant.GetJointIndices(instance)]
    frames = sorted(plant.get_frame(i).name() for i in plant.GetFrameIndices(instance))
    joint_list, frame_list = ", ".join(joints), ", ".join(frames)
    seen: set[str] = set()
    for i, name in enumerate(config.locked_joints):
        if name in seen:
            errors.add(f"{where}.locked_joints[{i}]: {name!r} is named twice")
        elif name not in joints:
            errors.add(
                f"{where}.locked_joints[{i}]: {name!r} is not a joint of the model (joints: {joint_list})"
            )
        seen.add(name)
    if config.tip.frame not in frames:
        errors.add(
            f"{where}.tip.frame: {config.tip.frame!r} is not a frame of the model (frames: {frame_list})"
        )
    return frames


def _couplers_of(config: PlantConfig, where: str, errors: ErrorCollector) -> None:
    """A mimic joint (a coupler constraint) that is not locked, on a continuous plant (Drake's coupler
    constraints need a discrete plant)."""
    try:
        path = resolve_model_file(config.model_file)
    except ValueError:
        return  # a model file that cannot be found: the next stage words it
    if config.time_step > 0:
        return
    for joint, leader in mimic_joints(path).items():
        if joint not in config.locked_joints:
            errors.add(
                f"{where}.model_file: joint {joint!r} of {str(path)!r} mimics {leader!r} (a coupler "
                f"constraint), which a continuous plant ({where}.time_step: 0) cannot simulate: lock it "
                f"({where}.locked_joints), or set {where}.time_step > 0 (a discrete plant)"
            )


def check_couplers(scenario: Scenario) -> None:
    """No mimic joint (coupler) is left free on a continuous plant, in ``plant`` and ``controller_model``:
    the first check of the model stage, since a coupler makes every later build fail.

    Raises:
        ScenarioError: one message per such joint, naming it and the remedies.
    """
    errors = ErrorCollector()
    _couplers_of(scenario.plant, "plant", errors)
    if scenario.controller_model is not None:
        _couplers_of(scenario.controller_model, "controller_model", errors)
    errors.raise_if_any()


def check_model_names(scenario: Scenario) -> None:
    """Every joint and frame name of ``plant`` and ``controller_model`` is one of its model's.

    Raises:
        ScenarioError: one message per wrong name, each listing the model's names.
    """
    errors = ErrorCollector()
    frames = _names_of(scenario.plant, "plant", errors)
    ft = scenario.hardware.ft_sensor_frame
    if ft and frames is not None and ft not in frames:
        listed = ", ".join(frames)
        errors.add(f"hardware.ft_sensor_frame: {ft!r} is not a frame of the model (frames: {listed})")
    if scenario.controller_model is not None:
        _names_of(scenario.controller_model, "controller_model", errors)
    errors.raise_if_any()


def model_plant(scenario: Scenario) -> MultibodyPlant:
    """The arm's controller plant, after the model checks of the simulated plant (``validate_arm_and_wall``:
    joints, actuators, the tip, the wall), or ScenarioError."""
    try:
        validate_arm_and_wall(scenario.plant)
        return MakeControllerPlant(scenario.plant)
    except ValueError as e:
        raise ScenarioError(str(e) if str(e).startswith("plant") else f"plant: {e}") from e


@dataclass
class CheckedScenario:
    """A scenario that passed every check made before a run, with what the checks built, for the builders
    and the run to reuse (:func:`LoadChecked`)."""

    scenario: Scenario
    theta0: np.ndarray
    """θ(0): the scenario's vector, (29)'s optimum or the tool pose's inverse kinematics."""
    stability: dict[str, dict] = field(default_factory=dict)
    """The stability check's metrics by controller (empty: not checked)."""
    loops: dict[str, ClosedLoop] = field(default_factory=dict)
    """The fused closed loops the memory check built, by controller, for :meth:`loop` to hand out."""

    def run_stability_check(self, refuse: bool = True) -> dict[str, dict]:
        """The stability check of every controller's sampled loop (:mod:`~rrc_drake.checks.stability`), kept
        in :attr:`stability`; refuses an unstable loop (ScenarioError) unless ``refuse`` is False."""
        self.stability = check_stability(self.scenario, self.theta0, refuse=refuse)
        return self.stability

    def loop(self, controller: str, meshcat: Meshcat | None = None, fused: bool = True) -> ClosedLoop:
        """The named Diagram of ``controller`` at θ(0): the fused loop the checks built (once; without a
        Meshcat), else a new one (``MakeClosedLoop``)."""
        if fused and meshcat is None and controller in self.loops:
            return self.loops.pop(controller)
        return MakeClosedLoop(self.scenario, controller, self.theta0, meshcat=meshcat, fused=fused)


def _model_stage(scenario: Scenario) -> int:
    """Stage 2 (module docstring): the model's names and every field, reported together; then the model
    (model_plant) and the fields that need its size n. Returns n."""
    check_couplers(scenario)  # before any other check: with a free coupler nothing else can be built
    errors = ErrorCollector()
    with errors.check():
        check_model_names(scenario)
    with errors.check():
        validate_scenario(scenario)
    errors.raise_if_any()
    model_plant(scenario)  # the model's own problems, worded as the plant's
    return check_scenario(scenario)  # the fields sized by n and the gains' sizes; returns n


def check_model(source: str | Path | Scenario) -> tuple[Scenario, int]:
    """Stages 1 and 2 only (the schema, the model's names, the fields, the model): what ``rrc-drake pose``
    needs, which does not use the file's θ(0). Returns (the scenario, n)."""
    scenario = source if isinstance(source, Scenario) else ReadScenario(filename=source)
    return scenario, _as_input_error(scenario, lambda: _model_stage(scenario))


def _as_input_error(scenario: Scenario, check):
    """``check()``, with an error of Drake or NumPy while the scenario's models are built reported as bad
    input (a set-up the checks did not foresee is still bad input, not a crash)."""
    try:
        return check()
    except ScenarioError:
        raise
    except (RuntimeError, ValueError, ArithmeticError, np.linalg.LinAlgError) as e:
        raise ScenarioError(f"scenario {scenario.name!r} cannot be set up: {first_line(e)}") from e


def LoadChecked(
    source: str | Path | Scenario,
    log_folder: Path | str | None = None,
    stability: bool = True,
    refuse_unstable: bool = True,
) -> CheckedScenario:
    """A scenario file (or a Scenario) through every check made before a run, once (module docstring):
    what ``simulate``, ``reproduce``, ``sweep``, ``control``, ``sim-robot`` and ``hil`` run first.

    Args:
        log_folder: where its runs will stream their logs (the disk whose free space must hold them), or
            None: ``simulate_closed_loop``'s default (``plausibility.log_place``).
        stability: run the stability check of the sampled loop (:mod:`~rrc_drake.checks.stability`);
            ``refuse_unstable`` False reports an unstable loop in the metrics instead of refusing it.

    Raises:
        ScenarioError: with one message per problem found (up to 20), each naming the field.
    """
    scenario, _ = check_model(source)

    def rest() -> CheckedScenario:
        theta0 = initial_configuration(scenario)
        if isinstance(scenario.theta0, ToolPose):
            print(f"{scenario.name}: theta0 from the tool pose: {shown(theta0)}", flush=True)
        checked = CheckedScenario(scenario, theta0)
        check_plausible(scenario, theta0, log_folder, built=checked.loops)
        if stability:
            checked.run_stability_check(refuse=refuse_unstable)
        return checked

    return _as_input_error(scenario, rest)
