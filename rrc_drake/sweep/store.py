"""results.jsonl: one JSON object per finished run, appended as each run finishes; the sweep's memory.

Every row is written with one ``write`` of a whole line, flushed and fsync'ed before the next result is
taken, so a sweep killed at any moment (SIGKILL, a lost node) loses no finished run; at worst the last line
is torn. On start the file is read back as bytes, line by line (:meth:`ResultStore.load`):

- a torn last line (no line end), a line that is not UTF-8 or not JSON, and a row that lacks a key or has
  one of the wrong kind (:func:`row_problem`, e.g. a hand-edited row without ``overrides``) are not used:
  their runs are redone, and the lines are moved to ``results.rejected.jsonl`` (:data:`REJECTED`) as they
  were, so nothing is lost;
- each id is kept once (a finished row, "complete" or "diverged", over a "failed" one; else the last).

Before appending, the file is rewritten (a temporary file, fsync'ed, renamed over it) if any of that changed
anything, if failed runs are about to be retried, or if rows of another spec are set aside; so after a
resume every run id appears exactly once.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

__all__ = ["FINISHED", "REJECTED", "ROW_KEYS", "ResultStore", "row_problem"]

#: Statuses of a run that a rerun skips.
FINISHED = ("complete", "diverged")
#: Every status a row may have.
STATUSES = (*FINISHED, "failed")
#: The keys of a results.jsonl row.
ROW_KEYS = ("id", "scenario", "overrides", "controller", "seed", "status", "metrics", "error", "wall_time_s")
#: Where lines of results.jsonl that are not rows go (relative to the folder).
REJECTED = "results.rejected.jsonl"
_ID = re.compile(r"[0-9a-f]{16}")


def _rank(row: dict) -> int:
    return 1 if row.get("status") in FINISHED else 0


def row_problem(row: object) -> str | None:
    """None if ``row`` is a results.jsonl row the sweep can use, else what is wrong with it (a few words)."""
    if not isinstance(row, dict):
        return "not a JSON object"
    if not isinstance(row.get("id"), str) or not _ID.fullmatch(row["id"]):
        return "no 'id' of 16 hex digits"
    kinds = {"overrides": dict, "controller": str, "status": str}
    for key, kind in kinds.items():
        if key not in row:
            return f"no {key!r}"
        if not isinstance(row[key], kind):
            return f"{key!r} is not a {'mapping' if kind is dict else 'string'}"
    if row["status"] not in STATUSES:
        return f"status {row['status']!r} is not one of {', '.join(STATUSES)}"
    if row.get("metrics") is not None and not isinstance(row["metrics"], dict):
        return "'metrics' is not a mapping"
    return None


class ResultStore:
    """The rows of ``folder``/results.jsonl (:meth:`load`), and appending to it (:meth:`append`)."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.path = folder / "results.jsonl"
        self.rows: dict[str, dict] = {}
        #: (line number, what is wrong, the line's bytes) of every line not used.
        self.rejected: list[tuple[int, str, bytes]] = []
        self._dirty = False
        self._file = None

    def load(self) -> dict[str, dict]:
        """The rows by id (see the module docstring); nothing is written."""
        self.rows, self.rejected, self._dirty = {}, [], False
        if not self.path.exists():
            return self.rows
        data = self.path.read_bytes()
        lines = data.split(b"\n")
        torn = lines.pop()  # after the last line end: b"" unless the last write was torn
        for number, line in enumerate(lines, start=1):
            if line.strip():
                self._add(number, line)
        if torn.strip():
            self._reject(len(lines) + 1, "torn (no line end: an interrupted write)", torn)
        elif torn:
            self._dirty = True
        return self.rows

    def _reject(self, number: int, why: str, line: bytes) -> None:
        self.rejected.append((number, why, line))
        self._dirty = True

    def _add(self, number: int, line: bytes) -> None:
        try:
            row = json.loads(line.decode("utf-8"))
        except UnicodeDecodeError as e:
            self._reject(number, f"not UTF-8 text (byte {e.start} of the line)", line)
            return
        except json.JSONDecodeError:
            self._reject(number, "not a JSON object (a torn or edited line)", line)
            return
        problem = row_problem(row)
        if problem is not None:
            self._reject(number, problem, line)
            return
        old = self.rows.get(row["id"])
        if old is not None:
            self._dirty = True
            if _rank(old) > _rank(row):
                return
        self.rows[row["id"]] = row

    def finished(self) -> set[str]:
        return {rid for rid, row in self.rows.items() if row.get("status") in FINISHED}

    def note(self) -> str | None:
        """One line on the lines not used, for stderr (None: every line was a row)."""
        if not self.rejected:
            return None
        number, why, _ = self.rejected[0]
        more = f" and {len(self.rejected) - 1} more" if len(self.rejected) > 1 else ""
        return (
            f"{self.path}: line {number} ({why}){more} not used; moved to {REJECTED}, their runs are redone"
        )

    def open(self, retried: set[str], set_aside: tuple[set[str], Path] | None = None) -> None:
        """Prepares appending: rows of ``retried`` ids (failed before) are dropped; with ``set_aside`` =
        (ids to keep, file), the rows of other ids are moved to that file; rejected lines are moved to
        :data:`REJECTED`; the file is rewritten if needed, and opened for appending."""
        drop = {rid for rid in retried if rid in self.rows and rid not in self.finished()}
        for rid in drop:
            del self.rows[rid]
        if set_aside is not None:
            keep, aside = set_aside
            other = [row for rid, row in self.rows.items() if rid not in keep]
            if other:
                _append_durably(aside, b"".join(json.dumps(row).encode() + b"\n" for row in other))
                self.rows = {rid: row for rid, row in self.rows.items() if rid in keep}
                self._dirty = True
        if self.rejected:
            _append_durably(self.folder / REJECTED, b"".join(line + b"\n" for _, _, line in self.rejected))
        if self._dirty or drop:
            tmp = self.path.with_name(self.path.name + ".sweep-tmp")
            with tmp.open("w", encoding="utf-8") as f:
                f.writelines(json.dumps(row) + "\n" for row in self.rows.values())
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, self.path)
            self._dirty = False
        self.rejected = []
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


def _append_durably(path: Path, data: bytes) -> None:
    with path.open("ab") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
