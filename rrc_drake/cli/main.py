"""Command-line interface: ``rrc-drake reproduce | simulate | pose | bench | sweep``.

Exit status, each with at most one line on stderr (no traceback), except for bad input (2), which has one
line per problem found (up to 20):

- 0: every run completed; the outputs are in ``--out``.
- 1: a run failed for a reason outside its input (the disk is full, the folder vanished); nothing is left
  behind.
- 2: bad input, before anything runs or is written: a bad option, a bad ``--out`` (empty, a file, below a
  file, unwritable, or holding earlier results without ``--force``), a bad scenario file (not UTF-8 text, a
  folder, malformed or duplicated YAML, an unknown field, a value of the wrong kind or out of range) or an
  implausible set-up (:mod:`rrc_drake.checks.plausibility`). Each line names the field and what is
  expected; every problem that the checks can find before the run is listed
  (:mod:`rrc_drake.checks.input`).
- 3: a run diverged (the runtime monitor stopped it); the outputs are written, its metrics say
  ``"status": "diverged"``, and the line names the run, the time and the reason.
- 4: every run ended as documented, but a bound of a scenario's ``acceptance`` fails; the outputs are
  written (metrics.md shows every bound), and the line names the run, the metric, its value and the bound.
- 130: interrupted (Ctrl-C); nothing is left behind: ``--out`` keeps what it had (:mod:`rrc_drake.outputs`).

Python warnings (NumPy, Matplotlib) are not shown unless asked for with ``-W`` or ``PYTHONWARNINGS``: they
are diagnostics for developers, and a diverged run (exit 3) says what went wrong in its one line.
"""

from __future__ import annotations

import argparse
import sys
import warnings

from rrc_drake.console import (
    EXIT_BAD_INPUT,
    EXIT_BOUNDS_FAILED,
    EXIT_DIVERGED,
    EXIT_FAILED,
    EXIT_INTERRUPTED,
    EXIT_OK,
    OneLineParser,
    UsageError,
    one_line,
    sigterm_as_interrupt,
)


def _add_out(parser: argparse.ArgumentParser) -> None:
    # A string, not a Path: Path("") is ".", and an empty --out must be an error, not the current folder.
    parser.add_argument("--out", default="out", help="output folder (default: out)")
    parser.add_argument(
        "--force", action="store_true", help="replace an --out that holds earlier results (replaced whole)"
    )


def _add_stability_flag(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--no-stability-check",
        action="store_true",
        help="run a controller whose linearized sampled loop is unstable (spectral radius > 1; else exit 2 "
        "before any run, naming the subspace and the largest stable gains: docs/stability.md)",
    )


def _add_modular_flag(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--modular",
        "--reference-accuracy",  # its former name
        dest="modular",
        action="store_true",
        help="run the modular configuration (one Drake system per signal) with the scenario's own "
        "simulator settings (default RK3 at 1e-6) instead of the fused one (one compiled call per sample, "
        "RK3 at 1e-4); the metrics agree within 0.5 %% (WP runs: 3 %%)",
    )


def _parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="rrc-drake",
        description="Cartesian position/force control of redundant robots (Colbaugh & Glass) on Drake.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    rep = sub.add_parser(
        "reproduce", help="the paper's Simulations 1a, 1b, 2 (proposed vs WP): figures, metrics"
    )
    _add_out(rep)
    rep.add_argument("--animate", action="store_true", help="also write Meshcat HTML animations")
    _add_modular_flag(rep)
    _add_stability_flag(rep)
    sim = sub.add_parser("simulate", help="one scenario YAML file: same outputs for it")
    sim.add_argument("scenario", help="scenario YAML file (see examples/)")
    _add_out(sim)
    sim.add_argument("--animate", action="store_true", help="also write Meshcat HTML animations")
    _add_modular_flag(sim)
    sim.add_argument(
        "--controller",
        action="append",
        metavar="NAME",
        help="run only this controller of the scenario (repeatable; default: every one)",
    )
    _add_stability_flag(sim)
    pose = sub.add_parser(
        "pose", help="θ(0) for a tool pose (inverse kinematics): prints θ, the task coordinates, the wall gap"
    )
    pose.add_argument("scenario", help="scenario YAML file: its plant, tip, task frame and wall")
    pose.add_argument("--tool-position", nargs=3, type=float, required=True, metavar=("X", "Y", "Z"))
    pose.add_argument("--tool-rpy", nargs=3, type=float, default=[], metavar=("R", "P", "Y"))
    pose.add_argument("--seed", nargs="+", type=float, default=[], help="θ to stay nearest to [rad]")
    sub.add_parser(
        "bench",
        help="update cost, real-time factors, scaling, profile (see rrc-drake bench --help)",
        add_help=False,
    )
    for name, text in (
        ("control", "the controller alone on Drake's LCM Panda protocol, in real time"),
        ("sim-robot", "a simulated Panda driver on LCM, in real time"),
        ("hil", "controller and simulated robot on one memq:// LCM bus, with simulate's metrics beside"),
    ):
        sub.add_parser(name, help=f"{text} (see rrc-drake {name} --help)", add_help=False)
    sub.add_parser(
        "sweep",
        help="a scenario over a grid of overrides on dask.distributed (see rrc-drake sweep --help)",
        add_help=False,
    )
    return parser


def _bench_parser() -> argparse.ArgumentParser:
    """The options of ``rrc-drake bench`` as :func:`rrc_drake.bench.main` reads them, plus ``--force``."""
    parser = OneLineParser(prog="rrc-drake bench", add_help=False)
    _add_out(parser)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--quick", action="store_true")
    return parser


def _bench(argv: list[str]) -> int:
    """The benchmark, with ``--out`` checked first and its outputs staged like the other commands'."""
    from rrc_drake.bench import main as bench_main

    if {"-h", "--help"} & set(argv):
        return bench_main(argv)
    args = _bench_parser().parse_args(argv)
    if args.repeats < 1:
        raise UsageError(f"argument --repeats: must be at least 1, got {args.repeats}")
    from rrc_drake.outputs import OutputFolder

    target = OutputFolder(args.out, force=args.force)
    with target as stage:
        passed = ["--out", str(stage), "--repeats", str(args.repeats)] + (["--quick"] if args.quick else [])
        return bench_main(passed)


def _run(argv: list[str]) -> int:
    if argv[:1] == ["bench"]:  # the benchmark has its own options (rrc-drake bench --help)
        return _bench(argv[1:])
    if argv[:1] and argv[0] in ("control", "sim-robot", "hil"):  # the LCM robot protocol (rrc_drake.hardware)
        from rrc_drake.cli.hardware import main as hardware_main

        with sigterm_as_interrupt():  # SIGTERM stops the loop as Ctrl-C does: zero torque, exit 130
            return hardware_main(argv[0], argv[1:])
    if argv[:1] == ["sweep"]:  # the sweep has its own options (rrc-drake sweep --help)
        from rrc_drake.sweep import main as sweep_main

        return sweep_main(argv[1:])
    args = _parser().parse_args(argv)
    if args.command == "pose":
        from rrc_drake.cli.pose import print_tool_pose

        return print_tool_pose(args.scenario, args.tool_position, args.tool_rpy, args.seed)
    from rrc_drake.metrics import diverged_runs, failed_bounds
    from rrc_drake.reproduce import reproduce, simulate

    options = {"animate": args.animate, "modular": args.modular, "force": args.force}
    options["stability_check"] = not args.no_stability_check
    if args.command == "reproduce":
        results = reproduce(args.out, **options)
    else:
        results = simulate(args.scenario, args.out, controllers=args.controller, **options)
    diverged = diverged_runs(results)
    if diverged:
        more = f" (and {len(diverged) - 1} more)" if len(diverged) > 1 else ""
        print(one_line(f"rrc-drake: diverged: {diverged[0]}{more}; outputs in {args.out}"), file=sys.stderr)
        return EXIT_DIVERGED
    failed = failed_bounds(results)
    if failed:
        more = f" (and {len(failed) - 1} more)" if len(failed) > 1 else ""
        line = f"rrc-drake: bounds failed: {failed[0]}{more}; outputs in {args.out}"
        print(one_line(line), file=sys.stderr)
        return EXIT_BOUNDS_FAILED
    return EXIT_OK


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    try:
        from rrc_drake.outputs import OutputError
        from rrc_drake.scenario.errors import ScenarioError

        try:
            with warnings.catch_warnings():
                if not sys.warnoptions:  # unless asked for (-W, PYTHONWARNINGS): stderr has one line
                    warnings.simplefilter("ignore")
                return _run(argv)
        except (UsageError, ScenarioError, OutputError) as e:
            for message in getattr(e, "messages", None) or [str(e)]:  # every input error, one line each
                print(f"rrc-drake: error: {one_line(message)}", file=sys.stderr)
            return EXIT_BAD_INPUT
        except OSError as e:  # writing the outputs: the machine, not the input
            print(f"rrc-drake: failed: {one_line(str(e))}", file=sys.stderr)
            return EXIT_FAILED
    except KeyboardInterrupt:
        print("rrc-drake: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
