"""A sweep's output folder (``--out``): checked before the cluster starts, one writer at a time, and only
the sweep's own files ever written, replaced or deleted.

Why: a sweep resumes into its folder, so the folder must say which study it holds and which files are the
sweep's. Without that, a sweep into ``make reproduce``'s ``out/`` deleted its figures, a changed sweep file
resumed into an old folder mixed two studies' rows, and a second study replaced the first one's reports.

- ``sweep.json`` (:data:`MANIFEST`) holds the sweep's name and file, ``spec_sha256`` (:func:`spec_sha256`:
  the SHA-256 of the name and the sorted run ids, and a run id hashes the run's overrides, controller, seed
  and scenario document) and ``written``, every file the sweep wrote there. A file is the sweep's if it is
  listed (or is sweep.json, the lock, or a temporary file of an atomic write).
- Before anything runs (:meth:`SweepFolder.check`): ``--out`` is not empty text, not a file or below one,
  and its nearest existing folder is writable. An ``--out`` that holds anything that is not the sweep's is
  refused unless ``force``; with ``force`` those files stay, untouched, and a file the sweep must write at a
  path the sweep does not own is refused even then. A folder of another spec is refused unless ``force``.
  A folder without sweep.json that holds only a sweep's file names (an older rrc-drake's sweep) is adopted
  with ``force``.
- ``with`` the folder: the folder is created, then locked (``.sweep.lock``, ``flock``): a second sweep into
  it is refused, and creating it is the writability probe, before the cluster starts. If the sweep ends
  having written nothing there (bad input found on the cluster, Ctrl-C before the first run), a folder it
  created is removed again.
- :meth:`SweepFolder.write_text` writes a file atomically (a temporary file, fsync, rename) after listing it
  in sweep.json, so a SIGKILL never leaves a torn report nor a file of the sweep's that sweep.json does not
  name.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import os
from pathlib import Path
from types import TracebackType

from rrc_drake.outputs import first_existing_folder
from rrc_drake.sweep.spec import Run, Sweep, SweepError

__all__ = ["LOCK", "MANIFEST", "RESULTS", "SweepFolder", "spec_sha256"]

MANIFEST = "sweep.json"
LOCK = ".sweep.lock"
RESULTS = "results.jsonl"
#: The top-level names an older rrc-drake's sweep wrote (a folder of only these may be adopted with force).
LEGACY_NAMES = frozenset(
    {RESULTS, "results.jsonl.tmp", "results.csv", "summary.md", "figures", LOCK, "bench.json"}
)
#: Suffix of the temporary files of atomic writes.
TMP_SUFFIX = ".sweep-tmp"


def spec_sha256(sweep: Sweep, runs: list[Run]) -> str:
    """The spec's hash: SHA-256 of the canonical JSON of the sweep's name and its sorted run ids."""
    key = json.dumps({"name": sweep.name, "runs": sorted(r.id for r in runs)}, separators=(",", ":"))
    return hashlib.sha256(key.encode()).hexdigest()


def _error(text: str, why: str) -> SweepError:
    return SweepError(f"--out {text!r}: {why}")


def _listing(path: Path) -> list[str]:
    """Every file and folder below ``path``, relative (folders end with /); a folder's content is listed."""
    out: list[str] = []
    for entry in sorted(path.iterdir()):
        if entry.is_dir() and not entry.is_symlink():
            inner = _listing(entry)
            out += [f"{entry.name}/{rel}" for rel in inner] if inner else [f"{entry.name}/"]
        else:
            out.append(entry.name)
    return out


class SweepFolder:
    """``--out`` of a sweep (module docstring). Construction checks the text and the path (reads only)."""

    def __init__(self, out: str | os.PathLike, force: bool = False) -> None:
        self.text, self.force = os.fspath(out), force
        if not self.text.strip():
            raise _error(self.text, "the folder name is empty; give a folder, e.g. --out out/study")
        if not self.text.isprintable():
            raise _error(self.text, "the folder name holds control characters")
        try:
            self.path = Path(self.text).expanduser().absolute()
            self._check_path()
            self.manifest = self._read_manifest()
            self.entries = _listing(self.path) if self.path.is_dir() else []
        except OSError as e:
            raise _error(self.text, f"cannot inspect it: {e.strerror or e}") from e
        self._created: list[Path] = []
        self._lock = None
        self._wrote = self._lock_existed = False

    def _check_path(self) -> None:
        path, text = self.path, self.text
        existing = first_existing_folder(path, text, _error)
        if not os.access(existing, os.W_OK | os.X_OK):
            what = "it" if existing == path else f"{str(existing)!r}"
            raise _error(text, f"cannot write into {what} (permission denied)")

    def _read_manifest(self) -> dict | None:
        file = self.path / MANIFEST
        if not file.is_file():
            return None
        try:
            manifest = json.loads(file.read_bytes().decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError):
            manifest = None
        ok = isinstance(manifest, dict) and isinstance(manifest.get("written"), list)
        if not ok or not isinstance(manifest.get("spec_sha256"), str):
            raise _error(
                self.text, f"its {MANIFEST} is not a sweep's manifest (edited?); choose another folder"
            )
        manifest["written"] = [w for w in manifest["written"] if isinstance(w, str)]
        return manifest

    # ------------------------------------------------------------------------------------------------------

    def owned(self, rel: str) -> bool:
        """Whether the file at ``rel`` (relative to --out) is the sweep's."""
        if rel in (MANIFEST, LOCK) or TMP_SUFFIX in rel.rsplit("/", 1)[-1]:
            return True
        return self.manifest is not None and rel in self.manifest["written"]

    def _legacy(self) -> bool:
        top = {e.split("/", 1)[0] for e in self.entries}
        return self.manifest is None and RESULTS in top and top <= LEGACY_NAMES

    def foreign(self) -> list[str]:
        """The entries of --out that are not the sweep's (empty folders below it are not counted)."""
        return [e for e in self.entries if not e.endswith("/") and not self.owned(e)]

    def check(self, spec: str, will_write: list[str]) -> None:
        """Refuses (SweepError) a folder of another spec, or one holding files that are not the sweep's,
        unless ``force``; and, even with ``force``, a file of ``will_write`` at a path not the sweep's."""
        previous = None if self.manifest is None else self.manifest["spec_sha256"]
        if previous not in (None, "", spec) and not self.force:  # "": no spec yet (a bench's folder)
            old = self.manifest
            raise _error(
                self.text,
                f"holds the results of another spec (sweep {old.get('name')!r} of {old.get('file')!r}, "
                f"{old.get('runs')} runs, spec {old['spec_sha256'][:12]}; this one: {spec[:12]}); give "
                "--force to run this spec there (runs in common are kept, the other rows set aside), or "
                "another folder",
            )
        if self._legacy():
            if not self.force:
                raise _error(
                    self.text,
                    f"holds a sweep's results without {MANIFEST} (an older rrc-drake's, or copied): give "
                    "--force to resume into it, or another folder",
                )
            self.manifest = {"spec_sha256": "", "written": list(self.entries)}
        foreign = self.foreign()
        if foreign and not self.force:
            shown = ", ".join(repr(e) for e in foreign[:3]) + (
                f", ... ({len(foreign)} files)" if len(foreign) > 3 else ""
            )
            raise _error(
                self.text,
                f"holds files that no sweep wrote there ({shown}); choose an empty or new folder, or give "
                "--force to write beside them (a sweep never deletes or replaces them)",
            )
        taken = [rel for rel in will_write if (self.path / rel).exists() and not self.owned(rel)]
        if taken:
            raise _error(
                self.text,
                f"{taken[0]!r} is there and no sweep wrote it; a sweep never replaces it, not even with "
                "--force: move it, or choose another folder",
            )

    def previous_spec(self) -> str | None:
        """The spec_sha256 of the sweep.json found (None: none; "": an adopted older folder)."""
        return None if self.manifest is None else self.manifest["spec_sha256"]

    # ------------------------------------------------------------------------------------------------------

    def __enter__(self) -> SweepFolder:
        missing = [p for p in [self.path, *self.path.parents] if not p.exists()]
        self._lock_existed = (self.path / LOCK).exists()
        try:
            for folder in reversed(missing):
                folder.mkdir()
                self._created.append(folder)
            lock = (self.path / LOCK).open("a+")
        except OSError as e:
            self._remove_created()
            raise _error(self.text, f"cannot write there: {e.strerror or e}") from e
        try:
            fcntl.flock(lock.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            lock.seek(0)
            holder = lock.read().strip()
            lock.close()
            who = f" (pid {holder})" if holder.isdigit() else ""
            raise _error(
                self.text, f"another sweep{who} is writing there; wait for it, or choose another folder"
            ) from None
        lock.seek(0)
        lock.truncate()
        lock.write(f"{os.getpid()}\n")
        lock.flush()
        self._lock = lock
        return self

    def __exit__(
        self, kind: type[BaseException] | None, error: BaseException | None, tb: TracebackType | None
    ) -> None:
        if self._lock is not None:
            with contextlib.suppress(OSError):
                fcntl.flock(self._lock.fileno(), fcntl.LOCK_UN)
            self._lock.close()
            self._lock = None
        if not self._wrote and not self._lock_existed:  # nothing of the sweep's there: leave nothing behind
            with contextlib.suppress(OSError):
                (self.path / LOCK).unlink()
            self._remove_created()

    def _remove_created(self) -> None:
        for folder in reversed(self._created):  # deepest first; only if empty
            with contextlib.suppress(OSError):
                folder.rmdir()
        self._created.clear()

    # ------------------------------------------------------------------------------------------------------

    def claim(
        self, rels: list[str], spec: str | None = None, sweep: Sweep | None = None, runs: int = 0
    ) -> None:
        """Lists ``rels`` in sweep.json (written atomically), with the spec when given, before they are
        written; refuses a path that is there and not the sweep's."""
        for rel in rels:
            if (self.path / rel).exists() and not self.owned(rel):
                raise _error(self.text, f"{rel!r} is there and no sweep wrote it; a sweep never replaces it")
        manifest = dict(self.manifest or {"spec_sha256": "", "written": []})
        if spec is not None and sweep is not None:
            manifest.update(format=1, name=sweep.name, file=str(sweep.path), spec_sha256=spec, runs=runs)
        new = [rel for rel in rels if rel not in manifest["written"]]
        if new or manifest != self.manifest:
            manifest["written"] = [*manifest["written"], *new]
            self._atomic(MANIFEST, json.dumps(manifest, indent=2) + "\n")
            self.manifest = manifest
        self._wrote = True

    def _atomic(self, rel: str, text: str) -> None:
        target = self.path / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        tmp = target.with_name(target.name + TMP_SUFFIX)
        with tmp.open("w", encoding="utf-8", newline="") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, target)

    def write_text(self, rel: str, text: str) -> None:
        """Writes the file ``rel`` atomically (listed in sweep.json first)."""
        self.claim([rel])
        self._atomic(rel, text)

    def write_with(self, rel: str, write) -> None:
        """``write(path)`` into a temporary file, then renamed to ``rel`` (listed in sweep.json first)."""
        self.claim([rel])
        target = self.path / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        tmp = target.with_name(target.stem + TMP_SUFFIX + target.suffix)  # the suffix picks the format
        try:
            write(tmp)
            if tmp.exists():  # (a figure without any metric to draw is not written)
                os.replace(tmp, target)
        finally:
            with contextlib.suppress(OSError):
                tmp.unlink()

    def remove(self, rel: str) -> None:
        """Deletes the file ``rel`` if it is the sweep's (else leaves it), and unlists it."""
        if not self.owned(rel) or self.manifest is None:
            return
        with contextlib.suppress(FileNotFoundError):
            (self.path / rel).unlink()
        self.manifest = {**self.manifest, "written": [w for w in self.manifest["written"] if w != rel]}
        self._atomic(MANIFEST, json.dumps(self.manifest, indent=2) + "\n")

    def owned_files(self, prefix: str) -> list[str]:
        """The sweep's files below ``prefix`` (e.g. "figures/")."""
        return [w for w in (self.manifest or {}).get("written", []) if w.startswith(prefix)]
