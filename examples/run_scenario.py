"""Build the paper's Simulation 1b closed loop in Python, run it, and plot force error and torque norm.

    .venv/bin/python examples/run_scenario.py [--duration 1.0] [--out sim1b.png]

The same objects the CLI uses: a Scenario (here loaded from examples/sim1b.yaml and edited in Python),
MakeClosedLoop → a Drake Diagram with loggers, simulate_closed_loop → arrays.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from rrc_drake.diagrams.closed_loop import MakeClosedLoop
from rrc_drake.scenario.loading import LoadScenario
from rrc_drake.simulation.simulate import simulate_closed_loop


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, default=1.0, help="simulated time [s]")
    parser.add_argument("--out", type=Path, default=Path("sim1b.png"))
    args = parser.parse_args()

    scenario = LoadScenario(filename=Path(__file__).parent / "sim1b.yaml")
    scenario.duration = args.duration
    fig, (ax_f, ax_t) = plt.subplots(2, 1, sharex=True, figsize=(6.4, 5.0), constrained_layout=True)
    for name in scenario.controllers:
        loop = MakeClosedLoop(scenario, name)
        print(loop.diagram.GetGraphvizString(max_depth=1)[:200], "...")  # the wiring, for Graphviz
        run = simulate_closed_loop(loop, scenario)
        ax_f.plot(run.t, run.signals["E_f"][:, 0], label=name)
        ax_t.plot(run.t, np.linalg.norm(run.signals["T"], axis=1), label=name)
        print(f"{name}: max |E_p| = {1e3 * np.abs(run.signals['E_p']).max():.3f} mm")
    ax_f.set_ylabel("E_f = P_d − P [N]")
    ax_t.set_ylabel("‖T‖ [N·m]")
    ax_t.set_xlabel("t [s]")
    ax_f.legend()
    fig.savefig(args.out, dpi=120)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
