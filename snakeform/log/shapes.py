"""The check of every message a log hands snakeform's readers against snakeform's schema of it.

The readers (export's tables, the report, replay) take a message's fields as its schema says
they are. A message of another shape (a field of the wrong type, a required one missing, a
payload that is no object) would stop them with a Python traceback, or turn into silent nulls;
:func:`shape_checker` refuses it instead, naming the topic, the message's log time, the field
and the reason.

Each message of a schema snakeform writes (a name of ``SCHEMA_NAMES``) is checked against the
current JSON schema of that name, read with two changes: integers must fit in 64 bits (the
tables' int64 columns; JSON Schema's ``integer`` takes 1e308), and a null member of an object
reads as absent (an older snakeform wrote ``null`` where messages now leave a field out): a
message that fails the check is checked again with its nulls dropped, and handed on so. A
protobuf scan decoded against the current schema record has its shape by construction and is
not checked again; one of another schema record (an older log's JSON scans, or an edited
record) is checked in its decoded form. Messages of other schemas are not snakeform's and are
not read by its tables, so they pass unchecked. jsonschema-rs does the checking: about 3 us a
message, 5 % of reading a log.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache
from pathlib import Path
from typing import Any

from snakeform.errors import InputError
from snakeform.log.schemas.catalogue import PROTOBUF, SCHEMA_NAMES, encodings, schema, schema_bytes

_INT64 = (-(2**63), 2**63 - 1)
_REASON_CHARS = 200

# (a payload in its JSON form, its log time in ns) -> the payload, checked (see shape_checker)
Checker = Callable[[Any, int], Any]


def _bounded(node: Any) -> Any:
    """A JSON schema with each ``integer`` bounded to int64 (the bounds it has, kept)."""
    if isinstance(node, list):
        return [_bounded(x) for x in node]
    if not isinstance(node, dict):
        return node
    out = {k: _bounded(v) for k, v in node.items()}
    if out.get("type") == "integer":
        out["minimum"] = max(out.get("minimum", _INT64[0]), _INT64[0])
        out["maximum"] = min(out.get("maximum", _INT64[1]), _INT64[1])
    return out


@cache
def _validator(name: str) -> Any:
    import jsonschema_rs  # 18 ms to import, which a run, not reading logs, does not pay

    return jsonschema_rs.validator_for(_bounded(schema(name)))


def _without_nulls(value: Any) -> Any:
    """``value`` with every null member of an object left out, at every depth."""
    if isinstance(value, dict):
        return {k: _without_nulls(v) for k, v in value.items() if v is not None}
    if isinstance(value, list):
        return [_without_nulls(v) for v in value]
    return value


def shape_checker(
    path: Path, topic: str, schema_name: str, schema_data: bytes | None
) -> Checker | None:
    """The check of ``topic``'s messages (``path``: the log, for the error), or None where
    there is nothing to check: a schema snakeform does not write, or protobuf decoded against
    the current schema record (``schema_data``: the channel's). The checker returns the payload
    to read (its nulls dropped if it holds any where the schema has none) and raises
    InputError for one of the wrong shape."""
    if schema_name not in SCHEMA_NAMES:
        return None
    if encodings(schema_name)[0] == PROTOBUF and schema_data == schema_bytes(schema_name):
        return None  # its decoder builds the schema's shape (the scans: 1081 floats each)
    validator = _validator(schema_name)

    def check(payload: Any, log_time_ns: int) -> Any:
        if validator.is_valid(payload):
            return payload
        payload = _without_nulls(payload)
        if validator.is_valid(payload):
            return payload
        error = next(iter(validator.iter_errors(payload)))
        where = ".".join(map(str, error.instance_path))
        reason = error.message
        if len(reason) > _REASON_CHARS:  # a long value: its head, and the rule it breaks
            reason = f"{reason[: _REASON_CHARS // 3]}...{reason[-_REASON_CHARS // 2 :]}"
        raise InputError(
            path,
            f"{topic}: {where}" if where else topic,
            f"{reason} (the message at {log_time_ns / 1e9:.3f} s, schema {schema_name})",
        )

    return check
