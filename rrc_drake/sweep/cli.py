"""``rrc-drake sweep SWEEP.yaml --out DIR [--workers N | --scheduler ADDRESS] [--dry-run] [--bench]``.

Exit status, with at most one line on stderr besides the progress line: 0 every run recorded (complete or
diverged: a diverged run is a result of the study); 1 some runs failed (recorded with their error; the
same command retries them); 2 bad input, before any run (the line names the sweep field and override);
130 interrupted (Ctrl-C; the finished runs are recorded, the same command resumes).
"""

from __future__ import annotations

import argparse
import logging
import sys
import warnings
from pathlib import Path
from typing import NoReturn

EXIT_OK, EXIT_FAILED_RUNS, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130


class _UsageError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line, not usage + message
        raise _UsageError(f"{message} (see {self.prog} --help)")


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="rrc-drake sweep",
        description="Run a scenario over a grid of overrides on dask.distributed (resumable).",
    )
    parser.add_argument("sweep", help="sweep YAML file (see examples/sweeps/)")
    parser.add_argument("--out", required=True, help="output folder; a rerun skips the runs it holds")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, help="worker processes of a local cluster (default: CPU count)")
    where.add_argument("--scheduler", help="join an existing cluster, e.g. tcp://host:8786")
    parser.add_argument("--dry-run", action="store_true", help="check every run and print the count")
    parser.add_argument(
        "--bench",
        action="store_true",
        help="run the sweep with 1 and with --workers (default 2) workers, "
        "each into a temporary folder; print wall times, speedup, engine overhead; write DIR/bench.json",
    )
    parser.add_argument("--bench-repeats", type=int, default=3, help="passes per worker count (fastest kept)")
    parser.add_argument("--no-progress", action="store_true", help="no progress line on stderr")
    return parser


def _dry_run(sweep, out: Path) -> int:
    from rrc_drake.sweep.engine import plan
    from rrc_drake.sweep.spec import points
    from rrc_drake.sweep.validate import validate_runs

    runs, finished = plan(sweep, out)
    validate_runs(sweep, runs)
    done = sum(r.id in finished for r in runs)
    controllers = sorted({r.controller for r in runs})
    print(
        f"sweep {sweep.name}: {len(runs)} runs ({len(points(sweep))} points × {max(len(sweep.seeds), 1)} "
        f"seeds × controllers {', '.join(controllers)}); {done} finished in {out}, "
        f"{len(runs) - done} to run; every run's scenario is valid"
    )
    return EXIT_OK


def _report(sweep, out: Path, outcome) -> int:
    counts = ", ".join(f"{n} {status}" for status, n in sorted(outcome.counts.items())) or "none recorded"
    where = f" in {outcome.run_phase_s:.1f} s on {outcome.workers} workers" if outcome.ran else ""
    print(
        f"sweep {sweep.name}: {outcome.total} runs ({counts}); ran {outcome.ran}{where}, "
        f"{outcome.skipped} finished before; wrote {out}/results.jsonl, results.csv, summary.md, figures/"
    )
    return EXIT_FAILED_RUNS if outcome.counts.get("failed") else EXIT_OK


def _main(argv: list[str]) -> int:
    args = _parser().parse_args(argv)
    if args.workers is not None and args.workers < 1:
        raise _UsageError(f"argument --workers: must be at least 1, got {args.workers}")
    if args.bench and (args.scheduler or args.dry_run):
        raise _UsageError("argument --bench: runs its own local clusters; not with --scheduler or --dry-run")
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise _UsageError("rrc-drake sweep needs dask.distributed: pip install distributed") from None
    from rrc_drake.sweep.spec import load_sweep

    sweep, out = load_sweep(args.sweep), Path(args.out)
    logging.getLogger("distributed").setLevel(logging.ERROR)
    if args.dry_run:
        return _dry_run(sweep, out)
    if args.bench:
        from rrc_drake.sweep.bench import bench_sweep, format_bench

        print(format_bench(bench_sweep(sweep, (1, args.workers or 2), out, max(args.bench_repeats, 1))))
        return EXIT_OK
    from rrc_drake.sweep.engine import run_sweep

    progress = not args.no_progress
    outcome = run_sweep(sweep, out, workers=args.workers, scheduler=args.scheduler, progress=progress)
    return _report(sweep, out, outcome)


def main(argv: list[str] | None = None) -> int:
    """The command line (module docstring); returns the exit status."""
    argv = sys.argv[1:] if argv is None else argv
    try:
        from rrc_drake.diagrams.scenario import ScenarioError
        from rrc_drake.sweep.spec import SweepError, SweepInterruptedError

        try:
            with warnings.catch_warnings():
                if not sys.warnoptions:  # as rrc-drake: warnings only when asked for (-W, PYTHONWARNINGS)
                    warnings.simplefilter("ignore")
                return _main(argv)
        except (_UsageError, SweepError, ScenarioError) as e:
            print(f"rrc-drake: error: {e}", file=sys.stderr)
            return EXIT_BAD_INPUT
        except SweepInterruptedError as e:
            print(f"rrc-drake: {e}", file=sys.stderr)
            return EXIT_INTERRUPTED
    except KeyboardInterrupt:
        print("\nrrc-drake: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
