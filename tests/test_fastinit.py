"""snakeform.fastinit: the frozen records' cheaper __init__ builds the same instances."""

from __future__ import annotations

import dataclasses
import math
import pickle

import pytest

from snakeform.fastinit import fast_init
from snakeform.types import Measurement, Pose2D


@dataclasses.dataclass(frozen=True, slots=True)
class Plain:
    a: float
    b: str = "b"
    c: float = math.inf


Fast = fast_init(dataclasses.make_dataclass("Fast", [("a", float), ("b", str, "b"),
                 ("c", float, math.inf)], frozen=True, slots=True))  # fmt: skip


def test_fast_init_fills_the_fields_as_the_dataclass_does():
    for args, kwargs in (((1.5,), {}), ((1.5, "x"), {}), ((), {"a": 2.0, "c": -1.0})):
        plain, fast = Plain(*args, **kwargs), Fast(*args, **kwargs)
        assert dataclasses.astuple(fast) == dataclasses.astuple(plain)
        assert repr(fast) == repr(plain).replace("Plain", "Fast")
    with pytest.raises(TypeError):
        Fast()  # a is required, as before
    p = Pose2D(1.0, -2.0, 0.5)
    assert p == Pose2D(1.0, -2.0, 0.5) and hash(p) == hash(Pose2D(1.0, -2.0, 0.5))
    assert pickle.loads(pickle.dumps(p)) == p
    assert dataclasses.replace(p, x=3.0) == Pose2D(3.0, -2.0, 0.5)
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.x = 0.0
    assert Measurement(0.0, None, None, p).front == math.inf  # a plain default kept


def test_fast_init_refuses_what_it_does_not_take():
    @dataclasses.dataclass(frozen=True)
    class NoSlots:
        a: float

    @dataclasses.dataclass(slots=True)
    class NotFrozen:
        a: float

    @dataclasses.dataclass(frozen=True, slots=True)
    class Factory:
        a: list = dataclasses.field(default_factory=list)

    @dataclasses.dataclass(frozen=True, slots=True)
    class Hook:
        a: float

        def __post_init__(self):
            pass

    for cls in (NoSlots, NotFrozen, Factory, Hook):
        with pytest.raises(TypeError, match="fast_init"):
            fast_init(cls)
