"""θ(0) from a tool pose and the refusals of a θ(0) that cannot start a run, on the
Panda of examples/panda_table.yaml: the inverse kinematics against Drake's forward kinematics, the
optimality of the solution (nearest to the seed), the YAML mapping, ``rrc-drake pose``, and each refusal
(exit 2 with its reason, before anything is written)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from pydrake.math import RollPitchYaw, RotationMatrix

from rrc_drake.checks.input import LoadChecked
from rrc_drake.cli import main
from rrc_drake.diagrams.initial_pose import joint_range_centres, solve_tool_pose
from rrc_drake.kinematics import rotation_vector
from rrc_drake.plant.arm_and_wall import MakeControllerPlant
from rrc_drake.plant.arm_model import TIP_FRAME_NAME
from rrc_drake.scenario.errors import ScenarioError
from rrc_drake.scenario.loading import LoadScenario
from rrc_drake.scenario.schema import ToolPose

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
PANDA = (EXAMPLES / "panda_table.yaml").read_text()
THETA0 = "theta0: [0.0, -0.18483, 0.0, -2.49674, 0.0, 2.31191, 0.7854]"
assert THETA0 in PANDA
#: The tool pose of panda_table.yaml's θ(0): the tool point at (0.45, 0, 0.25) m, pointing down.
POSITION, RPY = [0.45, 0.0, 0.25], [np.pi, 0.0, 0.0]


@pytest.fixture(scope="module")
def plant():
    return MakeControllerPlant(LoadScenario(data=PANDA).plant)


def _tip_pose(plant, theta: np.ndarray):
    """Drake's forward kinematics of the tip frame at θ, on a fresh context."""
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, theta)
    return plant.GetFrameByName(TIP_FRAME_NAME).CalcPoseInWorld(context)


def _within_limits(plant, theta: np.ndarray) -> bool:
    return bool(
        np.all(theta >= plant.GetPositionLowerLimits()) and np.all(theta <= plant.GetPositionUpperLimits())
    )


@pytest.mark.parametrize(
    "pose",
    [
        ToolPose(POSITION, RPY),
        ToolPose(POSITION),  # any orientation
        ToolPose([0.3, 0.2, 0.4], [np.pi, 0.3, 0.5]),
        ToolPose([0.5, -0.1, 0.3], [np.pi, 0.0, 0.0], seed=[0.3, 0.0, 0.0, -2.0, 0.0, 2.0, 0.0]),
    ],
)
def test_the_solved_pose_puts_the_tip_there_within_the_limits(plant, pose):
    theta = solve_tool_pose(plant, pose)
    X = _tip_pose(plant, theta)
    assert np.linalg.norm(X.translation() - pose.tool_position) < 1e-6
    if pose.tool_rpy:
        R = RotationMatrix(RollPitchYaw(pose.tool_rpy)).matrix()
        assert np.linalg.norm(rotation_vector(X.rotation().matrix() @ R.T)) < 1e-6
    assert _within_limits(plant, theta)


def test_the_solution_is_nearest_to_the_seed(plant):
    """panda_table's θ(0) has this tool pose: seeded with it, the nearest solution is θ(0) itself; seeded
    with the range centres, the solution is no farther from them than θ(0) (a feasible point)."""
    panda = np.array([0.0, -0.18483, 0.0, -2.49674, 0.0, 2.31191, 0.7854])
    X = _tip_pose(plant, panda)
    pose = ToolPose(list(X.translation()), list(RollPitchYaw(X.rotation()).vector()), seed=list(panda))
    assert solve_tool_pose(plant, pose) == pytest.approx(panda, abs=1e-6)
    free = solve_tool_pose(plant, ToolPose(pose.tool_position, pose.tool_rpy))
    centres = joint_range_centres(plant)
    assert np.linalg.norm(free - centres) <= np.linalg.norm(panda - centres) + 1e-6


def test_an_arm_without_real_limits_stays_within_a_turn_of_the_seed():
    """The paper's URDF gives ±1e6 rad limits: the search keeps each revolute joint within seed ± π (every
    configuration is there), and seeded with sim1b's θ(0), whose tip is at (2, 0, 0), it returns θ(0)."""
    planar = MakeControllerPlant(LoadScenario(filename=EXAMPLES / "sim1b.yaml").plant)
    theta = solve_tool_pose(planar, ToolPose([2.0, 0.0, 0.0]))
    assert np.linalg.norm(_tip_pose(planar, theta).translation() - [2.0, 0.0, 0.0]) < 1e-6
    assert np.all(np.abs(theta) <= np.pi + 1e-9)
    sim1b = [np.pi / 3, -2 * np.pi / 3, 2 * np.pi / 3, -2 * np.pi / 3]
    assert solve_tool_pose(planar, ToolPose([2.0, 0.0, 0.0], seed=sim1b)) == pytest.approx(sim1b, abs=1e-6)


def test_the_xarm7_pose_of_the_issue():
    """Issue 16's user solved the xArm7's θ(0) with their own InverseKinematics script: the tool point at
    (0.45, 0, 0.25) m pointing down gave [0, 0.124, 0, 0.852, 0, 0.728, 0] (3 digits)."""
    xarm = PANDA.replace(
        "package://example-robot-data/robots/panda_description/urdf/panda_collision.urdf",
        "package://example-robot-data/robots/xarm_description/urdf/xarm7.urdf",
    ).replace("[panda_finger_joint1, panda_finger_joint2]", "[]")
    arm = MakeControllerPlant(
        LoadScenario(data=xarm.replace("frame: panda_hand_tcp", "frame: link_eef")).plant
    )
    theta = solve_tool_pose(arm, ToolPose(POSITION, RPY))
    assert theta == pytest.approx([0.0, 0.124, 0.0, 0.852, 0.0, 0.728, 0.0], abs=1e-3)


def test_a_pose_out_of_reach_is_refused(plant):
    with pytest.raises(ScenarioError, match=r"theta0: no θ within the model's joint limits puts the tip"):
        solve_tool_pose(plant, ToolPose([2.0, 0.0, 0.25], RPY))


@pytest.mark.parametrize(
    "written",
    [
        "theta0: {tool_position: [0.45, 0.0, 0.25], tool_rpy: [3.141592653589793, 0.0, 0.0]}",
        "theta0:\n  tool_position: [0.45, 0.0, 0.25]   # block style\n"
        "  tool_rpy: [3.141592653589793, 0.0, 0.0]",
    ],
)
def test_theta0_as_a_plain_mapping_in_the_yaml(plant, written, capsys):
    scenario = LoadScenario(data=PANDA.replace(THETA0, written))
    assert isinstance(scenario.theta0, ToolPose)
    theta = LoadChecked(scenario, stability=False).theta0  # every check passes at the solved pose
    assert "theta0 from the tool pose" in capsys.readouterr().out
    assert np.linalg.norm(_tip_pose(plant, theta).translation() - POSITION) < 1e-6


def test_an_unreachable_tool_pose_in_the_file_is_refused(tmp_path, capsys):
    path = tmp_path / "far.yaml"
    path.write_text(PANDA.replace(THETA0, "theta0: {tool_position: [2.0, 0.0, 0.25]}"))
    assert main(["simulate", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("rrc-drake: error: theta0: no θ within the model's joint limits puts the tip"), err
    assert not (tmp_path / "out").exists()


def test_a_tool_pose_with_a_bad_field_names_it():
    with pytest.raises(ScenarioError, match=r"theta0.tool_rpy must be 3 finite numbers"):
        LoadScenario(
            data=PANDA.replace(THETA0, "theta0: {tool_position: [0.45, 0.0, 0.25], tool_rpy: [1.0]}")
        )
    with pytest.raises(ScenarioError, match=r"theta0.tool_positon: unknown key"):
        LoadScenario(data=PANDA.replace(THETA0, "theta0: {tool_positon: [0.45, 0.0, 0.25]}"))


def test_rrc_drake_pose_prints_a_theta0_to_paste(plant, capsys, tmp_path):
    path = tmp_path / "panda.yaml"
    path.write_text(PANDA.replace(THETA0, "theta0: [0.0, 0.0, 0.0, -2.5, 0.0, 2.3, 0.0]"))  # any θ(0)
    args = ["pose", str(path), "--tool-position", "0.45", "0", "0.25", "--tool-rpy", str(np.pi), "0", "0"]
    assert main(args) == 0
    out = capsys.readouterr().out
    line = re.search(r"^theta0: (\[.*\])$", out, re.MULTILINE).group(1)
    theta = np.array(json.loads(line))
    assert np.linalg.norm(_tip_pose(plant, theta).translation() - POSITION) < 1e-9
    assert "x1 = 0.45" in out and "distance of E from the wall surface along its normal: 0.001 m" in out
    assert main(["pose", str(path), "--tool-position", "2", "0", "0.25"]) == 2
    assert "theta0: no θ within the model's joint limits" in capsys.readouterr().err


# ----------------------------------------------------------------------------------------------------------
# Refusals before the run: exit 2, the reason, nothing written
# ----------------------------------------------------------------------------------------------------------

REFUSED = {
    # Joint 7 turns about the tool axis: the tool point stays, only the limit is passed.
    "outside the joint limits": (
        PANDA.replace(THETA0, "theta0: [0.0, -0.18483, 0.0, -2.49674, 0.0, 2.31191, 3.0]"),
        "theta0: outside the model's joint limits: θ7 = 3 rad (panda_joint7) not in [-2.897, 2.897]",
    ),
    "|θ| beyond 100 rad": (
        PANDA.replace(THETA0, "theta0: [1.0e300, -0.18483, 0.0, -2.49674, 0.0, 2.31191, 0.7854]"),
        "theta0[0] = 1e+300 rad: every |θᵢ(0)| must be at most 100 rad",
    ),
    # The issue's case: a two-row position task whose x_d(0) is far from the tip (it used to diverge).
    "x_d(0) far from the tip": (
        PANDA.replace("center: [0.40, 0.0]", "center: [0.40, 0.3]"),
        "theta0: the tip at θ(0) is 0.3 m from x_d(0) in the position subspace",
    ),
    "tighter start tolerance": (
        PANDA + "start_tolerance: 1.0e-9\n",  # θ(0) is given to 5 digits: the tip is 5e-7 m off
        "more than start_tolerance = 1e-09 m",
    ),
    "the wall too far": (
        PANDA.replace("point: [0.0, 0.0, 0.249]", "point: [0.0, 0.0, 0.0]"),
        "theta0: the tip at θ(0) is 0.25 m from the wall, farther than it closes in settle_time = 0.5 s at "
        "max_approach_speed = 0.1 m/s (0.05 m)",
    ),
}


@pytest.mark.parametrize("case", list(REFUSED))
def test_a_theta0_that_cannot_start_the_run_is_refused(tmp_path, capsys, case):
    text, reason = REFUSED[case]
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    out = tmp_path / "out"
    assert main(["simulate", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("rrc-drake: error:"), err  # one mistake, one line
    assert reason in err, err
    assert not out.exists()
