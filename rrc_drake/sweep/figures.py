"""One figure per sweep variable: each main metric against the variable's values, one marker set and median
line per series; diverged runs drawn as crosses. Axes are logarithmic where the values span 10× or more
(symmetric-log where they include 0)."""

from __future__ import annotations

from pathlib import Path
from statistics import median

import matplotlib
import numpy as np

matplotlib.use("Agg")
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from rrc_drake.sweep.columns import MAIN_METRICS, metric, scalar

__all__ = ["variable_figure"]


def _numeric(values: list) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


def _scale(values: list[float]) -> tuple[str, dict]:
    """("log" | "symlog" | "linear", options) for values that span 10× or more."""
    positive = [v for v in values if v > 0]
    if not positive or any(v < 0 for v in values) or max(positive) < 10 * min(positive):
        return "linear", {}
    if len(positive) < len(values):  # zeros among them
        return "symlog", {"linthresh": min(positive)}
    return "log", {}


def _set_x(ax: Axes, key: str, values: list) -> list[float]:
    """The x axis of ``values`` (numbers at their values, else categories at 0, 1, ...); their positions."""
    if not _numeric(values):
        ax.set_xticks(range(len(values)), [str(v) for v in values], rotation=30, ha="right", fontsize=8)
        ax.set_xlabel(key)
        return [float(i) for i in range(len(values))]
    x = [float(v) for v in values]
    scale, options = _scale(x)
    ax.set_xscale(scale, **options)
    if scale != "linear" and len(values) <= 8:  # the values themselves as ticks
        ax.set_xticks(x, [f"{v:g}" for v in values], fontsize=8)
        ax.minorticks_off()
    ax.set_xlabel(key)
    return x


def _dodged(ax: Axes, x: list[float], i: int, k: int) -> list[float]:
    """``x`` shifted for series ``i`` of ``k``, by a fraction of the closest spacing on the axis' scale, so
    the series' markers at one value sit side by side."""
    transform = ax.xaxis.get_transform()
    tx = np.asarray(transform.transform(np.asarray(x, dtype=float)), dtype=float)
    steps = np.diff(np.unique(tx))
    step = float(steps.min()) if len(steps) else 1.0
    shifted = tx + (i - (k - 1) / 2) * 0.5 * step / max(k, 2)
    return [float(v) for v in transform.inverted().transform(shifted)]


def _panel(ax: Axes, key: str, values: list, series: dict[str, list[dict]], m: tuple[str, bool, str]) -> None:
    name, after, label = m
    positions = _set_x(ax, key, values)
    drawn: list[float] = []
    for i, (label_s, rows) in enumerate(series.items()):
        color, x = f"C{i % 10}", _dodged(ax, positions, i, len(series))
        points: dict[str, tuple[list[float], list[float]]] = {"complete": ([], []), "diverged": ([], [])}
        medians = []
        for xi, v in zip(x, values, strict=True):
            at = [r for r in rows if key in r["overrides"] and scalar(r["overrides"][key]) == v]
            ys = [(metric(r, name, after), r["status"]) for r in at]
            ys = [(y, status) for y, status in ys if y is not None]
            for y, status in ys:
                points["diverged" if status == "diverged" else "complete"][0].append(xi)
                points["diverged" if status == "diverged" else "complete"][1].append(y)
            if ys:
                medians.append((xi, median(y for y, _ in ys)))
            drawn += [y for y, _ in ys]
        for status, (px, py) in points.items():
            ax.scatter(
                px, py, s=14, marker="x" if status == "diverged" else "o", color=color, alpha=0.45, lw=1
            )
        if medians:
            ax.plot(*zip(*medians, strict=True), "-", color=color, lw=1.5, label=label_s)
    if drawn:
        scale, options = _scale(drawn)
        ax.set_yscale(scale, **options)
    times = {(r.get("metrics") or {}).get("settle_time_s") for g in series.values() for r in g} - {None}
    ax.set_ylabel(label.replace("after T", f"after {times.pop():g} s") if len(times) == 1 else label)
    ax.grid(alpha=0.3, which="both")


def variable_figure(name: str, key: str, values: list, series: dict[str, list[dict]], path: Path) -> None:
    """The main metrics against ``key``'s ``values``, one panel per metric, written to ``path``."""
    rows = [r for group in series.values() for r in group]
    metrics = [m for m in MAIN_METRICS if any(metric(r, m[0], m[1]) is not None for r in rows)]
    if not metrics:
        return
    values = [scalar(v) for v in values]
    fig = Figure(figsize=(4.0 * len(metrics), 3.6), layout="constrained")
    axes = fig.subplots(1, len(metrics), squeeze=False)[0]
    for ax, m in zip(axes, metrics, strict=True):
        _panel(ax, key, values, series, m)
    axes[0].legend(fontsize=8)
    title = f"sweep {name}: main metrics against {key} (o complete, x diverged; line: median)"
    fig.suptitle(title, fontsize=10)
    fig.savefig(path, dpi=110)
