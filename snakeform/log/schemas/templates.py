"""Byte templates of JSON messages: a payload's bytes with ``%s`` where its values go.

A template is orjson's encoding of a payload whose values are placeholder strings
(:func:`marks`), with each placeholder, quotes included, turned into a ``%s`` of bytes
formatting. The values of many messages go through one orjson call (:func:`texts`), so each
text is orjson's own and ``template % texts`` is exactly the bytes orjson writes for the
payload itself; the fixed parts (keys, names, frames, constants) are encoded once.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from typing import Any

import orjson

from snakeform.log.format import ORJSON_OPTIONS, encode_payload

_MARK = "\x00{}\x00"  # a placeholder string no name or frame holds


@functools.cache
def marks(n: int) -> tuple[str, ...]:
    """n placeholder strings, the values of a template's payload in the order they appear
    (made once per n: a run's encoders ask for the same few counts)."""
    return tuple(_MARK.format(i) for i in range(n))


def template(payload: Any, slots: int) -> bytes:
    """The JSON bytes of payload, whose strings ``marks(slots)[i]`` stand for value i, with
    each placeholder (quotes included) turned into a ``%s`` of bytes formatting. The
    placeholders must appear in the payload in their order (a dict's insertion order)."""
    data = encode_payload(payload).replace(b"%", b"%%")
    for mark in marks(slots):
        data = data.replace(orjson.dumps(mark), b"%s", 1)
    if data.count(b"%s") != slots:
        raise ValueError(f"template: {slots} placeholders expected, {data.count(b'%s')} found")
    return data


def texts(values: Sequence[Any]) -> list[bytes]:
    """orjson's text of each value (JSON scalars: numbers, None, bools, strings), from one
    orjson call; a string holding a comma falls back to one call per value."""
    out = orjson.dumps(values, option=ORJSON_OPTIONS)[1:-1].split(b",") if values else []
    if len(out) != len(values):
        out = [orjson.dumps(v, option=ORJSON_OPTIONS) for v in values]
    return out
