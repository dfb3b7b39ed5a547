"""Command-line interface: ``rrc-drake reproduce | simulate | bench``.

Bad input (a missing file, malformed YAML, an unknown field or map, a bad value) exits with status 2 and
one line on stderr that names the field; nothing is written then.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="rrc-drake",
        description="Cartesian position/force control of redundant robots (Colbaugh & Glass) on Drake.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    rep = sub.add_parser(
        "reproduce", help="the paper's Simulations 1a, 1b, 2 (proposed vs WP): figures, metrics"
    )
    rep.add_argument("--out", type=Path, default=Path("out"), help="output folder (default: out)")
    rep.add_argument("--animate", action="store_true", help="also write Meshcat HTML animations")
    rep.add_argument(
        "--reference-accuracy",
        action="store_true",
        help="run the reference configuration (one Drake system per signal, RK3 at 1e-6) instead of the fast "
        "one (fused control system, RK3 at 1e-4); the metrics agree within 0.02 %%",
    )
    sim = sub.add_parser("simulate", help="one scenario YAML file: same outputs for it")
    sim.add_argument("scenario", type=Path, help="scenario YAML file (see examples/)")
    sim.add_argument("--out", type=Path, default=Path("out"), help="output folder (default: out)")
    sim.add_argument("--animate", action="store_true", help="also write Meshcat HTML animations")
    sim.add_argument(
        "--reference-accuracy",
        action="store_true",
        help="the modular diagram with the scenario's own simulator settings (default: fast configuration)",
    )
    sub.add_parser(
        "bench",
        help="update cost, real-time factors, scaling, profile (see rrc-drake bench --help)",
        add_help=False,
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["bench"]:  # the benchmark has its own options (rrc-drake bench --help)
        from rrc_drake.bench import main as bench_main

        return bench_main(argv[1:])
    args = _parser().parse_args(argv)
    from rrc_drake.diagrams.scenario import ScenarioError

    try:
        if args.command == "reproduce":
            from rrc_drake.reproduce import reproduce

            reproduce(args.out, animate=args.animate, reference=args.reference_accuracy)
        elif args.command == "simulate":
            from rrc_drake.reproduce import simulate

            simulate(args.scenario, args.out, animate=args.animate, reference=args.reference_accuracy)

    except ScenarioError as e:
        print(f"rrc-drake: error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
