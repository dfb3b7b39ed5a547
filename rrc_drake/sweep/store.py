"""results.jsonl: one JSON object per finished run, appended as each run finishes; the sweep's memory.

Every row is written with one ``write`` of a whole line, flushed and fsync'ed before the next result is
taken, so an interrupted sweep (Ctrl-C, a killed worker or a killed sweep) loses no finished run. On start
the file is read back: a torn last line is dropped, each id is kept once (a finished row, "complete" or
"diverged", over a "failed" one; else the last), and the file is rewritten (to a temporary file, then
renamed over it) if that changed anything or a failed run is about to be retried, so the file never holds
two rows of one id. A lock file keeps two sweeps from writing the same folder at once.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
from collections.abc import Iterator
from pathlib import Path

from rrc_drake.sweep.spec import SweepError

__all__ = ["FINISHED", "ROW_KEYS", "ResultStore"]

#: Statuses of a run that a rerun skips.
FINISHED = ("complete", "diverged")
#: The keys of a results.jsonl row.
ROW_KEYS = ("id", "scenario", "overrides", "controller", "seed", "status", "metrics", "error", "wall_time_s")


def _rank(row: dict) -> int:
    return 1 if row.get("status") in FINISHED else 0


class ResultStore:
    """The rows of ``folder``/results.jsonl (:meth:`load`), and appending to it (:meth:`append`)."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.path = folder / "results.jsonl"
        self.rows: dict[str, dict] = {}
        self._dirty = False
        self._file = None

    def load(self) -> dict[str, dict]:
        """The rows by id (see the module docstring); nothing is written."""
        self.rows, self._dirty = {}, False
        if not self.path.exists():
            return self.rows
        with self.path.open(encoding="utf-8") as f:
            text = f.read()
        if text and not text.endswith("\n"):
            self._dirty = True  # the last write was torn: rewrite before appending
        for line in text.splitlines():
            if line.strip():
                self._add(line)
        return self.rows

    def _add(self, line: str) -> None:
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            self._dirty = True  # a torn line of an interrupted write
            return
        if not isinstance(row, dict) or not isinstance(row.get("id"), str):
            self._dirty = True
            return
        old = self.rows.get(row["id"])
        if old is not None:
            self._dirty = True
            if _rank(old) > _rank(row):
                return
        self.rows[row["id"]] = row

    def finished(self) -> set[str]:
        return {rid for rid, row in self.rows.items() if row.get("status") in FINISHED}

    def open(self, retried: set[str]) -> None:
        """Prepares appending: rows of ``retried`` ids (failed before) are dropped, the file is rewritten if
        needed, and it is opened for appending."""
        drop = {rid for rid in retried if rid in self.rows and rid not in self.finished()}
        for rid in drop:
            del self.rows[rid]
        if self._dirty or drop:
            tmp = self.path.with_name(self.path.name + ".tmp")
            with tmp.open("w", encoding="utf-8") as f:
                f.writelines(json.dumps(row) + "\n" for row in self.rows.values())
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, self.path)
            self._dirty = False
        self._file = self.path.open("a", encoding="utf-8")

    def append(self, row: dict) -> None:
        """Writes one row as one line, durably (flush + fsync)."""
        assert self._file is not None, "ResultStore.open first"
        self._file.write(json.dumps(row) + "\n")
        self._file.flush()
        os.fsync(self._file.fileno())
        self.rows[row["id"]] = row

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None


@contextlib.contextmanager
def locked(folder: Path) -> Iterator[None]:
    """An exclusive lock on ``folder`` (its file .sweep.lock) for the sweep's lifetime."""
    folder.mkdir(parents=True, exist_ok=True)
    with (folder / ".sweep.lock").open("a+") as f:
        try:
            fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise SweepError(f"--out {str(folder)!r}: another sweep is writing there") from None
        try:
            yield
        finally:
            fcntl.flock(f.fileno(), fcntl.LOCK_UN)
