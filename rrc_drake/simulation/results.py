"""One run's record as ``rrc-drake simulate`` writes it into metrics.json: the metrics (docs/paper.md,
"The metrics") with the scenario's settle time and its controller plant's effort limits, the configuration,
the status the scenario expects, the model notes, and the verdict on the scenario's acceptance bounds."""

from __future__ import annotations

import numpy as np

from rrc_drake.diagrams.loop_parts import null_space_choice
from rrc_drake.kinematics import TaskKinematics
from rrc_drake.metrics import RunResult, acceptance_verdict, compute_metrics
from rrc_drake.plant.arm_and_wall import MakeControllerPlant
from rrc_drake.plant.arm_model import TIP_FRAME_NAME, arm_model_notes, plant_effort_limits
from rrc_drake.scenario.schema import Scenario, controller_acceptance


def run_metrics(
    run: RunResult,
    scenario: Scenario,
    configuration: str = "fused",
    w: np.ndarray | None = None,
    wmax: np.ndarray | None = None,
) -> dict:
    """The metrics.json record of ``run``, a run of ``scenario``'s controller ``run.controller``.

    Args:
        configuration: "fused" or "modular", as the run was built (recorded, not used).
        w, wmax: the manipulability along the run and its maximum along x_d(t), at the same samples
            (:mod:`rrc_drake.simulation.manipulability`), for the min w/w_max metric; None: not measured.

    Returns:
        :func:`rrc_drake.metrics.compute_metrics`'s metrics, then ``configuration``, ``expected_status``,
        ``model_notes``, for map (18) the null-space basis chosen
        (:func:`~rrc_drake.diagrams.loop_parts.null_space_choice`), and ``acceptance``
        (:func:`rrc_drake.metrics.acceptance_verdict` on the scenario's bounds for this controller,
        scenario-wide and the controller's own).
    """
    plant = MakeControllerPlant(scenario.plant)
    config = scenario.controllers[run.controller]
    metrics = {
        **compute_metrics(run, w, wmax, scenario.settle_time, plant_effort_limits(plant)),
        "configuration": configuration,
        "expected_status": config.expected_status,
        "model_notes": list(arm_model_notes(scenario.plant)),
    }
    if config.kind == "paper" and config.map == "constrained":  # the basis (null_space: auto picks at θ(0))
        task = TaskKinematics(plant, TIP_FRAME_NAME, scenario.task_frame, run.theta0)
        metrics.update(null_space_choice(config, task, run.theta0))
    metrics["acceptance"] = acceptance_verdict(metrics, *controller_acceptance(scenario, run.controller))
    return metrics
