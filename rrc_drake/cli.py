"""Command-line interface: ``rrc-drake reproduce|simulate|bench``."""

from __future__ import annotations

import argparse
import sys


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="rrc-drake", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    rep = sub.add_parser("reproduce", help="run the paper's simulations, write figures and metrics")
    rep.add_argument("--out", default="out", help="output folder")
    args = parser.parse_args(argv)
    if args.command == "reproduce":
        from rrc_drake.diagrams.demo import run_passive_demo

        run_passive_demo(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
