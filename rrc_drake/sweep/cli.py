"""``rrc-drake sweep SWEEP.yaml --out DIR [--workers N | --scheduler ADDRESS] [--force] [--dry-run]``.

Exit status, with one line on stderr besides the progress line (and a note on unreadable rows):

- 0: every run recorded, each ending as its scenario documents (complete, or ``expected_status: diverged``);
- 1: a failure outside the input: some runs failed (an exception in the run, or its worker died twice),
  recorded with their error, the reports written, the same command retries them; or no scheduler answered
  (``scheduler_timeout_s``), no worker joined, a write failed (``rrc-drake: failed: …``);
- 2: bad input, before any run and before the cluster starts (``rrc-drake: error: …`` naming the sweep
  field and override, ``--out``, ``--workers`` or ``--scheduler``): includes an ``--out`` of another spec
  or holding files no sweep wrote (unless ``--force``), and one another sweep is writing;
- 3: a run diverged that its scenario does not expect to (``rrc-drake: diverged: …``, as ``simulate``);
  every row and report is written;
- 130: Ctrl-C or SIGTERM (``rrc-drake: interrupted: …`` or ``terminated (SIGTERM): …``); the finished
  runs are kept in results.jsonl and the same command resumes.
"""

from __future__ import annotations

import argparse
import logging
import sys
import warnings

from rrc_drake.console import (
    EXIT_BAD_INPUT,
    EXIT_DIVERGED,
    EXIT_FAILED,
    EXIT_INTERRUPTED,
    EXIT_OK,
    OneLineParser,
    UsageError,
    one_line,
    sigterm_as_interrupt,
)
from rrc_drake.scenario.errors import ScenarioError  # a light module: no Drake


def _parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="rrc-drake sweep",
        description="Run a scenario over a grid of overrides on dask.distributed (resumable).",
    )
    parser.add_argument("sweep", help="sweep YAML file (see examples/sweeps/)")
    parser.add_argument(
        "--out",
        required=True,
        help="output folder (new, empty or this sweep's); a rerun skips the runs it holds",
    )
    parser.add_argument(
        "--force",
        action="store_true",
        help="run into an --out of another spec (runs in common kept, the other rows set aside), or beside "
        "files no sweep wrote there (never deleted or replaced)",
    )
    where = parser.add_mutually_exclusive_group()
    where.add_argument(
        "--workers", type=int, help="worker processes of a local cluster (default: CPU count; at most 4 × it)"
    )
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


def _dry_run(sweep, out: str, force: bool) -> int:
    from rrc_drake.sweep.engine import plan
    from rrc_drake.sweep.spec import points
    from rrc_drake.sweep.validate import validate_runs

    runs, finished, _ = plan(sweep, out, force)
    validate_runs(sweep, runs)
    done = sum(r.id in finished for r in runs)
    controllers = sorted({r.controller for r in runs})
    print(
        f"sweep {sweep.name}: {len(runs)} runs ({len(points(sweep))} points × {max(len(sweep.seeds), 1)} "
        f"seeds × controllers {', '.join(controllers)}); {done} finished in {out}, "
        f"{len(runs) - done} to run; every run's scenario is valid"
    )
    return EXIT_OK


def _report(sweep, out: str, outcome) -> int:
    counts = ", ".join(f"{n} {status}" for status, n in sorted(outcome.counts.items())) or "none recorded"
    where = f" in {outcome.run_phase_s:.1f} s on {outcome.workers} workers" if outcome.ran else ""
    print(
        f"sweep {sweep.name}: {outcome.total} runs ({counts}); ran {outcome.ran}{where}, "
        f"{outcome.skipped} finished before; wrote {out}/results.jsonl, results.csv, summary.md, figures/"
    )
    failed = outcome.counts.get("failed", 0)
    if failed:
        print(
            f"rrc-drake: failed: {failed} of {outcome.total} runs failed (their errors: {out}/summary.md); "
            "run the same command again to retry them",
            file=sys.stderr,
        )
        return EXIT_FAILED
    if outcome.unexpected:
        more = f" (and {len(outcome.unexpected) - 1} more)" if len(outcome.unexpected) > 1 else ""
        print(f"rrc-drake: diverged: {outcome.unexpected[0]}{more}; results in {out}", file=sys.stderr)
        return EXIT_DIVERGED
    return EXIT_OK


def _main(argv: list[str]) -> int:
    args = _parser().parse_args(argv)
    if args.bench and (args.scheduler is not None or args.dry_run):
        raise UsageError("argument --bench: runs its own local clusters; not with --scheduler or --dry-run")
    if not 1 <= args.bench_repeats <= 100:
        raise UsageError(f"argument --bench-repeats: must be 1 to 100, got {args.bench_repeats}")
    from rrc_drake.sweep.checks import check_scheduler, check_workers, probe_scheduler
    from rrc_drake.sweep.folder import SweepFolder
    from rrc_drake.sweep.spec import load_sweep

    # As text, before anything is read or started (none of these imports dask or Drake).
    SweepFolder(args.out, args.force)
    if args.scheduler is not None:
        check_scheduler(args.scheduler)
    else:
        check_workers(args.workers)
    sweep = load_sweep(args.sweep)
    if args.scheduler is not None and not args.dry_run:  # nothing listening: fail now, not after imports
        probe_scheduler(args.scheduler, sweep.scheduler_timeout_s)
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise UsageError("rrc-drake sweep needs dask.distributed: pip install distributed") from None
    logging.getLogger("distributed").setLevel(logging.ERROR)
    if args.dry_run:
        return _dry_run(sweep, args.out, args.force)
    if args.bench:
        from rrc_drake.sweep.bench import bench_sweep, format_bench

        print(
            format_bench(bench_sweep(sweep, (1, args.workers or 2), args.out, args.bench_repeats, args.force))
        )
        return EXIT_OK
    from rrc_drake.sweep.engine import run_sweep

    progress = not args.no_progress
    outcome = run_sweep(
        sweep, args.out, workers=args.workers, scheduler=args.scheduler, progress=progress, force=args.force
    )
    return _report(sweep, args.out, outcome)


def main(argv: list[str] | None = None) -> int:
    """The command line (module docstring); returns the exit status."""
    argv = sys.argv[1:] if argv is None else argv
    from rrc_drake.sweep.spec import SweepTerminated

    try:
        with sigterm_as_interrupt(SweepTerminated):
            from rrc_drake.sweep.spec import SweepError, SweepFailedError, SweepInterruptedError

            try:
                with warnings.catch_warnings():
                    if not sys.warnoptions:  # as rrc-drake: warnings only when asked for (-W, PYTHONWARNINGS)
                        warnings.simplefilter("ignore")
                    return _main(argv)
            except (SweepFailedError, OSError) as e:
                print(f"rrc-drake: failed: {one_line(str(e))}", file=sys.stderr)
                return EXIT_FAILED
            except SweepInterruptedError as e:
                print(f"rrc-drake: {one_line(str(e))}", file=sys.stderr)
                return EXIT_INTERRUPTED
            except Exception as e:
                if not isinstance(e, (UsageError, SweepError, ScenarioError)):
                    raise
                print(f"rrc-drake: error: {one_line(str(e))}", file=sys.stderr)
                return EXIT_BAD_INPUT
    except KeyboardInterrupt as e:
        how = "terminated (SIGTERM)" if isinstance(e, SweepTerminated) else "interrupted"
        print(("\n" if sys.stderr.isatty() else "") + f"rrc-drake: {how}", file=sys.stderr)
        return EXIT_INTERRUPTED
