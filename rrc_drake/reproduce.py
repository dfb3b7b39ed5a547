"""The main job: run scenarios, write metrics (JSON + Markdown), figures, diagram graphs and logs.

``rrc-drake reproduce --out DIR`` runs the paper's three scenarios (examples/sim1a.yaml, sim1b.yaml,
sim2.yaml), each with the proposed and the WP controller; ``rrc-drake simulate FILE --out DIR`` one file.

Both check everything first: ``--out`` (:class:`~rrc_drake.outputs.OutputFolder`), the scenario
(``LoadScenario``, ``check_scenario``, θ(0)) and its plausibility
(:func:`~rrc_drake.checks.plausibility.check_plausible`); only then do they run, writing into a staging
folder that becomes ``DIR`` when everything is written (an interrupted or failed run leaves ``DIR`` as it
was). A run that the runtime monitor stopped is still written, with ``"status": "diverged"`` in its metrics:
:func:`diverged_runs` lists them (the command line exits 3 then). Every run's metrics carry its verdict on
the scenario's ``acceptance`` bounds (``"acceptance"``): :func:`failed_bounds` lists the bounds that fail
(the command line exits 4 then).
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
from rrc_drake.checks.input import CheckedScenario, LoadChecked
from rrc_drake.console import first_line
from rrc_drake.diagrams.closed_loop import MakeClosedLoop
from rrc_drake.diagrams.fused_loop import choose_force_source
from rrc_drake.kernels import FIRST_RUN_MESSAGE, cache_folder, cache_is_cold
from rrc_drake.metrics import RunResult
from rrc_drake.objectives import (
    DidNotConvergeError,
)
from rrc_drake.outputs import OutputFolder
from rrc_drake.plant.arm_model import arm_model_notes
from rrc_drake.report import PAPER_SCENARIOS, write_outputs
from rrc_drake.scenario.errors import ScenarioError
from rrc_drake.scenario.schema import (
    FAST_SIMULATOR,
    Scenario,
)
from rrc_drake.simulation.logs import write_npz
from rrc_drake.simulation.manipulability import (
    manipulability_objective,
    manipulability_series,
    wmax_series,
)
from rrc_drake.simulation.results import run_metrics
from rrc_drake.simulation.simulate import simulate_closed_loop

EXAMPLES = EXAMPLES_DIR

#: The example scenarios beyond the paper that ``reproduce`` runs (each judged by its own ``acceptance``).
OTHER_EXAMPLES = ("panda_table", "xarm7_table", "panda_tilted_wall")


_MESHCAT = None
#: Frames per second of the saved animations (the visualizer publishes at 64 Hz; a viewer needs ~30).
RECORDING_FPS = 30.0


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
    checked: CheckedScenario,
    out: Path,
    results: dict,
    animate: bool = False,
    modular: bool = False,
    controllers: list[str] | None = None,
) -> dict[str, RunResult]:
    """Runs every controller of ``scenario``; writes logs and diagrams; fills ``results`` with metrics.

    Each run streams its signals into ``out/logs/<scenario>_<controller>/<name>.npy`` as it goes; they are
    packed into ``out/logs/<scenario>_<controller>.npz`` (:func:`~rrc_drake.simulation.logs.write_npz`, a
    block at a time); :func:`drop_signal_files` removes the folders once the figures are drawn.

    Args:
        controllers: the controllers to run (None: every one of the scenario).
        modular: the modular configuration with the scenario's own simulator
            settings) instead of the fused one (fused control system, :data:`FAST_SIMULATOR`).

    Returns:
        The runs' views (``RunResult.view``: a long run thinned for its figures), by controller.
    """
    configuration = "modular" if modular else "fused"
    scenario, theta0 = checked.scenario, checked.theta0  # θ(0) is shared by all controllers
    if not modular:  # the fast integration; the logs keep the scenario's period
        fast = dataclasses.replace(FAST_SIMULATOR, log_period=scenario.simulator.log_period)
        scenario = dataclasses.replace(scenario, simulator=fast)
    runs: dict[str, RunResult] = {}
    notes = list(arm_model_notes(scenario.plant))  # Drake's warnings about the model, once, in words
    for note in notes:
        print(f"{scenario.name:>8s} model: {note}", flush=True)
    meshcat = _meshcat() if animate else None
    for name in controllers or scenario.controllers:
        # The modular configuration's graph is written in both configurations: it shows the data flow.
        modular_loop = MakeClosedLoop(scenario, name, theta0, meshcat=meshcat if modular else None)
        write_diagram(modular_loop, out / "diagrams")
        loop = modular_loop if modular else checked.loop(name, meshcat=meshcat)
        if not modular:
            write_diagram(loop, out / "diagrams")
            source, why = choose_force_source(scenario)
            if why:  # the configuration line's exception: the force from the contact results
                print(f"{scenario.name:>8s} {name:>9s}: fused configuration, P from {source} ({why})")
            if getattr(loop.fused, "dynamics_note", ""):  # and the model's terms from Drake's queries
                print(f"{scenario.name:>8s} {name:>9s}: H, V_cc, G from Drake ({loop.fused.dynamics_note})")
        run = simulate_closed_loop(
            loop,
            scenario,
            log_folder=out / "logs" / f"{scenario.name}_{name}",
            meshcat=meshcat,
            recording_fps=RECORDING_FPS,
        )
        runs[name] = run
        if meshcat is not None:
            from rrc_drake.figures.animation import frame_camera
            from rrc_drake.figures.animation_meshes import lighten_meshes

            lighten_meshes(meshcat, loop.arm.scene_graph)  # the page embeds decimated visual meshes
            # A view that shows the motion (2-D side view for planar arms); after every run, since the
            # Delete() below clears the view and the drawn desired path.
            view = run.view()
            frame_camera(meshcat, scenario, theta0, view.signals["theta"], x_d=view.signals.get("x_d"))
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
    found = manipulability_objective(scenario)
    if found is not None:
        kin, objective = found
        try:
            idx, wmax = wmax_series(scenario, kin, objective, first, theta0)
        except (ValueError, np.linalg.LinAlgError, DidNotConvergeError) as e:  # an analysis, not the run
            found = None
            print(f"{scenario.name:>8s}: w_max(x_d(t)) not computed ({first_line(e)}): no w/w_max metrics")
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
        write_npz(out / "logs" / f"{scenario.name}_{name}.npz", run.signals)
    results[scenario.name] = {
        name: run_metrics(run, scenario, configuration, w_runs.get(name), wmax_by_run.get(name, wmax))
        for name, run in runs.items()
    }
    return {name: _view(run) for name, run in runs.items()}


def _view(run: RunResult) -> RunResult:
    """``run.view()`` with the manipulability signals that :func:`run_scenario` added (w thinned alike)."""
    view = run.view()
    if view is not run and "w" in run.signals:
        view.signals["w"] = np.array(run.signals["w"][:: run.view_stride])
        view.signals["w_max_t"], view.signals["w_max"] = run.signals["w_max_t"], run.signals["w_max"]
    return view


def drop_signal_files(out: Path) -> None:
    """Removes the runs' signal folders ``out/logs/*/`` (their contents are in the ``.npz`` files)."""
    for folder in (out / "logs").glob("*/"):
        shutil.rmtree(folder)


def _add_stability(results: dict, checked: CheckedScenario) -> None:
    runs = results[checked.scenario.name]
    for name, entries in checked.stability.items():
        if name in runs:
            runs[name].update(entries)


def _announce_compile(modular: bool) -> None:
    """The first-run message (numba compiles the fused step once) where the cache holds no compiled step."""
    if not modular and cache_is_cold():
        print(FIRST_RUN_MESSAGE.format(where=cache_folder()), flush=True)


def reproduce(
    out: Path | str,
    animate: bool = False,
    modular: bool = False,
    force: bool = False,
    stability_check: bool = True,
) -> dict:
    """The paper's three scenarios (proposed and WP) and the scenarios beyond the paper (the Panda table
    task, proposed, JᵀF alone and WP); figures and metrics into ``out``.

    Args:
        force: replace an ``out`` that holds earlier results (else that is an error).
        stability_check: refuse (ScenarioError) a controller whose sampled loop the stability check finds
            unstable; False runs it anyway (the spectral radii are reported either way).

    Raises:
        OutputError: a bad ``out``; ScenarioError: a bad scenario (both before anything runs).
    """
    from rrc_drake.figures.writers import write_paper_figures, write_scenario_figures

    target = OutputFolder(out, force=force)
    results: dict = {}
    all_runs = {}
    start = time.perf_counter()
    names = PAPER_SCENARIOS + OTHER_EXAMPLES
    # Every scenario's input first (nothing written yet), then every stability check.
    checked = [LoadChecked(EXAMPLES / f"{name}.yaml", target.path.parent, stability=False) for name in names]
    _announce_compile(modular)
    for c in checked:
        c.run_stability_check(refuse=stability_check)
    with target as stage:
        for name, c in zip(names, checked, strict=True):
            all_runs[name] = (c.scenario, run_scenario(c, stage, results, animate, modular))
            _add_stability(results, c)
        write_outputs(results, stage)
        write_paper_figures({k: v for k, v in all_runs.items() if k in PAPER_SCENARIOS}, stage / "figures")
        for name in OTHER_EXAMPLES:
            write_scenario_figures(*all_runs[name], stage / "figures")
        drop_signal_files(stage)
    print(
        f"wrote {target.text}/metrics.json, metrics.md, figures/, diagrams/, logs/ "
        f"in {time.perf_counter() - start:.1f} s"
    )
    sys.stdout.flush()
    return results


def simulate(
    path: Path | str,
    out: Path | str,
    animate: bool = False,
    modular: bool = False,
    force: bool = False,
    stability_check: bool = True,
    controllers: list[str] | None = None,
) -> dict:
    """One scenario file: metrics, figures, diagrams, logs into ``out`` (see :func:`reproduce`).

    Args:
        controllers: run only these of the scenario's controllers (None: every one); the checks still
            cover the whole scenario.
    """
    from rrc_drake.figures.writers import write_scenario_figures

    target = OutputFolder(out, force=force)
    # All bad input, before anything is written.
    checked = LoadChecked(path, target.path.parent, refuse_unstable=stability_check)
    known = ", ".join(checked.scenario.controllers)
    unknown = [name for name in controllers or [] if name not in checked.scenario.controllers]
    if unknown:
        lines = (f"--controller: no controller {n!r}; the scenario has {known}" for n in unknown)
        raise ScenarioError(*lines)
    _announce_compile(modular)
    results: dict = {}
    with target as stage:
        runs = run_scenario(checked, stage, results, animate, modular, controllers)
        _add_stability(results, checked)
        write_outputs(results, stage)
        write_scenario_figures(checked.scenario, runs, stage / "figures")
        drop_signal_files(stage)
    return results


def _stop_label(scenario: Scenario, controller: str) -> str:
    """How a stopped run is announced: as documented by its scenario (expected_status) or not."""
    expected = scenario.controllers[controller].expected_status == "diverged"
    return "STOPPED (as its scenario expects)" if expected else "TERMINATED"
