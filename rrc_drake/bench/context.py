"""What the measurements share: the settings of a benchmark, its scenarios, the bench.json being filled and
the runs that later measurements reuse; and the layout of bench.json."""

from __future__ import annotations

import importlib.metadata
import os
import platform
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rrc_drake.bench.scaling import SCALING_POSE
from rrc_drake.bench.settings import (
    CONFIGURATIONS,
    EXAMPLES,
    FAST_SIMULATOR,
    SCALING_N,
    SCENARIOS,
    describe_settings,
)
from rrc_drake.diagrams.initial_pose import initial_configuration
from rrc_drake.diagrams.loop_parts import ClosedLoop
from rrc_drake.metrics import RunResult
from rrc_drake.scenario.loading import LoadScenario
from rrc_drake.scenario.schema import Scenario


@dataclass(frozen=True)
class BenchConfig:
    """How much to measure (the arguments of :func:`~rrc_drake.bench.run_benchmark`).

    Attributes:
        repeats: passes per update timing and runs per real-time factor (the best is kept).
        update_samples: samples per update timing (default: every sample of the scenario, 2514).
        run_duration: cut every simulated scenario (reference, timed runs) to this many seconds.
        scaling_n: the arm sizes of the scaling row.
        scaling_duration: simulated seconds of each scaling arm's reference run.
        profile_samples: samples of the stage breakdown and of cProfile.
        reference_runs: also run the modular configuration at the scenarios' own settings: its real-time
            factors and ``fused_vs_modular`` (which needs runs longer than the scenarios' settle times).
    """

    repeats: int = 3
    update_samples: int | None = None
    run_duration: float | None = None
    scaling_n: tuple[int, ...] = SCALING_N
    scaling_duration: float = 0.3
    profile_samples: int = 500
    reference_runs: bool = True


#: ``rrc-drake bench --quick``: tiny sample counts, 50 ms runs (the Panda's too), no reference runs.
QUICK = BenchConfig(
    repeats=1,
    update_samples=30,
    run_duration=0.05,
    scaling_n=(4, 8),
    scaling_duration=0.03,
    profile_samples=20,
    reference_runs=False,
)


@dataclass
class TimedRun:
    """One timed run at the fast simulator settings: the scenario as run, its loop and its result."""

    scenario: Scenario
    loop: ClosedLoop
    run: RunResult


@dataclass
class Bench:
    """The state of one benchmark: settings, scenarios, the bench.json being filled (``result``), the timed
    runs per configuration and the plant-alone wall times per run (filled by the measurements)."""

    out: Path
    config: BenchConfig
    log: Callable[[str], None]
    scenarios: dict[str, Scenario]
    theta0: dict[str, np.ndarray]
    result: dict = field(default_factory=dict)
    runs: dict[str, dict[str, TimedRun]] = field(default_factory=lambda: {c: {} for c in CONFIGURATIONS})
    plant_s: dict[str, float] = field(default_factory=dict)
    references: dict[str, RunResult] = field(default_factory=dict)
    """The modular configuration's runs at the scenarios' own settings (``fused_vs_modular``), by run key."""

    @classmethod
    def create(cls, out: Path, config: BenchConfig, log: Callable[[str], None] = print) -> Bench:
        """The scenarios of :data:`~rrc_drake.bench.settings.SCENARIOS` (cut to ``run_duration``), their
        θ(0), and the layout of bench.json (:func:`new_result`)."""
        scenarios = {name: LoadScenario(filename=EXAMPLES / f"{name}.yaml") for name in SCENARIOS}
        if config.run_duration is not None:
            for s in scenarios.values():
                s.duration = min(s.duration, config.run_duration)
        theta0 = {name: initial_configuration(s) for name, s in scenarios.items()}
        bench = cls(Path(out), config, log, scenarios, theta0)
        bench.result = new_result(bench.reference_settings)
        return bench

    @property
    def reference_settings(self) -> str:
        """E.g. "sim1b: runge_kutta3 1e-6 max_step 1e-3; …" (the scenarios' own simulator settings)."""
        return "; ".join(f"{name}: {describe_settings(s.simulator)}" for name, s in self.scenarios.items())


def new_result(reference_settings: str) -> dict:
    """bench.json before any measurement: the configurations, the machine, and empty sections in the order
    they are written (the measurements fill them)."""
    fast = describe_settings(FAST_SIMULATOR)
    return {
        "configuration": {
            "fused": f"fused + {fast}",
            "modular": (
                f"modular configuration; realtime_factor with {fast} (as fused), realtime_factor_reference "
                f"with the scenarios' own settings ({reference_settings}), as reproduce --modular runs it"
            ),
        },
        "update_us": {},
        "realtime_factor": {},
        "scaling": {},
        "closed_loop_vs_plant_sim1b": None,
        "jit_compile_s": None,
        "modular": {"update_us": {}, "realtime_factor": {}, "scaling": {}},
        "fused_vs_modular": None,
        "profile": {
            "method": METHOD,
            "machine": {
                "cpus": os.cpu_count(),
                "python": platform.python_version(),
                "drake": _drake_version(),
            },
            "fast_simulator": {
                "integrator": FAST_SIMULATOR.integrator,
                "accuracy": FAST_SIMULATOR.accuracy,
                "max_step": FAST_SIMULATOR.max_step,
            },
            "stages_us": {},  # the modular configuration's (stages exist only there)
            "dominant_stage": {},
            "cprofile_top": {c: {} for c in CONFIGURATIONS},
            "runs": {c: {} for c in CONFIGURATIONS},
            "scaling_pose": SCALING_POSE,
        },
    }


#: profile.method in bench.json.
METHOD = {
    "fused": (
        "update: diagram.CalcForcedDiscreteVariableUpdate (the fused system's) + SetDiscreteState + "
        "fused_control T.Eval on a fresh context replaying the reference run's plant states"
    ),
    "modular": (
        "update: diagram.CalcForcedDiscreteVariableUpdate + hold sampling + SetDiscreteState + T.Eval on "
        "a fresh context replaying the reference run's plant states (see rrc_drake/bench/timers.py)"
    ),
}


def _drake_version() -> str:
    try:
        return importlib.metadata.version("drake")
    except importlib.metadata.PackageNotFoundError:  # pragma: no cover (a source build)
        return "unknown"


def put(result: dict, path: str, value: Any) -> None:
    """Sets ``result[a][b][c] = value`` for the dotted ``path`` "a.b.c" (creating the dicts on the way)."""
    *parents, leaf = path.split(".")
    node = result
    for key in parents:
        node = node.setdefault(key, {})
    node[leaf] = value


_MISSING = object()


def get(result: dict, path: str, default: Any = _MISSING) -> Any:
    """``result[a][b][c]`` for the dotted ``path`` "a.b.c"; ``default`` (if given) where it is missing."""
    node: Any = result
    for key in path.split("."):
        if not isinstance(node, dict) or key not in node:
            if default is _MISSING:
                raise KeyError(path)
            return default
        node = node[key]
    return node
