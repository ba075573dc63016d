"""Validation of payloads and logs against snakeform's schemas and conventions.

Needs jsonschema, a development dependency, imported only when a validator is first built.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import orjson
from mcap.records import Channel, Message, Schema

from snakeform.log.format import encode_payload
from snakeform.log.reader import decode_payload, report_damage
from snakeform.log.scanner import ScanStatus, require_footer, scan_records
from snakeform.log.schemas.catalogue import (
    MESSAGE_ENCODING,
    PROTOBUF,
    SCHEMA_ENCODING,
    SCHEMA_NAMES,
    encodings,
    json_schema_bytes,
)


class InvalidMessageError(ValueError):
    """A message does not match its schema."""


class InvalidLogError(ValueError):
    """A log breaks snakeform's conventions; ``problems`` lists what (at most 20)."""

    def __init__(self, path: str | os.PathLike[str], problems: Sequence[str], total: int):
        self.path = str(path)
        self.problems = list(problems)
        self.total = total
        super().__init__(f"{path}: {total} problem(s): " + "; ".join(self.problems))


def short_error(exc: BaseException) -> str:
    """A validation error in one line: where in the document, and what."""
    message = getattr(exc, "message", None) or str(exc)
    path = getattr(exc, "absolute_path", None)
    where = "/".join(str(p) for p in path) if path else ""
    return f"{where}: {message}" if where else message


_NUMBER_TYPES = {int, float}


def _is_number(x: object) -> bool:
    return (isinstance(x, int | float)) and not isinstance(x, bool)


def _finite(values: list) -> bool:
    return bool(np.isfinite(np.asarray(values, dtype=np.float64)).all())


@functools.lru_cache(maxsize=128)
def _compile(schema_data: bytes) -> Any:
    """A validator of the JSON schema ``schema_data``, checked against its metaschema once."""
    import jsonschema  # a development dependency, needed only to validate

    schema = orjson.loads(schema_data)

    base = jsonschema.validators.validator_for(schema, default=jsonschema.Draft202012Validator)
    base.check_schema(schema)
    general_items = base.VALIDATORS["items"]

    def items(validator: Any, item_schema: Any, instance: Any, parent: Any) -> Iterator[Any]:
        # A scan holds thousands of numbers; checking them one by one through jsonschema is
        # 100x slower than this loop, which gives the same verdict for {"type": "number"}.
        if item_schema == {"type": "number"} and isinstance(instance, list):
            if set(map(type, instance)) <= _NUMBER_TYPES:
                return
            for index, x in enumerate(instance):
                if not _is_number(x):
                    yield jsonschema.ValidationError(f"{x!r} is not of type 'number'", path=[index])
            return
        yield from general_items(validator, item_schema, instance, parent)

    cls = jsonschema.validators.extend(base, {"items": items})
    return cls(schema)


def validator_for(schema_name: str) -> Any:
    """The (cached) validator of the schema called ``schema_name`` (of its JSON form: a
    protobuf message is validated decoded)."""
    return _compile(json_schema_bytes(schema_name))


def validate_payload(schema_name: str, payload: Mapping[str, Any]) -> None:
    """Encode ``payload`` as the recorder would and validate it against ``schema_name``.

    Catches what orjson hides: NaN or Infinity in a numeric-only field becomes null and fails
    here. Raises InvalidMessageError. Needs jsonschema (a development dependency).
    """
    document = orjson.loads(encode_payload(payload))
    try:
        validator_for(schema_name).validate(document)
    except Exception as exc:
        raise InvalidMessageError(f"{schema_name}: {short_error(exc)}") from None


def validate_log(
    path: str | os.PathLike[str],
    *,
    allow_truncated: bool = False,
    every: int = 1,
    max_problems: int = 20,
) -> int:
    """Check a whole log against snakeform's conventions and return its message count.

    Every channel has a known schema (a name of SCHEMA_NAMES) and is JSON with a ``jsonschema``
    schema, or has the encodings snakeform writes that schema in (protobuf scans); every JSON
    message is strict JSON that validates against the schema stored in the file for its
    channel, and every protobuf one decodes (against the file's FileDescriptorSet) to what
    validates against the schema's JSON form; log_time == publish_time; log times never
    decrease; a top-level timestamp is not later than the log time. ``every``: check the
    schema of one message in ``every`` per channel (the first included; the other checks cover
    all messages), since jsonschema takes ~0.2 ms a message. Raises InvalidLogError listing the
    problems; InputError for a file that is not MCAP, or cut (unless ``allow_truncated``).
    Needs jsonschema.
    """
    if every < 1:
        raise ValueError(f"every must be >= 1, not {every}")
    p = Path(path)
    if not allow_truncated:
        require_footer(p, "truncated: no footer")
    status = ScanStatus()
    schemas: dict[int, Schema] = {}
    channels: dict[int, tuple[str, Any, tuple[str, str, bytes | None]]] = {}
    seen: dict[int, int] = {}
    problems: list[str] = []
    total = 0

    def problem(text: str) -> None:
        nonlocal total
        total += 1
        if len(problems) < max_problems:
            problems.append(text)

    count = 0
    last_t = -1
    for record in scan_records(p, status):
        if isinstance(record, Schema):
            schemas[record.id] = record
        elif isinstance(record, Channel):
            validator = None
            schema_record = schemas.get(record.schema_id)
            decoding = (record.message_encoding, "", None)
            if schema_record is None:
                problem(f"{record.topic}: no schema")
            elif schema_record.name not in SCHEMA_NAMES:
                problem(f"{record.topic}: unknown schema name {schema_record.name!r}")
            else:
                name = schema_record.name
                pair = (record.message_encoding, schema_record.encoding)
                if pair not in ((MESSAGE_ENCODING, SCHEMA_ENCODING), encodings(name)):
                    problem(f"{record.topic}: message and schema encodings {pair} for {name}")
                else:
                    decoding = (record.message_encoding, name, bytes(schema_record.data))
                    try:
                        json_schema = (
                            decoding[2] if pair[1] == SCHEMA_ENCODING else json_schema_bytes(name)
                        )
                        validator = _compile(json_schema)
                    except Exception as exc:
                        problem(f"{record.topic}: bad schema {name}: {short_error(exc)}")
            channels[record.id] = (record.topic, validator, decoding)
        elif isinstance(record, Message):
            count += 1
            topic, validator, decoding = channels.get(
                record.channel_id, (f"#{record.channel_id}", None, (MESSAGE_ENCODING, "", None))
            )
            at = f"{topic} @ {record.log_time} ns"
            if record.channel_id not in channels:
                problem(f"{at}: message on an unknown channel")
            if record.publish_time != record.log_time:
                problem(f"{at}: publish_time {record.publish_time} != log_time")
            if record.log_time < last_t:
                problem(f"{at}: log time goes back (previous {last_t} ns)")
            last_t = max(last_t, record.log_time)
            try:
                document = decode_payload(*decoding, record.data)
            except orjson.JSONDecodeError as exc:
                problem(f"{at}: not strict JSON: {exc}")
                continue
            except ValueError as exc:
                problem(f"{at}: {exc}")
                continue
            if decoding[0] == PROTOBUF:
                # JSON has no NaN nor Infinity; protobuf does, and a scan is held to the same rule.
                bad = [k for k, v in document.items() if isinstance(v, list) and not _finite(v)]
                if bad:
                    problem(f"{at}: {', '.join(bad)}: a non-finite number")
            n_seen = seen.get(record.channel_id, 0)
            seen[record.channel_id] = n_seen + 1
            if validator is not None and n_seen % every == 0:
                errors = sorted(validator.iter_errors(document), key=lambda e: list(e.path))
                if errors:
                    problem(f"{at}: {short_error(errors[0])}")
            ts = document.get("timestamp") if isinstance(document, dict) else None
            if isinstance(ts, dict) and isinstance(ts.get("sec"), int):
                t_msg = ts["sec"] * 1_000_000_000 + int(ts.get("nsec", 0))
                if t_msg > record.log_time:
                    problem(f"{at}: timestamp {t_msg} ns is later than the log time")
    report_damage(p, status, allow_truncated, count)
    if total:
        raise InvalidLogError(p, problems, total)
    return count
