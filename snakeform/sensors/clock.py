"""The one sensor clock, and the config checks every sensor config runs.

A sensor with a rate samples at the instants k / rate_hz, k = 0, 1, ... of simulated time
(s). A call at time t reaches the last instant at or before t; a tick that lands on an instant
(within :data:`CLOCK_EPS` of a period) counts as reaching it.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import typing

from snakeform.ranges import bounds_of

CLOCK_EPS = 1e-6  # in sensor periods: a tick that lands on a clock instant counts as reaching it


def clock_index(t_s: float, rate_hz: float) -> int:
    """Index of the last sensor clock instant k / rate_hz at or before t_s (s)."""
    return math.floor(t_s * rate_hz + CLOCK_EPS)


class SensorClock:
    """The clock of one sensor at rate_hz (Hz): which instants it has sampled so far."""

    __slots__ = ("rate_hz", "last_index")

    def __init__(self, rate_hz: float):
        self.rate_hz = rate_hz
        self.last_index: int | None = None

    def due(self, t_s: float) -> bool:
        """Has the clock reached a new instant at t_s (s) since the last sample (or none yet)?"""
        return self.last_index is None or clock_index(t_s, self.rate_hz) > self.last_index

    def advance(self, t_s: float) -> int:
        """Take a sample at t_s (s) if one is due: the instants elapsed since the last one (1 for
        the first), or 0 when none is due (the clock is then left as it is)."""
        k = clock_index(t_s, self.rate_hz)
        if self.last_index is None:
            self.last_index = k
            return 1
        n = k - self.last_index
        if n <= 0:
            return 0
        self.last_index = k
        return n


@functools.cache
def _limits(cls: type) -> tuple[tuple[str, tuple], ...]:
    hints = typing.get_type_hints(cls, include_extras=True)
    out = []
    for f in dataclasses.fields(cls):
        meta = getattr(hints[f.name], "__metadata__", ())
        out.append((f.name, tuple(meta)))
    return tuple(out)


def check_limits(obj: object) -> None:
    """Check a config dataclass's fields against their ``annotated_types`` bounds (Gt, Ge, Lt,
    Le, Interval) and refuse NaN or infinite numbers. Raises ValueError naming the field."""
    for name, meta in _limits(type(obj)):
        value = getattr(obj, name)
        if isinstance(value, bool) or not isinstance(value, int | float):
            continue
        if not math.isfinite(value):
            raise ValueError(f"{name}: must be a finite number, got {value}")
        for m in meta:
            for kind, bound in bounds_of(m):
                ok = {
                    "gt": value > bound,
                    "ge": value >= bound,
                    "lt": value < bound,
                    "le": value <= bound,
                }[kind]
                if not ok:
                    sym = {"gt": ">", "ge": ">=", "lt": "<", "le": "<="}[kind]
                    raise ValueError(f"{name}: must be {sym} {bound:g}, got {value:g}")


class CheckedConfig:
    """Base of the sensor configs (frozen dataclasses): each checks itself when built.

    ANGLE_FIELDS names the fields given in degrees in YAML (``<name>_deg``). :meth:`validate`
    checks the annotated bounds; a config with further rules extends it."""

    __slots__ = ()
    ANGLE_FIELDS: typing.ClassVar[frozenset[str]] = frozenset()

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Raise ValueError (naming the field) for out-of-range values."""
        check_limits(self)
