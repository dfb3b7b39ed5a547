"""What the command line says: the exit statuses (once, for every command) and one-line messages.

Exit status, each with at most one line on stderr (no traceback), except for bad input (2), which has one
line per problem found (up to 20):

- 0: every run completed; the outputs are in ``--out``.
- 1: a run failed for a reason outside its input (the disk is full, the folder vanished).
- 2: bad input, before anything runs or is written (each line names the field and what is expected).
- 3: a run diverged (the runtime monitor stopped it), or a robot-path stop.
- 4: every run ended as documented, but a bound of a scenario's ``acceptance`` fails.
- 130: interrupted (Ctrl-C).
"""

from __future__ import annotations

import argparse
import contextlib
import signal
import threading
from collections.abc import Iterator
from typing import NoReturn

#: Exit statuses (module docstring).
EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_DIVERGED, EXIT_INTERRUPTED = 0, 1, 2, 3, 130


EXIT_BOUNDS_FAILED = 4


class UsageError(Exception):
    """A command line that argparse rejects; the message is argparse's."""


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line (raised as :class:`UsageError`), not usage + message."""

    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{message} (see {self.prog} --help)")


def one_line(text: str) -> str:
    """``text`` as one line: line breaks and other control characters (from a value quoted in a message)
    escaped."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def first_line(e: BaseException) -> str:
    """The first line of an exception's message (its type's name if it has none): a one-line report."""
    text = str(e).strip()
    return text.splitlines()[0] if text else type(e).__name__


def shown(v) -> str:
    """A vector as ``[a, b, c]`` with 6 significant digits, as messages quote it."""
    return "[" + ", ".join(f"{float(x):.6g}" for x in v) + "]"


class Terminated(KeyboardInterrupt):
    """SIGTERM (``kill``, ``timeout``, SLURM), raised in the main thread as an interrupt: the command stops
    as after Ctrl-C (exit 130, its clean-up done: outputs left untouched, zero torque commanded)."""


@contextlib.contextmanager
def sigterm_as_interrupt(exception: type[BaseException] = Terminated) -> Iterator[None]:
    """While inside, SIGTERM raises ``exception`` (a KeyboardInterrupt) in the main thread."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        raise exception()

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
