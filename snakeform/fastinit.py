"""A cheaper ``__init__`` for the frozen, slotted dataclasses built every tick.

A frozen dataclass's generated ``__init__`` sets each field through ``object.__setattr__``
(the class's own ``__setattr__`` refuses), about 0.1 us a field. :func:`fast_init` gives such a
class an ``__init__`` of the same signature that fills each slot through its descriptor's
``__set__`` instead, about twice as fast. Nothing else changes: the instances are as frozen,
compare, hash, pickle and ``repr`` as before, and :func:`dataclasses.replace` still works.

It takes only the plain case: every field in ``__init__``, positional or with a plain default,
no ``default_factory``, no ``__post_init__``; any other class is refused with TypeError.
"""

from __future__ import annotations

import dataclasses
from typing import TypeVar

T = TypeVar("T", bound=type)


def fast_init(cls: T) -> T:
    """Decorate a ``@dataclass(frozen=True, slots=True)`` class (above that decorator)."""
    params = getattr(cls, "__dataclass_params__", None)
    if params is None or not params.frozen or "__slots__" not in vars(cls):
        raise TypeError(f"fast_init: {cls.__name__} is not a frozen, slotted dataclass")
    fields = dataclasses.fields(cls)
    plain = all(
        f.init and not f.kw_only and f.default_factory is dataclasses.MISSING for f in fields
    )
    if not plain or hasattr(cls, "__post_init__"):
        raise TypeError(f"fast_init: {cls.__name__} has a field or hook it does not take")
    names = [f.name for f in fields]
    scope = {f"_set_{n}": getattr(cls, n).__set__ for n in names}
    args = []
    for f in fields:
        if f.default is dataclasses.MISSING:
            args.append(f.name)
        else:
            scope[f"_default_{f.name}"] = f.default
            args.append(f"{f.name}=_default_{f.name}")
    body = "".join(f"    _set_{n}(self, {n})\n" for n in names) or "    pass\n"
    exec(f"def __init__(self, {', '.join(args)}):\n{body}", scope)  # noqa: S102 - as dataclasses
    init = scope["__init__"]
    init.__qualname__ = f"{cls.__qualname__}.__init__"
    init.__module__ = cls.__module__
    cls.__init__ = init
    return cls
