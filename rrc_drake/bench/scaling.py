"""The scaling row: sim1b's tip-tracking task on generated planar n-link arms (docstring of
:mod:`rrc_drake.bench`)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from rrc_drake.diagrams.initial_pose import scenario_kinematics, task_start
from rrc_drake.diagrams.loop_parts import MakeObjective
from rrc_drake.models import write_planar_arm_urdf
from rrc_drake.objectives import optimal_configuration
from rrc_drake.plant.arm_and_wall import PlantConfig
from rrc_drake.scenario.schema import ControllerConfig, Scenario
from rrc_drake.systems.trajectory import DesiredTrajectoryParams

#: How the arms of the scaling row start (profile.scaling_pose in bench.json).
SCALING_POSE = "folded: θ = [α, −2α, 2α, …], cos α = 2/n, tip at (2, 0) (all three controllers)"


def folded_pose(n: int, x0: float = 2.0, link_length: float = 1.0) -> np.ndarray:
    """θ = [α, −2α, 2α, −2α, …] with cos α = x0/(n l): for even n the tip is at (x0, 0) [rad]."""
    if n % 2 or not 0 < x0 < n * link_length:
        raise ValueError(f"the folded pose needs an even n and 0 < x0 < n·l, got n = {n}, x0 = {x0}")
    alpha = math.acos(x0 / (n * link_length))
    return np.array([alpha] + [(-2.0 if i % 2 else 2.0) * alpha for i in range(1, n)])


def scaling_scenario(n: int, model_dir: Path, duration: float) -> Scenario:
    """The tip-tracking task of the scaling row on a generated planar n-link arm (module docstring)."""
    urdf = write_planar_arm_urdf(n, model_dir / f"planar_{n}_link.urdf")
    theta0 = [float(v) for v in folded_pose(n)]
    return Scenario(
        name=f"planar_{n}",
        duration=duration,
        theta0=theta0,
        theta0_start=theta0,
        plant=PlantConfig(model_file=str(urdf)),
        trajectory=DesiredTrajectoryParams(x0=[2.0], A0=[0.8], omega=[1.25], P_d=[10.0]),
        controllers={
            "proposed": ControllerConfig(map="jacobian_transpose"),
            "wp": ControllerConfig(map="weighted_pseudoinverse"),
            "constrained": ControllerConfig(
                map="constrained", rho=0.1, objective="manipulability_absolute", null_space="partitioned"
            ),
        },
    )


def optimal_pose(scenario: Scenario, start: np.ndarray) -> np.ndarray:
    """θ*(0) of (29) for the scenario's constrained controller at the task's start, from ``start``; ``start``
    itself if the search does not get ‖g‖ below 1e-6."""
    kin = scenario_kinematics(scenario, start)
    config = next(c for c in scenario.controllers.values() if c.map == "constrained")
    objective = MakeObjective(config, kin, start)
    y0 = task_start(scenario)
    try:
        result = optimal_configuration(kin, objective, y0, start, raise_on_failure=False)
    except ValueError:  # a singular pose on the way
        return start
    return result.theta if result.g_norm < 1e-6 and result.tip_error < 1e-6 else start
