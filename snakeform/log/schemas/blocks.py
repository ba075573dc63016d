"""The building blocks of snakeform's JSON schemas, shaped as Foxglove's: objects that list
every field as required (but the ``optional`` ones, left out of a message when absent) and
refuse unknown keys, Foxglove's time, vectors, poses, colours, enums and arrays. Every property
has one string ``type`` (:mod:`.viewer`: the open-source Foxglove viewers read nothing else)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

JsonDict = dict[str, Any]
NUMBER: JsonDict = {"type": "number"}
STRING: JsonDict = {"type": "string"}
BOOL: JsonDict = {"type": "boolean"}


def obj(
    properties: Mapping[str, JsonDict],
    *,
    required: Sequence[str] | None = None,
    optional: Sequence[str] = (),
    title: str | None = None,
    description: str | None = None,
) -> JsonDict:
    """An object schema; ``required`` defaults to every property but the ``optional`` ones
    (fields a message leaves out when they are absent)."""
    out: JsonDict = {}
    if title is not None:
        out["title"] = title
    if description is not None:
        out["description"] = description
    out["type"] = "object"
    out["properties"] = dict(properties)
    if required is None:
        required = [k for k in properties if k not in optional]
    out["required"] = list(required)
    out["additionalProperties"] = False
    return out


def described(schema: JsonDict, description: str) -> JsonDict:
    return {**schema, "description": description}


def time_of(description: str) -> JsonDict:
    return obj(
        {
            "sec": {"type": "integer", "minimum": 0},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999},
        },
        title="time",
        description=description,
    )


def duration_of(description: str) -> JsonDict:
    return obj(
        {
            "sec": {"type": "integer"},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999},
        },
        title="duration",
        description=description,
    )


def vector3(description: str = "Vector in 3D space") -> JsonDict:
    return obj(
        {"x": NUMBER, "y": NUMBER, "z": NUMBER},
        title="foxglove.Vector3",
        description=description,
    )


def point3() -> JsonDict:
    return obj(
        {"x": NUMBER, "y": NUMBER, "z": NUMBER},
        title="foxglove.Point3",
        description="A point representing a position in 3D space",
    )


def quaternion(description: str = "Quaternion denoting orientation in 3D space") -> JsonDict:
    return obj(
        {"x": NUMBER, "y": NUMBER, "z": NUMBER, "w": NUMBER},
        title="foxglove.Quaternion",
        description=description,
    )


def pose(description: str = "A position and orientation in 3D space") -> JsonDict:
    return obj(
        {"position": vector3("Point denoting position in 3D space"), "orientation": quaternion()},
        title="foxglove.Pose",
        description=description,
    )


def color(description: str = "A color in RGBA format") -> JsonDict:
    c = {"type": "number", "minimum": 0, "maximum": 1}
    return obj({"r": c, "g": c, "b": c, "a": c}, title="foxglove.Color", description=description)


def enum_of(title: str, description: str, values: Sequence[tuple[str, int]]) -> JsonDict:
    return {
        "title": title,
        "description": description,
        "oneOf": [{"title": name, "const": value} for name, value in values],
    }


def array_of(items: JsonDict, description: str) -> JsonDict:
    return {"type": "array", "items": items, "description": description}


def indices() -> JsonDict:
    return array_of({"type": "integer", "minimum": 0}, "Indices into `points` and `colors`")


def stamped(time_description: str, properties: Mapping[str, JsonDict], **kwargs: Any) -> JsonDict:
    """An object schema (see :func:`obj`) whose first field is a Foxglove ``timestamp``."""
    return obj({"timestamp": time_of(time_description), **properties}, **kwargs)
