"""Figures mirroring the paper's Figures 2a–2e and 3a–3d, plus position error per scenario (SPEC §8).

Proposed and WP are overlaid on every time plot; axes carry units.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from rrc_drake.diagrams.arm_model import TIP_FRAME_NAME
from rrc_drake.diagrams.closed_loop import RunResult
from rrc_drake.diagrams.plant import MakeControllerPlant
from rrc_drake.diagrams.scenario import Scenario

STYLE = {"proposed": dict(color="tab:blue", ls="-"), "wp": dict(color="tab:red", ls="--")}
LABEL = {"proposed": "proposed", "wp": "WP (27)"}


def _style(name: str) -> dict:
    return STYLE.get(name, dict(ls=":"))


def _time_plot(runs: dict[str, RunResult], key: str, ylabel: str, title: str, path: Path, fn=None) -> None:
    fig, ax = plt.subplots(figsize=(6.4, 3.6), constrained_layout=True)
    for name, run in runs.items():
        y = run.signals[key] if fn is None else fn(run.signals)
        ax.plot(run.t, y, label=LABEL.get(name, name), lw=1.2, **_style(name))
    ax.set_xlabel("time t [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _joint_points(scenario: Scenario, theta: np.ndarray, plane: bool = True) -> np.ndarray:
    """World x–z positions (all three coordinates with ``plane=False``) of every joint and the tip."""
    plant = MakeControllerPlant(scenario.plant)
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, theta)
    frames = [
        plant.get_joint(i).frame_on_child()
        for i in plant.GetJointIndices()
        if plant.get_joint(i).num_velocities()
    ]
    frames.append(plant.GetFrameByName(TIP_FRAME_NAME))
    pts = [plant.CalcPointsPositions(context, f, np.zeros(3), plant.world_frame())[:, 0] for f in frames]
    return np.array(pts)[:, [0, 2]] if plane else np.array(pts)


def is_planar_xz(scenario: Scenario, theta: np.ndarray) -> bool:
    """Whether the arm is the paper's kind: joints and tip in the world x–z plane, no orientation rows, so
    the x–z stick figures show it faithfully."""
    points = _joint_points(scenario, theta, plane=False)
    return scenario.task_frame.l_o == 0 and bool(np.all(np.abs(points[:, 1]) < 1e-9))


def _configurations(scenario: Scenario, runs: dict[str, RunResult], title: str, path: Path, count: int = 8):
    fig, axes = plt.subplots(
        1, len(runs), figsize=(5.2 * len(runs), 4.2), constrained_layout=True, squeeze=False
    )
    for ax, (name, run) in zip(axes[0], runs.items(), strict=False):
        idx = np.linspace(0, len(run.t) - 1, count).astype(int)
        cmap = plt.get_cmap("viridis")
        for c, i in enumerate(idx):
            p = _joint_points(scenario, run.signals["theta"][i])
            ax.plot(
                p[:, 0],
                p[:, 1],
                "-o",
                ms=3,
                lw=1.2,
                color=cmap(c / max(count - 1, 1)),
                label=f"t = {run.t[i]:.2f} s",
            )
        ax.axhline(0.0, color="k", lw=2)
        ax.fill_between([-1.5, 4.5], -1.0, 0.0, color="0.85", zorder=0)
        ax.set_aspect("equal")
        ax.set_xlim(-1.0, 4.0)
        ax.set_ylim(-1.0, 2.5)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("z [m]")
        ax.set_title(f"{LABEL.get(name, name)}", fontsize=10)
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7, loc="upper right")
    fig.suptitle(title, fontsize=10)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _torque_norm(s: dict) -> np.ndarray:
    return np.linalg.norm(s["T"], axis=1)


def _position_error_mm(s: dict) -> np.ndarray:
    return 1e3 * s["E_p"][:, 0]


def write_scenario_figures(scenario: Scenario, runs: dict[str, RunResult], folder: Path, labels=None) -> None:
    """Configurations, force error, torque norm, position error (and w vs w_max) for one scenario.

    Args:
        labels: file-name prefix and caption per figure kind (the paper's figure numbers), if any.

    A spatial arm (not :func:`is_planar_xz`) gets the figures of :mod:`rrc_drake.figures_spatial` instead.
    """
    first = next(iter(runs.values()))
    if not is_planar_xz(scenario, first.theta0):
        from rrc_drake.figures_spatial import write_spatial_figures

        write_spatial_figures(scenario, runs, folder)
        return
    folder.mkdir(parents=True, exist_ok=True)
    name = scenario.name
    labels = labels or {}
    cap = f"{name}"

    def fname(kind: str) -> Path:
        return folder / (f"{labels[kind]}_{name}_{kind}.png" if kind in labels else f"{name}_{kind}.png")

    _configurations(scenario, runs, f"Robot configurations, {cap}", fname("configurations"))
    _time_plot(
        runs, "E_f", "force error E_f = P_d − P [N]", f"Contact force error, {cap}", fname("force_error")
    )
    _time_plot(
        runs, "T", "‖T‖ [N·m]", f"Norm of joint torque vector, {cap}", fname("torque_norm"), _torque_norm
    )
    _time_plot(
        runs,
        "E_p",
        "position error E_p = x_d − x [mm]",
        f"Position error, {cap}",
        fname("position_error"),
        _position_error_mm,
    )
    if "w" in first.signals:
        fig, ax = plt.subplots(figsize=(6.4, 3.6), constrained_layout=True)
        for n, run in runs.items():
            ax.plot(run.t, run.signals["w"], label=f"w, {LABEL.get(n, n)}", lw=1.2, **_style(n))
        ax.plot(first.signals["w_max_t"], first.signals["w_max"], "k:", lw=1.0, label="w_max(x_d(t))")
        ax.set_xlabel("time t [s]")
        ax.set_ylabel("manipulability w")
        ax.set_title(f"Variation of manipulability, {cap}", fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend()
        fig.savefig(fname("manipulability"), dpi=120)
        plt.close(fig)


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
