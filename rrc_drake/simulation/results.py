"""One run's record as ``rrc-drake simulate`` writes it into metrics.json: the metrics (docs/paper.md,
"The metrics") with the scenario's settle time and its controller plant's effort limits, the configuration,
the status the scenario expects, the model notes, and the verdict on the scenario's acceptance bounds."""

from __future__ import annotations

import numpy as np

from rrc_drake.metrics import RunResult, acceptance_verdict, compute_metrics
from rrc_drake.plant.arm_and_wall import MakeControllerPlant
from rrc_drake.plant.arm_model import arm_model_notes, plant_effort_limits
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
        ``model_notes`` and ``acceptance`` (:func:`rrc_drake.metrics.acceptance_verdict` on the scenario's
        bounds for this controller, scenario-wide and the controller's own).
    """
    limits = plant_effort_limits(MakeControllerPlant(scenario.plant))
    metrics = {
        **compute_metrics(run, w, wmax, scenario.settle_time, limits),
        "configuration": configuration,
        "expected_status": scenario.controllers[run.controller].expected_status,
        "model_notes": list(arm_model_notes(scenario.plant)),
    }
    metrics["acceptance"] = acceptance_verdict(metrics, *controller_acceptance(scenario, run.controller))
    return metrics
