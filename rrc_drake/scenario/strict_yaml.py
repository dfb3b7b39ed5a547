"""A strict reading of a YAML document against a dataclass schema, before Drake's ``yaml_load_typed``.

Why: Drake's loader is lenient where a scenario must not be. It sees a YAML mapping after PyYAML has built
it, so a duplicated key has already lost its first value (a controller written twice silently ran the last
one); it converts the string ``"0.05"`` to a number; and for a value of the wrong kind (a bare number where a
list or a mapping is expected) it fails with Python's own words ("'float' object is not iterable", or just
the value). Here the document is *composed* (PyYAML's node tree: every key, value, its style and its line)
and walked against the schema, so each problem is reported once, with the field's full dotted path, its line
and what is expected. Only then does the caller hand the text to Drake's loader.

Rules, for every field of the schema (``dataclasses.fields`` and ``typing.get_type_hints``):

- a mapping never names a key twice (merge keys ``<<:`` may be overridden, as YAML defines);
- a dataclass is a mapping whose keys are its fields (unknown keys are named with the allowed ones);
- a number (float, int) is a plain, unquoted YAML number, finite (no ``.nan``, ``.inf``); an int has no
  fraction; a bool is ``true`` or ``false``; a string is not a bare number, bool or null;
- a list is a YAML sequence (a bare number where a list is expected: "a list of numbers, e.g. [2.0]");
- a ``dict[str, X]`` is a mapping with string keys;
- no custom tags (``!Name``): a variant field (``theta0``: a list, a string or a mapping) is told apart by
  the kind of its node, and :func:`tag_mapping` adds the tag that Drake's loader needs for the mapping.

Every problem found is reported, not only the first (up to :data:`MAX_PROBLEMS`, in document order): a value
that does not fit is reported and its siblings are still checked; what is below it is not.
"""

from __future__ import annotations

import dataclasses
import math
import re
import types
import typing
from pathlib import Path

import yaml
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

__all__ = ["StrictYamlError", "check_document", "read_yaml_text", "tag_mapping"]

_FLOAT = "tag:yaml.org,2002:float"
_INT = "tag:yaml.org,2002:int"
_BOOL = "tag:yaml.org,2002:bool"
_NULL = "tag:yaml.org,2002:null"
_STR = "tag:yaml.org,2002:str"
_MERGE = "tag:yaml.org,2002:merge"
#: The tags of plain YAML data; anything else (``!Name``, ``!!python/…``) is no scenario's.
_KNOWN_TAGS = {_FLOAT, _INT, _BOOL, _NULL, _STR, _MERGE, "tag:yaml.org,2002:map", "tag:yaml.org,2002:seq"}

#: Decimal numbers that YAML 1.1 (PyYAML) leaves as strings but Drake reads as numbers, e.g. ``1e4``.
_DECIMAL = re.compile(r"[-+]?(\d+(\.\d*)?|\.\d+)([eE][-+]?\d+)?")
#: Spellings of NaN and infinity, quoted or not, YAML's or Python's.
_NON_FINITE = re.compile(r"[-+]?(\.?(nan|inf|infinity))", re.IGNORECASE)
_TRUE_FALSE = re.compile(r"true|false|True|False|TRUE|FALSE")


#: The largest YAML file read [bytes]: a scenario is a few kB; a larger file is not one.
MAX_FILE_BYTES = 10_000_000


#: The most problems one check reports (the rest would repeat the same mistake).
MAX_PROBLEMS = 20


class StrictYamlError(ValueError):
    """A document that does not fit its schema; the message names the field (dotted path) and its line.

    ``problems``: one line per problem (:func:`check_document` collects them); ``str()`` joins them.
    """

    def __init__(self, *problems: str) -> None:
        self.problems = [str(p) for p in problems]
        super().__init__("; ".join(self.problems))


class _EnoughError(Exception):
    """Raised inside the walk once :data:`MAX_PROBLEMS` are found."""


def read_yaml_text(path: Path, what: str = "scenario file") -> str:
    """The text of a YAML file: UTF-8 (a BOM is allowed), no NUL bytes, at most :data:`MAX_FILE_BYTES`.

    Raises:
        StrictYamlError: for a missing file, a folder, a device or pipe (``/dev/zero`` would never end), an
            unreadable or too large file, or one that is not UTF-8 text.
    """
    shown = repr(str(path))
    if path.is_dir():
        raise StrictYamlError(f"{what}: {shown} is a folder, not a file")
    if not path.exists():
        raise StrictYamlError(f"{what}: no such file {shown}")
    if not path.is_file():
        raise StrictYamlError(f"{what}: {shown} is not a regular file")
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise StrictYamlError(f"{what}: {shown} has {size / 1e6:.3g} MB; a scenario is a few kB of YAML")
        data = path.read_bytes()
    except OSError as e:
        raise StrictYamlError(f"{what}: cannot read {shown}: {e.strerror or e}") from e
    if b"\x00" in data:
        raise StrictYamlError(f"{what}: {shown} is not UTF-8 text (it holds NUL bytes: binary, or UTF-16)")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise StrictYamlError(f"{what}: {shown} is not UTF-8 text (byte {e.start} cannot be decoded)") from e


def compose(text: str) -> Node | None:
    """The document's node tree (None for an empty document).

    Raises:
        StrictYamlError: malformed YAML (with its line and column), or more than one document.
    """
    try:
        return yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.MarkedYAMLError as e:
        mark = e.problem_mark or e.context_mark
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = e.problem or e.context or type(e).__name__
        if e.context and e.problem and e.problem.startswith("but "):  # "expected …, but found …"
            problem = f"{e.context}, {e.problem}"
        raise StrictYamlError(f"malformed YAML{where}: {problem}") from e
    except yaml.YAMLError as e:
        raise StrictYamlError(f"malformed YAML: {str(e).strip().splitlines()[0]}") from e
    except RecursionError as e:
        raise StrictYamlError("malformed YAML: lists or mappings nested too deeply") from e


def check_document(text: str, schema: type) -> None:
    """Checks the YAML ``text`` against the dataclass ``schema`` (module docstring); returns if it fits.

    Raises:
        StrictYamlError: every problem (up to :data:`MAX_PROBLEMS`), in document order, each naming the
            field and what is expected; also for a document without content (only comments, or nothing).
    """
    root = compose(text)
    if root is None:
        raise StrictYamlError("the YAML is empty")
    problems: list[str] = []
    try:
        _check_duplicates(root, "", set(), problems)
        _Walker(problems)._child(root, schema, "")
    except _EnoughError:
        pass
    if problems:
        raise StrictYamlError(*problems[:MAX_PROBLEMS])


def tag_mapping(text: str, key: str, tag: str) -> str:
    """``text`` with the YAML tag ``tag`` (e.g. "!ToolPose") on the top-level ``key``'s value if that value
    is an untagged mapping; else ``text`` unchanged.

    Why: Drake's ``yaml_load_typed`` tells the alternatives of a Union apart by the value's tag, and a
    dataclass alternative needs its class name as one; a user writes the plain mapping.
    """
    root = compose(text)
    if not isinstance(root, MappingNode):
        return text
    for k, value in root.value:
        if isinstance(k, ScalarNode) and k.value == key and isinstance(value, MappingNode):
            if value.tag != "tag:yaml.org,2002:map" or text[value.start_mark.index] == "*":
                return text  # already tagged, or an alias (the anchor's node is tagged where it stands)
            colon = text.index(":", k.end_mark.index)
            return f"{text[: colon + 1]} {tag}{text[colon + 1 :]}"
    return text


# ----------------------------------------------------------------------------------------------------------
# Duplicate keys
# ----------------------------------------------------------------------------------------------------------


def _line(node: Node) -> int:
    return node.start_mark.line + 1


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def _check_duplicates(node: Node, path: str, seen: set[int], problems: list[str]) -> None:
    """Every mapping of the tree (aliases visited once), in document order, into ``problems``."""
    if id(node) in seen:
        return
    seen.add(id(node))
    if isinstance(node, MappingNode):
        first: dict[str, int] = {}
        for key, value in node.value:
            if isinstance(key, ScalarNode) and key.tag != _MERGE:
                name = key.value
                if name in first:
                    _add(
                        problems,
                        f"{_join(path, name)} is given twice (lines {first[name]} and {_line(key)}); YAML "
                        "would keep only the last one silently: remove one",
                    )
                else:
                    first[name] = _line(key)
            sub = key.value if isinstance(key, ScalarNode) else "?"
            _check_duplicates(value, path if key.tag == _MERGE else _join(path, sub), seen, problems)
    elif isinstance(node, SequenceNode):
        for i, item in enumerate(node.value):
            _check_duplicates(item, f"{path}[{i}]", seen, problems)


def _add(problems: list[str], message: str) -> None:
    """Adds a problem; stops the walk (:class:`_EnoughError`) at :data:`MAX_PROBLEMS`."""
    problems.append(message)
    if len(problems) >= MAX_PROBLEMS:
        raise _EnoughError


def _merged_pairs(node: MappingNode, path: str) -> list[tuple[ScalarNode, Node]]:
    """The mapping's (key, value) pairs after YAML merge keys (``<<: *anchor``); explicit keys win."""
    explicit: list[tuple[ScalarNode, Node]] = []
    merged: list[tuple[ScalarNode, Node]] = []
    for key, value in node.value:
        if not isinstance(key, ScalarNode):
            raise StrictYamlError(f"{path or 'the document'}: keys must be plain names (line {_line(key)})")
        if key.tag == _MERGE:
            sources = value.value if isinstance(value, SequenceNode) else [value]
            for source in sources:
                if not isinstance(source, MappingNode):
                    raise StrictYamlError(
                        f"{path or 'the document'}: a merge key '<<' needs a mapping (line {_line(source)})"
                    )
                merged.extend(_merged_pairs(source, path))
        else:
            explicit.append((key, value))
    names = {key.value for key, _ in explicit}
    kept: dict[str, tuple[ScalarNode, Node]] = {}
    for key, value in merged:  # a later merge source does not override an earlier one (YAML merge rules)
        if key.value not in names and key.value not in kept:
            kept[key.value] = (key, value)
    return list(kept.values()) + explicit


# ----------------------------------------------------------------------------------------------------------
# The schema walk
# ----------------------------------------------------------------------------------------------------------


def _shown(node: Node) -> str:
    """How a value appears in a message: a scalar as written (quotes kept), else its kind."""
    if isinstance(node, ScalarNode):
        text = node.value if len(node.value) <= 40 else node.value[:37] + "..."
        if not text.isprintable():  # control characters (some are line breaks) as escapes: one line
            return f"the string {text!r}"
        if node.style in ("'", '"'):
            return f"the string {node.style}{text}{node.style}"
        return repr(text) if node.tag == _STR and not _DECIMAL.fullmatch(node.value) else text or "nothing"
    if isinstance(node, SequenceNode):
        return "a list"
    return "a mapping"


def _printable(text: str) -> str:
    """``text`` with control characters escaped (some, like \\x1e, would break the one-line message)."""
    return text if text.isprintable() else repr(text)[1:-1]


def _is_null(node: Node) -> bool:
    return isinstance(node, ScalarNode) and node.tag == _NULL and node.style is None


def _is_union(tp: object) -> bool:
    return typing.get_origin(tp) in (typing.Union, types.UnionType)


def _describe(tp: object) -> str:
    """What a value of type ``tp`` looks like, for "expected …"."""
    if tp is float:
        return "a number"
    if tp is int:
        return "an integer"
    if tp is bool:
        return "true or false"
    if tp is str:
        return "a string"
    if dataclasses.is_dataclass(tp):
        return "a mapping {" + ", ".join(f.name for f in dataclasses.fields(tp)) + "}"
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin is list:
        item = args[0] if args else object
        if item is float:
            return "a list of numbers, e.g. [2.0]"
        if typing.get_origin(item) is list:
            return "a list of lists of numbers, e.g. [[1.0, 0.0, 0.0]]"
        return f"a list of {_describe(item).removeprefix('a ').removeprefix('an ')}s, e.g. [{_example(item)}]"
    if origin is dict:
        return f"a mapping of names to {_describe(args[1])}"
    if _is_union(tp):
        return " or ".join(_describe(a) for a in args if a is not type(None))
    return str(tp)


def _example(tp: object) -> str:
    return {float: "2.0", int: "0", str: "name", bool: "true"}.get(tp, "...")


class _Walker:
    """Checks nodes against types; every problem goes to ``problems`` (a node that does not fit is not
    walked further, its siblings are)."""

    def __init__(self, problems: list[str]) -> None:
        self.problems = problems

    def _child(self, node: Node, tp: object, path: str) -> None:
        """Checks one child; its problem is recorded and the walk goes on with the next sibling."""
        try:
            self.value(node, tp, path)
        except StrictYamlError as e:
            for problem in e.problems:
                _add(self.problems, problem)

    def value(self, node: Node, tp: object, path: str) -> None:
        if node.tag not in _KNOWN_TAGS:
            raise StrictYamlError(
                f"{path or 'the document'}: the YAML tag {node.tag!r} is not used by this schema "
                f"(line {_line(node)}); expected {_describe(tp)}"
            )
        if _is_union(tp):
            self._union(node, tp, path)
        elif dataclasses.is_dataclass(tp):
            self._dataclass(node, tp, path)
        elif typing.get_origin(tp) is list:
            self._list(node, tp, path)
        elif typing.get_origin(tp) is dict:
            self._dict(node, tp, path)
        elif tp in (float, int, bool, str):
            self._scalar(node, tp, path)
        # Any other annotation is left to Drake's loader.

    def _fail(self, node: Node, tp: object, path: str, reason: str = "") -> typing.NoReturn:
        what = path or "the document"
        if _is_null(node):
            raise StrictYamlError(f"{what} has no value (line {_line(node)}); expected {_describe(tp)}")
        got = reason or f"got {_shown(node)}"
        raise StrictYamlError(f"{what} must be {_describe(tp)}, {got} (line {_line(node)})")

    def _union(self, node: Node, tp: object, path: str) -> None:
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(args) < len(typing.get_args(tp)) and _is_null(node):
            return  # Optional: null is allowed
        for arg in args:  # the first alternative whose kind of node matches decides
            if (
                (isinstance(node, SequenceNode) and typing.get_origin(arg) is list)
                or (isinstance(node, MappingNode) and (dataclasses.is_dataclass(arg) or arg is dict))
                or (isinstance(node, ScalarNode) and arg in (float, int, bool, str) and self._fits(node, arg))
            ):
                self.value(node, arg, path)
                return
        self._fail(node, tp, path)

    def _dataclass(self, node: Node, tp: type, path: str) -> None:
        if not isinstance(node, MappingNode):
            self._fail(node, tp, path)
        hints = typing.get_type_hints(tp)
        names = [f.name for f in dataclasses.fields(tp)]
        for key, value in _merged_pairs(node, path):
            if key.value not in names:
                where = f"{path} has" if path else "the top level has"
                _add(
                    self.problems,
                    f"{_join(path, _printable(key.value))}: unknown key (line {_line(key)}); {where} "
                    f"{', '.join(names)}",
                )
                continue
            self._child(value, hints[key.value], _join(path, key.value))

    def _list(self, node: Node, tp: object, path: str) -> None:
        if not isinstance(node, SequenceNode):
            self._fail(node, tp, path)
        args = typing.get_args(tp)
        for i, item in enumerate(node.value):
            self._child(item, args[0] if args else object, f"{path}[{i}]")

    def _dict(self, node: Node, tp: object, path: str) -> None:
        if not isinstance(node, MappingNode):
            self._fail(node, tp, path)
        _, value_type = typing.get_args(tp)
        for key, value in _merged_pairs(node, path):
            if key.tag != _STR:
                _add(
                    self.problems,
                    f"{path}: the name {key.value!r} must be a string (line {_line(key)}); quote it if it "
                    "looks like a number",
                )
                continue
            self._child(value, value_type, _join(path, key.value))

    def _fits(self, node: ScalarNode, tp: type) -> bool:
        """Whether the scalar is a value of ``tp`` as written (numbers unquoted, no NaN or inf)."""
        plain = node.style is None
        if tp is bool:
            return plain and node.tag == _BOOL and bool(_TRUE_FALSE.fullmatch(node.value))
        if tp is int:
            return plain and node.tag == _INT and bool(re.fullmatch(r"[-+]?\d+", node.value))
        if tp is float:
            is_number = node.tag in (_INT, _FLOAT) or (node.tag == _STR and _DECIMAL.fullmatch(node.value))
            return bool(plain and is_number and not _NON_FINITE.fullmatch(node.value) and self._finite(node))
        if tp is str:
            return node.tag == _STR
        return False

    @staticmethod
    def _finite(node: ScalarNode) -> bool:
        try:
            return math.isfinite(float(node.value.replace("_", "")))
        except ValueError:
            return node.tag == _INT  # 0x…, 0o… integers: finite

    def _scalar(self, node: Node, tp: type, path: str) -> None:
        if not isinstance(node, ScalarNode):
            self._fail(node, tp, path)
        if self._fits(node, tp):
            return
        if tp in (float, int):
            if node.style in ("'", '"'):
                self._fail(node, tp, path, f"got {_shown(node)}: write numbers without quotes")
            number = node.tag in (_INT, _FLOAT) or bool(_DECIMAL.fullmatch(node.value))
            if _NON_FINITE.fullmatch(node.value) or (number and not self._finite(node)):
                self._fail(node, tp, path, f"got {node.value}: it must be finite")
            if tp is int and number:
                self._fail(node, tp, path, f"got {node.value}: an integer has no fraction or exponent")
        if tp is str and node.tag != _STR:
            self._fail(node, tp, path, f"got {_shown(node)}: quote it if it is meant as text")
        self._fail(node, tp, path)


# ----------------------------------------------------------------------------------------------------------
# Alias expansion
# ----------------------------------------------------------------------------------------------------------

#: The most nodes a document may expand to, aliases counted at every use (a scenario has a few hundred).
MAX_EXPANDED_NODES = 1_000_000


def check_expansion(root: Node | None, what: str, limit: int = MAX_EXPANDED_NODES) -> None:
    """Refuses a document whose node tree, every alias (``*a``) counted where it is used, exceeds ``limit``
    nodes: ten nested aliases of ten make 10¹⁰ values ("billion laughs"), which PyYAML builds as shared
    objects but anything that walks them (JSON, a copy) expands. Counted on the composed tree, each node's
    size once (memoized), so the check takes time in the document's length, not its expansion.

    Raises:
        StrictYamlError: naming ``what`` and the limit.
    """
    sizes: dict[int, int] = {}

    def size(node: Node) -> int:
        if id(node) in sizes:
            return sizes[id(node)]
        sizes[id(node)] = 1  # a recursive alias (PyYAML refuses them) would count once
        total = 1
        if isinstance(node, SequenceNode):
            total += sum(size(item) for item in node.value)
        elif isinstance(node, MappingNode):
            total += sum(size(k) + size(v) for k, v in node.value)
        total = min(total, limit + 1)
        sizes[id(node)] = total
        return total

    try:
        too_many = root is not None and size(root) > limit
    except RecursionError as e:
        raise StrictYamlError(f"{what}: malformed YAML: lists or mappings nested too deeply") from e
    if too_many:
        raise StrictYamlError(
            f"{what}: its aliases (*name) expand to more than {limit:,} values; write the values out, "
            "or use fewer nested aliases"
        )
