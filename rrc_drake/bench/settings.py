"""What the benchmark measures and against what: the cases, the simulator settings, the targets."""

from __future__ import annotations

import numpy as np

from rrc_drake import EXAMPLES_DIR
from rrc_drake.scenario.schema import FAST_SIMULATOR as _FAST_SIMULATOR
from rrc_drake.scenario.schema import FIXED_STEP_INTEGRATORS, SimulatorSettings

EXAMPLES = EXAMPLES_DIR

#: The fast simulator settings: RK3 with error control loose enough that every controller period is one
#: integration step where the arm allows it, chosen by the integrator table below (:data:`FAST_TOLERANCE`).
FAST_SIMULATOR = _FAST_SIMULATOR  # the fused configuration (rrc_drake.scenario.schema)

#: The performance targets (docs/performance.md), for the fused configuration: update medians [µs] (≤) ...
UPDATE_TARGET_US = {"proposed": 15.0, "wp": 20.0, "constrained": 25.0}
#: ... real-time factors [×] (≥) ...
RTF_TARGET = {"sim1b_proposed": 25.0, "sim1b_wp": 20.0, "sim2_proposed": 18.0}
#: ... the closed loop vs the plant alone (≥): realtime_factor.sim1b_proposed / .plant_only_sim1b ...
CLOSED_LOOP_VS_PLANT_TARGET = 0.7
#: ... the update of SCALING_TARGET_CONTROLLER at the largest n ≤ SCALING_TARGET × its cost at the smallest
#: n ...
SCALING_TARGET = 2.0
SCALING_TARGET_CONTROLLER = "constrained"
#: ... and the first run's compile time from a cold numba cache [s] (≤).
JIT_COMPILE_TARGET_S = 10.0

#: The integrator table (``rrc-drake bench``): (name, settings) on the fused configuration. "Fixed
#: step" RK3 is Drake's error-controlled RK3 with its error control off (accuracy 1: no step is shrunk; the
#: first steps grow from h/10 to max_step); at 1e-4 with max_step 1e-2 each 1 ms period is one step too.
INTEGRATORS = (
    ("rk2_1ms", SimulatorSettings(integrator="runge_kutta2", max_step=1e-3)),
    ("rk2_0.5ms", SimulatorSettings(integrator="runge_kutta2", max_step=5e-4)),
    ("rk2_0.25ms", SimulatorSettings(integrator="runge_kutta2", max_step=2.5e-4)),
    ("rk3_1ms", SimulatorSettings(integrator="runge_kutta3", accuracy=1.0, max_step=1e-3)),
    ("rk3_0.5ms", SimulatorSettings(integrator="runge_kutta3", accuracy=1.0, max_step=5e-4)),
    ("rk3_0.25ms", SimulatorSettings(integrator="runge_kutta3", accuracy=1.0, max_step=2.5e-4)),
    ("rk3_1e-4", SimulatorSettings(integrator="runge_kutta3", accuracy=1e-4, max_step=1e-2)),
)
#: The fused configuration's metrics agree with the reference-accuracy runs within this relative difference
#:: WP's runs leave the wall and their peaks are sensitive, so they get the wider one. The
#: integrator table chooses the fused configuration's integrator under the same bound.
FAST_TOLERANCE = {"proposed": 5e-3, "wp": 3e-2}
INTEGRATOR_TOLERANCE = FAST_TOLERANCE
#: The integrator table keeps an error-controlled setting unless a fixed step is faster by more than this
#: (the table's timings vary by about 5 % from run to run on this machine).
FIXED_STEP_MARGIN = 0.10


def fast_tolerance(controller: str) -> float:
    """The fast-vs-reference tolerance of a run of ``controller`` (:data:`FAST_TOLERANCE`)."""
    return FAST_TOLERANCE["wp" if controller == "wp" else "proposed"]


#: Metrics of compute_metrics that are not compared (they are timings).
UNCOMPARED_METRICS = ("wall_time_s", "sim_time_s")

#: The scenario files (examples/NAME.yaml) that the cases use.
SCENARIOS = ("sim1b", "sim2", "panda_table", "xarm7_table")
#: (name in bench.json, scenario file, controller) of the timed updates.
UPDATE_CASES = (("proposed", "sim1b", "proposed"), ("wp", "sim1b", "wp"), ("constrained", "sim2", "proposed"))
#: (name in bench.json, scenario file, controller) of the timed runs.
RUN_CASES = (
    ("sim1b_proposed", "sim1b", "proposed"),
    ("sim1b_wp", "sim1b", "wp"),
    ("sim2_proposed", "sim2", "proposed"),
    ("sim2_wp", "sim2", "wp"),
    ("panda_proposed", "panda_table", "proposed"),
    ("xarm7_proposed", "xarm7_table", "proposed"),  # the stiffest wrist: where a fixed step fails first
)
#: The run whose logged torques drive the plant alone (realtime_factor.plant_only_sim1b).
PLANT_ONLY_RUN = "sim1b_proposed"
SCALING_N = (4, 8, 16, 32)
SCALING_CONTROLLERS = ("proposed", "wp", "constrained")
WARMUP = 5
#: The two configurations, in the order they are reported.
CONFIGURATIONS = ("fused", "modular")


def conf_key(configuration: str, key: str) -> str:
    """The dotted bench.json path of ``key`` for a configuration: the fused one's at the top, the modular
    diagram's under ``diagram``."""
    return key if configuration == "fused" else f"modular.{key}"


def _sci(x: float) -> str:
    """1e-4, 2.5e-3 (short scientific notation for the configuration strings)."""
    return np.format_float_scientific(x, trim="-", exp_digits=1)


def describe_settings(settings: SimulatorSettings) -> str:
    """E.g. "runge_kutta3 1e-4 max_step 1e-2", "runge_kutta2 max_step 1e-3" (fixed step: no accuracy)."""
    if settings.integrator in FIXED_STEP_INTEGRATORS:
        return f"{settings.integrator} max_step {_sci(settings.max_step)}"
    return f"{settings.integrator} {_sci(settings.accuracy)} max_step {_sci(settings.max_step)}"
