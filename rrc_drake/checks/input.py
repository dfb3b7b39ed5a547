"""Every input error at once: the checks a scenario passes before anything runs, each reporting all it finds.

A user bringing up a new arm used to learn its mistakes one run at a time (a wrong locked joint, then a
wrong tip frame, then ...). :func:`CheckInput` runs the checks in stages; each stage reports every problem
it finds (up to :data:`~rrc_drake.scenario.schema.MAX_ERRORS`, one line each, naming the dotted field),
and a stage runs only if the ones it needs passed:

1. the YAML against the schema (:mod:`~rrc_drake.scenario.strict_yaml`, in ``LoadScenario``): without a
   document that fits, no scenario exists to check further;
2. the names the scenario gives the model (:func:`CheckModelNames`: ``plant.locked_joints``,
   ``plant.tip.frame``, and the same in ``controller_model``), then the model itself (its joints and
   actuators), together with the fields (``ValidateScenario``, with θ(0)'s size when the model is known);
3. θ(0) (a list, "optimal", or a tool pose solved by inverse kinematics) and the plausibility of the whole
   (:func:`~rrc_drake.checks.plausibility.CheckPlausible`: joint limits, the tip against x_d(0) and the
   wall, sampling, stiffness, gains, reach, rank, memory).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import DiagramBuilder

from rrc_drake.checks.plausibility import CheckPlausible
from rrc_drake.console import shown
from rrc_drake.diagrams.closed_loop import CheckScenario
from rrc_drake.diagrams.initial_pose import InitialConfiguration
from rrc_drake.plant.arm_and_wall import AddArmAndWall, MakeControllerPlant, PlantConfig
from rrc_drake.plant.arm_model import MakeParser, ResolveModelFile
from rrc_drake.plant.model_geometry import ParseModel
from rrc_drake.plant.model_notes import ParseOnce
from rrc_drake.scenario.schema import (
    ErrorCollector,
    Scenario,
    ScenarioError,
    ToolPose,
    ValidateScenario,
)

__all__ = ["CheckInput", "CheckModelNames", "ModelPlant"]


def _names_of(config: PlantConfig, where: str, errors: ErrorCollector) -> None:
    """The joint and frame names of one plant section against its model file (parsed, not built)."""
    plant = MultibodyPlant(0.0)  # no SceneGraph: the model's geometry is not registered, only its tree
    parser = MakeParser(plant)
    try:
        path = ResolveModelFile(config.model_file, parser)
        # As the run parses it: Drake's warnings captured (summarized once per file), no collision geometry.
        models = ParseOnce(path, lambda: ParseModel(parser, path, link_collisions=False))
    except Exception:  # a model that does not parse: the build in stage 2 words it, with its remedy
        return
    if len(models) != 1:
        return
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


def CheckModelNames(scenario: Scenario) -> None:
    """Every joint and frame name of ``plant`` and ``controller_model`` is one of its model's.

    Raises:
        ScenarioError: one message per wrong name, each listing the model's names.
    """
    errors = ErrorCollector()
    _names_of(scenario.plant, "plant", errors)
    if scenario.controller_model is not None:
        _names_of(scenario.controller_model, "controller_model", errors)
    errors.raise_if_any()


def ModelPlant(scenario: Scenario) -> MultibodyPlant:
    """The arm's controller plant, after the model checks of the simulated plant (``AddArmAndWall``:
    joints, actuators, the tip, the wall), or ScenarioError."""
    try:
        AddArmAndWall(DiagramBuilder(), scenario.plant)
        return MakeControllerPlant(scenario.plant)
    except ValueError as e:
        raise ScenarioError(str(e) if str(e).startswith("plant") else f"plant: {e}") from e


def CheckInput(scenario: Scenario, log_folder: Path | str | None = None) -> np.ndarray:
    """θ(0) of a scenario that passed every check before the run (module docstring), or every problem.

    Args:
        log_folder: where its runs will stream their logs (the disk whose free space must hold them), or
            None: ``SimulateClosedLoop``'s default (``plausibility.LogPlace``).

    Raises:
        ScenarioError: with one message per problem found (up to 20), each naming the field.
    """
    errors = ErrorCollector()
    n = None
    with errors.check():
        CheckModelNames(scenario)
        n = ModelPlant(scenario).num_velocities()
    with errors.check():
        ValidateScenario(scenario, num_joints=n)
    errors.raise_if_any()
    CheckScenario(scenario)  # the gains' sizes against the task and n (validated above, so quiet)
    theta0 = InitialConfiguration(scenario)
    if isinstance(scenario.theta0, ToolPose):
        print(f"{scenario.name}: theta0 from the tool pose: {shown(theta0)}", flush=True)
    CheckPlausible(scenario, theta0, log_folder)
    return theta0
