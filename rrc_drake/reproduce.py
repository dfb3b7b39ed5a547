"""The main job: run scenarios, write metrics (JSON + Markdown), figures, diagram graphs and logs.

``rrc-drake reproduce --out DIR`` runs the paper's three scenarios (examples/sim1a.yaml, sim1b.yaml,
sim2.yaml), each with the proposed and the WP controller; ``rrc-drake simulate FILE --out DIR`` one file.

Both check everything first: ``--out`` (:class:`~rrc_drake.outputs.OutputFolder`), the scenario
(``LoadScenario``, ``CheckScenario``, θ(0)) and its plausibility
(:func:`~rrc_drake.diagrams.plausibility.CheckPlausible`); only then do they run, writing into a staging
folder that becomes ``DIR`` when everything is written (an interrupted or failed run leaves ``DIR`` as it
was). A run that the runtime monitor stopped is still written, with ``"status": "diverged"`` in its metrics:
:func:`diverged_runs` lists them (the command line exits 3 then).
"""

from __future__ import annotations

import dataclasses
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from rrc_drake import EXAMPLES_DIR
from rrc_drake.diagrams.arm_model import EffortLimits
from rrc_drake.diagrams.closed_loop import (
    CheckScenario,
    InitialConfiguration,
    MakeClosedLoop,
    RunResult,
    ScenarioKinematics,
    SimulateClosedLoop,
)
from rrc_drake.diagrams.fused_loop import ForceSource
from rrc_drake.diagrams.plant import MakeControllerPlant
from rrc_drake.diagrams.plausibility import CheckPlausible
from rrc_drake.diagrams.scenario import (
    FAST_SIMULATOR,
    LoadScenario,
    Scenario,
    ScenarioError,
    WallSurfaceCoordinates,
)
from rrc_drake.kernels import FIRST_RUN_MESSAGE, cache_folder, cache_is_cold
from rrc_drake.kinematics import TaskKinematics
from rrc_drake.metrics import compute_metrics
from rrc_drake.objectives import (
    DidNotConvergeError,
    KinematicObjective,
    SerialChainKinematics,
    make_objective,
    max_manipulability_along,
)
from rrc_drake.outputs import OutputFolder
from rrc_drake.report import BEYOND_PAPER, PAPER_SCENARIOS, write_outputs

EXAMPLES = EXAMPLES_DIR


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


def _first_line(e: BaseException) -> str:
    text = str(e).strip()
    return text.splitlines()[0] if text else type(e).__name__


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
            source, why = ForceSource(scenario)
            if why:  # the configuration line's exception: the force from the contact results
                print(f"{scenario.name:>8s} {name:>9s}: fast configuration, P from {source} ({why})")
        run = SimulateClosedLoop(loop, scenario)
        runs[name] = run
        if meshcat is not None:
            from rrc_drake.animation import FrameCamera

            # A view that shows the motion (2-D side view for planar arms); after every run, since the
            # Delete() below clears the view and the drawn desired path.
            FrameCamera(meshcat, scenario, theta0, run.signals["theta"], x_d=run.signals.get("x_d"))
            (out / "animations").mkdir(parents=True, exist_ok=True)
            (out / "animations" / f"{scenario.name}_{name}.html").write_text(meshcat.StaticHtml())
            meshcat.Delete()
            loop.visualizer.DeleteRecording()
        print(
            f"{scenario.name:>8s} {name:>9s}: simulated {run.sim_time_s:6.3f} s in {run.wall_time_s:6.2f} s "
            f"wall ({run.sim_time_s / max(run.wall_time_s, 1e-9):5.2f}x real time)"
            + (f"  {_stop_label(scenario, name)}: {run.terminated_early}" if run.terminated_early else ""),
            flush=True,
        )
    w_runs: dict[str, np.ndarray] = {}
    wmax_by_run: dict[str, np.ndarray] = {}
    wmax = None
    first = next(iter(runs.values()))
    found = _objective(scenario)
    if found is not None:
        kin, objective = found
        try:
            idx, wmax = wmax_series(scenario, kin, objective, first, theta0)
        except (ValueError, np.linalg.LinAlgError, DidNotConvergeError) as e:  # an analysis, not the run
            found = None
            print(f"{scenario.name:>8s}: w_max(x_d(t)) not computed ({_first_line(e)}): no w/w_max metrics")
    if found is not None:
        for name, run in runs.items():
            w = manipulability_series(kin, objective, run.signals["theta"])
            run.signals["w"] = w
            run.signals["w_max_t"] = run.t[idx]
            run.signals["w_max"] = wmax
            # w_max is sampled on the first run's time grid: a run that stopped early covers a prefix.
            covered = idx < len(w)
            w_runs[name] = w[idx[covered]]
            if not covered.all():
                wmax_by_run[name] = wmax[covered]
    (out / "logs").mkdir(parents=True, exist_ok=True)
    for name, run in runs.items():
        np.savez_compressed(out / "logs" / f"{scenario.name}_{name}.npz", **run.signals)
    limits = EffortLimits(MakeControllerPlant(scenario.plant))
    results[scenario.name] = {
        name: {
            **compute_metrics(
                run, w_runs.get(name), wmax_by_run.get(name, wmax), scenario.settle_time, limits
            ),
            "configuration": configuration,
            "expected_status": scenario.controllers[name].expected_status,
        }
        for name, run in runs.items()
    }
    return runs


def _checked(scenario: Scenario) -> np.ndarray:
    """θ(0) of a scenario that passed every check that can fail on input (nothing is written).

    Raises:
        ScenarioError: naming the field; also for an error of Drake or NumPy while the scenario's models are
            built here (a set-up the checks above did not foresee is still bad input, not a crash).
    """
    try:
        CheckScenario(scenario)
        theta0 = InitialConfiguration(scenario)
        CheckPlausible(scenario, theta0)
    except (RuntimeError, ValueError, ArithmeticError, np.linalg.LinAlgError) as e:
        if isinstance(e, ScenarioError):
            raise
        text = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise ScenarioError(f"scenario {scenario.name!r} cannot be set up: {text}") from e
    return theta0


def reproduce(out: Path | str, animate: bool = False, reference: bool = False, force: bool = False) -> dict:
    """The paper's three scenarios (proposed and WP) and the scenarios beyond the paper (the Panda table
    task, proposed, JᵀF alone and WP); figures and metrics into ``out``.

    Args:
        force: replace an ``out`` that holds earlier results (else that is an error).

    Raises:
        OutputError: a bad ``out``; ScenarioError: a bad scenario (both before anything runs).
    """
    from rrc_drake.figures import write_paper_figures, write_scenario_figures

    target = OutputFolder(out, force=force)
    results: dict = {}
    all_runs = {}
    start = time.perf_counter()
    names = PAPER_SCENARIOS + BEYOND_PAPER
    scenarios = [LoadScenario(filename=EXAMPLES / f"{name}.yaml") for name in names]
    theta0s = [_checked(scenario) for scenario in scenarios]  # before anything is written
    if not reference and cache_is_cold():
        print(FIRST_RUN_MESSAGE.format(where=cache_folder()), flush=True)
    with target as stage:
        for name, scenario, theta0 in zip(names, scenarios, theta0s, strict=True):
            all_runs[name] = (scenario, run_scenario(scenario, stage, results, animate, reference, theta0))
        write_outputs(results, stage)
        write_paper_figures({k: v for k, v in all_runs.items() if k in PAPER_SCENARIOS}, stage / "figures")
        for name in BEYOND_PAPER:
            write_scenario_figures(*all_runs[name], stage / "figures")
    print(
        f"wrote {target.text}/metrics.json, metrics.md, figures/, diagrams/, logs/ "
        f"in {time.perf_counter() - start:.1f} s"
    )
    sys.stdout.flush()
    return results


def simulate(
    path: Path | str, out: Path | str, animate: bool = False, reference: bool = False, force: bool = False
) -> dict:
    """One scenario file: metrics, figures, diagrams, logs into ``out`` (see :func:`reproduce`)."""
    from rrc_drake.figures import write_scenario_figures

    target = OutputFolder(out, force=force)
    scenario = LoadScenario(filename=path)
    theta0 = _checked(scenario)  # all bad input is reported before anything is written
    results: dict = {}
    with target as stage:
        runs = run_scenario(scenario, stage, results, animate, reference, theta0)
        write_outputs(results, stage)
        write_scenario_figures(scenario, runs, stage / "figures")
    return results


def _stop_label(scenario: Scenario, controller: str) -> str:
    """How a stopped run is announced: as documented by its scenario (expected_status) or not."""
    expected = scenario.controllers[controller].expected_status == "diverged"
    return "STOPPED (as its scenario expects)" if expected else "TERMINATED"


def diverged_runs(results: dict) -> list[str]:
    """The runs of ``results`` (scenario → controller → metrics) whose status is not the one their scenario
    documents (``controllers.<name>.expected_status``, "complete" by default), one line each:
    "scenario/controller stopped at t = … s: reason" (or "… completed, expected to diverge")."""
    lines = []
    for scenario, controllers in results.items():
        for controller, m in controllers.items():
            status, expected = m.get("status", "complete"), m.get("expected_status", "complete")
            if status == expected:
                continue
            if status == "complete":
                lines.append(f"{scenario}/{controller} completed, but its scenario expects it to diverge")
            else:
                at = m.get("stopped_at_s")
                when = f" at t = {at:.6g} s" if isinstance(at, (int, float)) else ""
                reason = m.get("terminated_early") or m.get("status")
                lines.append(f"{scenario}/{controller} stopped{when}: {reason}")
    return lines
