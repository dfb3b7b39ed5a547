"""Sweep files and their expansion into runs: overrides of the scenario document, ids, run parameters.

A run is (overrides, controller, seed). Its scenario is the scenario file's YAML document with the
overrides set at their dotted paths (:func:`set_dotted`), dumped back to YAML text: that text, the
controller's name and the seed are all a worker receives. The id hashes what determines the run, so the same
sweep expands to the same ids on every machine and every rerun (:func:`run_id`).
"""

import copy
import dataclasses
import hashlib
import itertools
import json
import math
import re
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from rrc_drake.console import first_line
from rrc_drake.scenario.strict_yaml import (
    StrictYamlError,
    check_document,
    check_expansion,
    compose,
    read_yaml_text,
)

__all__ = [
    "MAX_RUNS_CEILING",
    "MAX_SWEEP_FILE_BYTES",
    "SCENARIO_KEY",
    "SEED_FIELD",
    "Run",
    "Sweep",
    "SweepError",
    "SweepFailedError",
    "SweepInterruptedError",
    "SweepTerminated",
    "dump_document",
    "expand",
    "load_sweep",
    "load_yaml",
    "run_id",
    "set_dotted",
]

#: The scenario field that a sweep's ``seeds`` set (the sensors' random generator).
SEED_FIELD = "sensors.seed"
#: An override key that is not a scenario field: it picks another scenario file (relative to the sweep file).
SCENARIO_KEY = "scenario"
#: The largest sweep file read [bytes]. A sweep file is a few kB (a grid of 10 000 values takes about 70 kB);
#: the bound keeps reading and checking one under a second (scenario files: strict_yaml.MAX_FILE_BYTES).
MAX_SWEEP_FILE_BYTES = 256_000
#: The largest value of the sweep field ``max_runs``.
MAX_RUNS_CEILING = 1_000_000


class SweepError(ValueError):
    """A sweep that cannot run; the one-line message names the sweep field (and override) at fault."""


class SweepInterruptedError(Exception):
    """Ctrl-C or SIGTERM during a sweep; the message says what was recorded and how to resume."""


class SweepTerminated(KeyboardInterrupt):
    """SIGTERM (``timeout``, SLURM's end of a job), handled as Ctrl-C is."""


class SweepFailedError(RuntimeError):
    """A failure outside the input (no scheduler answers, no worker joins, the disk): exit 1, one line."""


class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader, refusing duplicated keys and reading ``5e3`` as a number (as Drake does)."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict:
        seen: set[str] = set()
        for key, _ in node.value:
            if key.tag == "tag:yaml.org,2002:merge":
                continue
            if key.value in seen:
                raise SweepError(f"the key {key.value!r} appears twice (line {key.start_mark.line + 1})")
            seen.add(key.value)
        return super().construct_mapping(node, deep=deep)


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:\d+(?:\.\d*)?|\.\d+)[eE][-+]?\d+$"),
    list("-+0123456789."),
)


def load_yaml(text: str, what: str) -> Any:
    """The YAML document of ``text`` (see :class:`_Loader`); errors name ``what``."""
    try:
        return yaml.load(text, Loader=_Loader)
    except SweepError as e:
        raise SweepError(f"{what}: {e}") from e
    except yaml.YAMLError as e:
        raise SweepError(f"{what}: malformed YAML: {str(e).strip().splitlines()[0]}") from e


def dump_document(doc: Any) -> str:
    """YAML text of a document, keys in their order (the controllers' order matters), floats exact."""
    return yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, allow_unicode=True, width=1000)


@dataclass
class SweepFields:
    """The fields of a sweep file, the schema that strict_yaml.check_document checks it against.

    Attributes:
        name: the study's name (titles of summary.md and the figures).
        scenario: the scenario YAML file, relative to the sweep file.
        controllers: the scenario's controllers to run (empty: all of them).
        seeds: values of ``sensors.seed``; every grid point and case runs once per seed (empty: no seed).
        max_runs: the most runs the sweep may have (checked before anything is expanded or run); at most
            :data:`MAX_RUNS_CEILING`.
        scheduler_timeout_s: how long ``--scheduler`` may take to answer [s], (0, 3600].
        grid, cases, overrides: free-form (any YAML values under string keys; checked by :func:`load_sweep`).
    """

    name: str = ""
    scenario: str = ""
    controllers: list[str] = field(default_factory=list)
    seeds: list[int] = field(default_factory=list)
    max_runs: int = 10_000
    scheduler_timeout_s: float = 30.0
    grid: dict[str, Any] = field(default_factory=dict)
    cases: list[dict[str, Any]] = field(default_factory=list)
    overrides: dict[str, Any] = field(default_factory=dict)


#: The free-form fields (any YAML values): dotted field → list of values; lists of overrides; overrides.
FREE_FORM = ("grid", "cases", "overrides")


@dataclass
class Sweep:
    """A loaded sweep file (:func:`load_sweep`); see the package docstring for the format."""

    name: str
    path: Path
    scenario: str
    controllers: list[str] = field(default_factory=list)
    seeds: list[int] = field(default_factory=list)
    grid: dict[str, list] = field(default_factory=dict)
    cases: list[dict[str, Any]] = field(default_factory=list)
    overrides: dict[str, Any] = field(default_factory=dict)
    max_runs: int = 10_000
    scheduler_timeout_s: float = 30.0


@dataclass(frozen=True)
class Run:
    """One run of a sweep: what the row records and what the worker gets.

    Attributes:
        id: :func:`run_id`.
        overrides: every override of the run (the sweep's ``overrides``, then its grid point or case).
        controller, seed: the controller to run and the seed (None without ``seeds``).
        source: where its overrides come from ("grid", "cases[2]"), for messages.
        scenario_file: the scenario file it starts from.
        scenario_name: the scenario's ``name`` after the overrides.
        yaml: the scenario's YAML text after the overrides (and the seed).
    """

    id: str
    overrides: dict[str, Any]
    controller: str
    seed: int | None
    source: str
    scenario_file: Path
    scenario_name: str
    yaml: str = dataclasses.field(repr=False)


def _canonical(value: Any) -> str:
    return json.dumps(value, sort_keys=True, separators=(",", ":"), ensure_ascii=True, default=str)


def run_id(overrides: dict, controller: str, seed: int | None, scenario_sha256: str) -> str:
    """The first 16 hex digits of the SHA-256 of the canonical JSON of the run's overrides, controller, seed
    and the scenario document it starts from (so an edited scenario file gives new runs; comments do not)."""
    key = {"controller": controller, "overrides": overrides, "scenario": scenario_sha256, "seed": seed}
    return hashlib.sha256(_canonical(key).encode()).hexdigest()[:16]


_INDEX = re.compile(r"-?\d+")


def _step(node: Any, part: str, path: str) -> Any:
    """The child ``part`` of ``node``: a mapping's key or a list's index."""
    if isinstance(node, list):
        if not _INDEX.fullmatch(part) or not -len(node) <= int(part) < len(node):
            raise SweepError(f"{path!r}: {part!r} is not an index of a list of {len(node)} entries")
        return node[int(part)]
    if not isinstance(node, dict):
        raise SweepError(f"{path!r}: cannot set a field inside the value {node!r}")
    return node[part]


def _default_at(schema: type | None, parts: list[str]) -> Any:
    """The default value of the dataclass ``schema``'s field at the dotted path ``parts`` (None: unknown)."""
    tp, value = schema, None
    for part in parts:
        if not (isinstance(tp, type) and dataclasses.is_dataclass(tp)):
            return None
        found = {f.name: f for f in dataclasses.fields(tp)}.get(part)
        if found is None:
            return None
        if found.default is not dataclasses.MISSING:
            value = found.default
        elif found.default_factory is not dataclasses.MISSING:
            value = found.default_factory()
        tp = typing.get_type_hints(tp).get(part)
    return value


def set_dotted(doc: dict, path: str, value: Any, schema: type | None = None) -> None:
    """Sets ``doc[a][b][c] = value`` for ``path`` "a.b.c"; ``value`` is copied. Mappings on the way are
    created as needed; a part that meets a list is an index (``plant.gravity.1``). A missing list that is
    indexed starts as ``schema``'s default (a dataclass, e.g. Scenario: plant.gravity = [0, -9.81, 0])."""
    parts = path.split(".")
    if not path or any(not p for p in parts):
        raise SweepError(f"{path!r}: not a dotted field name (e.g. plant.wall.stiffness)")
    node = doc
    for i, part in enumerate(parts[:-1]):
        if isinstance(node, dict) and node.get(part) is None:
            default = _default_at(schema, parts[: i + 1]) if _INDEX.fullmatch(parts[i + 1]) else None
            scalars = isinstance(default, list) and all(isinstance(v, (int, float, str)) for v in default)
            node[part] = list(default) if scalars else {}
        node = _step(node, part, path)
    last = parts[-1]
    if isinstance(node, list):
        _step(node, last, path)  # checks the index
        node[int(last)] = copy.deepcopy(value)
    elif isinstance(node, dict):
        node[last] = copy.deepcopy(value)
    else:
        raise SweepError(f"{path!r}: cannot set a field inside the value {node!r}")


def _read_text(path: Path, what: str, max_bytes: int | None = None) -> str:
    """The file's UTF-8 text (strict_yaml.read_yaml_text: no folder, device, NUL bytes or other encoding),
    at most ``max_bytes``."""
    try:
        size = path.stat().st_size if path.is_file() else None
    except OSError:
        size = None
    if max_bytes is not None and size is not None and size > max_bytes:
        raise SweepError(
            f"{what}: {str(path)!r} has {size / 1e3:,.0f} kB; a sweep file is at most "
            f"{max_bytes / 1e3:.0f} kB (a grid of 10 000 values takes about 70 kB)"
        )
    try:
        return read_yaml_text(path, what)
    except StrictYamlError as e:
        raise SweepError(first_line(e)) from e


def _parse(text: str, what: str, schema: type | None = None) -> Any:
    """The YAML document of ``text``: aliases expanding to at most strict_yaml.MAX_EXPANDED_NODES values,
    checked against ``schema`` (strict_yaml.check_document) if given, then loaded (:func:`load_yaml`)."""
    try:
        root = compose(text)
    except StrictYamlError as e:
        raise SweepError(f"{what}: {first_line(e)}") from e
    try:
        check_expansion(root, what)
    except StrictYamlError as e:
        raise SweepError(first_line(e)) from e
    if schema is not None:
        try:
            check_document(text, schema)
        except StrictYamlError as e:
            raise SweepError(f"{what}: {first_line(e)}") from e
    return load_yaml(text, what)


def _check_free_form(doc: dict) -> tuple[dict, list, dict]:
    """grid (dotted field → non-empty list), cases (list of mappings), overrides (a mapping)."""
    grid, cases, overrides = doc.get("grid") or {}, doc.get("cases") or [], doc.get("overrides") or {}
    if not isinstance(grid, dict):
        raise SweepError("sweep grid: must be a mapping of dotted fields to lists of values")
    for key, values in grid.items():
        if not isinstance(key, str) or not isinstance(values, list) or not values:
            raise SweepError(f"sweep grid {key!r}: must be a non-empty list of values, e.g. [5.0e3, 1.0e4]")
    if not isinstance(cases, list) or not all(isinstance(c, dict) for c in cases):
        raise SweepError("sweep cases: must be a list of mappings (dotted field → value)")
    if not isinstance(overrides, dict):
        raise SweepError("sweep overrides: must be a mapping (dotted field → value)")
    for where, mapping in [("grid", grid), ("overrides", overrides)] + [
        (f"cases[{i}]", c) for i, c in enumerate(cases)
    ]:
        for key in mapping:
            if not isinstance(key, str) or not key or any(not p for p in key.split(".")):
                raise SweepError(f"sweep {where} {key!r}: not a dotted field name, e.g. plant.wall.stiffness")
    return grid, cases, overrides


def _count_runs(grid: dict, cases: list, seeds: list, controllers: list) -> tuple[int, str]:
    """The number of runs before expanding (controllers: the sweep's, else counted as one), and how."""
    lengths = [len(v) for v in grid.values()]
    points = (math.prod(lengths) if grid or not cases else 0) + len(cases)
    n = points * max(len(seeds), 1) * max(len(controllers), 1)
    how = [" × ".join(f"{k}" for k in lengths) + " grid points" if grid else ""]
    how += [f"{len(cases)} cases" if cases else "", f"× {len(seeds)} seeds" if seeds else ""]
    how += [f"× {len(controllers)} controllers" if controllers else ""]
    return n, " ".join(h for h in how if h)


def _check_limits(fields: SweepFields, grid: dict, cases: list) -> None:
    if not 1 <= fields.max_runs <= MAX_RUNS_CEILING:
        raise SweepError(f"sweep max_runs: must be in [1, {MAX_RUNS_CEILING:,}], got {fields.max_runs}")
    if not 0 < fields.scheduler_timeout_s <= 3600:
        raise SweepError(
            f"sweep scheduler_timeout_s: must be in (0, 3600] s, got {fields.scheduler_timeout_s}"
        )
    n, how = _count_runs(grid, cases, fields.seeds, fields.controllers)
    if n > fields.max_runs:
        raise SweepError(
            f"sweep grid: {n:,} runs ({how}) exceed max_runs = {fields.max_runs:,}; shrink the grid, or "
            f"raise max_runs (at most {MAX_RUNS_CEILING:,})"
        )


def load_sweep(path: str | Path) -> Sweep:
    """Reads a sweep file; raises :class:`SweepError` naming the field for anything malformed. Bounded before
    anything is built: the file's size (:data:`MAX_SWEEP_FILE_BYTES`), its aliases' expansion, the number
    of runs (``max_runs``)."""
    path = Path(path)
    allowed = [f.name for f in dataclasses.fields(SweepFields)]
    doc = _parse(_read_text(path, "sweep file", MAX_SWEEP_FILE_BYTES), "sweep file", SweepFields)
    if not isinstance(doc, dict):
        raise SweepError(f"sweep file: expected a mapping with the keys {', '.join(allowed)}")
    for key in doc:
        if key not in allowed:
            raise SweepError(f"sweep {key}: unknown key; a sweep has {', '.join(allowed)}")
    typed = {k: v for k, v in doc.items() if k not in FREE_FORM and v is not None}
    fields = SweepFields(**typed)  # the types are checked (check_document)
    grid, cases, overrides = _check_free_form(doc)
    _check_limits(fields, grid, cases)
    if not fields.name:
        raise SweepError("sweep name: missing (e.g. name: robustness)")
    if not fields.scenario:
        raise SweepError("sweep scenario: missing (the scenario file, relative to the sweep file)")
    if len(set(fields.controllers)) != len(fields.controllers):
        raise SweepError(f"sweep controllers: a name appears twice in {fields.controllers}")
    if fields.seeds and any(SEED_FIELD in m for m in [grid, overrides, *cases]):
        raise SweepError(f"sweep seeds: set {SEED_FIELD} either by seeds or by overrides, not both")
    return Sweep(
        fields.name,
        path,
        fields.scenario,
        fields.controllers,
        fields.seeds,
        grid,
        cases,
        overrides,
        fields.max_runs,
        fields.scheduler_timeout_s,
    )


def points(sweep: Sweep) -> list[tuple[str, dict[str, Any]]]:
    """(source, overrides) of every grid point (the Cartesian product, in the grid's order) and every case;
    the sweep's ``overrides`` first, so a grid point or case overrides them."""
    out: list[tuple[str, dict[str, Any]]] = []
    if sweep.grid or not sweep.cases:
        keys = list(sweep.grid)
        for combo in itertools.product(*(sweep.grid[k] for k in keys)):
            out.append(("grid", {**sweep.overrides, **dict(zip(keys, combo, strict=True))}))
    for i, case in enumerate(sweep.cases):
        out.append((f"cases[{i}]", {**sweep.overrides, **case}))
    return out


def key_source(sweep: Sweep, source: str, key: str) -> str:
    """Where the override ``key`` of a run from ``source`` was written: "grid", "cases[i]", "overrides"."""
    if key == SEED_FIELD and sweep.seeds:
        return "seeds"
    if source == "grid" and key in sweep.grid:
        return "grid"
    if source.startswith("cases[") and key in sweep.cases[int(source[6:-1])]:
        return source
    return "overrides"


@dataclass(frozen=True)
class ScenarioBase:
    """A scenario file's document and the SHA-256 of its canonical JSON (comments and layout do not count)."""

    file: Path
    doc: dict
    sha256: str


class Documents:
    """The scenario documents of a sweep's runs: base files read once, overrides applied to copies."""

    def __init__(self, sweep: Sweep) -> None:
        self.sweep = sweep
        self._bases: dict[Path, ScenarioBase] = {}

    def base(self, relative: str, where: str = "scenario") -> ScenarioBase:
        if not isinstance(relative, str) or not relative:
            raise SweepError(f"sweep {where}: a scenario file name, relative to the sweep file")
        file = Path(relative) if Path(relative).is_absolute() else self.sweep.path.parent / relative
        if file not in self._bases:
            what = f"sweep {where} {relative!r}"
            doc = _parse(_read_text(file, what), what)
            if not isinstance(doc, dict):
                raise SweepError(f"{what}: a scenario file holds a mapping (name, duration, plant, ...)")
            sha = hashlib.sha256(_canonical(doc).encode()).hexdigest()
            self._bases[file] = ScenarioBase(file, doc, sha)
        return self._bases[file]

    def document(
        self, source: str, overrides: dict[str, Any], seed: int | None = None
    ) -> tuple[ScenarioBase, dict]:
        """The base of a run and a copy of its document with the overrides (and the seed) set."""
        if SCENARIO_KEY in overrides:
            where = f"{key_source(self.sweep, source, SCENARIO_KEY)} {SCENARIO_KEY!r}"
            base = self.base(overrides[SCENARIO_KEY], where)
        else:
            base = self.base(self.sweep.scenario)
        from rrc_drake.scenario.schema import Scenario

        doc = copy.deepcopy(base.doc)
        for key, value in overrides.items():
            if key == SCENARIO_KEY:
                continue
            try:
                set_dotted(doc, key, value, Scenario)
            except SweepError as e:
                raise SweepError(f"sweep {key_source(self.sweep, source, key)} {e}") from e
        if seed is not None:
            set_dotted(doc, SEED_FIELD, seed)
        return base, doc


def _controllers(sweep: Sweep, doc: dict, base: ScenarioBase) -> list[str]:
    present = doc.get("controllers")
    present = list(present) if isinstance(present, dict) else []
    names = sweep.controllers or present
    if not names:
        raise SweepError(f"sweep controllers: {base.file.name} names no controllers; list them in the sweep")
    for name in names:
        if name not in present:
            raise SweepError(
                f"sweep controllers: {name!r} is not a controller of {base.file.name} "
                f"(it has {', '.join(map(str, present)) or 'none'})"
            )
    return names


def expand(sweep: Sweep, documents: Documents | None = None) -> list[Run]:
    """Every run of the sweep, in order: points (:func:`points`), then seeds, then controllers. Runs with
    the same id (a case equal to a grid point) are kept once."""
    documents = documents or Documents(sweep)
    runs: dict[str, Run] = {}
    for source, overrides in points(sweep):
        for seed in sweep.seeds or [None]:
            base, doc = documents.document(source, overrides, seed)
            text = dump_document(doc)
            name = str(doc.get("name", "scenario"))
            for controller in _controllers(sweep, doc, base):
                rid = run_id(overrides, controller, seed, base.sha256)
                runs.setdefault(rid, Run(rid, overrides, controller, seed, source, base.file, name, text))
                if len(runs) > sweep.max_runs:
                    raise SweepError(
                        f"sweep controllers: more than max_runs = {sweep.max_runs:,} runs "
                        f"({len(points(sweep)):,} points × seeds × controllers); shrink the grid, or raise "
                        f"max_runs (at most {MAX_RUNS_CEILING:,})"
                    )
    return list(runs.values())
