"""The main job: run scenarios, write metrics (JSON + Markdown), figures, diagram graphs and logs.

``rrc-drake reproduce --out DIR`` runs the paper's three scenarios (examples/sim1a.yaml, sim1b.yaml,
sim2.yaml), each with the proposed and the WP controller; ``rrc-drake simulate FILE --out DIR`` one file.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from rrc_drake import EXAMPLES_DIR
from rrc_drake.diagrams.closed_loop import (
    CheckScenario,
    InitialConfiguration,
    MakeClosedLoop,
    RunResult,
    ScenarioKinematics,
    SimulateClosedLoop,
)
from rrc_drake.diagrams.scenario import FAST_SIMULATOR, LoadScenario, Scenario, WallSurfaceCoordinates
from rrc_drake.kinematics import TaskKinematics
from rrc_drake.objectives import (
    KinematicObjective,
    SerialChainKinematics,
    make_objective,
    max_manipulability_along,
)

EXAMPLES = EXAMPLES_DIR
PAPER_SCENARIOS = ("sim1a", "sim1b", "sim2")

#: Metrics after the first 0.1 s exclude the transient of the initial 10 N force error (SPEC §8).
SETTLE_S = 0.1


def _objective(scenario: Scenario) -> tuple[TaskKinematics, KinematicObjective] | None:
    """(kinematics, objective) of the scenario's constrained controller, or None if it has none."""
    configs = [
        c
        for c in scenario.controllers.values()
        if c.map == "constrained" and c.objective.startswith("manipulability")
    ]
    if not configs:
        return None
    kin = ScenarioKinematics(scenario)
    return kin, make_objective(configs[0].objective, kin)


def manipulability_series(
    kin: TaskKinematics, objective: KinematicObjective, theta: np.ndarray
) -> np.ndarray:
    """w(θ(t)): the objective along a logged joint trajectory."""
    chain = SerialChainKinematics(kin)
    return np.array([objective.evaluate(chain.evaluate(q), order=0).G for q in theta])


#: w_max is computed at this many samples of x_d(t) (continuation + multi-start), not at every log row.
WMAX_SAMPLES = 101


def wmax_series(
    scenario: Scenario, kin: TaskKinematics, objective: KinematicObjective, run: RunResult, theta0: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(sample indices, w_max) along x_d(t) with the tip on the wall (SPEC §6, Figure 3d).

    w_max(x) is the largest w over all θ with the tip at (x, wall): continuation of the optimum from θ(0)
    along x, checked by multi-start at every tenth point (:func:`max_manipulability_along`).
    """
    idx = np.unique(np.linspace(0, len(run.t) - 1, WMAX_SAMPLES).astype(int))
    z_surface = WallSurfaceCoordinates(scenario)
    targets = np.hstack([run.signals["x_d"][idx], np.tile(z_surface, (len(idx), 1))])
    profile = max_manipulability_along(kin, objective, targets, theta0, check_every=10)
    return idx, profile.best_values


def compute_metrics(run: RunResult, w: np.ndarray | None = None, wmax: np.ndarray | None = None) -> dict:
    """The metrics of SPEC §8 / issue 5 for one run (units: m, N, N·m, rad/s, s)."""
    s = run.signals
    t = s["t"]
    late = t >= SETTLE_S - 1e-12
    Ep = np.abs(s["E_p"]).max(axis=1) if s["E_p"].ndim == 2 else np.abs(s["E_p"])
    Ef = np.abs(s["E_f"]).max(axis=1)
    Tn = np.linalg.norm(s["T"], axis=1)

    log_dt = float(t[1] - t[0]) if len(t) > 1 else 0.0

    def after(fn, x):  # a metric after the first 0.1 s; None (JSON null) for a run that ends sooner
        return float(fn(x[late])) if late.any() else None

    out = {
        "max_abs_Ep": float(Ep.max()),
        "rms_Ep": float(np.sqrt(np.mean(s["E_p"] ** 2))),
        "max_abs_Ef_after_0.1s": after(np.max, Ef),
        "rms_Ef_after_0.1s": after(lambda e: np.sqrt(np.mean(e**2)), s["E_f"]),
        "max_torque_norm": float(Tn.max()),
        "max_torque_norm_after_0.1s": after(np.max, Tn),
        "min_P_after_0.1s": after(np.min, s["P"]),
        # Time the tip spent off the wall after 0.1 s: logged samples with no contact force × log period.
        "contact_lost_s_after_0.1s": after(lambda P: np.sum(P.max(axis=1) <= 0.0) * log_dt, s["P"]),
        "max_abs_thetadot": float(np.abs(s["thetadot"]).max()),
        "theta0": [float(v) for v in run.theta0],
        "sim_time_s": float(run.sim_time_s),
        "wall_time_s": float(run.wall_time_s),
    }
    if w is not None and wmax is not None:
        out["min_w_over_wmax"] = float(np.min(w / wmax))
    if run.terminated_early:
        out["terminated_early"] = run.terminated_early
    return out


_MESHCAT = None


def _meshcat():
    """One Meshcat server (on localhost) for all animations of this process."""
    global _MESHCAT
    if _MESHCAT is None:
        from pydrake.geometry import StartMeshcat

        _MESHCAT = StartMeshcat()
    return _MESHCAT


def write_diagram(loop, folder: Path) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    name = loop.diagram.get_name()
    dot = loop.diagram.GetGraphvizString(max_depth=1)
    (folder / f"{name}.dot").write_text(dot)
    if shutil.which("dot"):
        subprocess.run(
            ["dot", "-Tsvg", str(folder / f"{name}.dot"), "-o", str(folder / f"{name}.svg")],
            check=False,
            capture_output=True,
        )


#: What each configuration runs (README, "Fast and reference configurations").
CONFIGURATIONS = {
    "fast": "fused control system (one update per sample), runge_kutta3, accuracy 1e-4, max_step 1e-2",
    "reference": "one Drake system per signal, the scenario's simulator settings (default runge_kutta3, "
    "accuracy 1e-6, max_step 1e-3)",
}


def run_scenario(
    scenario: Scenario,
    out: Path,
    results: dict,
    animate: bool = False,
    reference: bool = False,
    theta0: np.ndarray | None = None,
) -> dict[str, RunResult]:
    """Runs every controller of ``scenario``; writes logs and diagrams; fills ``results`` with metrics.

    Args:
        reference: the reference-accuracy configuration (modular diagram, the scenario's own simulator
            settings) instead of the fast one (fused control system, :data:`FAST_SIMULATOR`).
    """
    configuration = "reference" if reference else "fast"
    if not reference:  # the fast integration; the logs keep the scenario's period
        fast = dataclasses.replace(FAST_SIMULATOR, log_period=scenario.simulator.log_period)
        scenario = dataclasses.replace(scenario, simulator=fast)
    if theta0 is None:
        theta0 = InitialConfiguration(scenario)  # shared by all controllers of the scenario
    runs: dict[str, RunResult] = {}
    meshcat = _meshcat() if animate else None
    for name in scenario.controllers:
        # The modular diagram's graph is written in both configurations: it shows the data flow.
        modular = MakeClosedLoop(scenario, name, theta0, meshcat=meshcat if reference else None)
        write_diagram(modular, out / "diagrams")
        loop = modular if reference else MakeClosedLoop(scenario, name, theta0, meshcat=meshcat, fused=True)
        if not reference:
            write_diagram(loop, out / "diagrams")
        run = SimulateClosedLoop(loop, scenario)
        runs[name] = run
        if meshcat is not None:
            (out / "animations").mkdir(parents=True, exist_ok=True)
            (out / "animations" / f"{scenario.name}_{name}.html").write_text(meshcat.StaticHtml())
            meshcat.Delete()
            loop.visualizer.DeleteRecording()
        print(
            f"{scenario.name:>8s} {name:>9s}: simulated {run.sim_time_s:6.3f} s in {run.wall_time_s:6.2f} s "
            f"wall ({run.sim_time_s / max(run.wall_time_s, 1e-9):5.2f}x real time)"
            + (f"  TERMINATED: {run.terminated_early}" if run.terminated_early else ""),
            flush=True,
        )
    w_runs: dict[str, np.ndarray] = {}
    wmax = None
    first = next(iter(runs.values()))
    found = _objective(scenario)
    if found is not None:
        kin, objective = found
        idx, wmax = wmax_series(scenario, kin, objective, first, theta0)
        for name, run in runs.items():
            w = manipulability_series(kin, objective, run.signals["theta"])
            run.signals["w"] = w
            run.signals["w_max_t"] = run.t[idx]
            run.signals["w_max"] = wmax
            w_runs[name] = w[idx]
    (out / "logs").mkdir(parents=True, exist_ok=True)
    for name, run in runs.items():
        np.savez_compressed(out / "logs" / f"{scenario.name}_{name}.npz", **run.signals)
    results[scenario.name] = {
        name: {**compute_metrics(run, w_runs.get(name), wmax), "configuration": configuration}
        for name, run in runs.items()
    }
    return runs


def metrics_markdown(results: dict) -> str:
    rows = [
        ("max_abs_Ep", "max abs E_p [mm]", 1e3),
        ("rms_Ep", "RMS E_p [mm]", 1e3),
        ("max_abs_Ef_after_0.1s", "max abs E_f after 0.1 s [N]", 1.0),
        ("rms_Ef_after_0.1s", "RMS E_f after 0.1 s [N]", 1.0),
        ("max_torque_norm", "max ‖T‖ [N·m]", 1.0),
        ("max_torque_norm_after_0.1s", "max ‖T‖ after 0.1 s [N·m]", 1.0),
        ("min_P_after_0.1s", "min P after 0.1 s [N]", 1.0),
        ("contact_lost_s_after_0.1s", "time off the wall after 0.1 s [s]", 1.0),
        ("max_abs_thetadot", "max abs θ̇ [rad/s]", 1.0),
        ("min_w_over_wmax", "min w/w_max", 1.0),
        ("wall_time_s", "wall time [s]", 1.0),
    ]
    lines = []
    configurations = {c.get("configuration") for cs in results.values() for c in cs.values()}
    for configuration in sorted(configurations - {None}):
        lines.append(f"Configuration: {configuration}: {CONFIGURATIONS[configuration]}.\n")
    for scenario, controllers in results.items():
        names = list(controllers)
        lines.append(f"### {scenario}\n")
        lines.append("| metric | " + " | ".join(names) + " |")
        lines.append("|---|" + "---:|" * len(names))
        for key, label, scale in rows:
            if not any(key in controllers[c] for c in names):
                continue
            cells = [
                f"{controllers[c][key] * scale:.4g}" if controllers[c].get(key) is not None else "n/a"
                for c in names
            ]
            lines.append(f"| {label} | " + " | ".join(cells) + " |")
        keys = ("max_torque_norm_after_0.1s", "max_abs_Ep", "rms_Ef_after_0.1s")
        if {"proposed", "wp"} <= set(names) and all(
            controllers[c].get(k) for c in ("proposed", "wp") for k in keys
        ):
            p, w = controllers["proposed"], controllers["wp"]
            lines.append("")
            ratio = {k: w[k] / p[k] for k in keys}
            lines.append(
                f"WP / proposed: max ‖T‖ after 0.1 s ×{ratio['max_torque_norm_after_0.1s']:.3g}, "
                f"max abs E_p ×{ratio['max_abs_Ep']:.3g}, "
                f"RMS E_f after 0.1 s ×{ratio['rms_Ef_after_0.1s']:.3g}."
            )
        lines.append("")
    return "\n".join(lines)


def claims_markdown(results: dict) -> str:
    """The paper's claims (section 5), each checked against the measured metrics (not asserted)."""

    def verdict(ok: bool) -> str:
        return "holds" if ok else "does NOT hold"

    lines = ["## The paper's claims, checked\n"]
    if "sim1a" in results:
        p, w = results["sim1a"]["proposed"], results["sim1a"]["wp"]
        ep = max(p["max_abs_Ep"], w["max_abs_Ep"])
        ef = max(p["max_abs_Ef_after_0.1s"], w["max_abs_Ef_after_0.1s"])
        lines.append(
            f"- sim1a, both controllers track (|E_p| < 1 mm, |E_f| < 1 N after 0.1 s): "
            f"{verdict(ep < 1e-3 and ef < 1.0)} (worst |E_p| {ep * 1e3:.3g} mm, |E_f| {ef:.3g} N)."
        )
    for name in ("sim1b", "sim2"):
        if name not in results:
            continue
        p, w = results[name]["proposed"], results[name]["wp"]
        torque = w["max_torque_norm_after_0.1s"] / p["max_torque_norm_after_0.1s"]
        track = w["max_abs_Ep"] / p["max_abs_Ep"]
        force = w["rms_Ef_after_0.1s"] / p["rms_Ef_after_0.1s"]
        lines.append(
            f"- {name}, WP needs much larger torque and tracks worse: {verdict(torque > 2 and track > 1)} "
            f"(WP/proposed: max ‖T‖ after 0.1 s ×{torque:.3g}, max |E_p| ×{track:.3g}, "
            f"RMS E_f after 0.1 s ×{force:.3g}; WP off the wall for {w['contact_lost_s_after_0.1s']:.3g} s)."
        )
    if "sim2" in results and "min_w_over_wmax" in results["sim2"]["proposed"]:
        ratio = results["sim2"]["proposed"]["min_w_over_wmax"]
        lines.append(
            f"- sim2, w stays very nearly at w_max (proposed, absolute-angle measure): min w/w_max = "
            f"{ratio:.4f} ({verdict(ratio > 0.95)} at a 5 % margin)."
        )
    return "\n".join(lines) + "\n"


def write_outputs(results: dict, out: Path) -> None:
    (out / "metrics.json").write_text(json.dumps(results, indent=2))
    text = metrics_markdown(results)
    if {"sim1a", "sim1b", "sim2"} & set(results) and all(
        "wp" in c and "proposed" in c for c in results.values()
    ):
        text = claims_markdown(results) + "\n" + text
    (out / "metrics.md").write_text(text)


def reproduce(out: Path, animate: bool = False, reference: bool = False) -> dict:
    """All three paper scenarios, proposed and WP; figures and metrics into ``out``."""
    from rrc_drake.figures import write_paper_figures

    results: dict = {}
    all_runs = {}
    start = time.perf_counter()
    scenarios = [LoadScenario(filename=EXAMPLES / f"{name}.yaml") for name in PAPER_SCENARIOS]
    theta0s = []
    for scenario in scenarios:  # everything that can fail on input, before anything is written
        CheckScenario(scenario)
        theta0s.append(InitialConfiguration(scenario))
    out.mkdir(parents=True, exist_ok=True)
    for name, scenario, theta0 in zip(PAPER_SCENARIOS, scenarios, theta0s, strict=True):
        all_runs[name] = (scenario, run_scenario(scenario, out, results, animate, reference, theta0))
    write_outputs(results, out)
    write_paper_figures(all_runs, out / "figures")
    print(
        f"wrote {out}/metrics.json, metrics.md, figures/, diagrams/, logs/ "
        f"in {time.perf_counter() - start:.1f} s"
    )
    sys.stdout.flush()
    return results


def simulate(path: Path, out: Path, animate: bool = False, reference: bool = False) -> dict:
    from rrc_drake.figures import write_scenario_figures

    scenario = LoadScenario(filename=path)
    CheckScenario(scenario)  # all bad input is reported before anything is written
    theta0 = InitialConfiguration(scenario)
    out.mkdir(parents=True, exist_ok=True)
    results: dict = {}
    runs = run_scenario(scenario, out, results, animate, reference, theta0)
    write_outputs(results, out)
    write_scenario_figures(scenario, runs, out / "figures")
    return results
