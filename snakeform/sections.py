"""A scenario section (a YAML mapping) -> the frozen config dataclass that consumes it.

The strict pydantic model of each dataclass is derived from the dataclass's own annotations,
so each setting has one source of truth, ranges included (:mod:`snakeform.ranges`): every
float must be finite (unless marked ``INFINITY_ALLOWED``), every integer fits in 64 bits, and
a refusal names the file, the dotted field, the value and the accepted range.

Angles are given in YAML in degrees with a ``_deg`` suffix and held in radians inside: a field
listed in the dataclass's ``ANGLE_FIELDS`` (or in :data:`ANGLE_FIELDS` here) is read from
``<name>_deg``.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import typing
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Annotated, Any

import annotated_types as at
from pydantic import AllowInfNan, ConfigDict, ValidationError, create_model

from snakeform.agents.follower_config import FollowerConfig
from snakeform.agents.leader import LeaderParams
from snakeform.agents.params import FollowerParams
from snakeform.errors import InputError
from snakeform.input_errors import validation_error
from snakeform.inputs import dotted
from snakeform.ranges import INT_MAX, InfinityAllowed

ANGLE_FIELDS: dict[type, frozenset[str]] = {
    FollowerParams: frozenset({"alpha_min", "alpha_max", "alpha_d", "alpha_od", "theta_delta"}),
    LeaderParams: frozenset({"turn_in_place"}),
    FollowerConfig: frozenset(
        {
            n
            for n in ("align_tolerance", "sweep_amplitude", "hysteresis_bearing")
            if n in {f.name for f in dataclasses.fields(FollowerConfig)}
        }
    ),
}


def angle_fields(cls: type) -> frozenset[str]:
    return ANGLE_FIELDS.get(cls) or getattr(cls, "ANGLE_FIELDS", frozenset())


def _tuples(x: Any) -> Any:
    if isinstance(x, list):
        return tuple(_tuples(i) for i in x)
    if isinstance(x, dict):
        return {k: _tuples(v) for k, v in x.items()}
    return x


def _field_type(hint: Any) -> Any:
    """A dataclass field's annotation as the model holds it: a float marked INFINITY_ALLOWED
    accepts +inf (the model refuses non-finite floats otherwise), and an integer without an
    upper bound is held to INT_MAX (see snakeform.ranges)."""
    meta = getattr(hint, "__metadata__", ())
    if any(isinstance(m, InfinityAllowed) for m in meta):
        return Annotated[hint, AllowInfNan(True)]
    base = typing.get_args(hint)[0] if meta else hint
    bounded = any(
        getattr(m, "le", None) is not None or getattr(m, "lt", None) is not None for m in meta
    )
    if base is int and not bounded:
        return Annotated[hint, at.Le(INT_MAX), at.Ge(-INT_MAX)]
    return hint


@functools.cache
def _model_for(cls: type):
    hints = typing.get_type_hints(cls, include_extras=True)
    spec = {}
    for f in dataclasses.fields(cls):
        if f.default is not dataclasses.MISSING:
            default = f.default
        elif f.default_factory is not dataclasses.MISSING:
            default = f.default_factory()
        else:
            default = ...
        spec[f.name] = (_field_type(hints[f.name]), default)
    return create_model(
        f"{cls.__name__}Model",
        __config__=ConfigDict(
            strict=True, extra="forbid", arbitrary_types_allowed=True, allow_inf_nan=False
        ),
        **spec,
    )


def build_dataclass(
    cls: type,
    data: Any,
    source: str | Path,
    prefix: str,
    base=None,
    also: Iterable[str] = (),
    elsewhere: Iterable[str] = (),
):
    """Validate a YAML mapping into the frozen dataclass ``cls``.

    ``base``: an instance whose values are the defaults (a preset); otherwise the dataclass's
    own defaults apply. Angles listed in ANGLE_FIELDS are read from ``<name>_deg`` in degrees.
    An unknown key's error lists the keys the section takes: the fields, and ``also`` (keys
    the caller took out of data first), without ``elsewhere`` (fields other keys set).
    """
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise InputError(source, prefix, f"must be a mapping, got {type(data).__name__}")
    names = {f.name for f in dataclasses.fields(cls)}
    angles = angle_fields(cls)
    values: dict[str, Any] = {}
    if base is not None:
        values.update({n: getattr(base, n) for n in names})
    renamed: dict[str, str] = {}
    for key, value in data.items():
        key = str(key)
        if key.endswith("_deg") and key[:-4] in angles:
            # Not a number: the model refuses it as it is, with the range in degrees.
            number = isinstance(value, int | float) and not isinstance(value, bool)
            values[key[:-4]] = math.radians(value) if number else value
            renamed[key[:-4]] = key
        elif key in angles:
            raise InputError(
                source, dotted((key,), prefix), f"angles are given in degrees: use {key}_deg"
            )
        elif key in names:
            values[key] = value
        else:
            fields = [n for n in names if n not in angles and n not in elsewhere]
            allowed = sorted([*fields, *(f"{n}_deg" for n in angles), *also])
            raise InputError(
                source, dotted((key,), prefix), f"unknown key (allowed: {', '.join(allowed)})"
            )
    model = _model_for(cls)
    try:
        checked = model.model_validate(_tuples(values))
    except ValidationError as e:
        raise validation_error(source, e, model, prefix, renamed) from None
    kwargs = {n: getattr(checked, n) for n in names}
    try:
        obj = cls(**kwargs)
        validate = getattr(obj, "validate", None)
        if callable(validate):
            validate()
    except (ValueError, TypeError) as e:
        # A check that names its field ("FollowerConfig.fixes: ...") is named by its key.
        field, sep, reason = str(e).removeprefix(f"{cls.__name__}.").partition(": ")
        if sep and str(e).startswith(f"{cls.__name__}.") and field.isidentifier():
            raise InputError(source, f"{prefix}.{field}", reason) from None
        raise InputError(source, prefix, str(e)) from None
    return obj
