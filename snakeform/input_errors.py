"""The one pydantic error formatter: a ValidationError as the :class:`~snakeform.errors.InputError`
of its first error (file, dotted field, reason), e.g. ``w.yaml: boxes[2].size[1]: must be a
number in [0.001, 10000], got -0.4``, for scenario, world and sweep files alike."""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import UnionType
from typing import Annotated, Any, Union, get_args, get_origin

from pydantic import BaseModel, ValidationError
from pydantic.fields import FieldInfo

from snakeform.errors import InputError, cut
from snakeform.inputs import dotted
from snakeform.ranges import describe


class _Cut:
    """A value whose ``!r`` is its repr cut to 80 characters (see :func:`cut`)."""

    def __init__(self, value: Any):
        self.value = value

    def __repr__(self) -> str:
        return cut(self.value)


def _unwrap(annotation: Any) -> Any:
    """Strip Annotated and Optional from a type annotation."""
    while True:
        origin = get_origin(annotation)
        if origin is Annotated:
            annotation = get_args(annotation)[0]
        elif origin in (Union, UnionType):
            args = [a for a in get_args(annotation) if a is not type(None)]
            annotation = args[0]
        else:
            return annotation


def _field_at(root: type[BaseModel] | None, loc: Sequence[int | str]) -> Any:
    """The annotation (or FieldInfo) of the value at ``loc`` below ``root``; None if unknown."""
    current: Any = root
    for part in loc:
        if isinstance(current, FieldInfo):
            current = current.annotation
        current = _unwrap(current)
        if isinstance(part, int):
            origin = get_origin(current)
            args = get_args(current)
            if origin is list and args:
                current = args[0]
            elif origin is tuple and len(args) == 2 and args[1] is Ellipsis:
                current = args[0]
            elif origin is tuple and part < len(args):
                current = args[part]
            else:
                return None
        else:
            if not (isinstance(current, type) and issubclass(current, BaseModel)):
                return None
            fields = {f.alias or k: f for k, f in current.model_fields.items()}
            if part not in fields:
                return None
            current = fields[part]
    return current


def _model_at(root: type[BaseModel] | None, loc: Sequence[int | str]) -> type[BaseModel] | None:
    """The model below ``root`` that holds the keys at ``loc`` (for 'allowed keys' hints)."""
    current = _field_at(root, loc) if loc else root
    if isinstance(current, FieldInfo):
        current = current.annotation
    current = _unwrap(current)
    return current if isinstance(current, type) and issubclass(current, BaseModel) else None


def _range_at(
    root: type[BaseModel] | None, loc: Sequence[int | str], scale: float
) -> tuple[str, str]:
    """The declared range of the value at ``loc`` ('' if none), e.g. 'in (0, 20]', and what
    the value must be ('a number', 'an integer')."""
    found = _field_at(root, loc)
    if found is None:
        return "", ""
    meta: list = []
    if isinstance(found, FieldInfo):
        meta = list(found.metadata)
        found = found.annotation
    meta = [n for m in meta for n in (m.metadata if isinstance(m, FieldInfo) else [m])]
    while get_origin(found) is Annotated or get_origin(found) in (Union, UnionType):
        if get_origin(found) is Annotated:
            meta = list(found.__metadata__) + meta
            found = get_args(found)[0]
        else:
            found = [a for a in get_args(found) if a is not type(None)][0]
    meta = [n for m in meta for n in (m.metadata if isinstance(m, FieldInfo) else [m])]
    return describe(tuple(meta), scale), "an integer" if found is int else "a number"


_REASONS = {
    "float_type": "must be a number, got {got!r}",
    "float_parsing": "must be a number, got {got!r}",
    "finite_number": "must be a finite number, got {got!r}",
    "int_type": "must be an integer, got {got!r}",
    "int_from_float": "must be an integer, got {got!r}",
    "int_parsing": "must be an integer, got {got!r}",
    "bool_type": "must be true or false, got {got!r}",
    "bool_parsing": "must be true or false, got {got!r}",
    "string_type": "must be a string, got {got!r}",
    "list_type": "must be a list, got {got!r}",
    "tuple_type": "must be a list, got {got!r}",
    "model_type": "must be a mapping of keys, got {got!r}",
    "dict_type": "must be a mapping of keys, got {got!r}",
    "model_attributes_type": "must be a mapping of keys, got {got!r}",
    "dataclass_type": "must be a mapping of keys, got {got!r}",
    "greater_than": "must be > {gt:g}, got {got!r}",
    "greater_than_equal": "must be >= {ge:g}, got {got!r}",
    "less_than": "must be < {lt:g}, got {got!r}",
    "less_than_equal": "must be <= {le:g}, got {got!r}",
    "too_short": "must have at least {min_length} items, got {actual_length}",
    "too_long": "must have at most {max_length} items, got {actual_length}",
    "string_too_short": "must not be empty",
    "literal_error": "must be one of {expected}, got {got!r}",
    "enum": "must be one of {expected}, got {got!r}",
    "missing": "required key is missing",
}


_RANGED = {
    "greater_than",
    "greater_than_equal",
    "less_than",
    "less_than_equal",
    "finite_number",
    "int_type",
    "int_from_float",
    "float_type",
}


def _reason(err: Mapping[str, Any], root: type[BaseModel] | None, scale: float = 1.0) -> str:
    kind, ctx = err["type"], err.get("ctx") or {}
    if kind in _RANGED:
        accepted, what = _range_at(root, err["loc"], scale)
        if accepted:
            what = "a finite number" if kind == "finite_number" else what
            got = err.get("input")
            if scale != 1.0 and isinstance(got, float):  # back in the file's unit, 10 digits
                got = float(f"{got * scale:.10g}")
            return f"must be {what} {accepted}, got {cut(got)}"
    if kind == "extra_forbidden":
        model = _model_at(root, err["loc"][:-1])
        allowed = sorted(f.alias or k for k, f in model.model_fields.items()) if model else []
        return "unknown key" + (f" (allowed: {', '.join(allowed)})" if allowed else "")
    template = _REASONS.get(kind)
    if template is not None:
        try:
            return template.format(got=_Cut(err.get("input")), **ctx)
        except (KeyError, ValueError, TypeError):  # a context pydantic did not give
            pass
    msg = str(err["msg"])
    return msg[:1].lower() + msg[1:]


_UNION_TAG = re.compile(r"[a-z][\w-]*\[.*\]")  # pydantic's name of a union's branch: list[any]


def _untagged(loc: Sequence[int | str]) -> tuple[int | str, ...]:
    return tuple(p for p in loc if not (isinstance(p, str) and _UNION_TAG.fullmatch(p)))


def _union_reason(reasons: Sequence[str]) -> str | None:
    """``must be a list, got 2`` and ``must be a mapping, got 2`` as ``must be a list or a
    mapping, got 2``; None when the reasons are not all of that form."""
    heads, gots = [], set()
    for r in reasons:
        head, sep, got = r.rpartition(", got ")
        if not (sep and head.startswith("must be ")):
            return None
        heads.append(head.removeprefix("must be "))
        gots.add(got)
    return f"must be {' or '.join(heads)}, got {gots.pop()}" if len(gots) == 1 else None


def validation_error(
    source: str | Path,
    exc: ValidationError,
    root: type[BaseModel] | None = None,
    prefix: str = "",
    rename: Mapping[str, str] | None = None,
) -> InputError:
    """The InputError of a pydantic ValidationError: its first error's dotted field and reason,
    with a count of the others.

    root: the validated model (names the allowed keys of an unknown one); prefix: the dotted
    field of the validated mapping inside its file; rename: field name -> the key the file
    gave it (e.g. an angle ``alpha_max`` read from ``alpha_max_deg``).
    """
    errors = exc.errors(include_url=False)
    kinds = {e["type"] for e in errors}
    if "missing" in kinds and "extra_forbidden" in kinds:  # a misspelt key: the missing one's
        errors.sort(key=lambda e: e["type"] != "extra_forbidden")  # stable: first unknown first
    first = errors[0]
    loc = _untagged(first["loc"])
    degrees = bool(rename and loc and str(rename.get(loc[0], "")).endswith("_deg"))
    scale = math.degrees(1.0) if degrees else 1.0
    # A union's branches fail one by one, each under its own tag: one reason for them all.
    same = [e for e in errors if _untagged(e["loc"]) == loc] if loc != tuple(first["loc"]) else []
    reason = _union_reason([_reason(e, root, scale) for e in same]) if len(same) > 1 else None
    if reason is None:
        same, reason = [first], _reason(first, root, scale)
    more = len(errors) - len(same)
    if more:
        reason += f" (and {more} more error{'s' if more > 1 else ''})"
    if rename and loc and loc[0] in rename:
        loc = (rename[loc[0]], *loc[1:])
    return InputError(source, dotted(loc, prefix), reason)
