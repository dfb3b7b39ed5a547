"""``rrc-drake pose``: θ(0) for a tool pose, with its task coordinates and the wall gap."""

from __future__ import annotations

import numpy as np

from rrc_drake.console import shown
from rrc_drake.diagrams.initial_pose import solve_tool_pose
from rrc_drake.plant.arm_model import TIP_FRAME_NAME
from rrc_drake.scenario.errors import ScenarioError
from rrc_drake.scenario.schema import ToolPose


def print_tool_pose(path: str, tool_position: list[float], tool_rpy: list[float], seed: list[float]) -> int:
    """``rrc-drake pose``: θ for a tool pose on the scenario's arm, its task coordinates and the wall gap.

    The scenario supplies the plant, its tip, the task frame and the wall (its own theta0 is not used, so a
    wrong θ(0) there does not stop this). Prints a ``theta0: [...]`` line to paste into the file.

    Raises:
        ScenarioError: a bad scenario or model names, or a pose that no θ within the limits reaches.
    """
    from rrc_drake.checks.input import check_model
    from rrc_drake.kinematics import TaskKinematics
    from rrc_drake.plant.arm_and_wall import MakeControllerPlant
    from rrc_drake.scenario.schema import wall_surface_coordinates

    scenario, _ = check_model(path)  # the file's own θ(0) is not used
    pose = ToolPose(list(tool_position), list(tool_rpy), list(seed))
    for name, v in (("--tool-position", pose.tool_position), ("--tool-rpy", pose.tool_rpy), ("--seed", seed)):
        if not np.all(np.isfinite(v)):
            raise ScenarioError(f"{name} must be finite numbers, got {shown(v)}")
    plant = MakeControllerPlant(scenario.plant)
    theta = solve_tool_pose(plant, pose)
    kin = TaskKinematics(plant, TIP_FRAME_NAME, scenario.task_frame, theta)
    sample = kin.evaluate(theta)
    frame, wall = scenario.task_frame, scenario.plant.wall
    gap = float(wall.unit_normal @ (sample.p_WE - np.asarray(wall.point, dtype=float)))
    print("theta0: [" + ", ".join(f"{v:.12g}" for v in theta) + "]")
    print(
        f"  # tip point E at {shown(sample.p_WE)} m in world"
        + (f", rpy {shown(pose.tool_rpy)}" if pose.tool_rpy else "")
    )
    rows = [f"x{i + 1}" for i in range(frame.l_p)] + [f"o{i + 1}" for i in range(frame.l_o)]
    rows += [f"z{i + 1}" for i in range(frame.j)]
    coordinates = ", ".join(f"{r} = {v:.6g}" for r, v in zip(rows, sample.y, strict=True))
    print(f"  # task coordinates y_C (x: position [m], o: orientation [rad], z: force [m]): {coordinates}")
    if frame.j:
        print(f"  # wall surface at z = {shown(wall_surface_coordinates(scenario))} m")
    print(f"  # distance of E from the wall surface along its normal: {gap:.6g} m (> 0: off the wall)")
    return 0
