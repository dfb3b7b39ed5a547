"""Running a sweep on dask.distributed: check every run, submit the unfinished ones, record each as it ends.

The cluster is a LocalCluster of single-threaded worker processes (one run per process at a time: a run is
one Python thread, and processes keep Drake's and numpy's state apart), or an existing cluster joined by
its scheduler's address. Each worker is warmed up once by a worker plugin (imports; for our own
LocalCluster it also ignores SIGINT, so Ctrl-C reaches this process alone, which closes the cluster).

Runs are submitted all at once with ``retries=0``; the task itself never raises (a failure is a row), so a
failed run costs nothing to the others. A worker that dies mid-run is replaced by its nanny and the
scheduler reschedules the run (up to ``distributed.scheduler.allowed-failures`` times, then the run is
recorded as failed, ``KilledWorker``). Rows are written here, in the sweep's process, as results arrive.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import sys
import time
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

from rrc_drake.sweep.spec import Documents, Run, Sweep, SweepError, SweepInterruptedError, expand
from rrc_drake.sweep.store import ResultStore, locked
from rrc_drake.sweep.validate import texts_to_check, validate_runs
from rrc_drake.sweep.worker import run_one

#: Up to this many distinct scenarios are checked in this process before the cluster starts; more, on it.
LOCAL_CHECKS = 16

__all__ = ["SweepInterruptedError", "SweepOutcome", "open_client", "plan", "run_sweep"]


@dataclass
class SweepOutcome:
    """What a sweep did.

    Attributes:
        total: runs in the sweep; skipped: finished before (results.jsonl); ran: run now.
        counts: rows of this sweep's runs by status (all of them, earlier ones included).
        workers: worker processes; startup_s: starting (or joining) the cluster and warming it up;
        validation_s: checking every run's scenario; run_phase_s: from submitting the runs to the last row
        written; run_time_s: the sum of the runs' own task times (row ``wall_time_s``).
    """

    total: int
    skipped: int
    ran: int
    counts: dict[str, int]
    workers: int = 0
    startup_s: float = 0.0
    validation_s: float = 0.0
    run_phase_s: float = 0.0
    run_time_s: float = 0.0


def _format_eta(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "--:--"
    seconds = round(seconds)
    h, rest = divmod(seconds, 3600)
    return f"{h}:{rest // 60:02d}:{rest % 60:02d}" if h else f"{rest // 60:02d}:{rest % 60:02d}"


class Progress:
    """``sweep NAME: done/total runs, F failed, ETA mm:ss`` on stderr: one line updated in place (``\\r``) on
    a terminal, else a line every ``every_s`` seconds."""

    def __init__(self, name: str, total: int, done: int, stream: TextIO | None = None, every_s: float = 10.0):
        self.name, self.total, self.done, self.failed = name, total, done, 0
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        self.start = time.perf_counter()
        self.ran = 0
        self.every_s, self._last = every_s, -math.inf

    def line(self) -> str:
        elapsed = time.perf_counter() - self.start
        left = self.total - self.done
        eta = elapsed / self.ran * left if self.ran else math.inf
        return (
            f"sweep {self.name}: {self.done}/{self.total} runs, {self.failed} failed, "
            f"ETA {_format_eta(eta if left else 0.0)}"
        )

    def update(self, failed: bool = False, force: bool = False) -> None:
        self.done, self.ran, self.failed = self.done + 1, self.ran + 1, self.failed + bool(failed)
        self.show(force or self.done == self.total)

    def show(self, force: bool = False) -> None:
        now = time.perf_counter()
        if self.tty:
            self.stream.write("\r" + self.line() + "\033[K")
        elif force or now - self._last >= self.every_s:
            self.stream.write(self.line() + "\n")
            self._last = now
        self.stream.flush()

    def end(self) -> None:
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()


@contextlib.contextmanager
def open_client(workers: int | None = None, scheduler: str | None = None) -> Iterator:
    """A distributed Client: a new LocalCluster of ``workers`` single-threaded processes (default: the CPU
    count), or the cluster at ``scheduler`` (e.g. tcp://host:8786). Closed (with our cluster) at exit."""
    from distributed import Client, LocalCluster

    from rrc_drake.sweep.worker import WarmUp

    cluster = None
    if scheduler:
        try:
            client = Client(scheduler, timeout="30s")
        except (OSError, TimeoutError) as e:
            raise SweepError(f"--scheduler {scheduler!r}: cannot connect: {e}") from e
    else:
        with warnings.catch_warnings():  # the scheduler's HTTP port (health, no dashboard) moves
            warnings.filterwarnings("ignore", message="Port .* is already in use", category=UserWarning)
            cluster = LocalCluster(
                n_workers=workers or cpu_count(),
                processes=True,
                threads_per_worker=1,
                dashboard_address=None,
                silence_logs=logging.ERROR,
            )
        client = Client(cluster)
    try:
        client.register_plugin(WarmUp(ignore_sigint=cluster is not None), name="rrc-drake-warm-up")
        yield client
    finally:
        with contextlib.suppress(Exception):
            client.close(timeout=10)
        if cluster is not None:
            with contextlib.suppress(Exception):
                cluster.close(timeout=10)


def cpu_count() -> int:
    """The CPUs this process may run on (its affinity; os.cpu_count() where that is unknown)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def _wait_for_workers(client, scheduler: str | None, timeout_s: float = 120.0) -> None:
    try:
        client.wait_for_workers(1, timeout=timeout_s)
    except TimeoutError:
        where = f"the cluster at {scheduler}" if scheduler else "the local cluster"
        raise SweepError(f"no worker joined {where} within {timeout_s:g} s") from None


def _worker_count(client) -> int:
    return len(client.scheduler_info().get("workers", {}))


def _cluster_mapper(client):
    def mapper(fn, items: list) -> list:
        return client.gather(client.map(fn, items, pure=False, retries=0)) if items else []

    return mapper


def _row(run: Run, result: dict) -> dict:
    return {
        "id": run.id,
        "scenario": run.scenario_name,
        "overrides": run.overrides,
        "controller": run.controller,
        "seed": run.seed,
        "status": result["status"],
        "metrics": result["metrics"],
        "error": result["error"],
        "wall_time_s": result["wall_time_s"],
    }


def _result(future) -> dict:
    """The task's result, or a failed one if the task itself could not run (e.g. its workers died)."""
    try:
        return future.result()
    except Exception as e:
        lines = str(e).strip().splitlines()
        error = f"{type(e).__name__}: {lines[0]}" if lines else type(e).__name__
        return {"status": "failed", "metrics": None, "error": error, "wall_time_s": None}


def _execute(client, runs: list[Run], store: ResultStore, progress: Progress | None) -> float:
    """Submits ``runs``, appends each row as it arrives; returns the sum of the runs' task times."""
    from distributed import as_completed

    jobs = [{"id": r.id, "yaml": r.yaml, "controller": r.controller, "seed": r.seed} for r in runs]
    futures = client.map(run_one, jobs, pure=False, retries=0)
    by_key = {f.key: run for f, run in zip(futures, runs, strict=True)}
    total = 0.0
    try:
        for future in as_completed(futures):
            row = _row(by_key[future.key], _result(future))
            store.append(row)
            total += row["wall_time_s"] or 0.0
            future.release()
            if progress is not None:
                progress.update(failed=row["status"] == "failed")
    except BaseException:
        with contextlib.suppress(Exception):
            client.cancel(futures)
        raise
    return total


def plan(sweep: Sweep, out: Path) -> tuple[list[Run], set[str]]:
    """The sweep's runs and the ids of those results.jsonl in ``out`` holds finished (read only)."""
    if out.exists() and not out.is_dir():
        raise SweepError(f"--out {str(out)!r} is a file, not a folder")
    runs = expand(sweep, Documents(sweep))
    store = ResultStore(out)
    store.load()
    return runs, store.finished()


def _counts(runs: list[Run], rows: dict[str, dict]) -> dict[str, int]:
    counts: dict[str, int] = {}
    for run in runs:
        if run.id in rows:
            status = rows[run.id].get("status", "failed")
            counts[status] = counts.get(status, 0) + 1
    return counts


def run_sweep(
    sweep: Sweep,
    out: Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    client=None,
    progress: bool = True,
) -> SweepOutcome:
    """Runs the sweep's unfinished runs into ``out`` (see the package docstring); writes the reports.

    Args:
        client: an existing distributed Client to use (else one is opened: :func:`open_client`).

    Raises:
        SweepError: bad input, before any run; SweepInterruptedError: Ctrl-C (finished runs are recorded).
    """
    runs, finished = plan(sweep, out)
    outcome = SweepOutcome(len(runs), sum(r.id in finished for r in runs), 0, {})
    if outcome.skipped < len(runs):
        local = len(texts_to_check(runs, sweep.seeds)) <= LOCAL_CHECKS
        if local:  # a few checks: here, before a cluster starts
            start = time.perf_counter()
            validate_runs(sweep, runs)
            outcome.validation_s = time.perf_counter() - start
        start = time.perf_counter()
        with contextlib.ExitStack() as stack:
            if client is None:
                client = stack.enter_context(open_client(workers, scheduler))
            _wait_for_workers(client, scheduler)
            outcome.workers, outcome.startup_s = _worker_count(client), time.perf_counter() - start
            if not local:
                start = time.perf_counter()
                validate_runs(sweep, runs, _cluster_mapper(client))
                outcome.validation_s = time.perf_counter() - start
            _run_pending(client, sweep, runs, out, outcome, progress)
    from rrc_drake.sweep.report import write_reports

    with locked(out):
        rows = ResultStore(out).load()
        outcome.counts = _counts(runs, rows)
        write_reports(sweep, runs, rows, out)
    return outcome


def _run_pending(client, sweep: Sweep, runs: list[Run], out: Path, outcome: SweepOutcome, progress: bool):
    """Runs the unfinished runs (finished: read again under the folder's lock), recording each."""
    with locked(out):
        store = ResultStore(out)
        store.load()
        finished = store.finished()
        pending = [r for r in runs if r.id not in finished]
        outcome.skipped, outcome.ran = len(runs) - len(pending), len(pending)
        shown = Progress(sweep.name, len(runs), outcome.skipped) if progress and pending else None
        if shown is not None:
            shown.show(force=True)
        store.open(retried={r.id for r in pending})
        start = time.perf_counter()
        try:
            outcome.run_time_s = _execute(client, pending, store, shown)
        except KeyboardInterrupt:
            done = len(store.finished() & {r.id for r in runs})
            raise SweepInterruptedError(
                f"interrupted: {done} of {len(runs)} runs recorded in {store.path}; run the same command "
                "again to resume"
            ) from None
        finally:
            store.close()
            if shown is not None:
                shown.end()
        outcome.run_phase_s = time.perf_counter() - start
