"""Input files: the one strict YAML reader (pydantic's errors: :mod:`snakeform.input_errors`).

Scenario, world and sweep files are all read here, so they fail alike, each time with an
:class:`~snakeform.errors.InputError` (file, dotted field, reason) that the CLI prints on one
line before exiting with status 2:

- a file that cannot be read: ``w.yaml: file not found``;
- a YAML syntax error, with its line, column and cause:
  ``scen.yaml: line 4, column 7: mapping values are not allowed here``;
- a key given twice in one mapping, with the dotted field and both lines (PyYAML would keep the
  last one silently): ``w.yaml: floor.size: duplicate key, at line 2 and again at line 5``;
- a value pydantic refuses, through :func:`~snakeform.input_errors.validation_error`:
  ``w.yaml: boxes[2].size[1]: must be a number in [0.001, 10000], got -0.4``.
"""

from __future__ import annotations

import copy
import functools
import os
import re
import stat
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

from snakeform.errors import InputError, cut
from snakeform.ranges import INT_MAX

MERGE_TAG = "tag:yaml.org,2002:merge"


MAX_FILE_BYTES = 1_000_000
"""The largest scenario, world or sweep file read (1 MB; the shipped ones are < 10 kB)."""
MAX_DEPTH = 64
"""The deepest nesting of mappings and lists in an input file."""
MAX_NODES = 200_000
"""The most values a file may hold once its aliases are expanded (an alias bomb's defence)."""


def regular_file(
    path: str | Path, what: str = "file", missing: str | None = None, article: str = "a"
) -> os.stat_result:
    """The stat of an existing regular file, or an InputError: missing (``missing``, default
    '<what> not found'), a directory ('not <article> <what>'), a FIFO, a device, a symlink
    loop. Checked before opening, so a FIFO never blocks the reader."""
    source = str(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise InputError(source, "", missing or f"{what} not found") from None
    except (OSError, ValueError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        raise InputError(source, "", f"cannot read: {reason.lower()}") from None
    if stat.S_ISDIR(st.st_mode):
        raise InputError(source, "", f"is a directory, not {article} {what}")
    if not stat.S_ISREG(st.st_mode):
        kind = "a FIFO" if stat.S_ISFIFO(st.st_mode) else "a device or special file"
        raise InputError(source, "", f"is {kind}, not a regular {what}")
    return st


def named_path(
    written: str, source: str | Path, field: str, locate: Callable[[str], Path] = Path
) -> Path:
    """The absolute, symlink-free path that file ``source`` names in ``field`` as ``written``
    (a scenario's world, a sweep's base), found by ``locate`` (e.g. relative to the file). A
    text no file can have (a NUL byte) is an InputError naming the field; a path that does not
    resolve (missing, a symlink loop) is returned as it is, for its reader to refuse."""
    if "\0" in written:
        raise InputError(source, field, f"{cut(written)} holds a NUL byte: not a file path")
    # os.path.realpath, not Path.resolve: on a symlink loop, resolve raises RuntimeError
    return Path(os.path.realpath(locate(written)))


def read_text(
    path: str | Path, limit: int = MAX_FILE_BYTES, missing: str = "file not found"
) -> str:
    """The UTF-8 text of a regular file of at most ``limit`` bytes; anything else (missing:
    the reason ``missing``; a directory or special file, too large, unreadable, not UTF-8) is
    an InputError."""
    source = str(path)
    st = regular_file(path, missing=missing)
    if st.st_size > limit:
        raise InputError(source, "", f"is {st.st_size} bytes, more than the limit of {limit} bytes")
    try:
        with open(path, "rb") as fh:
            data = fh.read(limit + 1)
    except OSError as exc:
        raise InputError(source, "", f"cannot read: {(exc.strerror or str(exc)).lower()}") from None
    if len(data) > limit:
        raise InputError(source, "", f"is more than the limit of {limit} bytes")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(
            source, "", f"is not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start})"
        ) from None


# --- the YAML loader: YAML 1.2 numbers, bounded depth and aliases ---------------------------

_INT_12 = re.compile(r"^(?:[-+]?[0-9]+|0o[0-7]+|0x[0-9a-fA-F]+)$")
_FLOAT_12 = re.compile(
    r"^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?"
    r"|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$"
)
_BOOL = re.compile(
    r"^(?:true|True|TRUE|false|False|FALSE|yes|Yes|YES|no|No|NO|on|On|ON|off|Off|OFF)$"
)


class StrictLoader(yaml.SafeLoader):
    """PyYAML's SafeLoader with YAML 1.2 core-schema numbers and bounded nesting and aliases.

    Numbers: decimal, ``0o`` octal and ``0x`` hex integers, and floats with ``.inf``/``.nan``;
    so ``1:30`` (YAML 1.1's sexagesimal 90), ``0b1`` and ``1_000`` are strings, which the
    schema then refuses, and ``017`` is 17. Booleans keep YAML 1.1's words (``yes``/``no``/
    ``on``/``off`` as well as ``true``/``false``), so ``safety: off`` means false, as users
    of PyYAML expect. Integers beyond 64 bits are refused where they stand.
    """

    yaml_implicit_resolvers: dict = {}

    def __init__(self, stream: str):
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent, index):
        self._depth += 1
        if self._depth > MAX_DEPTH:
            mark = self.peek_event().start_mark
            raise yaml.composer.ComposerError(
                None, None, f"nested more than {MAX_DEPTH} levels deep", mark
            )
        try:
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_yaml_int(self, node):
        text = self.construct_scalar(node)
        sign, digits = (-1, text[1:]) if text[:1] == "-" else (1, text.lstrip("+"))
        if digits.startswith("0x"):
            value = sign * int(digits[2:], 16)
        elif digits.startswith("0o"):
            value = sign * int(digits[2:], 8)
        else:
            value = sign * int(digits, 10)
        if not -INT_MAX - 1 <= value <= INT_MAX:
            raise yaml.constructor.ConstructorError(
                None,
                None,
                f"integer {cut(text, 40)[1:-1]} does not fit in 64 bits",
                node.start_mark,
            )
        return value


for _first, _resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items():
    StrictLoader.yaml_implicit_resolvers[_first] = [
        (tag, regexp)
        for tag, regexp in _resolvers
        if tag.rsplit(":", 1)[-1] not in ("int", "float", "bool")
    ]
StrictLoader.add_implicit_resolver("tag:yaml.org,2002:bool", _BOOL, list("tTfFyYnNoO"))
StrictLoader.add_implicit_resolver("tag:yaml.org,2002:int", _INT_12, list("-+0123456789"))
StrictLoader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT_12, list("-+.0123456789"))


def _checked(kind: str, pattern: re.Pattern[str], construct):
    """A constructor that first checks its scalar's text against ``pattern``: the implicit
    resolvers only hand such texts to it, but an explicit tag (``!!int x``) hands it any, and
    PyYAML's constructors then raised plain ValueErrors (a traceback), or read YAML 1.1 forms
    (``!!float 1:30`` as 90)."""

    def constructor(loader, node):
        text = loader.construct_scalar(node)
        if not pattern.fullmatch(text):
            raise yaml.constructor.ConstructorError(
                None, None, f"{cut(text, 40)} is not {kind}", node.start_mark
            )
        return construct(loader, node)

    return constructor


for _tag, _kind, _pattern, _construct in (
    ("int", "an integer", _INT_12, StrictLoader.construct_yaml_int),
    ("float", "a number", _FLOAT_12, yaml.constructor.SafeConstructor.construct_yaml_float),
    ("bool", "a boolean", _BOOL, yaml.constructor.SafeConstructor.construct_yaml_bool),
    (
        "timestamp",
        "a date",
        yaml.constructor.SafeConstructor.timestamp_regexp,
        yaml.constructor.SafeConstructor.construct_yaml_timestamp,
    ),
):
    StrictLoader.add_constructor(f"tag:yaml.org,2002:{_tag}", _checked(_kind, _pattern, _construct))


def _kids(node: yaml.Node) -> list[yaml.Node]:
    """A node's children: a sequence's items, a mapping's keys and values."""
    if isinstance(node, yaml.SequenceNode):
        return node.value
    if isinstance(node, yaml.MappingNode):
        return [n for kv in node.value for n in kv]
    return []


def _expanded_size(root: yaml.Node, source: str) -> None:
    """Refuse a document whose aliases expand it beyond MAX_NODES values or MAX_DEPTH levels
    (each node's expanded size and depth computed once, so a bomb costs its own size), or
    refer to a node that holds them (``&a [*a]``: a document without end)."""
    sizes: dict[int, tuple[int, int]] = {}
    entered: set[int] = set()  # nodes whose children are being walked: the path from the root
    order: list[yaml.Node] = []  # children before parents
    stack: list[tuple[yaml.Node, bool]] = [(root, False)]
    while stack:
        node, leaving = stack.pop()
        if leaving:
            entered.discard(id(node))
            sizes[id(node)] = (0, 0)
            order.append(node)
            continue
        if id(node) in sizes:
            continue
        if id(node) in entered:  # an alias to a node that holds it: no finite document
            line = node.start_mark.line + 1
            raise InputError(source, "", f"line {line}: an alias refers to a node that holds it")
        entered.add(id(node))
        stack.append((node, True))
        stack.extend((kid, False) for kid in _kids(node))
    for node in order:
        kids = _kids(node)
        size = 1 + sum(sizes[id(k)][0] for k in kids)
        depth = 1 + max((sizes[id(k)][1] for k in kids), default=0)
        if size > MAX_NODES or depth > MAX_DEPTH:
            line = node.start_mark.line + 1
            what = (
                f"more than {MAX_NODES} values"
                if size > MAX_NODES
                else f"nesting more than {MAX_DEPTH} levels deep"
            )
            raise InputError(source, "", f"line {line}: its aliases expand to {what} (the limit)")
        sizes[id(node)] = (size, depth)


def is_decimal(text: str) -> bool:
    """Whether text is a plain decimal integer: ASCII digits only (``str.isdigit`` alone takes
    other scripts' digits and superscripts, which ``int`` refuses or reads otherwise)."""
    return text.isascii() and text.isdigit()


def dotted(loc: Sequence[int | str], prefix: str = "") -> str:
    """The dotted field of a location: ``("boxes", 2, "size", 1)`` -> ``boxes[2].size[1]``,
    appended to ``prefix`` (itself a dotted field, or '')."""
    out = prefix
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out = f"{out}.{part}" if out else str(part)
    return out


def _field_at(root: yaml.Node, mark) -> str | None:
    """The dotted field of the scalar value that starts at ``mark`` below ``root`` (None:
    none, or a key's own text)."""
    if mark is None:
        return None
    stack: list[tuple[yaml.Node, str]] = [(root, "")]
    seen: set[int] = set()
    while stack:
        node, at = stack.pop()
        if id(node) in seen:
            continue
        seen.add(id(node))
        here = (node.start_mark.line, node.start_mark.column) == (mark.line, mark.column)
        if at and here and isinstance(node, yaml.ScalarNode):
            return at
        if isinstance(node, yaml.SequenceNode):
            stack.extend((item, f"{at}[{i}]") for i, item in enumerate(node.value))
        elif isinstance(node, yaml.MappingNode):
            for key_node, value_node in node.value:
                if key_node.tag == MERGE_TAG:
                    stack.append((value_node, at))
                elif isinstance(key_node, yaml.ScalarNode):
                    stack.append((value_node, dotted((key_node.value,), at)))
    return None


def _check_duplicates(loader: yaml.SafeLoader, node: yaml.Node, source: str, at: str) -> None:
    """Refuse a key given twice in any mapping below ``node`` (``at``: its dotted field)."""
    seen: set[int] = set()
    stack: list[tuple[yaml.Node, str]] = [(node, at)]
    while stack:
        node, at = stack.pop()
        if id(node) in seen:  # an alias: checked where its anchor is
            continue
        seen.add(id(node))
        if isinstance(node, yaml.SequenceNode):
            stack.extend((item, f"{at}[{i}]") for i, item in enumerate(node.value))
        elif isinstance(node, yaml.MappingNode):
            lines: dict[Any, int] = {}
            for key_node, value_node in node.value:
                if key_node.tag == MERGE_TAG:  # `<<: *base` merges a mapping, it is no key
                    stack.append((value_node, at))
                    continue
                key = loader.construct_object(key_node, deep=True)
                field = dotted((str(key),), at)
                line = key_node.start_mark.line + 1
                try:
                    if key in lines:
                        where = (
                            f"twice at line {line}"
                            if lines[key] == line
                            else f"at line {lines[key]} and again at line {line}"
                        )
                        raise InputError(source, field, f"duplicate key, {where}")
                    lines[key] = line
                except TypeError:  # an unhashable (mapping or list) key: PyYAML refuses it
                    continue
                stack.append((value_node, field))


def parse_yaml(text: str, source: str | Path) -> Any:
    """Parse YAML text read from ``source`` (named in errors) with duplicate keys refused.

    Returns the document (None for an empty one), a copy the caller may change. Syntax errors
    and duplicate keys are InputErrors naming the source. The same text read again (a sweep
    checks every combination with the same base scenario and world files) is parsed once:
    PyYAML's pure-Python parser was 85 % of loading a scenario.
    """
    return copy.deepcopy(_parsed(text, str(source)))


_NODE_EVENTS = (yaml.ScalarEvent, yaml.SequenceStartEvent, yaml.MappingStartEvent)


def _count_values(text: str, source: str) -> None:
    """Refuse a document of more than MAX_NODES values before the pure-Python parse, which
    took 22 s for a 1 MB file of them, from libyaml's events (0.6 s there). A text libyaml
    does not read is left to that parse, whose errors are the ones reported."""
    if not yaml.__with_libyaml__:
        return
    count = 0
    try:
        for event in yaml.parse(text, Loader=yaml.CSafeLoader):
            if isinstance(event, _NODE_EVENTS):
                count += 1
                if count > MAX_NODES:
                    at = f"line {event.start_mark.line + 1}"
                    why = f"{at}: the document holds more than {MAX_NODES} values (the limit)"
                    raise InputError(source, "", why)
    except yaml.YAMLError:
        return


@functools.lru_cache(maxsize=32)
def _parsed(text: str, source: str) -> Any:
    _count_values(text, source)
    try:
        loader = StrictLoader(text)
        try:
            node = loader.get_single_node()
            if node is None:
                return None
            _expanded_size(node, source)
            _check_duplicates(loader, node, source, "")
            try:
                return loader.construct_document(node)
            except yaml.constructor.ConstructorError as exc:  # a value: named by its field
                field = _field_at(node, exc.problem_mark)
                if field is None:
                    raise
                mark = exc.problem_mark
                where = f" (line {mark.line + 1}, column {mark.column + 1})"
                raise InputError(source, field, f"{exc.problem}{where}") from None
        finally:
            loader.dispose()
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        what = exc.problem or exc.context or "not valid YAML"
        raise InputError(source, "", f"{where}{what}") from None
    except yaml.YAMLError as exc:
        raise InputError(source, "", f"not valid YAML: {cut(str(exc))[1:-1]}") from None
    except RecursionError:
        raise InputError(source, "", f"nested more than {MAX_DEPTH} levels deep") from None


def read_yaml(path: str | Path) -> Any:
    """Read and parse a YAML file strictly (see :func:`parse_yaml`)."""
    return parse_yaml(read_text(path), path)


def require_mapping(data: Any, source: str | Path, what: str) -> dict:
    """``data`` as a dict, or an InputError: '<what> must be a mapping of keys, got ...'."""
    if isinstance(data, Mapping):
        return dict(data)
    got = "an empty document" if data is None else f"a {type(data).__name__}"
    raise InputError(source, "", f"{what} must be a mapping of keys, got {got}")


# Each kind of file: what it is called, the key every such file has, and what a file of it
# given to another kind's command is said to be.
_KINDS = {
    "scenario": ("a scenario", "world", "a scenario (snakeform run)"),
    "world": ("a world file", "floor", "a world file"),
    "sweep": ("a sweep file", "base", "a sweep file (snakeform sweep)"),
}


def check_kind(data: Mapping, source: str | Path, kind: str) -> None:
    """InputError when a file read as ``kind`` (scenario, world or sweep) lacks that kind's
    own key but has another kind's: it names what the file is, where the schema would list
    every key it does not know."""
    name, key, _ = _KINDS[kind]
    if key in data:
        return
    for other, (_, other_key, what) in _KINDS.items():
        if other != kind and other_key in data:
            raise InputError(source, "", f"is {what}, not {name} (no {key}: key)")
