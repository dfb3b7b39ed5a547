"""Every single-arm model of example-robot-data loads as it ships (docs/any-arm.md, "Arms as they ship"):
a scenario on it, a tool pose solved as ``rrc-drake pose`` solves it, the closed loop built; and T_i of the
laws always drives joint i, whatever order Drake creates the actuators in."""

from __future__ import annotations

import copy
import dataclasses
import logging
import math
from pathlib import Path

import numpy as np
import pytest
from pydrake.math import RollPitchYaw
from pydrake.systems.framework import DiagramBuilder

from rrc_drake import EXAMPLES_DIR
from rrc_drake.checks.input import LoadChecked, check_model
from rrc_drake.diagrams.closed_loop import MakeClosedLoop
from rrc_drake.diagrams.initial_pose import joint_range_centres, solve_tool_pose
from rrc_drake.models import planar_arm_urdf
from rrc_drake.plant.arm_and_wall import AddArmAndWall, MakeControllerPlant, PlantConfig, TipConfig
from rrc_drake.plant.arm_model import TIP_FRAME_NAME, arm_model_notes
from rrc_drake.scenario.errors import ScenarioError
from rrc_drake.scenario.loading import LoadScenario
from rrc_drake.scenario.schema import ToolPose

ROBOTS = "package://example-robot-data/robots/"

#: (id, model file, tip frame, locked joints): every single-arm model of example-robot-data with a serial
#: chain of one-dof joints (docs/any-arm.md lists them).
MODELS = [
    (
        "panda",
        "panda_description/urdf/panda.urdf",
        "panda_hand",
        ["panda_finger_joint1", "panda_finger_joint2"],
    ),
    (
        "panda_collision",
        "panda_description/urdf/panda_collision.urdf",
        "panda_hand_tcp",
        ["panda_finger_joint1", "panda_finger_joint2"],
    ),
    ("ur3", "ur_description/urdf/ur3_robot.urdf", "tool0", []),
    ("ur3_gripper", "ur_description/urdf/ur3_gripper.urdf", "tool0", []),
    ("ur5", "ur_description/urdf/ur5_robot.urdf", "tool0", []),
    ("ur5_gripper", "ur_description/urdf/ur5_gripper.urdf", "tool0", []),
    ("ur10", "ur_description/urdf/ur10_robot.urdf", "tool0", []),
    ("kinova_jaco", "kinova_description/robots/kinova.urdf", "j2s6s200_end_effector", []),
    ("xarm7", "xarm_description/urdf/xarm7.urdf", "link_eef", []),
    ("z1", "z1_description/urdf/z1.urdf", "link06", ["jointGripper"]),
    ("so100", "so_arm_description/urdf/so100.urdf", "gripper", ["gripper"]),
    ("so101", "so_arm_description/urdf/so101.urdf", "gripper_link", ["gripper"]),
]


def _plant_config(model: str, tip: str, locked: list[str]) -> PlantConfig:
    return PlantConfig(
        model_file=ROBOTS + model,
        tip=TipConfig(frame=tip, radius=0.005),
        locked_joints=list(locked),
        gravity=[0.0, 0.0, -9.81],
    )


@pytest.fixture(scope="module")
def base_scenario():
    """The xArm7's table task (examples/xarm7_table.yaml) as a template: x, y and the force into the table,
    no orientation rows (m = 3 fits every arm here), its `proposed` controller only."""
    scenario = LoadScenario(filename=EXAMPLES_DIR / "xarm7_table.yaml")
    proposed = scenario.controllers["proposed"]
    scenario.controllers = {"proposed": dataclasses.replace(proposed, acceptance=type(proposed.acceptance)())}
    scenario.task_frame.orientation_axes = []
    return scenario


def _scenario_on(base, config: PlantConfig):
    """The template on ``config``'s arm, with a tool pose it reaches: the tip's pose at the joint-range
    centres moved by 0.1 rad per joint, the table 1 mm below it, the circle starting there."""
    scenario = copy.deepcopy(base)
    scenario.plant = dataclasses.replace(
        scenario.plant, model_file=config.model_file, tip=config.tip, locked_joints=config.locked_joints
    )
    plant = MakeControllerPlant(scenario.plant)
    context = plant.CreateDefaultContext()
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    q = np.clip(joint_range_centres(plant) + 0.1, lower, upper)
    plant.SetPositions(context, q)
    X_WE = plant.GetFrameByName(TIP_FRAME_NAME).CalcPoseInWorld(context)
    p = X_WE.translation()
    pose = ToolPose(list(p), list(RollPitchYaw(X_WE.rotation()).vector()), [])
    return scenario, pose, p


@pytest.mark.parametrize("name, model, tip, locked", MODELS, ids=[m[0] for m in MODELS])
def test_model_as_shipped_closes_the_loop(base_scenario, name, model, tip, locked):
    """The model loads as it ships (no derived file), a tool pose is solved on it as ``rrc-drake pose``
    solves it, and its closed loop is built (modular: no compiled kernels, no run)."""
    config = _plant_config(model, tip, locked)
    scenario, pose, p = _scenario_on(base_scenario, config)
    _, n = check_model(scenario)  # the stages `rrc-drake pose` runs
    theta = solve_tool_pose(MakeControllerPlant(scenario.plant), pose)
    assert theta.shape == (n,) and n >= 5
    scenario.theta0 = [float(v) for v in theta]
    scenario.plant.wall = dataclasses.replace(scenario.plant.wall, point=[0.0, 0.0, float(p[2]) - 0.001])
    scenario.trajectory.x0 = [float(p[0]), float(p[1])]
    scenario.trajectory.circle.center = [float(p[0]) - scenario.trajectory.circle.radius, float(p[1])]
    loop = MakeClosedLoop(scenario, "proposed", theta, fused=False)
    assert loop.arm.plant.num_velocities() == n


def _unit_torque_accelerates_its_joint(config: PlantConfig) -> None:
    """On the simulated plant (the loops' actuation port): a unit torque in entry i of the actuation input
    adds H⁻¹ e_i to q̈ (H Δq̈ = e_i), so it acts on joint i, the i-th joint from the base."""
    builder = DiagramBuilder()
    arm = AddArmAndWall(builder, config)
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant = arm.plant
    plant_context = plant.GetMyMutableContextFromRoot(context)
    n = plant.num_velocities()
    port = plant.get_actuation_input_port(arm.model_instance)
    H = plant.CalcMassMatrix(plant_context)

    def qdd(u: np.ndarray) -> np.ndarray:
        port.FixValue(plant_context, u)
        return plant.EvalTimeDerivatives(plant_context).get_vector().CopyToVector()[n:].copy()

    rest = qdd(np.zeros(n))
    joints = sorted(
        (plant.get_joint(j) for j in plant.GetJointIndices(arm.model_instance)),
        key=lambda j: j.velocity_start() if j.num_velocities() else math.inf,
    )[:n]
    for i in range(n):
        force = H @ (qdd(np.eye(n)[i]) - rest)
        np.testing.assert_allclose(force, np.eye(n)[i], atol=1e-9, err_msg=f"T_{i} on {joints[i].name()}")
        assert (np.linalg.solve(H, np.eye(n)[i]))[i] > 0


@pytest.mark.parametrize("name, model, tip, locked", MODELS, ids=[m[0] for m in MODELS])
def test_torque_i_drives_joint_i(name, model, tip, locked):
    _unit_torque_accelerates_its_joint(_plant_config(model, tip, locked))


def test_so101_lists_its_joints_tip_first():
    """so101.urdf lists its joints and transmissions from the gripper down: Drake creates the actuators in
    that order, and the project re-adds them in joint order (B = I)."""
    plant = MakeControllerPlant(_plant_config("so_arm_description/urdf/so101.urdf", "gripper_link", []))
    driven = [plant.get_joint_actuator(i).joint().name() for i in plant.GetJointActuatorIndices()]
    assert driven == ["shoulder_pan", "shoulder_lift", "elbow_flex", "wrist_flex", "wrist_roll", "gripper"]
    np.testing.assert_array_equal(plant.MakeActuationMatrix(), np.eye(6))


def test_zero_effort_joint_is_unlimited_and_keeps_its_input(tmp_path):
    """A joint of ``<limit effort="0">`` with a transmission: Drake skips its actuator, the project adds it
    (unlimited, docs/any-arm.md) at its joint's place in the actuation input, not last."""
    text = planar_arm_urdf(3)
    first = text.index('<joint name="joint2"')
    cut = text.index('effort="1e6"', first)
    path = tmp_path / "zero_effort.urdf"
    path.write_text(text[:cut] + 'effort="0"' + text[cut + len('effort="1e6"') :])
    config = PlantConfig(model_file=str(path), tip=TipConfig(frame="tip"))
    plant = MakeControllerPlant(config)
    driven = [plant.get_joint_actuator(i).joint().name() for i in plant.GetJointActuatorIndices()]
    assert driven == ["joint1", "joint2", "joint3"]
    limits = [plant.get_joint_actuator(i).effort_limit() for i in plant.GetJointActuatorIndices()]
    assert limits == [1e6, math.inf, 1e6]
    _unit_torque_accelerates_its_joint(config)


def test_kinova_materials_renamed_with_a_note():
    """The Jaco defines 'carbon_fiber' in two colours, which Drake refuses; the second is renamed and the
    run's notes say so."""
    notes = arm_model_notes(
        _plant_config("kinova_description/robots/kinova.urdf", "j2s6s200_end_effector", [])
    )
    assert any("'carbon_fiber' is defined with 2 colours" in note for note in notes)


def _arm_with(tmp_path: Path, visual_mesh: str, bad_line: bool = False) -> Path:
    """The planar 3-link arm with a mesh visual on link2 and (``bad_line``) a joint of an unknown type."""
    text = planar_arm_urdf(3)
    visual = f'\n    <visual><geometry><mesh filename="{visual_mesh}"/></geometry></visual>'
    at = text.index("<visual>", text.index('<link name="link2"'))
    text = text[:at] + visual.strip() + "\n    " + text[at:]
    if bad_line:
        text = text.replace('<joint name="joint3" type="revolute">', '<joint name="joint3" type="twisty">')
    path = tmp_path / "arm.urdf"
    path.write_text(text)
    return path


def test_missing_visual_mesh_dropped_with_a_note(tmp_path):
    path = _arm_with(tmp_path, "meshes/missing.stl")
    config = PlantConfig(model_file=str(path), tip=TipConfig(frame="tip"))
    builder = DiagramBuilder()
    AddArmAndWall(builder, config)
    notes = arm_model_notes(config)
    assert any(
        "1 visual mesh Drake cannot open dropped" in note and "'link2' (missing.stl)" in note
        for note in notes
    )


def test_parser_error_names_the_files_own_line(tmp_path, caplog):
    path = _arm_with(tmp_path, "meshes/missing.stl", bad_line=True)
    line = next(i for i, text in enumerate(path.read_text().splitlines(), 1) if 'type="twisty"' in text)
    config = PlantConfig(model_file=str(path), tip=TipConfig(frame="tip"))
    with caplog.at_level(logging.ERROR), pytest.raises(ValueError) as error:
        AddArmAndWall(DiagramBuilder(), config)
    message = str(error.value)
    assert f"{path}:{line}:" in message and "<literal-string>" not in message
    assert "correct that line" in message


def test_mimic_joint_refused_first(tmp_path):
    """The Panda with its fingers free: the mimic finger is refused before any other check (a wrong tip
    frame is not reported yet), naming the joint and both remedies."""
    scenario = LoadScenario(filename=EXAMPLES_DIR / "panda_table.yaml")
    scenario.plant.locked_joints = ["panda_finger_joint1"]
    scenario.plant.tip.frame = "no_such_frame"
    with pytest.raises(ScenarioError) as error:
        LoadChecked(scenario, stability=False)
    lines = str(error.value).splitlines()
    assert len(lines) == 1, lines
    assert (
        "plant.model_file: joint 'panda_finger_joint2'" in lines[0]
        and "mimics 'panda_finger_joint1'" in lines[0]
    )
    assert "lock it (plant.locked_joints)" in lines[0] and "plant.time_step > 0" in lines[0]
    scenario.plant.time_step = 1e-3  # a discrete plant takes the coupler: the next check speaks
    with pytest.raises(ScenarioError) as error:
        LoadChecked(scenario, stability=False)
    assert "plant.tip.frame: 'no_such_frame'" in str(error.value)


def test_model_file_relative_to_the_scenario_file(tmp_path, monkeypatch):
    """``plant.model_file: arm.urdf`` names the file next to the scenario, whatever the current directory;
    messages show the resolved path."""
    folder = tmp_path / "scenarios"
    folder.mkdir()
    (folder / "arm.urdf").write_text(planar_arm_urdf(4))
    text = (EXAMPLES_DIR / "sim1b.yaml").read_text()
    scenario_file = folder / "relative.yaml"
    assert "\nplant:" not in text  # sim1b takes the default plant: the four-link arm
    scenario_file.write_text(text + "plant:\n  model_file: arm.urdf\n")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    scenario, n = check_model(scenario_file)
    assert scenario.plant.model_file == str((folder / "arm.urdf").resolve()) and n == 4
    scenario_file.write_text(text + "plant:\n  model_file: missing.urdf\n")
    with pytest.raises(ScenarioError) as error:
        check_model(scenario_file)
    assert f"no such file {str((folder / 'missing.urdf').resolve())!r}" in str(error.value)
