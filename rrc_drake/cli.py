"""Command-line interface: ``rrc-drake reproduce | simulate | bench | sweep``.

Exit status, each with at most one line on stderr (no traceback):

- 0: every run completed; the outputs are in ``--out``.
- 1: a run failed for a reason outside its input (the disk is full, the folder vanished); nothing is left
  behind.
- 2: bad input, before anything runs or is written: a bad option, a bad ``--out`` (empty, a file, below a
  file, unwritable, or holding earlier results without ``--force``), a bad scenario file (not UTF-8 text, a
  folder, malformed or duplicated YAML, an unknown field, a value of the wrong kind or out of range) or an
  implausible set-up (:mod:`rrc_drake.diagrams.plausibility`). The line names the field and what is expected.
- 3: a run diverged (the runtime monitor stopped it); the outputs are written, its metrics say
  ``"status": "diverged"``, and the line names the run, the time and the reason.
- 130: interrupted (Ctrl-C); nothing is left behind: ``--out`` keeps what it had (:mod:`rrc_drake.outputs`).

Python warnings (NumPy, Matplotlib) are not shown unless asked for with ``-W`` or ``PYTHONWARNINGS``: they
are diagnostics for developers, and a diverged run (exit 3) says what went wrong in its one line.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from typing import NoReturn

#: Exit statuses (module docstring).
EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_DIVERGED, EXIT_INTERRUPTED = 0, 1, 2, 3, 130


class UsageError(Exception):
    """A command line that argparse rejects; the message is argparse's."""


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line (raised as :class:`UsageError`), not usage + message."""

    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{message} (see {self.prog} --help)")


def _add_out(parser: argparse.ArgumentParser) -> None:
    # A string, not a Path: Path("") is ".", and an empty --out must be an error, not the current folder.
    parser.add_argument("--out", default="out", help="output folder (default: out)")
    parser.add_argument(
        "--force", action="store_true", help="replace an --out that holds earlier results (replaced whole)"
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
    rep.add_argument(
        "--reference-accuracy",
        action="store_true",
        help="run the reference configuration (one Drake system per signal, RK3 at 1e-6) instead of the fast "
        "one (fused control system, RK3 at 1e-4); the metrics agree within 0.02 %%",
    )
    sim = sub.add_parser("simulate", help="one scenario YAML file: same outputs for it")
    sim.add_argument("scenario", help="scenario YAML file (see examples/)")
    _add_out(sim)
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
        from rrc_drake.hardware.cli import main as hardware_main

        return hardware_main(argv[0], argv[1:])
    if argv[:1] == ["sweep"]:  # the sweep has its own options (rrc-drake sweep --help)
        from rrc_drake.sweep import main as sweep_main

        return sweep_main(argv[1:])
    args = _parser().parse_args(argv)
    from rrc_drake.reproduce import diverged_runs, reproduce, simulate

    options = {"animate": args.animate, "reference": args.reference_accuracy, "force": args.force}
    if args.command == "reproduce":
        results = reproduce(args.out, **options)
    else:
        results = simulate(args.scenario, args.out, **options)
    diverged = diverged_runs(results)
    if diverged:
        more = f" (and {len(diverged) - 1} more)" if len(diverged) > 1 else ""
        print(_one_line(f"rrc-drake: diverged: {diverged[0]}{more}; outputs in {args.out}"), file=sys.stderr)
        return EXIT_DIVERGED
    return EXIT_OK


def _one_line(text: str) -> str:
    """``text`` as one line: line breaks and other control characters (from a value quoted in a message)
    escaped."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    try:
        from rrc_drake.diagrams.scenario import ScenarioError
        from rrc_drake.outputs import OutputError

        try:
            with warnings.catch_warnings():
                if not sys.warnoptions:  # unless asked for (-W, PYTHONWARNINGS): stderr has one line
                    warnings.simplefilter("ignore")
                return _run(argv)
        except (UsageError, ScenarioError, OutputError) as e:
            print(f"rrc-drake: error: {_one_line(str(e))}", file=sys.stderr)
            return EXIT_BAD_INPUT
        except OSError as e:  # writing the outputs: the machine, not the input
            print(f"rrc-drake: failed: {_one_line(str(e))}", file=sys.stderr)
            return EXIT_FAILED
    except KeyboardInterrupt:
        print("rrc-drake: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
