"""Drake's parser warnings about a model, collected once per model file and said in words.

Drake's parser warns once per element (each joint's friction, each transmission's reduction), and every
plant of the arm is parsed anew (the validation probe, the simulated plant, each controller plant). Here
every parse runs with the warnings captured instead of printed; the first parse of a file keeps them, as
one line per kind with what it means for the simulation (:func:`summarize`), for the run's report
(``ArmAndWall.model_notes``, ``model_notes`` in metrics.json).
"""

import logging
import re
from collections import Counter, defaultdict
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TypeVar

T = TypeVar("T")

#: file (resolved) → its notes, from the first parse of it in this process.
_NOTES: dict[str, tuple[str, ...]] = {}


class _Collect(logging.Filter):
    """Keeps the messages of Drake's logger and drops them from the output (a logger filter)."""

    def __init__(self) -> None:
        super().__init__()
        self.messages: list[str] = []

    def filter(self, record: logging.LogRecord) -> bool:
        if record.levelno >= logging.ERROR:
            return True  # errors stay visible
        self.messages.append(record.getMessage())
        return False


#: The loggers whose messages about a parse become its notes: Drake's, and the one on which
#: :mod:`.model_geometry` says what it filtered out of the model's text (its ``NOTES_LOGGER``).
_LOGGERS = ("drake", "rrc_drake.model_text")


@contextmanager
def _captured() -> Iterator[list[str]]:
    loggers, collect = [logging.getLogger(name) for name in _LOGGERS], _Collect()
    for logger in loggers:
        logger.addFilter(collect)
    try:
        yield collect.messages
    finally:
        for logger in loggers:
            logger.removeFilter(collect)


def parse_once(path: Path, parse: Callable[[], T]) -> T:
    """Runs ``parse`` (a parse of the model file ``path``) with Drake's warnings captured; the first
    successful parse of ``path`` keeps their summary (:func:`notes_for`)."""
    with _captured() as messages:
        result = parse()
    _NOTES.setdefault(str(Path(path).resolve()), tuple(summarize(messages)))
    return result


def notes_for(path: Path) -> tuple[str, ...] | None:
    """The summary kept for the model file ``path``, or None if it has not been parsed in this process."""
    return _NOTES.get(str(Path(path).resolve()))


def _text(message: str) -> str:
    """A warning without its "file:line: warning: " prefix, on one line."""
    text = re.sub(r"^.*?:\d+: (warning|error): ", "", message.strip())
    return " ".join(text.split())


def _plural(count: int, word: str) -> str:
    return f"{count} {word}" if count == 1 else f"{count} {word}s"


#: (pattern, sentence(count, the pattern's first groups)) per kind; the sentence says what it means here.
_KINDS: tuple[tuple[str, Callable[[int, list[str]], str]], ...] = (
    (
        r"non-zero value for the 'friction' attribute",
        lambda n, _: (
            f"joint friction of {_plural(n, 'joint')} is not simulated (Drake's continuous plant has none)"
        ),
    ),
    (
        r"mechanicalReduction element with a value '([^']*)'",
        lambda n, values: (
            f"mechanicalReduction ({', '.join(sorted(set(values)))}) of "
            f"{_plural(n, 'transmission')} ignored: rotor inertia not reflected "
            "(plant.reflected_inertia gives it)"
        ),
    ),
    (
        r"Skipping transmission since it's attached to a fixed joint",
        lambda n, _: f"{_plural(n, 'transmission')} on fixed joints skipped (no joint to drive)",
    ),
    (
        r"<transmission> has a type that isn't 'SimpleTransmission'",
        lambda n, _: (
            f"{_plural(n, 'transmission')} of a type other than SimpleTransmission ignored "
            "(their joints get an actuator with the model's effort limit)"
        ),
    ),
    (
        r"The tag '([^']*)' found as a child of '([^']*)' is currently unsupported",
        None,  # one line per tag: below
    ),
    (
        r"While parsing inertia matrix",
        lambda n, _: (
            f"{_plural(n, 'link inertia')} fail Drake's physical-validity test "
            "(kept as given; check the model's <inertia>)"
        ),
    ),
)


def summarize(messages: list[str]) -> list[str]:
    """One line per kind of warning, with its count and what it means for the simulation; a warning of no
    known kind is kept in Drake's words with its count."""
    counts: Counter[str] = Counter()
    groups: defaultdict[str, list[str]] = defaultdict(list)
    sentences: dict[str, Callable[[int, list[str]], str]] = {}
    for message in messages:
        text = _text(message)
        for pattern, sentence in _KINDS:
            match = re.search(pattern, text)
            if match is None:
                continue
            if sentence is None:  # an unsupported tag: one kind per (tag, parent)
                tag, parent = match.groups()
                key = f"tag {tag} {parent}"
                sentences[key] = lambda n, _, t=tag, p=parent: (
                    f"<{t}> of {_plural(n, p)} ignored (Drake does not read it)"
                )
            else:
                key = pattern
                sentences[key] = sentence
                groups[key].extend(match.groups())
            break
        else:
            key = text
            sentences[key] = lambda n, _, t=text: t if n == 1 else f"{t} ({n}×)"
        counts[key] += 1
    return [sentences[key](count, groups[key]) for key, count in counts.items()]
