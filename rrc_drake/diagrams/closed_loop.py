"""The closed loop of the paper: plant + wall + sensors + trajectory + adaptive controller + one F→T map.

The entry points: :func:`MakeClosedLoop` builds the named Diagram of one controller of a scenario, either
the modular configuration (:mod:`rrc_drake.diagrams.modular_loop`: one Drake system per signal, the readable
reference) or the fused configuration (``fused=True``, :mod:`rrc_drake.diagrams.fused_loop`: the plant and one
:class:`~rrc_drake.systems.fused.FusedControlSystem`, one compiled call per sample; the two agree to 1e-12,
tested); :func:`~rrc_drake.simulation.simulate.simulate_closed_loop` runs it. The parts both builders use
are in :mod:`rrc_drake.diagrams.loop_parts`.
"""

from __future__ import annotations

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.systems.framework import DiagramBuilder

from rrc_drake.diagrams.baseline_loop import MakeBaselineClosedLoop
from rrc_drake.diagrams.fused_loop import MakeFusedClosedLoop
from rrc_drake.diagrams.initial_pose import initial_configuration
from rrc_drake.diagrams.loop_parts import ClosedLoop, MakeCartesianController
from rrc_drake.diagrams.modular_loop import MakeModularClosedLoop
from rrc_drake.plant.arm_and_wall import AddArmAndWall, MakeControllerPlant, validate_arm_and_wall
from rrc_drake.scenario.errors import ScenarioError
from rrc_drake.scenario.schema import Scenario
from rrc_drake.scenario.validation import validate_scenario
from rrc_drake.systems.adaptive import AdaptiveConstraintController


def check_scenario(scenario: Scenario) -> int:
    """Validates ``scenario`` completely, including sizes that need the model (θ(0) has n entries).

    Returns:
        n, the number of joints.

    Raises:
        ScenarioError: naming the field.
    """
    validate_scenario(scenario)
    try:
        plant = MakeControllerPlant(scenario.plant)
        validate_arm_and_wall(scenario.plant)  # the full model checks (tip frame, actuators, wall)
    except ValueError as e:
        raise ScenarioError(f"plant: {e}") from e
    n = plant.num_velocities()
    validate_scenario(scenario, num_joints=n)
    frame = scenario.task_frame
    for name, c in scenario.controllers.items():  # sizes of the gains (e.g. initial_values) need l, j, r
        try:
            MakeCartesianController(frame, c)
            if c.map == "constrained":
                AdaptiveConstraintController(n - frame.m, c.constraint, c.period)
        except (ValueError, TypeError) as e:
            raise ScenarioError(f"controllers.{name}: {e}") from e
    return n


def MakeClosedLoop(
    scenario: Scenario,
    controller_name: str,
    theta0: np.ndarray | None = None,
    meshcat: Meshcat | None = None,
    fused: bool = False,
) -> ClosedLoop:
    """Builds the named Diagram for one controller of ``scenario``.

    Args:
        theta0: θ(0), if already known (saves recomputing "optimal" for each controller).
        meshcat: if given, a MeshcatVisualizer of the arm and the wall is added.
        fused: the fused configuration: the whole control subsystem as one
            :class:`~rrc_drake.systems.fused.FusedControlSystem` (the same objects and math, one Python
            callback per sample) instead of one system per signal.

    Raises:
        ScenarioError: naming the field, for anything the scenario gets wrong.
    """
    check_scenario(scenario)
    if controller_name not in scenario.controllers:
        raise ScenarioError(
            f"controllers: no controller {controller_name!r}; "
            f"the scenario has {', '.join(scenario.controllers)}"
        )
    builder = DiagramBuilder()
    arm = AddArmAndWall(builder, scenario.plant)
    theta0 = initial_configuration(scenario) if theta0 is None else np.asarray(theta0, dtype=float)
    if scenario.controllers[controller_name].kind != "paper":  # OSC, impedance (docs/baselines.md)
        return MakeBaselineClosedLoop(scenario, controller_name, builder, arm, theta0, meshcat, fused)
    if fused:
        return MakeFusedClosedLoop(scenario, controller_name, builder, arm, theta0, meshcat)
    return MakeModularClosedLoop(scenario, controller_name, builder, arm, theta0, meshcat)
