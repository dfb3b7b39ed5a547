"""The baselines study's table and figures (examples/sweeps/baselines.yaml).

    python -m rrc_drake.baseline_study OUT_DIR    # the sweep's --out directory (its results.jsonl)

Writes ``OUT_DIR/baselines.md`` (per controller: the fraction of runs within all of the Panda's bounds, the
median and worst of each bounded metric, the worst torque; then every case) and
``OUT_DIR/figures/baselines_<axis>.png``, one per variation axis, the four controllers as lines. The sweep's
own figures group by override key; here the nominal case belongs to every axis (payload 0 kg, mass ×1,
1e4 N/m, σ = 0, tilt 0°).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np


def _task_bounds() -> tuple[dict[str, float], dict[str, float]]:
    """The Panda task's (upper, lower) bounds, read from panda_table.yaml's acceptance (its ``proposed``
    controller's): metric key → bound."""
    from rrc_drake import EXAMPLES_DIR
    from rrc_drake.scenario.loading import LoadScenario
    from rrc_drake.scenario.schema import controller_acceptance

    upper, lower, _ = controller_acceptance(
        LoadScenario(filename=EXAMPLES_DIR / "panda_table.yaml"), "proposed"
    )
    return upper, lower


BOUNDS, LOWER_BOUNDS = _task_bounds()
#: (metric key, label, scale to the table's unit).
COLUMNS = [
    ("max_abs_Ep_after_0.5s", "max|E_p| after 0.5 s [mm]", 1e3),
    ("max_abs_Eo_after_0.5s", "max|E_o| after 0.5 s [mrad]", 1e3),
    ("max_abs_Ef_after_0.5s", "max|E_f| after 0.5 s [N]", 1.0),
    ("max_joint_excursion_rad", "excursion [rad]", 1.0),
    ("saturated_fraction", "saturated samples [%]", 100.0),
    ("contact_lost_s_after_0.5s", "off the table after 0.5 s [s]", 1.0),
    ("max_torque_norm_after_0.5s", "max ‖T‖ after 0.5 s [N·m]", 1.0),
]
#: Variation axes: name → (label, function of the overrides giving the axis value, or None off the axis).
NOMINAL = {"payload": 0.0, "mass": 1.0, "stiffness": 1.0e4, "noise": 0.0, "tilt": 0.0}


def axis_value(overrides: dict) -> tuple[str | None, float | None]:
    """(axis, value) of a case's overrides; ("nominal", None) for the nominal case."""
    if "plant.payload.mass" in overrides:
        return "payload", float(overrides["plant.payload.mass"])
    if "plant.mass_scale" in overrides:
        return "mass", float(overrides["plant.mass_scale"][0])
    if "plant.wall.stiffness" in overrides:
        return "stiffness", float(overrides["plant.wall.stiffness"])
    if "sensors.force_noise_std" in overrides:
        return "noise", float(overrides["sensors.force_noise_std"])
    if "plant.wall.normal" in overrides:
        n = overrides["plant.wall.normal"]
        return "tilt", round(math.degrees(math.acos(max(-1.0, min(1.0, n[2])))), 6)
    return "nominal", None


LABELS = {
    "payload": "payload at the hand [kg]",
    "mass": "link masses [×]",
    "stiffness": "table stiffness [N/m]",
    "noise": "force noise σ [N]",
    "tilt": "table tilt about x [deg] (unknown)",
}


def within(row: dict) -> bool:
    m = row.get("metrics") or {}
    if row.get("status") != "complete":
        return False
    return all(m.get(k) is not None and m[k] <= b + 1e-15 for k, b in BOUNDS.items()) and all(
        m.get(k) is not None and m[k] >= b for k, b in LOWER_BOUNDS.items()
    )


def load(out: Path) -> list[dict]:
    rows = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines() if line.strip()]
    return [r for r in rows if r.get("metrics")] + [r for r in rows if not r.get("metrics")]


def _value(x: float | None) -> float:
    return math.nan if x is None else float(x)


def _fmt(x: float | None, scale: float = 1.0) -> str:
    """``x × scale`` to 3 digits; "—" for a metric a run did not reach (None) or not finite."""
    if x is None or not math.isfinite(x):
        return "—"
    return f"{x * scale:.3g}"


def summary(rows: list[dict]) -> str:
    controllers = list(dict.fromkeys(r["controller"] for r in rows))
    lines = ["# Baselines study", "", "| controller | runs within all bounds |" + "".join(
        f" {label} median / worst |" for _, label, _ in COLUMNS
    ), "|---|---:|" + "---:|" * len(COLUMNS)]  # fmt: skip
    for c in controllers:
        mine = [r for r in rows if r["controller"] == c]
        ok = sum(within(r) for r in mine)
        cells = []
        for key, _, scale in COLUMNS:
            values = [
                r["metrics"][key] for r in mine if r.get("metrics") and r["metrics"].get(key) is not None
            ]
            median = np.median(values) * scale if values else None
            cells.append(f" {_fmt(median)} / {_fmt(max(values) * scale if values else None)} |")
        lines.append(f"| {c} | {ok} of {len(mine)} |" + "".join(cells))
    lines += [
        "",
        "Per case (max|E_p| [mm] / max|E_o| [mrad] / max|E_f| [N] after 0.5 s, max ‖T‖ [N·m]; *: all held):",
        "",
    ]
    lines += ["| case | " + " | ".join(controllers) + " |", "|---|" + "---|" * len(controllers)]
    cases = list(dict.fromkeys(json.dumps(r["overrides"], sort_keys=True) for r in rows))
    for case in cases:
        ov = json.loads(case)
        axis, value = axis_value(ov)
        name = "nominal" if axis == "nominal" else f"{axis} {value:g}"
        cells = []
        for c in controllers:
            r = next(
                (
                    r
                    for r in rows
                    if r["controller"] == c and json.dumps(r["overrides"], sort_keys=True) == case
                ),
                None,
            )
            if r is None or not r.get("metrics"):
                cells.append(r["status"] if r else "—")
                continue
            m = r["metrics"]
            cell = (
                f"{_fmt(m['max_abs_Ep_after_0.5s'], 1e3)} / {_fmt(m['max_abs_Eo_after_0.5s'], 1e3)} / "
                f"{_fmt(m['max_abs_Ef_after_0.5s'])}, {_fmt(m['max_torque_norm_after_0.5s'])}"
            )
            cells.append(
                cell
                + (" *" if within(r) else "")
                + ("" if r["status"] == "complete" else f" ({r['status']})")
            )
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def figures(rows: list[dict], folder: Path) -> list[Path]:
    """One figure per variation axis: four panels (E_p, E_o, E_f after 0.5 s, ‖T‖), a line per controller."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    controllers = list(dict.fromkeys(r["controller"] for r in rows))
    panels = [COLUMNS[0], COLUMNS[1], COLUMNS[2], COLUMNS[6]]
    paths = []
    for axis, label in LABELS.items():
        fig, axes = plt.subplots(1, 4, figsize=(16, 3.8))
        for c in controllers:
            points = []
            for r in rows:
                if r["controller"] != c or not r.get("metrics"):
                    continue
                a, v = axis_value(r["overrides"])
                if a == "nominal":
                    points.append((NOMINAL[axis], r))
                elif a == axis:
                    points.append((v, r))
            points.sort(key=lambda p: p[0])
            for ax, (key, _, scale) in zip(axes, panels, strict=True):
                xs = [p[0] for p in points]
                ys = [_value(p[1]["metrics"].get(key)) * scale for p in points]  # NaN: not reached
                ax.plot(xs, ys, marker="o", label=c)
                bad = [(x, y) for (x, r), y in zip(points, ys, strict=True) if r["status"] != "complete"]
                if bad:
                    ax.plot(*zip(*bad, strict=True), "kx", ms=9)
        for ax, (key, name, _) in zip(axes, panels, strict=True):
            ax.set_xlabel(label)
            ax.set_title(name, fontsize=10)
            ax.set_yscale("log")
            if key in BOUNDS:
                ax.axhline(BOUNDS[key] * dict((k, s) for k, _, s in COLUMNS)[key], color="r", ls="--", lw=1)
            if axis == "stiffness":
                ax.set_xscale("log")
            ax.grid(True, which="both", alpha=0.3)
        axes[0].legend(fontsize=8)
        fig.suptitle(f"Panda circle task: {label}; red dashed: the task's bound; x: run stopped (diverged)")
        fig.tight_layout()
        path = folder / f"baselines_{axis}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path, help="the sweep's --out directory")
    args = parser.parse_args(argv)
    rows = load(args.out)
    text = summary(rows)
    (args.out / "baselines.md").write_text(text)
    figures(rows, args.out / "figures")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
