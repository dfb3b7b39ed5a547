"""The figures of a scenario's runs, chosen by its arm: the paper's planar figures
(:mod:`rrc_drake.figures.planar`) or the spatial task's (:mod:`rrc_drake.figures.spatial`)."""

from __future__ import annotations

from pathlib import Path

from rrc_drake.figures.planar import (
    _configurations,
    _manipulability_figure,
    _position_error_mm,
    _title,
    _torque_norm,
    _zero_line,
    is_planar_xz,
    time_figure,
)
from rrc_drake.figures.spatial import write_spatial_figures
from rrc_drake.metrics import RunResult
from rrc_drake.scenario.schema import Scenario


def write_scenario_figures(scenario: Scenario, runs: dict[str, RunResult], folder: Path, labels=None) -> None:
    """Configurations, force error, torque norm, position error (and w vs w_max) for one scenario.

    Args:
        labels: file-name prefix per figure kind (the paper's figure numbers, "fig2b"), if any; the titles
            carry the figure number too.

    A spatial arm (not :func:`is_planar_xz`) gets the figures of :mod:`rrc_drake.figures.spatial` instead.
    """
    first = next(iter(runs.values()))
    if not is_planar_xz(scenario, first.theta0):
        write_spatial_figures(scenario, runs, folder)
        return
    folder.mkdir(parents=True, exist_ok=True)
    name = scenario.name
    labels = labels or {}

    def fname(kind: str) -> Path:
        return folder / (f"{labels[kind]}_{name}_{kind}.png" if kind in labels else f"{name}_{kind}.png")

    def title(kind: str, what: str) -> str:
        return _title(labels.get(kind), what, scenario)

    _configurations(scenario, runs, title("configurations", "Robot configurations"), fname("configurations"))
    if first.signals["E_f"].shape[1]:
        time_figure(
            scenario,
            runs,
            {n: r.signals["E_f"][:, 0] for n, r in runs.items()},
            ylabel="E_f = P_d − P [N]",
            title=title("force_error", "End-effector/environment contact force error"),
            path=fname("force_error"),
            reference=_zero_line,
        )
    time_figure(
        scenario,
        runs,
        {n: _torque_norm(r.signals) for n, r in runs.items()},
        ylabel="‖T‖ [N·m]",
        title=title("torque_norm", "Norm of joint torque vector"),
        path=fname("torque_norm"),
        log=None,
    )
    if first.signals["E_p"].shape[1]:
        time_figure(
            scenario,
            runs,
            {n: _position_error_mm(r.signals) for n, r in runs.items()},
            ylabel="E_p = x_d − x [mm]",
            title=title("position_error", "End-effector position error"),
            path=fname("position_error"),
            reference=_zero_line,
        )
    if "w" in first.signals:
        _manipulability_figure(
            scenario, runs, title("manipulability", "Variation of manipulability"), fname("manipulability")
        )


#: The paper's figure numbers per scenario and figure kind.
PAPER_LABELS = {
    "sim1a": {"configurations": "fig2a", "force_error": "fig2b", "torque_norm": "fig2c"},
    "sim1b": {"force_error": "fig2d", "torque_norm": "fig2e"},
    "sim2": {
        "configurations": "fig3a",
        "force_error": "fig3b",
        "torque_norm": "fig3c",
        "manipulability": "fig3d",
    },
}


def write_paper_figures(all_runs: dict[str, tuple[Scenario, dict[str, RunResult]]], folder: Path) -> None:
    for name, (scenario, runs) in all_runs.items():
        write_scenario_figures(scenario, runs, folder, PAPER_LABELS.get(name))
