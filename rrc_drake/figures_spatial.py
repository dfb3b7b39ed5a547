"""Figures of a spatial task (e.g. the Panda on a table, examples/panda_table.yaml): what the paper's
planar stick figures cannot show.

- the tip path on the table (world x–y) against the desired path, zoomed on the desired path;
- the contact force P against P_d;
- the orientation error ‖E_o‖ and the position error ‖E_p‖ on log axes (the controllers differ by orders of
  magnitude);
- the joint excursion max_i |θ_i(t) − θ_i(0)|;
- the torques against their effort limits, max_i |T_i|/T_max,i.

Every controller of the scenario is overlaid; axes carry units.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from rrc_drake.diagrams.arm_model import TIP_FRAME_NAME, EffortLimits
from rrc_drake.diagrams.closed_loop import RunResult
from rrc_drake.diagrams.plant import MakeControllerPlant
from rrc_drake.diagrams.scenario import Scenario

STYLE = {
    "proposed": dict(color="tab:blue", ls="-"),
    "wp": dict(color="tab:red", ls="--"),
    "jt": dict(color="tab:green", ls=":"),
}
LABEL = {"proposed": "proposed (18), model-free", "wp": "WP (27), model-based", "jt": "JᵀF (16) alone"}


def _style(name: str) -> dict:
    return STYLE.get(name, dict(ls="-."))


def _label(name: str) -> str:
    return LABEL.get(name, name)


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


def _finish(fig, ax, title: str, path: Path, legend: bool = True) -> None:
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3, which="both")
    if legend:
        ax.legend(fontsize=8)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _tip_path(scenario: Scenario, runs: dict[str, RunResult], path: Path) -> None:
    fig, ax = plt.subplots(figsize=(5.2, 5.0), constrained_layout=True)
    first = next(iter(runs.values()))
    axes = scenario.task_frame.R_CW[: scenario.task_frame.l_p]
    desired = first.signals["x_d"] @ axes[:, :2] if axes.shape[0] >= 2 else None
    for name, run in runs.items():
        p = tip_positions(scenario, run.signals["theta"])
        ax.plot(p[:, 0], p[:, 1], lw=1.2, label=_label(name), **_style(name))
    if desired is not None:
        ax.plot(desired[:, 0], desired[:, 1], "k", lw=0.6, alpha=0.6, label="desired x_d(t)")
        lo, hi = desired.min(axis=0), desired.max(axis=0)
        pad = 0.3 * max(hi - lo) + 1e-3
        ax.set_xlim(lo[0] - pad, hi[0] + pad)
        ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("world x [m]")
    ax.set_ylabel("world y [m]")
    _finish(fig, ax, f"Tip path on the table, {scenario.name} (zoomed on the desired path)", path)


def _time(runs: dict[str, RunResult], fn, ylabel: str, title: str, path: Path, log: bool = False, extra=None):
    fig, ax = plt.subplots(figsize=(6.4, 3.6), constrained_layout=True)
    for name, run in runs.items():
        y = fn(run)
        if log:
            y = np.maximum(y, 1e-9)
        ax.plot(run.t, y, lw=1.1, label=_label(name), **_style(name))
    if extra is not None:
        extra(ax)
    if log:
        ax.set_yscale("log")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel(ylabel)
    _finish(fig, ax, title, path)


def write_spatial_figures(scenario: Scenario, runs: dict[str, RunResult], folder: Path) -> None:
    """The figures of the module docstring for one spatial scenario, as ``folder/<name>_<kind>.png``."""
    folder.mkdir(parents=True, exist_ok=True)
    name = scenario.name
    limits = EffortLimits(MakeControllerPlant(scenario.plant))
    first = next(iter(runs.values()))
    settle = scenario.settle_time

    def settle_line(ax) -> None:
        ax.axvline(settle, color="0.5", lw=0.8, ls="--", label=f"settle time {settle:g} s")

    _tip_path(scenario, runs, folder / f"{name}_tip_path.png")
    if first.signals["P"].shape[1]:

        def desired_force(ax) -> None:
            ax.plot(first.t, first.signals["P_d"][:, 0], "k", lw=0.6, label="P_d")

        _time(
            runs,
            lambda r: r.signals["P"][:, 0],
            "contact force P [N]",
            f"Contact force on the table, {name}",
            folder / f"{name}_contact_force.png",
            extra=desired_force,
        )
    if first.signals["E_o"].shape[1]:
        _time(
            runs,
            lambda r: np.linalg.norm(r.signals["E_o"], axis=1),
            "‖E_o‖ [rad] (log)",
            f"Orientation error, {name}",
            folder / f"{name}_orientation_error.png",
            log=True,
            extra=settle_line,
        )
    _time(
        runs,
        lambda r: 1e3 * np.linalg.norm(r.signals["E_p"], axis=1),
        "‖E_p‖ [mm] (log)",
        f"Position error, {name}",
        folder / f"{name}_position_error.png",
        log=True,
        extra=settle_line,
    )
    _time(
        runs,
        lambda r: np.abs(r.signals["theta"] - r.theta0).max(axis=1),
        "max_i |θ_i − θ_i(0)| [rad]",
        f"Joint excursion, {name}",
        folder / f"{name}_joint_excursion.png",
    )

    def limit_line(ax) -> None:
        ax.axhline(1.0, color="k", lw=0.8, label="effort limit")

    _time(
        runs,
        lambda r: (np.abs(r.signals["T"]) / limits).max(axis=1),
        "max_i |T_i| / T_max,i",
        f"Torques against their limits, {name}",
        folder / f"{name}_torque_limits.png",
        extra=limit_line,
    )
