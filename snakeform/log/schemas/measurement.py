"""``snakeform.Measurement``: a follower's :class:`~snakeform.types.Measurement` exactly as its
controller received it, derived from the dataclasses themselves.

The schema, the encoder and the decoder all walk the fields of ``Measurement`` (and of the
``Detection``, ``Obstacle`` and ``Pose2D`` inside it), so a field added to one of them is logged
and read back without a change here. Floats are written at full precision (orjson writes the
shortest text that reads back to the same double), so a decoded measurement equals the one the
controller got, bit for bit: :mod:`snakeform.analysis.replay` relies on it.

:class:`MeasurementEncoder` writes the same bytes from byte templates (one per follower and
shape: which optional sub-messages are present), its values read with one ``attrgetter`` and
encoded with the tick's other follower messages in one orjson call
(:mod:`snakeform.log.schemas.followers`).

Strict JSON has no infinity: the two plain floats whose +inf means nothing in range
(``obstacle.rho_o``, ``front``: :data:`INF_MEANS_NOTHING`) are left out for it; an optional
field (``detection.rho``, ``detection`` itself) is left out for None (no field is ever
``null``: :mod:`.viewer`). Every other float is required: any other non-finite value cannot be
logged and raises ValueError, and a message without it does not decode. Logs written before
wrote ``null`` for the absent ones: they decode the same.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import math
import operator
import types
import typing
from collections.abc import Callable, Mapping
from typing import Any

from snakeform.log.schemas.blocks import BOOL, NUMBER, STRING, JsonDict, described, obj, stamped
from snakeform.log.schemas.templates import marks, template
from snakeform.types import Measurement

MEASUREMENT_SCHEMA = "snakeform.Measurement"
# (class, field) of the plain floats for which +inf means "nothing in range" (left out of a
# message); the others (times, odometry, true values, bearings) are finite in every measurement.
INF_MEANS_NOTHING = frozenset({("Obstacle", "rho_o"), ("Measurement", "front")})


def _inf_absent(owner: str, name: str, kind: str) -> bool:
    """Whether field name of class owner is a float for which +inf means nothing in range."""
    return kind == "float" and (owner, name) in INF_MEANS_NOTHING


# One field's plan: (name, kind, optional, payload) where kind is "float", "int", "bool", "str",
# "enum" (payload: the enum class) or "dataclass" (payload: the class).
_Plan = tuple[tuple[str, str, bool, Any, Any], ...]


def _kind_of(tp: Any) -> tuple[str, bool, Any]:
    optional = False
    if isinstance(tp, types.UnionType) or typing.get_origin(tp) is typing.Union:
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(args) != 1:
            raise TypeError(f"unsupported union {tp!r}")
        optional, tp = True, args[0]
    if isinstance(tp, type) and issubclass(tp, enum.Enum):
        return "enum", optional, tp
    if dataclasses.is_dataclass(tp):
        return "dataclass", optional, tp
    for kind, py in (("bool", bool), ("int", int), ("float", float), ("str", str)):
        if tp is py:
            return kind, optional, None
    raise TypeError(f"unsupported field type {tp!r}")


@functools.cache
def _plan(cls: type) -> _Plan:
    hints = typing.get_type_hints(cls)
    out = []
    for f in dataclasses.fields(cls):
        kind, optional, payload = _kind_of(hints[f.name])
        default = f.default if f.default is not dataclasses.MISSING else dataclasses.MISSING
        out.append((f.name, kind, optional, payload, default))
    return tuple(out)


def _enum_type(values: list[Any]) -> str:
    if all(isinstance(v, str) for v in values):
        return "string"
    if all(isinstance(v, int) and not isinstance(v, bool) for v in values):
        return "integer"
    raise TypeError(f"enum values of mixed types: {values!r}")


def _schema_of(cls: type) -> JsonDict:
    props: dict[str, JsonDict] = {}
    absent: list[str] = []  # fields left out of a message for None (or +inf: INF_MEANS_NOTHING)
    for name, kind, optional, payload, _ in _plan(cls):
        inf_absent = _inf_absent(cls.__name__, name, kind)
        if optional or inf_absent:
            absent.append(name)
        if kind == "dataclass":
            sub = _schema_of(payload)
            props[name] = described(sub, "absent: None") if optional else sub
            continue
        if kind == "float":
            if optional:
                s = described(NUMBER, "absent: None")
            elif inf_absent:
                s = described(NUMBER, "absent: +inf (nothing in range)")
            else:
                s = dict(NUMBER)
        elif kind == "enum":
            values = [m.value for m in payload]
            s = {"type": _enum_type(values), "enum": values}
        else:
            s = dict({"bool": BOOL, "int": {"type": "integer"}, "str": STRING}[kind])
        props[name] = s
    return obj(props, optional=absent, title=f"snakeform.{cls.__name__}")


def measurement() -> JsonDict:
    """The ``snakeform.Measurement`` schema: robot, dt and every field of Measurement."""
    inner = _schema_of(Measurement)
    return stamped(
        "Simulated time of the control tick",
        {
            "robot": described(STRING, "The follower whose controller received it"),
            "dt": described({"type": "number"}, "the control period it was stepped with, s"),
            **inner["properties"],
        },
        optional=[k for k in inner["properties"] if k not in inner["required"]],
        title=MEASUREMENT_SCHEMA,
        description="A follower's Measurement exactly as its controller received it",
    )


def _encode(value: Any) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name, kind, optional, payload, _ in _plan(type(value)):
        x = getattr(value, name)
        if x is None:
            continue
        if kind == "dataclass":
            out[name] = _encode(x)
        elif kind == "float":
            x = float(x)
            if math.isfinite(x):
                out[name] = x
            elif x != math.inf or optional or not _inf_absent(type(value).__name__, name, kind):
                raise ValueError(f"{type(value).__name__}.{name}: cannot log {x!r}")
        elif kind == "enum":
            out[name] = payload(x).value
        else:
            out[name] = x
    return out


def measurement_msg(robot: str, meas: Measurement, dt: float) -> JsonDict:
    """snakeform.Measurement payload (without timestamp) of follower ``robot``'s measurement,
    stepped with control period dt (s)."""
    return {"robot": robot, "dt": float(dt), **_encode(meas)}


def _converter(owner: str, name: str, kind: str, optional: bool, payload: Any):
    """The leaf's conversion as _encode makes it, for orjson to write (None: the value as it
    is; an enum's member stays a member, which orjson writes as its value)."""
    if kind == "float":
        inf_absent = not optional and _inf_absent(owner, name, kind)

        def to_float(x: Any) -> float | None:
            if x is None:
                return None
            x = float(x)
            if math.isfinite(x):
                return x
            if x == math.inf and inf_absent:
                return None
            raise ValueError(f"{owner}.{name}: cannot log {x!r}")

        to_float.keeps_finite_floats = True  # type: ignore[attr-defined]
        return to_float
    if kind == "enum":
        return lambda x: x if x.__class__ is payload or x is None else payload(x)
    return None


@functools.cache
def _optional_paths(cls: type, prefix: str = "") -> tuple[str, ...]:
    """The dotted paths of cls's optional dataclass fields, depth first."""
    out: list[str] = []
    for name, kind, optional, payload, _ in _plan(cls):
        if kind == "dataclass":
            path = prefix + name
            out += [path] if optional else []
            out += _optional_paths(payload, path + ".")
    return tuple(out)


def _shape(cls: type, present: frozenset[str], absent: frozenset[str], it, prefix: str = ""):
    """(payload with placeholders from ``it``, [(dotted path, converter, may be None)]) of
    cls's fields: the optional dataclasses in ``present`` filled and the others left out, as
    are the leaves in ``absent``."""
    doc: dict[str, Any] = {}
    leaves: list[tuple[str, Callable[[Any], Any] | None, bool]] = []
    for name, kind, optional, payload, _ in _plan(cls):
        path = prefix + name
        if kind == "dataclass":
            if optional and path not in present:
                continue
            doc[name], sub = _shape(payload, present, absent, it, path + ".")
            leaves += sub
        else:
            if path not in absent:
                doc[name] = next(it)
            conv = _converter(cls.__name__, name, kind, optional, payload)
            leaves.append((path, conv, optional or _inf_absent(cls.__name__, name, kind)))
    return doc, leaves


# A template's key: which optional dataclasses are present, and which of the shape's leaves are
# absent (their absent_mask).
_Key = tuple[tuple[bool, ...], bytes]


class MeasurementEncoder:
    """The snakeform.Measurement bytes of followers' measurements, stepped with control
    period dt (s): :meth:`values` reads a measurement's values, :meth:`template` gives the
    follower's template for them; ``template % (sec, nsec, *texts)`` is orjson's encoding of
    ``{"timestamp": ..., **measurement_msg(robot, meas, dt)}``. A template is made once per
    follower and presence pattern (absent fields are left out, not written null)."""

    def __init__(self, dt: float) -> None:
        self._dt = float(dt)
        self._paths = _optional_paths(Measurement)
        self._parts = [path.split(".") for path in self._paths]
        # presence key -> (getter, converters, paths, float leaves, other converted leaves)
        self._shapes: dict[tuple[bool, ...], tuple[Any, tuple, tuple[str, ...], tuple, tuple]] = {}
        self._templates: dict[tuple[str, _Key], bytes] = {}

    def _present(self, meas: Measurement) -> tuple[bool, ...]:
        out = []
        for parts in self._parts:
            x: Any = meas
            for part in parts:
                x = getattr(x, part, None)
            out.append(x is not None)
        return tuple(out)

    def _present_set(self, key: tuple[bool, ...]) -> frozenset[str]:
        return frozenset(p for p, on in zip(self._paths, key, strict=True) if on)

    def _shape(self, key: tuple[bool, ...]) -> tuple[Any, tuple, tuple[str, ...], tuple, tuple]:
        _, leaves = _shape(Measurement, self._present_set(key), frozenset(), iter(marks(1000)))
        paths = [p for p, _, _ in leaves]
        get = operator.attrgetter(*paths)
        getter = get if len(paths) > 1 else (lambda m: (get(m),))
        convs = tuple(c for _, c, _ in leaves)
        floats = tuple(i for i, c in enumerate(convs) if getattr(c, "keeps_finite_floats", False))
        others = tuple(i for i, c in enumerate(convs) if c is not None and i not in floats)
        return getter, convs, tuple(paths), floats, others

    def values(self, meas: Measurement) -> tuple[tuple[bool, ...], list[Any]] | None:
        """(shape, the values in the template's order: None for absent) of a measurement; None
        when it does not fit a template (measurement_msg then raises the reason, or encodes it
        itself)."""
        key = self._present(meas)
        shape = self._shapes.get(key)
        if shape is None:
            shape = self._shapes[key] = self._shape(key)
        getter, convs, _, floats, others = shape
        try:
            out = list(getter(meas))
            isfinite = math.isfinite
            for i in floats:  # a finite float is its own conversion
                x = out[i]
                if x.__class__ is not float or not isfinite(x):
                    out[i] = convs[i](x)
            for i in others:
                out[i] = convs[i](out[i])
            return key, out
        except (AttributeError, TypeError, ValueError):
            return None

    def template(self, robot: str, key: _Key) -> bytes:
        """Follower ``robot``'s template of a measurement of key: its shape (after
        :meth:`values`) and which of its values write null (1 a value; those fields are left
        out, as measurement_msg leaves every None out)."""
        out = self._templates.get((robot, key))
        if out is None:
            present, mask = key
            paths = self._shapes[present][2]
            gone = [i for i, off in enumerate(mask) if off]
            absent = frozenset(paths[i] for i in gone)
            doc, leaves = _shape(
                Measurement, self._present_set(present), absent, iter(marks(1000)[2:])
            )
            m = marks(2)
            payload = {"timestamp": {"sec": m[0], "nsec": m[1]}, "robot": robot, "dt": self._dt}
            slots = 2 + len(leaves) - len(gone)
            out = self._templates[(robot, key)] = template({**payload, **doc}, slots)
        return out


def _decode(cls: type, data: Any, where: str) -> Any:
    if not isinstance(data, Mapping):
        raise ValueError(f"{where}: not an object")
    kwargs = {}
    for name, kind, optional, payload, default in _plan(cls):
        x = data.get(name)  # absent, or null in logs written before: None (or +inf)
        if x is None:
            if optional:
                kwargs[name] = None
            elif _inf_absent(cls.__name__, name, kind):
                kwargs[name] = math.inf
            elif default is dataclasses.MISSING:
                raise ValueError(f"{where}.{name}: {'null' if name in data else 'missing'}")
        elif kind == "dataclass":
            kwargs[name] = _decode(payload, x, f"{where}.{name}")
        elif kind == "float":
            if isinstance(x, bool) or not isinstance(x, int | float):
                raise ValueError(f"{where}.{name}: not a number")
            kwargs[name] = float(x)
        elif kind == "enum":
            try:
                kwargs[name] = payload(x)
            except ValueError:
                raise ValueError(f"{where}.{name}: unknown value {x!r}") from None
        else:
            kwargs[name] = x
    return cls(**kwargs)


def measurement_from_msg(data: Mapping[str, Any]) -> tuple[Measurement, float]:
    """The Measurement and dt (s) of a ``snakeform.Measurement`` payload; ValueError naming
    the field for a payload that is not one."""
    dt = data.get("dt")
    if isinstance(dt, bool) or not isinstance(dt, int | float) or not dt > 0:
        raise ValueError("dt: not a positive number")
    return _decode(Measurement, data, "measurement"), float(dt)
