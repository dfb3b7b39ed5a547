"""Output folders that are either complete or untouched: staged beside ``--out``, moved into place at the end.

Why: a run writes many files (metrics, figures, diagrams, logs) over minutes. Written in place, an
interrupted or failed run left a folder that looked complete, and a rerun into a folder with earlier results
mixed stale and new files. Here every run writes into a fresh hidden folder beside ``--out``
(``.NAME.partial-XXXX``, on the same file system) and renames it to ``--out`` when everything is written:

- ``--out`` is checked before anything runs (:class:`OutputFolder`): not empty text, not a file, not below a
  file, not the current folder or one that holds it, and its parent writable. A folder that holds earlier
  results (any non-empty folder) is refused unless ``force``; then it is replaced whole, and only if it holds
  nothing but what rrc-drake writes (:data:`OUTPUT_NAMES`), so ``--force`` can never delete someone's files.
- With ``force`` the old folder is first renamed aside, the new one renamed into place, then the old one
  deleted: at every instant ``--out`` is either the old results or the new ones, never a mixture.
- A run that fails or is interrupted (Ctrl-C) leaves nothing: the partial folder is deleted, ``--out`` keeps
  what it had. If the partial folder cannot be deleted, it is kept with a file ``STATUS`` saying
  ``status: interrupted`` (or ``status: failed``), and its name says it is partial.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import tempfile
import threading
import uuid
from collections.abc import Iterator
from pathlib import Path
from types import TracebackType

__all__ = ["OUTPUT_NAMES", "OutputError", "OutputFolder"]

#: Everything rrc-drake writes into an output folder (reproduce, simulate, bench).
OUTPUT_NAMES = frozenset(
    {
        "metrics.json",
        "metrics.md",
        "figures",
        "diagrams",
        "logs",
        "animations",
        "bench.json",
        "models",
        "STATUS",
    }
)


class OutputError(ValueError):
    """An ``--out`` that cannot be used; the message names it and says why."""


def _error(text: str, why: str) -> OutputError:
    return OutputError(f"--out {text!r}: {why}")


def first_existing_folder(path: Path, text: str, error) -> Path:
    """The nearest of ``path`` and its parents that exists; ``error(text, why)`` is raised where ``path`` or a
    parent is a file (shared by ``--out`` here and a sweep's ``--out``, :mod:`rrc_drake.sweep.folder`)."""
    for ancestor in [path, *path.parents]:
        if ancestor.exists() and not ancestor.is_dir():
            if ancestor == path:
                raise error(text, "is a file, not a folder")
            raise error(text, f"is below {str(ancestor)!r}, which is a file, not a folder")
    return next(p for p in [path, *path.parents] if p.exists())


class OutputFolder:
    """``--out``, checked on construction (nothing is written); ``with`` it for the staging folder.

    Usage::

        target = OutputFolder(args.out, force=args.force)  # bad --out: OutputError, before anything runs
        ...                                                # check the inputs
        with target as stage:                              # a fresh folder beside --out
            write everything into stage                    # on success: renamed to --out

    Raises:
        OutputError: naming ``--out``, for every problem (module docstring).
    """

    def __init__(self, out: str | os.PathLike, force: bool = False) -> None:
        self.text = os.fspath(out)
        self.force = force
        if not self.text.strip():
            raise _error(self.text, "the folder name is empty; give a folder, e.g. --out out")
        try:
            self.path = Path(self.text).expanduser().resolve()
            self._check()
        except OSError as e:
            raise _error(self.text, f"cannot inspect it: {e.strerror or e}") from e
        self._stage: Path | None = None
        self._created: list[Path] = []

    def _check(self) -> None:
        path, text = self.path, self.text
        if path.parent == path:
            raise _error(text, "is the root folder; write the outputs into a folder of their own")
        cwd = Path.cwd().resolve()
        if path == cwd or path in cwd.parents:
            raise _error(
                text, "is the current folder or holds it; write the outputs into a folder of their own"
            )
        existing = first_existing_folder(path, text, _error)
        if existing != path and not os.access(existing, os.W_OK | os.X_OK):
            raise _error(text, f"cannot create folders in {str(existing)!r} (permission denied)")
        if path.exists():
            if not os.access(path.parent, os.W_OK | os.X_OK):
                raise _error(text, f"cannot replace it: {str(path.parent)!r} is not writable")
            entries = sorted(os.listdir(path))
            if entries and not self.force:
                raise _error(text, "holds earlier results; give --force to replace it, or another folder")
            foreign = [e for e in entries if e not in OUTPUT_NAMES]
            if foreign:
                shown = ", ".join(repr(e) for e in foreign[:3]) + (", ..." if len(foreign) > 3 else "")
                raise _error(
                    text,
                    f"holds files that rrc-drake does not write ({shown}); --force replaces only an earlier "
                    "output folder: choose another folder",
                )

    # ------------------------------------------------------------------------------------------------------
    # Staging
    # ------------------------------------------------------------------------------------------------------

    def __enter__(self) -> Path:
        """Creates the missing parents and the staging folder beside ``--out``; returns the staging folder."""
        missing = [p for p in [self.path.parent, *self.path.parent.parents] if not p.exists()]
        try:
            for folder in reversed(missing):
                folder.mkdir()
                self._created.append(folder)
            self._stage = Path(tempfile.mkdtemp(dir=self.path.parent, prefix=f".{self.path.name}.partial-"))
        except OSError as e:
            self._remove_created()
            raise _error(
                self.text, f"cannot create a folder in {str(self.path.parent)!r}: {e.strerror or e}"
            ) from e
        return self._stage

    def __exit__(
        self, kind: type[BaseException] | None, error: BaseException | None, tb: TracebackType | None
    ) -> None:
        with _uninterrupted():
            if kind is not None:
                self._discard("interrupted" if issubclass(kind, KeyboardInterrupt) else "failed")
                return
            try:
                self._commit()
            except OutputError:
                raise  # --out was filled during the run: the staged outputs are kept, the message says where
            except BaseException:
                self._discard("failed")
                raise

    def _commit(self) -> None:
        stage, path = self._stage, self.path
        assert stage is not None
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(stage, 0o777 & ~umask)  # mkdtemp's folder is private (0700); an output folder is not
        if path.exists() and os.listdir(path):
            if not self.force:  # filled by someone else while this run ran
                raise _error(
                    self.text, f"was filled during the run; this run's outputs are in {str(stage)!r}"
                )
            aside = path.parent / f".{path.name}.old-{uuid.uuid4().hex[:8]}"
            os.rename(path, aside)
            try:
                os.rename(stage, path)
            except OSError:
                os.rename(aside, path)
                raise
            shutil.rmtree(aside, ignore_errors=True)
        else:
            os.replace(stage, path)  # onto nothing, or onto an empty folder
        self._stage = None

    def _discard(self, status: str) -> None:
        stage = self._stage
        if stage is None:
            return
        shutil.rmtree(stage, ignore_errors=True)
        if stage.exists():  # could not be deleted: say what it is
            with contextlib.suppress(OSError):
                (stage / "STATUS").write_text(f"status: {status}\n")
        else:
            self._remove_created()
        self._stage = None

    def _remove_created(self) -> None:
        for folder in reversed(self._created):  # deepest first; only if still empty
            with contextlib.suppress(OSError):
                folder.rmdir()
        self._created.clear()


@contextlib.contextmanager
def _uninterrupted() -> Iterator[None]:
    """Ctrl-C is ignored while the block runs (the commit or the clean-up must not stop half-way)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
