"""The flat columns of a topic's table, derived from the JSON schema of its channel.

Nested objects join their keys with ``_`` (``pose.x`` -> ``pose_x``, ``saturated.omega`` ->
``saturated_omega``, ``path.l_dot`` -> ``path_l_dot``); every quaternion also gets a derived
``..._yaw`` column (rad), e.g. ``pose_yaw`` beside ``pose_orientation_{x,y,z,w}`` (``yaw`` for a
transform's ``rotation``). Types: numbers -> float64, with NaN for null or absent; integers ->
int64; booleans -> bool (integers and booleans that may be absent, or inside an object that may
be: float64, NaN where absent); strings and enums -> str (None for null or absent); free-form
objects and arrays of objects -> compact JSON text; arrays of numbers or booleans (1.0 and
0.0: the sonar's ``hit``) -> 2D float64 (``arrays="keep"``) or left out (``arrays="drop"``).
Timestamps are left out: they equal the log time. Logs written before wrote null where messages
now leave a field out: both read as absent.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Literal

from snakeform.log.schemas.catalogue import schema
from snakeform.types import quaternion_yaw as _yaw

ArrayMode = Literal["keep", "drop"]
# Schemas whose rows are the items of one array field: (field, item schema).
EXPLODED = {"foxglove.FrameTransforms": ("transforms", "foxglove.FrameTransform")}


@dataclass(frozen=True, slots=True)
class ColumnSpec:
    """One flat column: its name, the key path into the payload and its kind.

    kind: ``float`` (float64, NaN for null or absent), ``int`` (int64), ``bool``, ``str``
    (None for null or absent), ``json`` (compact JSON text of the value), ``array`` (numbers;
    a 2D float64 column) or ``yaw`` (the yaw, rad, of the quaternion at ``path``).
    """

    name: str
    path: tuple[str, ...]
    kind: str


def _types(sub: Mapping[str, Any]) -> set[str]:
    t = sub.get("type")
    if t is None:
        return set()
    return {t} if isinstance(t, str) else set(t)


def _is_time(sub: Mapping[str, Any]) -> bool:
    return sub.get("title") in ("time", "duration") and set(sub.get("properties", {})) == {
        "sec",
        "nsec",
    }


def _kind(sub: Mapping[str, Any]) -> str | Mapping[str, Any]:
    """The column kind of a leaf schema, or the object schema to flatten."""
    if "oneOf" in sub:
        options = sub["oneOf"]
        if all("const" in o for o in options):
            values = [o["const"] for o in options]
            return "int" if all(isinstance(v, int) for v in values) else "str"
        objects = [o for o in options if _types(o) == {"object"} and "properties" in o]
        if len(objects) == 1 and all(o is objects[0] or _types(o) == {"null"} for o in options):
            return objects[0]
        return "json"
    if "enum" in sub:
        values = sub["enum"]
        return (
            "int" if all(isinstance(v, int) and not isinstance(v, bool) for v in values) else "str"
        )
    if "const" in sub:
        return "str" if isinstance(sub["const"], str) else "json"
    types = _types(sub) - {"null"}
    nullable = "null" in _types(sub)
    if types == {"number"}:
        return "float"
    if types == {"integer"}:
        return "float" if nullable else "int"
    if types == {"boolean"}:
        return "bool"
    if types == {"string"}:
        return "str"
    if types == {"object"}:
        return sub if sub.get("properties") else "json"
    if types == {"array"}:
        items = sub.get("items", {})
        numeric = ({"number"}, {"integer"}, {"boolean"})  # booleans as 1.0 and 0.0, as hits
        return "array" if _types(items) - {"null"} in numeric else "json"
    return "json"


def _flatten(
    obj_schema: Mapping[str, Any], prefix: tuple[str, ...], optional: bool = False
) -> list[ColumnSpec]:
    """The columns of an object's fields; optional: the object may be absent (left out of
    its parent's ``required``, or a oneOf with null in older schemas), so its integers and
    booleans become float columns (NaN where it is absent). A field left out of ``required``
    is optional in the same way."""
    out: list[ColumnSpec] = []
    props = obj_schema.get("properties", {})
    required = set(obj_schema.get("required", props))
    for key, sub in props.items():
        path = (*prefix, key)
        if _is_time(sub):
            continue  # timestamps equal the log time (time_s); lifetimes are in JSON columns
        kind = _kind(sub)
        absent = optional or key not in required
        if isinstance(kind, Mapping):
            out += _flatten(kind, path, absent or kind is not sub)
            if set(kind.get("properties", {})) == {"x", "y", "z", "w"}:
                name = "_".join((*path[:-1], "yaw")) if len(path) > 1 else "yaw"
                out.append(ColumnSpec(name, path, "yaw"))
        else:
            if absent and kind in ("bool", "int"):
                kind = "float"
            out.append(ColumnSpec("_".join(path), path, kind))
    return out


def columns_for(schema_name: str, arrays: ArrayMode = "keep") -> tuple[ColumnSpec, ...]:
    """The flat field columns of a snakeform schema (without time_s, time_ns and robot).

    For ``foxglove.FrameTransforms`` these are the columns of one transform (a row per
    transform). Raises ValueError for a schema name snakeform does not write.
    """
    if arrays not in ("keep", "drop"):
        raise ValueError(f"arrays must be 'keep' or 'drop', not {arrays!r}")
    item = EXPLODED.get(schema_name)
    sch = schema(item[1] if item else schema_name)
    cols = [c for c in _flatten(sch, ()) if c.path != ("robot",)]
    if arrays == "drop":
        cols = [c for c in cols if c.kind != "array"]
    return tuple(cols)


def getter(path: tuple[str, ...]) -> Callable[[Mapping[str, Any]], Any]:
    """A function reading the value at key ``path`` of a payload (None where it is absent)."""
    if len(path) == 1:
        (a,) = path
        return lambda d: d.get(a)
    if len(path) == 2:
        a, b = path

        def get2(d: Mapping[str, Any]) -> Any:
            x = d.get(a)
            return x.get(b) if isinstance(x, dict) else None

        return get2

    def get(d: Mapping[str, Any]) -> Any:
        x: Any = d
        for k in path:
            if not isinstance(x, dict):
                return None
            x = x.get(k)
        return x

    return get


def quaternion_yaw(q: Mapping[str, float] | None) -> float:
    """Yaw (rad, about z) of a quaternion {x, y, z, w}; NaN for None."""
    if not q:
        return math.nan
    return _yaw(q.get("x", 0.0), q.get("y", 0.0), q.get("z", 0.0), q.get("w", 1.0))
