"""Figures mirroring the paper's Figures 2a–2e and 3a–3d, plus position error per scenario (docs/paper.md).

Every figure follows the same rules, so that a reader of the paper can read it:

- titles name the figure and the simulation as the paper does ("Fig. 2b — … Simulation 1 (A₀ = 0.5,
  ω = 0.25)"), not the scenario's file name (:func:`scenario_caption`);
- time plots show the whole run with the start-up window (t < ``scenario.settle_time``) shaded, plus a panel
  for the window after it, where the "after" metrics and the paper's claims live. Where the controllers'
  ranges in that window differ by 10× or more, each range gets its own axis (:func:`range_groups`); positive
  quantities that span decades (‖T‖) get a log axis instead;
- samples without contact after the settle time (P = 0: the tip left the wall) are shaded in the
  controller's colour (:func:`contact_loss_intervals`); a run that the runtime monitor stopped ends in a ×
  and a dotted line at its stop time;
- the proposed controller is drawn on top of the comparison controllers, so it is never hidden;
- the configuration plots take their axis limits from the arm's reach and the poses it reached
  (:func:`reach_limits`), share one time scale between the panels, and say that only the tip touches the
  wall;
- Fig. 3d names its measure, shows w and w_max on an axis from 0, and their ratio on a second axis.

Proposed and WP are overlaid on every time plot; axes carry units.
"""

from __future__ import annotations

import textwrap
from collections.abc import Callable, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.cm import ScalarMappable
from matplotlib.colors import LinearSegmentedColormap, Normalize

from rrc_drake.diagrams.initial_pose import scenario_kinematics
from rrc_drake.diagrams.loop_parts import MODEL_BASED_MAPS
from rrc_drake.metrics import RunResult
from rrc_drake.objectives import Manipulability, SerialChainKinematics
from rrc_drake.plant.arm_and_wall import MakeControllerPlant
from rrc_drake.plant.arm_model import TIP_FRAME_NAME
from rrc_drake.scenario.schema import Scenario, wall_surface_coordinates

STYLE = {
    "proposed": dict(color="tab:blue", ls="-", lw=1.2),
    "wp": dict(color="tab:red", ls="--", lw=2.2),
    "jt": dict(color="tab:green", ls=":", lw=1.8),
    "osc": dict(color="tab:purple", ls="-.", lw=1.4),
    "impedance": dict(color="tab:orange", ls="-.", lw=1.4),
}
LABEL = {"proposed": "proposed", "wp": "WP", "jt": "JᵀF alone", "osc": "OSC", "impedance": "impedance"}
#: The F→T maps by the paper's equation numbers.
MAP_EQUATION = {
    "jacobian_transpose": "(16)",
    "constrained": "(18)",
    "weighted_pseudoinverse": "(27)",
    "min_torque": "(8)",
    "min_kinetic_energy": "(15)",
}
#: The paper's simulation per scenario name (examples/sim1a.yaml, sim1b.yaml, sim2.yaml).
PAPER_SIMULATION = {"sim1a": "Simulation 1", "sim1b": "Simulation 1", "sim2": "Simulation 2"}
#: Titles of the scenarios beyond the paper.
SCENARIO_TITLE = {
    "panda_table": "the Panda table task (beyond the paper)",
    "xarm7_table": "the xArm7 table task (a second arm)",
}
#: Ranges of the controllers that differ by this factor or more get separate axes (or a log axis).
RANGE_FACTOR = 10.0
#: The time colours of the configuration plots: plasma without its faint yellow end.
POSE_CMAP = LinearSegmentedColormap.from_list(
    "plasma_dark", plt.get_cmap("plasma")(np.linspace(0.0, 0.8, 256))
)
DPI = 130


def _style(name: str) -> dict:
    return dict(STYLE.get(name, dict(color="0.35", ls="-.", lw=1.4)))  # any other name: grey


def controller_label(scenario: Scenario | None, name: str) -> str:
    """'proposed, map (18) ρ = 0.1, model-free', 'WP, map (27), model-based', …"""
    base = LABEL.get(name, name)
    config = scenario.controllers.get(name) if scenario is not None else None
    if config is None:
        return base
    if getattr(config, "kind", "paper") != "paper":  # the baselines (docs/baselines.md)
        anchor = {"osc": "Isaac Lab OSC", "impedance": "franka_ros impedance"}[config.kind]
        return f"{base}, {anchor}, model-based"
    eq = MAP_EQUATION.get(config.map, config.map)
    if config.map == "constrained":
        eq = f"{eq} ρ = {config.rho:g}"
    model = "model-based" if config.map in MODEL_BASED_MAPS or config.gravity_compensation else "model-free"
    return f"{base}, map {eq}, {model}"


def scenario_caption(scenario: Scenario) -> str:
    """The simulation as the paper's captions name it: "Simulation 1 (A₀ = 0.5, ω = 0.25)"; for a scenario
    beyond the paper its name and its task."""
    tr = scenario.trajectory
    frame = scenario.task_frame
    parts = []
    if frame.l_p and tr.profile == "cosine":
        parts.append(f"A₀ = {tr.A0[0]:g}, ω = {tr.omega[0]:g}")
    elif frame.l_p and tr.profile == "circle":
        parts.append(f"circle r = {100 * tr.circle.radius:g} cm, {tr.circle.period:g} s per turn")
    elif frame.l_p:
        parts.append(f"{tr.profile} path")
    rhos = [c.rho for c in scenario.controllers.values() if c.map == "constrained"]
    objectives = [c.objective for c in scenario.controllers.values() if c.map == "constrained"]
    if rhos:
        parts.append(f"ρ = {rhos[0]:g}, {objectives[0].split('_')[0]}")
    if frame.j:
        parts.append(f"P_d = {tr.P_d[0]:g} N")
    simulation = PAPER_SIMULATION.get(scenario.name)
    if simulation == "Simulation 1":  # the paper's captions carry (A₀, ω) only
        parts = parts[:1]
    if simulation:
        return f"{simulation} ({'; '.join(parts)})" if parts else simulation
    head = SCENARIO_TITLE.get(scenario.name, scenario.name.replace("_", " "))
    return f"{head}: {'; '.join(parts)}" if parts else head


def surface_word(scenario: Scenario) -> str:
    """ "table" for a surface facing up under gravity, else "wall" (the paper's arm moves in a horizontal
    plane, its surface is a wall)."""
    normal = np.asarray(scenario.plant.wall.normal, dtype=float)
    gravity = np.asarray(scenario.plant.gravity, dtype=float)
    g = np.linalg.norm(gravity)
    up = g > 0 and float(np.dot(normal, -gravity)) / (np.linalg.norm(normal) * g) > 0.9
    return "table" if up else "wall"


def _title(kind_label: str | None, what: str, scenario: Scenario) -> str:
    """'Fig. 2b — <what>\nin <caption>' (wrapped to the figure's width)."""
    fig = f"Fig. {kind_label[3:]} — " if kind_label and kind_label.startswith("fig") else ""
    return textwrap.fill(f"{fig}{what}", 100) + "\n" + textwrap.fill(f"in {scenario_caption(scenario)}", 100)


# --------------------------------------------------------------------------------------------------------
# Helpers of the rules above (tested in tests/test_figures.py).


def contact_loss_intervals(
    t: np.ndarray, P: np.ndarray, after: float = 0.0, tol: float = 1e-9
) -> list[tuple[float, float]]:
    """[(t_first, t_last)] of the runs of consecutive samples with no contact force (all |P| ≤ tol) at
    t ≥ ``after`` (the settle time: the tip's first approach to the wall is not a loss of contact).

    Args:
        t: sample times (N,).
        P: contact force (N,) or (N, j).
    """
    t = np.asarray(t, dtype=float)
    P = np.asarray(P, dtype=float).reshape(len(t), -1)
    if P.shape[1] == 0 or len(t) == 0:
        return []
    off = np.all(np.abs(P) <= tol, axis=1) & (t >= after - 1e-12)
    edges = np.diff(np.concatenate([[0], off.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    return [(float(t[a]), float(t[b])) for a, b in zip(starts, ends, strict=True)]


def range_groups(peaks: dict[str, float], factor: float = RANGE_FACTOR) -> list[list[str]]:
    """The names grouped so that the peaks within a group differ by less than ``factor``: each group shares
    one axis. Groups are ordered by their first name's position in ``peaks``."""
    order = sorted(peaks, key=lambda k: peaks[k])
    groups: list[list[str]] = []
    for name in order:
        if groups and peaks[name] <= factor * max(peaks[groups[-1][0]], 1e-300):
            groups[-1].append(name)
        else:
            groups.append([name])
    names = list(peaks)
    for g in groups:
        g.sort(key=names.index)
    return sorted(groups, key=lambda g: names.index(g[0]))


def reach_limits(
    points: np.ndarray, base: np.ndarray, reach: float, pad: float = 0.06
) -> tuple[tuple[float, float], tuple[float, float]]:
    """Axis limits ((x_lo, x_hi), (z_lo, z_hi)) of a planar plot: the box of ``points`` (k×2, every joint
    and tip point to be drawn) padded by ``pad``·reach, never beyond the disc the arm can reach
    (``base`` ± (1 + pad)·``reach``). Every point lies inside (a point can never be outside the reach)."""
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    base = np.asarray(base, dtype=float)
    margin = pad * reach
    lo = np.maximum(points.min(axis=0) - margin, base - reach - margin)
    hi = np.minimum(points.max(axis=0) + margin, base + reach + margin)
    lo, hi = np.minimum(lo, points.min(axis=0)), np.maximum(hi, points.max(axis=0))
    return (float(lo[0]), float(hi[0])), (float(lo[1]), float(hi[1]))


class ArmPoints:
    """World positions of every joint and of the tip, along logged joint trajectories (one plant)."""

    def __init__(self, scenario: Scenario) -> None:
        self.plant = MakeControllerPlant(scenario.plant)
        self.context = self.plant.CreateDefaultContext()
        plant = self.plant
        self.frames = [
            plant.get_joint(i).frame_on_child()
            for i in plant.GetJointIndices()
            if plant.get_joint(i).num_velocities()
        ]
        self.frames.append(plant.GetFrameByName(TIP_FRAME_NAME))

    def __call__(self, theta: np.ndarray) -> np.ndarray:
        """(k, 3) at one θ, or (N, k, 3) along θ (N×n)."""
        theta = np.asarray(theta, dtype=float)
        if theta.ndim == 2:
            return np.array([self(q) for q in theta])
        self.plant.SetPositions(self.context, theta)
        world = self.plant.world_frame()
        return np.array(
            [self.plant.CalcPointsPositions(self.context, f, np.zeros(3), world)[:, 0] for f in self.frames]
        )

    def reach(self, theta0: np.ndarray) -> float:
        """The arm's reach [m]: the sum of the distances between consecutive joints and the tip (planar
        arms: the sum of the link lengths; the joints' positions along a link do not change)."""
        p = self(theta0)
        return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


def _joint_points(scenario: Scenario, theta: np.ndarray, plane: bool = True) -> np.ndarray:
    """World x–z positions (all three coordinates with ``plane=False``) of every joint and the tip."""
    pts = ArmPoints(scenario)(theta)
    return pts[..., [0, 2]] if plane else pts


def is_planar_xz(scenario: Scenario, theta: np.ndarray) -> bool:
    """Whether the arm is the paper's kind: joints and tip in the world x–z plane, no orientation rows, so
    the x–z stick figures show it faithfully."""
    points = _joint_points(scenario, theta, plane=False)
    return scenario.task_frame.l_o == 0 and bool(np.all(np.abs(points[:, 1]) < 1e-9))


def _stride(n: int, count: int) -> np.ndarray:
    """About ``count`` indices spread over range(n), the last one included."""
    return np.unique(np.concatenate([np.arange(0, n, max(1, n // count)), [n - 1]]))


# --------------------------------------------------------------------------------------------------------
# Time plots.


def _finite(y: np.ndarray) -> np.ndarray:
    y = np.asarray(y, dtype=float)
    return y[np.isfinite(y)]


def _peak(t: np.ndarray, y: np.ndarray, after: float) -> float:
    sel = _finite(np.abs(y[t >= after])) if np.any(t >= after) else _finite(np.abs(y))
    return float(sel.max()) if sel.size else 0.0


def _plot_runs(ax, runs: dict[str, RunResult], ys: dict[str, np.ndarray], scenario, names, floor=None):
    """The curves, the first controller on top; a diverged run ends in a ×."""
    handles = {}
    for k, name in enumerate(names):
        run, y = runs[name], np.asarray(ys[name], dtype=float)
        if floor is not None:
            y = np.maximum(y, floor)
        style = _style(name)
        z = 3 + len(names) - k
        (h,) = ax.plot(run.t, y, label=controller_label(scenario, name), zorder=z, **style)
        handles[name] = h
        if run.terminated_early and len(run.t):
            ax.plot(run.t[-1], y[-1], "X", color=style["color"], ms=8, mec="k", mew=0.6, zorder=z + 10)
    return handles


def _mark_events(ax, runs: dict[str, RunResult], names, scenario, settle: float, label: bool) -> None:
    """Start-up window, contact loss after it, and stop times of diverged runs."""
    if settle > 0:
        ax.axvspan(
            0.0,
            settle,
            color="0.6",
            alpha=0.18,
            lw=0,
            zorder=0,
            label=f"start-up window t < {settle:g} s" if label else None,
        )
    surface = surface_word(scenario)
    for name in names:
        run = runs[name]
        color = _style(name)["color"]
        if "P" in run.signals and run.signals["P"].size:
            spans = contact_loss_intervals(run.t, run.signals["P"], after=settle)
            total = sum(b - a for a, b in spans)
            for i, (a, b) in enumerate(spans):
                ax.axvspan(
                    a,
                    max(b, a + 1e-3),
                    color=color,
                    alpha=0.13,
                    lw=0,
                    zorder=0,
                    label=(
                        f"{LABEL.get(name, name)}: tip off the {surface}, P = 0 ({total:.2f} s)"
                        if label and i == 0
                        else None
                    ),
                )
        if run.terminated_early and run.stopped_at_s is not None:
            ax.axvline(
                run.stopped_at_s,
                color=color,
                ls=(0, (1, 2)),
                lw=1.2,
                zorder=2,
                label=(
                    f"{LABEL.get(name, name)}: stopped at t = {run.stopped_at_s:.2f} s (diverged)"
                    if label
                    else None
                ),
            )


def _free_height(ax, a: float, b: float) -> tuple[float, str]:
    """Where (axes fraction, vertical alignment) a label over [a, b] covers the fewest plotted points."""
    to_axes = ax.transData + ax.transAxes.inverted()
    ys = []
    for line in ax.get_lines():
        x, y = (np.asarray(v, dtype=float) for v in line.get_data())
        if x.size < 3:
            continue
        sel = (x >= a) & (x <= b) & np.isfinite(y)
        if np.any(sel):
            ys.append(to_axes.transform(np.column_stack([x[sel], y[sel]]))[:, 1])
    ys = np.concatenate(ys) if ys else np.zeros(0)
    options = [(0.97, "top", (0.75, 1.0)), (0.03, "bottom", (0.0, 0.25)), (0.5, "center", (0.38, 0.62))]
    best = min(options, key=lambda o: int(np.count_nonzero((ys >= o[2][0]) & (ys <= o[2][1]))))
    return best[0], best[1]


def _annotate_contact_loss(ax, runs, names, settle: float, scenario: Scenario) -> None:
    """'off the wall' written over the wider contact-loss spans, where it covers the fewest points."""
    x0, x1 = ax.get_xlim()
    ax.get_ylim()  # the limits are final before the free space is looked for
    for name in names:
        run = runs[name]
        if "P" not in run.signals or not run.signals["P"].size:
            continue
        for a, b in contact_loss_intervals(run.t, run.signals["P"], after=settle):
            if a >= x0 and b <= x1 and (b - a) > 0.04 * (x1 - x0):
                y, va = _free_height(ax, a, b)
                ax.text(
                    0.5 * (a + b),
                    y,
                    f"{LABEL.get(name, name)} off\nthe {surface_word(scenario)}",
                    transform=ax.get_xaxis_transform(),
                    ha="center",
                    va=va,
                    fontsize=7,
                    color=_style(name)["color"],
                    style="italic",
                    bbox=dict(fc="white", ec="none", alpha=0.7, pad=0.6),
                )


def time_figure(
    scenario: Scenario,
    runs: dict[str, RunResult],
    values: dict[str, np.ndarray],
    *,
    ylabel: str,
    title: str,
    path: Path,
    log: bool | None = False,
    reference: Callable | None = None,
) -> None:
    """One quantity of every run against time, by the module's rules.

    Args:
        values: controller name → the quantity at each sample of its run.
        log: True: one log-scale panel; None: a log panel if the peaks differ by :data:`RANGE_FACTOR` (for
            positive quantities), else linear panels; False: linear panels (a panel per range group after
            the settle time).
        reference: ``reference(ax)`` draws reference lines (P_d, limits) on every panel.
    """
    settle = float(scenario.settle_time)
    names = list(runs)
    peaks = {n: _peak(runs[n].t, np.asarray(values[n]), settle) for n in names}
    nonzero = [p for p in peaks.values() if p > 0]
    spread = max(nonzero) / min(nonzero) if nonzero else 1.0
    if log is None:
        log = spread >= RANGE_FACTOR
    groups = [] if log else range_groups(peaks)
    if not log and len(groups) == 1 and settle > 0:  # a zoom panel only if the start-up sets the scale
        full = max(_finite(np.abs(np.asarray(values[n]))).max(initial=0.0) for n in names)
        if full <= 1.5 * max(peaks.values()):
            groups = []
    rows = 1 + len(groups)
    fig, axes = plt.subplots(
        rows,
        1,
        figsize=(7.6, 3.3 + 2.3 * len(groups)),
        constrained_layout=True,
        squeeze=False,
        height_ratios=[1.25] + [1.0] * len(groups),
    )
    axes = axes[:, 0]
    floor = None
    if log:
        top = max([_finite(np.abs(np.asarray(v))).max(initial=0.0) for v in values.values()] + [1e-300])
        floor = 1e-7 * top
    ax = axes[0]
    _plot_runs(ax, runs, values, scenario, names, floor)
    _mark_events(ax, runs, names, scenario, settle, label=True)
    if reference is not None:
        reference(ax)
    if log:
        ax.set_yscale("log")
    t_end = max(float(r.t[-1]) for r in runs.values() if len(r.t))
    ax.set_xlim(0.0, t_end)
    ax.set_ylabel(ylabel + (" (log)" if log else ""))
    ax.set_title(f"{title}\nwhole run{', log axis' if log else ''}", fontsize=9.5)
    _annotate_contact_loss(ax, runs, names, settle, scenario)
    for ax, group in zip(axes[1:], groups, strict=True):
        sub = {n: runs[n] for n in group}
        _plot_runs(ax, sub, values, scenario, group)
        _mark_events(ax, sub, group, scenario, settle, label=False)
        if reference is not None:
            reference(ax)
        window = [np.asarray(values[n])[runs[n].t >= settle] for n in group]
        data = np.concatenate([_finite(w) for w in window]) if window else np.zeros(1)
        if data.size:
            lo, hi = float(data.min()), float(data.max())
            pad = 0.08 * (hi - lo) if hi > lo else max(abs(hi), 1e-9) * 0.1 + 1e-12
            ax.set_ylim(lo - pad, hi + pad)
        end = max(float(runs[n].t[-1]) for n in group)
        stopped = any(runs[n].terminated_early for n in group)
        ax.set_xlim(settle, max(settle + 1e-3, end + (0.02 * (end - settle) if stopped else 0.0)))
        who = ", ".join(LABEL.get(n, n) for n in group)
        scale = " (own y-scale: ranges differ by ≥ 10×)" if len(groups) > 1 else ""
        ax.set_title(f"after the start-up window, t ≥ {settle:g} s: {who}{scale}", fontsize=8.5)
        ax.set_ylabel(ylabel, fontsize=8.5)
        _annotate_contact_loss(ax, sub, group, settle, scenario)
    for ax in axes:
        ax.grid(alpha=0.3, which="both")
    axes[-1].set_xlabel("time t [s]")
    handles, texts = axes[0].get_legend_handles_labels()
    fig.legend(handles, texts, loc="outside lower center", ncol=2, fontsize=7.5, frameon=False)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


# --------------------------------------------------------------------------------------------------------
# Configurations (Figures 2a, 3a).


def _wall_polygon(point: np.ndarray, normal: np.ndarray, xlim, zlim) -> np.ndarray:
    """The part of the plot rectangle behind the wall line (inside the wall), as a polygon (x–z)."""
    rect = [(xlim[0], zlim[0]), (xlim[1], zlim[0]), (xlim[1], zlim[1]), (xlim[0], zlim[1])]
    d = [float(np.dot(np.subtract(p, point), normal)) for p in rect]
    out = []
    for i in range(4):
        p, q, dp, dq = np.array(rect[i]), np.array(rect[(i + 1) % 4]), d[i], d[(i + 1) % 4]
        if dp <= 0:
            out.append(p)
        if dp * dq < 0:
            out.append(p + (q - p) * dp / (dp - dq))
    return np.array(out).reshape(-1, 2)


def _configurations(
    scenario: Scenario, runs: dict[str, RunResult], title: str, path: Path, count: int = 8
) -> None:
    arm = ArmPoints(scenario)
    first = next(iter(runs.values()))
    reach = arm.reach(first.theta0)
    duration = max(float(scenario.duration), max(float(r.t[-1]) for r in runs.values()))
    times = np.linspace(0.0, duration, count)
    norm = Normalize(0.0, duration)
    poses, paths = {}, {}
    for name, run in runs.items():
        idx = np.unique([min(np.searchsorted(run.t, tk - 1e-9), len(run.t) - 1) for tk in times])
        poses[name] = (idx, arm(run.signals["theta"][idx])[..., [0, 2]])
        paths[name] = arm(run.signals["theta"][_stride(len(run.t), 600)])[..., [0, 2]]
    base = poses[next(iter(runs))][1][0, 0]
    wall = scenario.plant.wall
    w_point = np.asarray(wall.point, dtype=float)[[0, 2]]
    w_normal = np.asarray(wall.normal, dtype=float)[[0, 2]]
    w_normal = w_normal / max(np.linalg.norm(w_normal), 1e-12)
    every = np.concatenate(
        [p.reshape(-1, 2) for p in paths.values()] + [p.reshape(-1, 2) for _, p in poses.values()]
    )
    # The desired tip path on the wall, so the task is visible too.
    frame = scenario.task_frame
    desired = None
    if frame.l_p and "x_d" in first.signals:
        y = np.hstack([first.signals["x_d"], np.tile(wall_surface_coordinates(scenario), (len(first.t), 1))])
        axes_C = np.vstack([frame.R_CW[: frame.l_p], frame.R_force])
        desired = (frame.p_WCo + y @ axes_C)[:, [0, 2]]
        every = np.vstack([every, desired])
    xlim, zlim = reach_limits(np.vstack([every, [w_point]]), base, reach)
    # Equal axes: the panels' height follows the limits' aspect (plus titles and the note).
    height = float(np.clip(4.6 * (zlim[1] - zlim[0]) / (xlim[1] - xlim[0]) + 2.0, 3.8, 8.0))
    fig, axes = plt.subplots(
        1, len(runs), figsize=(5.0 * len(runs) + 1.2, height), constrained_layout=True, squeeze=False
    )
    for ax, (name, run) in zip(axes[0], runs.items(), strict=True):
        poly = _wall_polygon(w_point, w_normal, xlim, zlim)
        if len(poly):
            ax.fill(poly[:, 0], poly[:, 1], facecolor="0.93", edgecolor="0.75", hatch="//", lw=0, zorder=0)
        tangent = np.array([-w_normal[1], w_normal[0]])
        line = np.array([w_point - 10 * reach * tangent, w_point + 10 * reach * tangent])
        ax.plot(line[:, 0], line[:, 1], color="k", lw=1.6, zorder=1)
        if desired is not None:
            ax.plot(
                desired[:, 0],
                desired[:, 1],
                color="k",
                lw=4.0,
                alpha=0.35,
                solid_capstyle="butt",
                zorder=1,
                label="desired tip path x_d(t)",
            )
        ax.plot(
            paths[name][:, -1, 0],
            paths[name][:, -1, 1],
            color="0.35",
            lw=0.8,
            ls=":",
            zorder=2,
            label="tip path",
        )
        idx, pts = poses[name]
        for c, (i, p) in enumerate(zip(idx, pts, strict=True)):
            end = c in (0, len(idx) - 1)
            ax.plot(
                p[:, 0],
                p[:, 1],
                "-o",
                ms=3.5 if end else 2.8,
                lw=2.2 if end else 1.3,
                color=POSE_CMAP(norm(run.t[i])),
                mec="k" if end else None,
                mew=0.4,
                zorder=3 + c,
            )
        ax.plot(*base, "ks", ms=6, zorder=20)
        ax.set_aspect("equal")
        ax.set_xlim(*xlim)
        ax.set_ylim(*zlim)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("z [m]")
        head = controller_label(scenario, name)
        if run.terminated_early and run.stopped_at_s is not None:
            head += f"\nstopped at t = {run.stopped_at_s:.2f} s (diverged)"
        ax.set_title(head, fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
    bar = fig.colorbar(ScalarMappable(norm=norm, cmap=POSE_CMAP), ax=axes[0].tolist(), shrink=0.85, pad=0.02)
    bar.set_ticks(times)
    bar.set_ticklabels([f"{tk:.2f}" for tk in times])
    bar.set_label("time t [s] of each pose (both panels)")
    touch = (
        "the links touch it too (plant.link_collisions)"
        if getattr(scenario.plant, "link_collisions", False)
        else "only the tip touches it, as in the paper (a point contact): links drawn inside it pass through"
    )
    fig.suptitle(title, fontsize=10)
    fig.text(
        0.01,
        0.005,
        f"Hatched: the wall; {touch}.\nAxis limits: the poses the arm reached, within its reach of "
        f"{reach:.2f} m around the base (■). Thick outlined poses: the first and the last.",
        fontsize=8,
        ha="left",
        va="bottom",
    )
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


# --------------------------------------------------------------------------------------------------------
# Manipulability (Figure 3d).


def manipulability_events(
    t_max: np.ndarray, w_max: np.ndarray, w: dict[str, np.ndarray], tol: float = 1e-3
) -> list[tuple[str, float]]:
    """[(who, t)]: when w_max first falls below (1 − tol)·w_max(0) (who = "w_max"), and when each run's w
    first falls below (1 − tol)·w_max (its name); ``w`` holds each run's w at the samples ``t_max``."""
    events = []
    falls = np.flatnonzero(w_max < (1 - tol) * w_max[0])
    if falls.size:
        events.append(("w_max", float(t_max[falls[0]])))
    for name, values in w.items():
        below = np.flatnonzero(values < (1 - tol) * w_max)
        if below.size:
            events.append((name, float(t_max[below[0]])))
    return events


def _manipulability_figure(scenario: Scenario, runs: dict[str, RunResult], title: str, path: Path) -> None:
    """w(t) of every run and w_max(x_d(t)) on an axis from 0, their ratio on its own axis; the measure
    named, with eq. (28)'s joint-angle value at the same θ(0)."""
    first = next(iter(runs.values()))
    objective = next(
        (c.objective for c in scenario.controllers.values() if c.map == "constrained"),
        "manipulability_absolute",
    )
    state0 = SerialChainKinematics(scenario_kinematics(scenario)).evaluate(first.theta0)
    w_abs0 = Manipulability("absolute").evaluate(state0, order=0).G
    w_joint0 = Manipulability("joint").evaluate(state0, order=0).G
    if objective == "manipulability_joint":
        measure = "w = √det(J Jᵀ): eq. (28) with the joint-angle Jacobian J"
        note = (
            f"w = {w_joint0:.2f} at θ(0). With J_φ = J S⁻¹ (the Jacobian w.r.t. the absolute link angles "
            f"φ = Sθ) it would be {w_abs0:.2f}."
        )
    else:
        measure = "w = √det(J_φ J_φᵀ), J_φ = J S⁻¹: the Jacobian w.r.t. the absolute link angles φ = Sθ"
        note = (
            f"The measure that the paper's θ*(0) maximizes: w = {w_abs0:.2f} at θ*(0). Eq. (28) with the "
            f"joint-angle Jacobian J, √det(J Jᵀ), is {w_joint0:.2f} at the same pose."
        )
    t_max, w_max = first.signals["w_max_t"], first.signals["w_max"]
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(7.6, 7.0), constrained_layout=True, sharex=True)
    names = list(runs)
    at_samples = {}
    for k, name in enumerate(names):
        run = runs[name]
        style = _style(name)
        z = 3 + len(names) - k
        ax.plot(run.t, run.signals["w"], label=f"w, {controller_label(scenario, name)}", zorder=z, **style)
        idx = np.clip(np.searchsorted(run.t, t_max - 1e-9), 0, len(run.t) - 1)
        at_samples[name] = run.signals["w"][idx]
        ratio = 100.0 * at_samples[name] / w_max
        ax2.plot(
            t_max,
            ratio,
            marker=".",
            ms=3,
            zorder=z,
            label=f"{LABEL.get(name, name)}: min {ratio.min():.1f} % at t = {t_max[ratio.argmin()]:.2f} s",
            **style,
        )
    ax.plot(
        t_max, w_max, color="k", ls=":", lw=1.6, label="w_max(x_d(t)): the largest w with the tip at x_d(t)"
    )
    top = max(float(np.nanmax(w_max)), max(float(np.nanmax(r.signals["w"])) for r in runs.values()))
    ax.set_ylim(0.0, 1.12 * top)
    ax.set_ylabel("manipulability w (axis from 0)")
    ax.set_title(title, fontsize=9.5)
    ax.legend(fontsize=7.5, loc="lower right")
    ax.text(
        0.015,
        0.06,
        textwrap.fill(measure, 60) + "\n\n" + textwrap.fill(note, 60),
        transform=ax.transAxes,
        fontsize=7.5,
        va="bottom",
        ha="left",
        bbox=dict(fc="white", ec="0.7", pad=4),
        zorder=20,
    )
    text = {"w_max": "w_max starts to fall: w_max < 99.9 % of w_max(0)"}
    events = sorted(manipulability_events(t_max, w_max, at_samples), key=lambda e: -e[1])
    for k, (who, te) in enumerate(events):
        color = "k" if who == "w_max" else _style(who)["color"]
        label = text.get(who, f"{LABEL.get(who, who)} leaves w_max: w < 99.9 % of w_max")
        for a in (ax, ax2):
            a.axvline(te, color=color, lw=0.9, ls="-.", alpha=0.8, zorder=1)
        ax.text(
            0.985,
            0.36 + 0.08 * k,
            f"{label} from t = {te:.2f} s (dash-dotted)",
            transform=ax.transAxes,
            fontsize=7.5,
            color=color,
            ha="right",
            va="bottom",
            bbox=dict(fc="white", ec="none", alpha=0.8, pad=0.5),
            zorder=20,
        )
    ax2.axhline(100.0, color="k", lw=0.8)
    ax2.set_ylabel("w / w_max [%] (own axis, not from 0)")
    ax2.set_xlabel("time t [s]")
    ax2.set_title(f"w / w_max at the {len(t_max)} samples of x_d(t) where w_max is computed", fontsize=8.5)
    ax2.legend(fontsize=7.5, loc="lower left")
    for a in (ax, ax2):
        a.grid(alpha=0.3)
    ax.set_xlim(0.0, float(first.t[-1]))
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


# --------------------------------------------------------------------------------------------------------


def _torque_norm(s: dict) -> np.ndarray:
    return np.linalg.norm(s["T"], axis=1)


def _position_error_mm(s: dict) -> np.ndarray:
    return 1e3 * s["E_p"][:, 0]


def _zero_line(ax) -> None:
    ax.axhline(0.0, color="k", lw=0.6, zorder=1)


__all__: Sequence[str] = [
    "ArmPoints",
    "contact_loss_intervals",
    "controller_label",
    "is_planar_xz",
    "range_groups",
    "reach_limits",
    "scenario_caption",
    "time_figure",
]
