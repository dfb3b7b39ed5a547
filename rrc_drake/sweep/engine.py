"""Running a sweep on dask.distributed: check every run, submit the unfinished ones, record each as it ends.

The cluster is a LocalCluster of single-threaded worker processes (one run per process at a time: a run is
one Python thread, and processes keep Drake's and numpy's state apart), or an existing cluster joined by
its scheduler's address. Each worker is warmed up once by a worker plugin (imports; for our own
LocalCluster it also ignores SIGINT, so Ctrl-C reaches this process alone, which closes the cluster).

Runs are submitted all at once with ``retries=0``; the task itself never raises (a failure is a row), so a
failed run costs nothing to the others. A worker that dies mid-run is replaced by its nanny and the
scheduler reschedules the run once (our LocalCluster's ``distributed.scheduler.allowed-failures`` is
:data:`LOST_WORKER_RETRIES`; a joined cluster keeps its own setting, dask's default 3); if that worker dies
too, the run is recorded as failed (``KilledWorker``, with the reason) and the sweep goes on. Rows are
written here, in the sweep's process, as results arrive.

Before the cluster starts: the sweep file and its limits (:func:`~rrc_drake.sweep.spec.load_sweep`), the
runs, ``--out`` (:class:`~rrc_drake.sweep.folder.SweepFolder`: the spec, the files it holds, created and
locked: the writability probe), ``--workers`` (:func:`check_workers`) and ``--scheduler``
(:func:`check_scheduler`; a joined scheduler must answer within ``scheduler_timeout_s``).
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import logging
import math
import sys
import threading
import time
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

from rrc_drake.metrics import diverged_runs
from rrc_drake.sweep.checks import check_scheduler, check_workers, cpu_count, probe_scheduler
from rrc_drake.sweep.folder import MANIFEST, RESULTS, SweepFolder, spec_sha256
from rrc_drake.sweep.report import report_files
from rrc_drake.sweep.spec import (
    Documents,
    Run,
    Sweep,
    SweepFailedError,
    SweepInterruptedError,
    SweepTerminated,
    expand,
)
from rrc_drake.sweep.store import REJECTED, ResultStore
from rrc_drake.sweep.validate import texts_to_check, validate_runs
from rrc_drake.sweep.worker import run_one

#: Up to this many distinct scenarios are checked in this process before the cluster starts; more, on it.
LOCAL_CHECKS = 16
#: How often a run whose worker died is run again on our LocalCluster before it is recorded as failed.
LOST_WORKER_RETRIES = 1
#: How long a local cluster, or a joined one, may take for its first worker [s].
WORKER_WAIT_S = 120.0

__all__ = [
    "SweepInterruptedError",
    "SweepOutcome",
    "SweepTerminated",
    "check_scheduler",
    "check_workers",
    "cpu_count",
    "open_client",
    "plan",
    "run_sweep",
]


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
    unexpected: list[str] = dataclasses.field(default_factory=list)
    note: str | None = None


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


def _join(scheduler: str, timeout_s: float):
    """A Client of the cluster at ``scheduler``, within ``timeout_s`` (the Client's own timeout does not
    bound every wait: it is created in a thread, given up after the timeout and a grace of 5 s)."""
    from distributed import Client

    probe_scheduler(scheduler, timeout_s)
    made: dict = {}

    def connect() -> None:
        try:
            made["client"] = Client(scheduler.strip(), timeout=f"{timeout_s}s")
        except BaseException as e:  # handed to the sweep's thread
            made["error"] = e

    thread = threading.Thread(target=connect, name="rrc-drake-join", daemon=True)
    thread.start()
    thread.join(timeout_s + 5.0)
    error = made.get("error")
    if "client" not in made:
        how = f": {type(error).__name__}" if error is not None else ""
        raise SweepFailedError(
            f"--scheduler {scheduler!r}: no scheduler answered within {timeout_s:g} s "
            f"(scheduler_timeout_s){how}"
        ) from None
    return made["client"]


def _local_cluster(workers: int):
    import dask
    from distributed import LocalCluster

    with (
        warnings.catch_warnings(),
        dask.config.set({"distributed.scheduler.allowed-failures": LOST_WORKER_RETRIES}),
    ):
        # the scheduler's HTTP port (health, no dashboard) moves
        warnings.filterwarnings("ignore", message="Port .* is already in use", category=UserWarning)
        return LocalCluster(
            n_workers=workers,
            processes=True,
            threads_per_worker=1,
            dashboard_address=None,
            silence_logs=logging.ERROR,
        )


@contextlib.contextmanager
def open_client(
    workers: int | None = None, scheduler: str | None = None, scheduler_timeout_s: float = 30.0
) -> Iterator:
    """A distributed Client: a new LocalCluster of ``workers`` single-threaded processes (default: the CPU
    count), or the cluster at ``scheduler`` (e.g. tcp://host:8786), which must answer within
    ``scheduler_timeout_s`` (SweepFailedError). Closed (with our cluster) at exit."""
    from distributed import Client

    from rrc_drake.sweep.worker import WarmUp

    cluster = None
    if scheduler is not None:
        client = _join(scheduler, scheduler_timeout_s)
    else:
        cluster = _local_cluster(check_workers(workers))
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


def _wait_for_workers(client, scheduler: str | None, timeout_s: float = WORKER_WAIT_S) -> None:
    try:
        client.wait_for_workers(1, timeout=timeout_s)
    except (TimeoutError, OSError):
        where = f"the cluster at {scheduler}" if scheduler else "the local cluster"
        raise SweepFailedError(f"no worker joined {where} within {timeout_s:g} s") from None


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
        if type(e).__name__ == "KilledWorker":
            tries = getattr(e, "allowed_failures", LOST_WORKER_RETRIES) + 1
            last = getattr(getattr(e, "last_worker", None), "address", "?")
            error = (
                f"KilledWorker: the worker process running it died, {tries} times (it was retried "
                f"{tries - 1}; the last worker was {last})"
            )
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


def plan(sweep: Sweep, out: Path | str, force: bool = False) -> tuple[list[Run], set[str], SweepFolder]:
    """The sweep's runs, the ids of those results.jsonl in ``out`` holds finished, and the checked folder
    (read only: --out, the spec, the files it holds; SweepError for any problem)."""
    folder = SweepFolder(out, force)
    runs = expand(sweep, Documents(sweep))
    folder.check(spec_sha256(sweep, runs), [RESULTS, MANIFEST, *report_files(runs)])
    store = ResultStore(folder.path)
    store.load()
    return runs, store.finished(), folder


def _counts(runs: list[Run], rows: dict[str, dict]) -> dict[str, int]:
    counts: dict[str, int] = {}
    for run in runs:
        if run.id in rows:
            status = rows[run.id].get("status", "failed")
            counts[status] = counts.get(status, 0) + 1
    return counts


def unexpected_runs(runs: list[Run], rows: dict[str, dict]) -> list[str]:
    """One line per run whose status is not the one its scenario documents (``expected_status``), as
    ``rrc-drake simulate`` reports them, with the run's id and overrides."""
    lines = []
    for run in runs:
        row = rows.get(run.id)
        if row is None or row["status"] == "failed" or not isinstance(row.get("metrics"), dict):
            continue
        for line in diverged_runs({row.get("scenario", "?"): {row["controller"]: row["metrics"]}}):
            lines.append(f"{line} (run {run.id}, {json.dumps(run.overrides, default=str)})")
    return lines


def run_sweep(
    sweep: Sweep,
    out: Path | str,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    client=None,
    progress: bool = True,
    force: bool = False,
) -> SweepOutcome:
    """Runs the sweep's unfinished runs into ``out`` (see the package docstring); writes the reports.

    Args:
        client: an existing distributed Client to use (else one is opened: :func:`open_client`).
        force: write into an ``out`` of another spec, or beside files that no sweep wrote there
            (:class:`~rrc_drake.sweep.folder.SweepFolder`).

    Raises:
        SweepError: bad input, before any run; SweepFailedError: no scheduler or worker, before any run;
        SweepInterruptedError: Ctrl-C or SIGTERM (finished runs are recorded).
    """
    if scheduler is not None:
        check_scheduler(scheduler)
    elif client is None:
        check_workers(workers)
    runs, finished, folder = plan(sweep, out, force)
    outcome = SweepOutcome(len(runs), sum(r.id in finished for r in runs), 0, {})
    with folder:  # created and locked: the writability probe, before the cluster starts
        if outcome.skipped < len(runs):
            _run_cluster(sweep, runs, folder, outcome, workers, scheduler, client, progress)
        else:
            aside = _claim(sweep, runs, folder)
            if aside is not None:  # another spec's rows, with every run of this one finished there
                store = ResultStore(folder.path)
                store.load()
                store.open(retried=set(), set_aside=aside)
                store.close()
        from rrc_drake.sweep.report import write_reports

        rows = ResultStore(folder.path).load()
        outcome.counts = _counts(runs, rows)
        outcome.unexpected = unexpected_runs(runs, rows)
        write_reports(sweep, runs, rows, folder)
    return outcome


def _claim(sweep: Sweep, runs: list[Run], folder: SweepFolder) -> tuple[set[str], Path] | None:
    """Writes sweep.json with this spec (before results.jsonl is written); returns the rows to set aside
    (ids to keep, file) where the folder held another spec (``force``)."""
    spec, previous = spec_sha256(sweep, runs), folder.previous_spec()
    aside = None
    if previous is not None and previous != spec and (folder.path / RESULTS).exists():
        rel = f"results.{previous[:12] or 'older'}.jsonl"
        folder.claim([rel])
        aside = ({r.id for r in runs}, folder.path / rel)
    folder.claim([RESULTS, REJECTED], spec, sweep, len(runs))
    return aside


def _run_cluster(sweep, runs, folder, outcome, workers, scheduler, client, progress) -> None:
    local = len(texts_to_check(runs, sweep.seeds)) <= LOCAL_CHECKS
    if local:  # a few checks: here, before a cluster starts
        start = time.perf_counter()
        validate_runs(sweep, runs)
        outcome.validation_s = time.perf_counter() - start
    start = time.perf_counter()
    with contextlib.ExitStack() as stack:
        if client is None:
            client = stack.enter_context(open_client(workers, scheduler, sweep.scheduler_timeout_s))
        _wait_for_workers(client, scheduler)
        outcome.workers, outcome.startup_s = _worker_count(client), time.perf_counter() - start
        if not local:
            start = time.perf_counter()
            validate_runs(sweep, runs, _cluster_mapper(client))
            outcome.validation_s = time.perf_counter() - start
        _run_pending(client, sweep, runs, folder, outcome, progress)


def _run_pending(client, sweep: Sweep, runs: list[Run], folder: SweepFolder, outcome: SweepOutcome, progress):
    """Runs the unfinished runs (finished: read again under the folder's lock), recording each."""
    store = ResultStore(folder.path)
    store.load()
    outcome.note = store.note()
    finished = store.finished()
    pending = [r for r in runs if r.id not in finished]
    outcome.skipped, outcome.ran = len(runs) - len(pending), len(pending)
    aside = _claim(sweep, runs, folder)
    store.open(retried={r.id for r in pending}, set_aside=aside)
    if outcome.note is not None and progress:
        print(f"rrc-drake: note: {outcome.note}", file=sys.stderr)
    shown = Progress(sweep.name, len(runs), outcome.skipped) if progress and pending else None
    if shown is not None:
        shown.show(force=True)
    start = time.perf_counter()
    try:
        outcome.run_time_s = _execute(client, pending, store, shown)
    except KeyboardInterrupt as e:
        done = len(store.finished() & {r.id for r in runs})
        how = "terminated (SIGTERM)" if isinstance(e, SweepTerminated) else "interrupted"
        raise SweepInterruptedError(
            f"{how}: {done} of {len(runs)} runs recorded in {store.path}; run the same command again to "
            "resume"
        ) from None
    finally:
        store.close()
        if shown is not None:
            shown.end()
    outcome.run_phase_s = time.perf_counter() - start
