"""Figures of a spatial task (e.g. the Panda on a table, examples/panda_table.yaml): what the paper's
planar stick figures cannot show.

- the tip path on the table (world x–y): every path whole, within the arm's reach, and zoomed on the
  desired path;
- the contact force P against P_d;
- the orientation error ‖E_o‖ and the position error ‖E_p‖ on log axes (the controllers differ by orders of
  magnitude);
- the joint excursion max_i |θ_i(t) − θ_i(0)|;
- the torques against their effort limits, max_i |T_i|/T_max,i.

Every controller of the scenario is overlaid; axes carry units. The rules of :mod:`rrc_drake.figures.planar`
hold here too: titles name the task, the start-up window (t < settle time) is shaded and a panel shows the
window after it, ranges that differ by 10× get their own axes, samples without contact (P = 0) after the
settle time are shaded, and a run the runtime monitor stopped ends in a × at its stop time.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from rrc_drake.figures.planar import (
    DPI,
    LABEL,
    ArmPoints,
    _style,
    controller_label,
    reach_limits,
    scenario_caption,
    time_figure,
)
from rrc_drake.metrics import RunResult
from rrc_drake.plant.arm_and_wall import MakeControllerPlant
from rrc_drake.plant.arm_model import TIP_FRAME_NAME, plant_effort_limits
from rrc_drake.scenario.schema import Scenario


def _label(scenario: Scenario, name: str) -> str:
    return controller_label(scenario, name)


def tip_positions(scenario: Scenario, theta: np.ndarray) -> np.ndarray:
    """p_WE (N×3) [m] of the tip point along a logged joint trajectory (the controller plant's kinematics)."""
    plant = MakeControllerPlant(scenario.plant)
    context = plant.CreateDefaultContext()
    tip, world = plant.GetFrameByName(TIP_FRAME_NAME), plant.world_frame()
    out = np.empty((len(theta), 3))
    for k, q in enumerate(theta):
        plant.SetPositions(context, q)
        out[k] = plant.CalcPointsPositions(context, tip, np.zeros(3), world)[:, 0]
    return out


def _title(what: str, scenario: Scenario) -> str:
    return f"{what}\nin {scenario_caption(scenario)}"


def _tip_path(scenario: Scenario, runs: dict[str, RunResult], path: Path) -> None:
    """Left: every path whole (limits from the paths, within the arm's reach); right: zoomed on x_d."""
    first = next(iter(runs.values()))
    frame = scenario.task_frame
    axes_C = frame.R_CW[: frame.l_p]
    desired = None
    if axes_C.shape[0] >= 2 and "x_d" in first.signals:
        desired = (frame.p_WCo + first.signals["x_d"] @ axes_C)[:, :2]
    tips = {name: tip_positions(scenario, run.signals["theta"])[:, :2] for name, run in runs.items()}
    arm = ArmPoints(scenario)
    base = arm(first.theta0)[0, :2]
    reach = arm.reach(first.theta0)
    fig, axes = plt.subplots(1, 2, figsize=(10.4, 5.4), constrained_layout=True)
    every = np.vstack([p for p in tips.values()] + ([desired] if desired is not None else []))
    whole = reach_limits(np.vstack([every, [base]]), base, reach)
    views = [("every path, whole (limits: the paths, within the arm's reach)", whole)]
    if desired is not None:
        lo, hi = desired.min(axis=0), desired.max(axis=0)
        pad = 0.3 * max(hi - lo) + 1e-3
        views.append(("zoomed on the desired path", ((lo[0] - pad, hi[0] + pad), (lo[1] - pad, hi[1] + pad))))
    else:
        axes[1].set_visible(False)
    names = list(runs)
    for ax, (what, (xlim, ylim)) in zip(axes, views, strict=False):
        if desired is not None:
            ax.plot(
                desired[:, 0], desired[:, 1], color="k", lw=3.5, alpha=0.25, label="desired x_d(t)", zorder=1
            )
        for k, name in enumerate(names):
            run, p = runs[name], tips[name]
            style = _style(name)
            z = 3 + len(names) - k
            ax.plot(p[:, 0], p[:, 1], label=_label(scenario, name), zorder=z, **style)
            if run.terminated_early and run.stopped_at_s is not None:
                ax.plot(
                    *p[-1],
                    "X",
                    color=style["color"],
                    ms=9,
                    mec="k",
                    mew=0.6,
                    zorder=30,
                    label=f"{LABEL.get(name, name)}: stopped at t = {run.stopped_at_s:.2f} s (diverged)",
                )
        ax.plot(*tips[names[0]][0], "o", color="k", ms=5, zorder=31, label="start")
        if ax is axes[0]:
            ax.plot(*base, "ks", ms=7, zorder=31, label="arm base")
        ax.set_aspect("equal")
        ax.set_xlim(*xlim)
        ax.set_ylim(*ylim)
        ax.set_xlabel("world x [m]")
        ax.set_ylabel("world y [m]")
        ax.set_title(what, fontsize=9)
        ax.grid(alpha=0.3)
    handles, texts = axes[0].get_legend_handles_labels()
    fig.legend(handles, texts, loc="outside lower center", ncol=3, fontsize=7.5, frameon=False)
    fig.suptitle(_title("Tip path on the table (seen from above)", scenario), fontsize=10)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def write_spatial_figures(scenario: Scenario, runs: dict[str, RunResult], folder: Path) -> None:
    """The figures of the module docstring for one spatial scenario, as ``folder/<name>_<kind>.png``."""
    folder.mkdir(parents=True, exist_ok=True)
    name = scenario.name
    limits = plant_effort_limits(MakeControllerPlant(scenario.plant))
    first = next(iter(runs.values()))

    _tip_path(scenario, runs, folder / f"{name}_tip_path.png")
    if first.signals["P"].shape[1]:

        def desired_force(ax) -> None:
            ax.plot(first.t, first.signals["P_d"][:, 0], color="k", lw=0.8, label="P_d", zorder=2)

        time_figure(
            scenario,
            runs,
            {n: r.signals["P"][:, 0] for n, r in runs.items()},
            ylabel="contact force P [N]",
            title=_title("Contact force on the table", scenario),
            path=folder / f"{name}_contact_force.png",
            reference=desired_force,
        )
    if first.signals["E_o"].shape[1]:
        time_figure(
            scenario,
            runs,
            {n: np.linalg.norm(r.signals["E_o"], axis=1) for n, r in runs.items()},
            ylabel="‖E_o‖ [rad]",
            title=_title("Orientation error", scenario),
            path=folder / f"{name}_orientation_error.png",
            log=True,
        )
    time_figure(
        scenario,
        runs,
        {n: 1e3 * np.linalg.norm(r.signals["E_p"], axis=1) for n, r in runs.items()},
        ylabel="‖E_p‖ [mm]",
        title=_title("Position error", scenario),
        path=folder / f"{name}_position_error.png",
        log=True,
    )
    time_figure(
        scenario,
        runs,
        {n: np.abs(r.signals["theta"] - r.theta0).max(axis=1) for n, r in runs.items()},
        ylabel="max_i |θ_i − θ_i(0)| [rad]",
        title=_title("Joint excursion", scenario),
        path=folder / f"{name}_joint_excursion.png",
    )

    def limit_line(ax) -> None:
        ax.axhline(1.0, color="k", lw=0.9, label="effort limit", zorder=2)

    time_figure(
        scenario,
        runs,
        {n: (np.abs(r.signals["T"]) / limits).max(axis=1) for n, r in runs.items()},
        ylabel="max_i |T_i| / T_max,i",
        title=_title("Torques against their limits", scenario),
        path=folder / f"{name}_torque_limits.png",
        reference=limit_line,
    )
