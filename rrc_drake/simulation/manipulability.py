"""The manipulability along a run (the paper's Figure 3d): w(θ(t)) and w_max along x_d(t)."""

from __future__ import annotations

import numpy as np

from rrc_drake.diagrams.initial_pose import scenario_kinematics
from rrc_drake.kinematics import TaskKinematics
from rrc_drake.metrics import RunResult
from rrc_drake.objectives import (
    KinematicObjective,
    SerialChainKinematics,
    max_manipulability_along,
    objective_named,
)
from rrc_drake.scenario.schema import (
    Scenario,
    wall_surface_coordinates,
)
from rrc_drake.simulation.logs import iter_rows


def manipulability_objective(scenario: Scenario) -> tuple[TaskKinematics, KinematicObjective] | None:
    """(kinematics, objective) of the scenario's constrained controller, or None if it has none."""
    configs = [
        c
        for c in scenario.controllers.values()
        if c.map == "constrained" and c.objective.startswith("manipulability")
    ]
    if not configs:
        return None
    kin = scenario_kinematics(scenario)
    return kin, objective_named(configs[0].objective, kin)


def manipulability_series(
    kin: TaskKinematics, objective: KinematicObjective, theta: np.ndarray
) -> np.ndarray:
    """w(θ(t)): the objective along a logged joint trajectory (read a block at a time: it may be on disk)."""
    chain = SerialChainKinematics(kin)
    w = np.empty(len(theta))
    for start, block in iter_rows(theta):
        w[start : start + len(block)] = [objective.evaluate(chain.evaluate(q), order=0).G for q in block]
    return w


#: w_max is computed at this many samples of x_d(t) (continuation + multi-start), not at every log row.
WMAX_SAMPLES = 101


def wmax_series(
    scenario: Scenario, kin: TaskKinematics, objective: KinematicObjective, run: RunResult, theta0: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(sample indices, w_max) along x_d(t) with the tip on the wall (docs/manipulability.md, Figure 3d).

    w_max(x) is the largest w over all θ with the tip at (x, wall): continuation of the optimum from θ(0)
    along x, checked by multi-start at every tenth point (:func:`max_manipulability_along`).
    """
    idx = np.unique(np.linspace(0, len(run.t) - 1, WMAX_SAMPLES).astype(int))
    z_surface = wall_surface_coordinates(scenario)
    targets = np.hstack([run.signals["x_d"][idx], np.tile(z_surface, (len(idx), 1))])
    profile = max_manipulability_along(kin, objective, targets, theta0, check_every=10)
    return idx, profile.best_values
