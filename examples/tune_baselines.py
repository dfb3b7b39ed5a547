"""The baselines' tuning on the Panda circle task: one run per gain set, its bounds.

    python examples/tune_baselines.py CONTROLLER 'section.field=value;...' [...] [--duration S]

Each argument after the controller is one gain set (``;``-separated overrides of the controller's
parameter section, e.g. ``stiffness_position=[1000.0];force_stiffness=[1.0]``); each run is the fast
configuration on the nominal plant of examples/panda_table.yaml. Printed per run: max|E_p|, max|E_o|,
max|E_f| after 0.5 s, the excursion, the saturated fraction, min P after 0.5 s, the worst torque, and the
chatter: the largest fraction (over the joints) of samples after 0.5 s at which the torque's increment
changes sign (1: T flips at every sample). A gain set is admissible when it keeps the task's bounds (1 mm,
0.01 rad, 1 N, 0.5 rad, no saturation, never off the table) and chatter < 0.5; the chosen one has the
smallest max|E_p| after 0.5 s among them.
"""

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from rrc_drake.diagrams.closed_loop import MakeClosedLoop
from rrc_drake.metrics import compute_metrics
from rrc_drake.scenario.loading import LoadScenario
from rrc_drake.scenario.schema import FAST_SIMULATOR
from rrc_drake.simulation.simulate import simulate_closed_loop

BOUNDS = {"Ep": 1e-3, "Eo": 0.01, "Ef": 1.0, "excursion": 0.5}


def chatter(T: np.ndarray) -> float:
    """The largest fraction, over the joints, of samples at which the torque's increment changes sign."""
    d = np.diff(T, axis=0)
    flips = (d[1:] * d[:-1]) < 0
    return float(flips.mean(axis=0).max()) if len(flips) else 0.0


def run(controller: str, overrides: str, duration: float, scenario_file: str) -> dict:
    scenario = LoadScenario(filename=scenario_file)
    scenario.duration = duration
    scenario.simulator = dataclasses.replace(FAST_SIMULATOR, log_period=scenario.simulator.log_period)
    config = scenario.controllers[controller]
    section = getattr(config, config.kind)
    for item in filter(None, (s.strip() for s in overrides.split(";"))):
        key, value = item.split("=", 1)
        setattr(section, key.strip(), yaml.safe_load(value))
    loop = MakeClosedLoop(scenario, controller, fused=True)
    result = simulate_closed_loop(loop, scenario)
    m = compute_metrics(result, settle_time=0.5, effort_limits=loop.arm.effort_limits)
    late = result.t >= 0.5
    out = {
        "Ep": m["max_abs_Ep_after_0.5s"],
        "Eo": m["max_abs_Eo_after_0.5s"],
        "Ef": m["max_abs_Ef_after_0.5s"],
        "excursion": m["max_joint_excursion_rad"],
        "saturated": m["saturated_fraction"],
        "min_P": m["min_P_after_0.5s"],
        "T": m["max_torque_norm_after_0.5s"],
        "chatter": chatter(result.signals["T"][late]),
        "status": result.status,
    }
    ok = result.status == "complete" and all(out[k] is not None and out[k] <= b for k, b in BOUNDS.items())
    out["admissible"] = bool(ok and out["saturated"] == 0 and out["min_P"] > 0 and out["chatter"] < 0.5)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("controller")
    parser.add_argument("gains", nargs="+")
    parser.add_argument("--duration", type=float, default=4.0)
    parser.add_argument("--scenario", default="examples/panda_table.yaml")
    args = parser.parse_args()
    for gains in args.gains:
        r = run(args.controller, gains, args.duration, args.scenario)
        print(
            f"{args.controller} [{gains}] Ep {r['Ep'] * 1e3:.3f} mm, Eo {r['Eo'] * 1e3:.2f} mrad,"
            f" Ef {r['Ef']:.3f} N,"
            f" exc {r['excursion']:.3f}, sat {r['saturated']:.3f}, minP {r['min_P']:.2f}, |T| {r['T']:.1f},"
            f" chatter {r['chatter']:.2f}, {r['status']}, admissible {r['admissible']}",
            flush=True,
        )


if __name__ == "__main__":
    main()
