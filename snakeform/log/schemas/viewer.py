"""The rule the open-source Foxglove viewers' JSON-schema reader holds a schema to.

Foxglove Studio 1.48 (``parseJsonSchema`` of its mcap-support package; Lichtblick keeps the
same code) turns a channel's JSON schema into message definitions before it decodes a single
message, and gives up on the whole topic at the first property it cannot type. It reads only
``type``, ``properties``, ``items``, ``oneOf``, ``title`` and ``contentEncoding``:

- the root, and every object, is ``"type": "object"`` with a ``properties`` mapping;
- a property is ``oneOf`` alternatives that all hold a numeric ``const`` (an enum; each
  alternative titled), or has one string ``type``: ``boolean``, ``string`` (no
  ``contentEncoding``, or ``base64``), ``number``, ``integer``, ``object`` (read recursively) or
  ``array`` whose ``items`` is a boolean, string (no ``contentEncoding``), number, integer or
  object schema.

Anything else throws there: a list of types (``["number", "null"]``), ``"null"``, a ``oneOf``
with a null alternative, a property with only ``enum`` or ``const``, a missing ``type``, an
object without ``properties``. So snakeform's schemas write a field that may be absent as its
one type, left out of ``required``, and its messages leave the field out instead of writing
null. Other keywords (``required``, ``enum``, ``const`` beside a ``type``, ``if``/``then``/
``else``) are ignored by that reader and kept for validation.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

_SCALARS = ("boolean", "number", "integer")


def _object_problems(schema: Any, where: str) -> list[str]:
    if not isinstance(schema, Mapping) or schema.get("type") != "object":
        got = schema.get("type") if isinstance(schema, Mapping) else schema
        return [f'{where}: expected "type": "object", got {got!r}']
    props = schema.get("properties")
    if not isinstance(props, Mapping):
        return [f"{where}: an object without a properties mapping"]
    out: list[str] = []
    for name, sub in props.items():
        out += _property_problems(sub, f"{where}.{name}" if where else name)
    return out


def _is_number(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)


def _property_problems(sub: Any, where: str) -> list[str]:
    if not isinstance(sub, Mapping):
        return [f"{where}: not a schema"]
    one_of = sub.get("oneOf")
    if isinstance(one_of, list):
        if all(isinstance(a, Mapping) and _is_number(a.get("const")) for a in one_of) and all(
            isinstance(a.get("title"), str) for a in one_of
        ):
            return []
        return [f"{where}: oneOf alternatives must all be titled numeric consts"]
    t = sub.get("type")
    if t in _SCALARS:
        return []
    if t == "string":
        enc = sub.get("contentEncoding")
        return [] if enc in (None, "base64") else [f"{where}: contentEncoding {enc!r}"]
    if t == "object":
        return _object_problems(sub, where)
    if t == "array":
        items = sub.get("items")
        it = items.get("type") if isinstance(items, Mapping) else None
        if it in _SCALARS or (it == "string" and items.get("contentEncoding") is None):
            return []
        if it == "object":
            return _object_problems(items, f"{where}[]")
        return [f"{where}: unsupported array items type {it!r}"]
    return [f"{where}: unsupported type {t!r}"]


def viewer_problems(schema: Mapping[str, Any]) -> list[str]:
    """Every place where a message's JSON schema breaks the open-source Foxglove viewers' rule
    (see the module), as ``dotted.path: reason``; empty when they can decode its messages."""
    return _object_problems(schema, "")
