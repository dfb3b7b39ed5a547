"""The errors a scenario is refused with: one line per problem, each naming the dotted field
(``controllers.proposed.position.K_pp.k1``) and what is expected; :class:`ErrorCollector` gathers every
problem of a stage, so a user sees them all at once."""

from __future__ import annotations

from contextlib import contextmanager

#: The most input errors reported at once.
MAX_ERRORS = 20


class ScenarioError(ValueError):
    """A scenario that cannot be run; each message names the field.

    ``messages``: one line per problem (validation collects several, :class:`ErrorCollector`); ``str()``
    joins them with "; ".
    """

    def __init__(self, *messages: str) -> None:
        self.messages = [str(m) for m in messages] or ["bad scenario"]
        super().__init__("; ".join(self.messages))


class ErrorCollector:
    """The problems of a scenario, collected so that all of them are reported at once (up to
    :data:`MAX_ERRORS`, each once).

    ``with errors.check(): ...`` records a :class:`ScenarioError` raised in the block and goes on after
    it: the statements of one block depend on each other, the blocks do not.
    """

    def __init__(self) -> None:
        self.messages: list[str] = []

    def add(self, *messages: str) -> None:
        self.messages += [m for m in messages if m not in self.messages]

    @contextmanager
    def check(self):
        try:
            yield
        except ScenarioError as e:
            self.add(*e.messages)

    @property
    def ok(self) -> bool:
        return not self.messages

    def raise_if_any(self) -> None:
        """Raises one :class:`ScenarioError` with every message (the first :data:`MAX_ERRORS`)."""
        if not self.messages:
            return
        shown = self.messages[:MAX_ERRORS]
        if len(self.messages) > MAX_ERRORS:
            shown[-1] += f" (and {len(self.messages) - MAX_ERRORS} more problems)"
        raise ScenarioError(*shown)
