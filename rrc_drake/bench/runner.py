"""``rrc-drake bench``: runs the measurements, writes bench.json, prints the table."""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict
from pathlib import Path

from rrc_drake.bench.context import QUICK, Bench, BenchConfig
from rrc_drake.bench.measurements import run_measurements
from rrc_drake.bench.settings import SCALING_N
from rrc_drake.bench.table import format_table

DESCRIPTION = (
    "Benchmark: the cost of one controller update, real-time factors of whole runs, and where the time goes."
)


def run_benchmark(
    out: Path,
    *,
    repeats: int = 3,
    update_samples: int | None = None,
    run_duration: float | None = None,
    scaling_n: Sequence[int] = SCALING_N,
    scaling_duration: float = 0.3,
    profile_samples: int = 500,
    reference_runs: bool = True,
    log: Callable[[str], None] = print,
) -> dict:
    """Runs the benchmark (every measurement of :data:`~rrc_drake.bench.measurements.MEASUREMENTS`, in
    order), writes ``out/bench.json``, prints the table; returns the dict.

    Args:
        out: output folder (created).
        log: where the table goes.
        The others: :class:`~rrc_drake.bench.context.BenchConfig`.
    """
    config = BenchConfig(
        repeats=repeats,
        update_samples=update_samples,
        run_duration=run_duration,
        scaling_n=tuple(scaling_n),
        scaling_duration=scaling_duration,
        profile_samples=profile_samples,
        reference_runs=reference_runs,
    )
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    bench = Bench.create(out, config, log)
    run_measurements(bench)
    result = bench.result
    result["profile"]["bench_wall_s"] = time.perf_counter() - start
    (out / "bench.json").write_text(json.dumps(finite_json(result), indent=2))
    log(format_table(result))
    return result


def finite_json(x):
    """NaN/inf → None, so the file is strict JSON."""
    if isinstance(x, dict):
        return {k: finite_json(v) for k, v in x.items()}
    if isinstance(x, list):
        return [finite_json(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="rrc-drake bench", description=DESCRIPTION)
    parser.add_argument("--out", type=Path, default=Path("out"), help="output folder (default: out)")
    parser.add_argument("--repeats", type=int, default=3, help="passes per timing (best kept)")
    parser.add_argument(
        "--quick",
        action="store_true",
        help="tiny sample counts, 50 ms runs, no reference runs (a smoke test)",
    )
    args = parser.parse_args(argv)
    if args.quick:
        run_benchmark(args.out, **asdict(QUICK))
    else:
        run_benchmark(args.out, repeats=args.repeats)
    sys.stdout.flush()
    return 0
