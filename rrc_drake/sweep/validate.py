"""Every run's scenario is checked before the first run starts, as ``rrc-drake simulate`` checks its file.

The checks (:func:`check_scenario_text`) run wherever ``mapper`` runs them: in this process for
``--dry-run``, on the cluster's workers otherwise. A failing run is explained by leaving its overrides out
one at a time (:func:`explain`): the one whose removal makes the scenario valid is named, with where the
sweep file sets it, e.g. ``sweep grid 'plant.wall.stifness' = 5000.0: scenario: plant.wall.stifness:
unknown key; plant.wall has stiffness, point, normal, ...``.
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable, Iterable

from rrc_drake.sweep.spec import (
    SCENARIO_KEY,
    SEED_FIELD,
    Documents,
    Run,
    Sweep,
    SweepError,
    dump_document,
    key_source,
)

__all__ = ["check_scenario_text", "explain", "texts_to_check", "validate_runs"]

Mapper = Callable[[Callable[[str], str | None], list[str]], Iterable[str | None]]


def check_scenario_text(text: str) -> str | None:
    """None if the scenario YAML text passes the checks made before a run (``LoadChecked``, as
    ``rrc-drake simulate`` runs them, without the stability check), else the one-line reason (line numbers
    of the generated text left out)."""
    from rrc_drake.checks.input import LoadChecked
    from rrc_drake.scenario.loading import ReadScenario

    try:
        LoadChecked(ReadScenario(data=text), stability=False)
    except Exception as e:  # ScenarioError, or anything else that would stop the run before it starts
        lines = str(e).strip().splitlines()
        message = lines[0] if lines else type(e).__name__
        return re.sub(r" \(line \d+\)", "", message)
    return None


def texts_to_check(runs: list[Run], seeds: list[int]) -> dict[str, Run]:
    """The distinct scenario texts to check, with a run of each. A seed only sets one integer field, so each
    grid point and case is checked with the first seed, and every seed with the first point."""
    first_point = runs[0].overrides if runs else None
    texts: dict[str, Run] = {}
    for run in runs:
        if run.seed is None or run.seed == seeds[0] or run.overrides == first_point:
            texts.setdefault(run.yaml, run)
    return texts


def _value(value) -> str:
    return json.dumps(value, ensure_ascii=False, default=str)


def explain(sweep: Sweep, run: Run, error: str, documents: Documents | None = None) -> str:
    """The message for a run whose scenario fails: the override at fault (the one whose removal makes the
    scenario valid), else the scenario file itself, else the whole combination."""
    documents = documents or Documents(sweep)
    keys = [k for k in run.overrides if k != SCENARIO_KEY] + ([SEED_FIELD] if run.seed is not None else [])
    for key in keys:
        rest = {k: v for k, v in run.overrides.items() if k != key}
        seed = None if key == SEED_FIELD else run.seed
        if check_scenario_text(dump_document(documents.document(run.source, rest, seed)[1])) is None:
            value = run.seed if key == SEED_FIELD else run.overrides[key]
            return f"sweep {key_source(sweep, run.source, key)} {key!r} = {_value(value)}: {error}"
    only_file = {k: v for k, v in run.overrides.items() if k == SCENARIO_KEY}
    if check_scenario_text(dump_document(documents.document(run.source, only_file)[1])) is not None:
        return f"sweep scenario {run.overrides.get(SCENARIO_KEY, sweep.scenario)!r}: {error}"
    seed = f", seed {run.seed}" if run.seed is not None else ""
    return f"sweep {run.source} {_value(run.overrides)}{seed}: {error}"


def validate_runs(sweep: Sweep, runs: list[Run], mapper: Mapper = map) -> None:
    """Checks the scenario of every run (see :func:`texts_to_check`); raises :class:`SweepError` for the
    first that fails, naming the override at fault (:func:`explain`)."""
    texts = texts_to_check(runs, sweep.seeds)
    errors = list(mapper(check_scenario_text, list(texts)))
    for run, error in zip(texts.values(), errors, strict=True):
        if error is not None:
            raise SweepError(explain(sweep, run, error))
