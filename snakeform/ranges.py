"""Declared ranges of the numeric input fields: one vocabulary for every config dataclass.

A field states its range where it is declared, with one of these ``Annotated`` types (or
``Annotated[float, at.Interval(...)]`` for a range of its own)::

    from snakeform.ranges import Metres, PositiveMetres, Probability
    @dataclass(frozen=True, slots=True)
    class SonarConfig:
        range_max: PositiveMetres = 4.0
        dropout: Probability = 0.0

The one model builder of the scenario files (``snakeform.sections.build_dataclass``) turns the
annotation into a pydantic constraint, and refuses in one line, naming the file, the dotted
field, the value and this range. Every float is also finite there (NaN and infinities refused)
unless the field carries :data:`INFINITY_ALLOWED`; every integer without a declared upper
bound is held to :data:`INT_MAX`, what the log's JSON and numpy carry.

The bounds are generous plausibility limits (a robot, not a rocket): they keep nonsense out,
not unusual experiments. SI units throughout (m, s, rad, m/s, rad/s); angles read from
``<name>_deg`` keys are shown in degrees in the error.

This module imports only annotated-types, so the pure controllers can use it.
"""

from __future__ import annotations

import math
from typing import Annotated

import annotated_types as at

INT_MAX = 2**63 - 1
"""The largest integer any input may hold: a signed 64-bit integer (orjson, numpy)."""
MAX_EXTENT = 1.0e4  # m: a coordinate or length (10 km; the shipped worlds are < 100 m)
MAX_SPEED = 20.0  # m/s (the Pioneer 3-AT's top speed is 0.7 m/s)
MAX_RATE = 50.0  # rad/s, and rad/s^2 / m/s^2 for accelerations (MAX_ACCEL)
MAX_ACCEL = 100.0
MAX_GAIN = 1.0e4  # a controller gain or slope
MAX_HZ = 1.0e4  # a sensor rate
MAX_DURATION_S = 86_400.0  # one simulated day
MAX_TICKS = 2_000_000
"""The ceiling on duration_s / control_period_s: 16.7 simulated hours at 30 ms."""
MAX_BEAMS = 20_000  # beams of one lidar
MAX_RAYS_PER_TICK = 500_000
"""The ceiling on lidar beams x robots, the rays cast in one tick."""
MAX_ROBOTS = 500  # robots in one formation (followers + the leader)
MAX_THREADS = 256


class InfinityAllowed:
    """Marker: this float field accepts +inf (e.g. a timeout that never fires)."""

    def __repr__(self) -> str:
        return "INFINITY_ALLOWED"


INFINITY_ALLOWED = InfinityAllowed()

# --- numbers of any unit ---
Finite = Annotated[float, at.Interval(ge=-1.0e12, le=1.0e12)]
"""Any finite number (a bound only against absurd magnitudes)."""
Positive = Annotated[float, at.Interval(gt=0, le=1.0e12)]
NonNegative = Annotated[float, at.Interval(ge=0, le=1.0e12)]
Probability = Annotated[float, at.Interval(ge=0, le=1)]
Fraction = Probability
Gain = Annotated[float, at.Interval(gt=0, le=MAX_GAIN)]
"""A strictly positive gain, slope or weight."""
NonNegativeGain = Annotated[float, at.Interval(ge=0, le=MAX_GAIN)]
Friction = Annotated[float, at.Interval(ge=0, le=10)]
"""A friction coefficient."""

# --- lengths (m) ---
Metres = Annotated[float, at.Interval(ge=-MAX_EXTENT, le=MAX_EXTENT)]
"""A coordinate in metres (x or y in ``world``)."""
PositiveMetres = Annotated[float, at.Interval(gt=0, le=MAX_EXTENT)]
NonNegativeMetres = Annotated[float, at.Interval(ge=0, le=MAX_EXTENT)]
NoiseMetres = Annotated[float, at.Interval(ge=0, le=10.0)]
"""A standard deviation in metres."""

# --- angles (rad) ---
Angle = Annotated[float, at.Interval(ge=-2 * math.pi, le=2 * math.pi)]
"""A heading or bearing, rad (YAML ``_deg``: -360..360 degrees)."""
MIN_ANGLE = math.radians(1e-4)
"""The smallest field of view, spread or tolerance, rad (0.0001 degrees): finer than any
sensor resolves, and a beam spacing of a denormal angle overflows the casts' index arithmetic."""
HalfTurn = Annotated[float, at.Interval(ge=MIN_ANGLE, le=math.pi)]
"""A strictly positive angle up to pi (a half field of view, a spread)."""
FullTurn = Annotated[float, at.Interval(ge=MIN_ANGLE, le=2 * math.pi)]
NoiseAngle = Annotated[float, at.Interval(ge=0, le=math.pi)]
"""A standard deviation of an angle, rad."""

# --- rates and time ---
Speed = Annotated[float, at.Interval(gt=0, le=MAX_SPEED)]
"""A strictly positive speed limit, m/s."""
AngularSpeed = Annotated[float, at.Interval(gt=0, le=MAX_RATE)]
"""A strictly positive yaw-rate limit, rad/s."""
Accel = Annotated[float, at.Interval(gt=0, le=MAX_ACCEL)]
"""A strictly positive acceleration limit, m/s^2 or rad/s^2."""
Hz = Annotated[float, at.Interval(gt=0, le=MAX_HZ)]
Seconds = Annotated[float, at.Interval(gt=0, le=MAX_DURATION_S)]
"""A strictly positive time, s."""
NonNegativeSeconds = Annotated[float, at.Interval(ge=0, le=MAX_DURATION_S)]
Timeout = Annotated[float, at.Interval(gt=0, le=math.inf), INFINITY_ALLOWED]
"""A strictly positive time in s, or .inf for never."""

# --- integers ---
Seed = Annotated[int, at.Interval(ge=0, le=INT_MAX)]
Count = Annotated[int, at.Interval(ge=0, le=1_000_000)]
"""A count of things (cycles, frames)."""
PositiveCount = Annotated[int, at.Interval(ge=1, le=1_000_000)]
Threads = Annotated[int, at.Interval(ge=0, le=MAX_THREADS)]
Beams = Annotated[int, at.Interval(ge=2, le=MAX_BEAMS)]
Followers = Annotated[int, at.Interval(ge=0, le=MAX_ROBOTS - 1)]


def bounds_of(constraint: object) -> list[tuple[str, float]]:
    """The (kind, bound) pairs, kind in gt/ge/lt/le, of one ``annotated_types`` constraint
    (Gt, Ge, Lt, Le or Interval; anything else has none)."""
    kinds = ("gt", "ge", "lt", "le")
    pairs = [(k, getattr(constraint, k, None)) for k in kinds]
    return [(k, b) for k, b in pairs if b is not None]


def describe(metadata: tuple, scale: float = 1.0) -> str:
    """The accepted range of an ``Annotated`` field's metadata, e.g. ``in (0, 20]``; ''
    without bounds. ``scale`` multiplies the bounds (180/pi shows radians in degrees)."""
    lo = hi = None
    lo_open = hi_open = False
    for m in metadata:
        for kind, bound in bounds_of(m):
            if kind in ("gt", "ge"):
                lo, lo_open = bound, kind == "gt"
            else:
                hi, hi_open = bound, kind == "lt"
    if lo is None and hi is None:
        return ""
    return span(lo, hi, lo_open, hi_open, scale)


def span(lo, hi, lo_open: bool = False, hi_open: bool = False, scale: float = 1.0) -> str:
    """``in [lo, hi]`` with open ends as parentheses; None is unbounded."""

    def fmt(x, inward: int) -> str:
        # Six digits, rounded into the range (inward: +1 for a lower bound, -1 for an upper):
        # 1 rad shown as 57.2958 degrees would name a value the range refuses.
        if isinstance(x, int) and not isinstance(x, bool) and scale == 1.0:
            return str(x)
        v = x * scale
        if math.isinf(v) or v == 0.0 or math.isclose(float(f"{v:.6g}"), v, rel_tol=1e-12):
            return "inf" if math.isinf(v) else f"{v:.6g}"
        q = 10.0 ** (math.floor(math.log10(abs(v))) - 5)
        return f"{(math.ceil(v / q) if inward > 0 else math.floor(v / q)) * q:.6g}"

    if hi is None or (isinstance(hi, float) and math.isinf(hi)):
        return f"{'>' if lo_open else '>='} {fmt(lo, 1)}" + (" or .inf" if hi is not None else "")
    if lo is None:
        return f"{'<' if hi_open else '<='} {fmt(hi, -1)}"
    return f"in {'(' if lo_open else '['}{fmt(lo, 1)}, {fmt(hi, -1)}{')' if hi_open else ']'}"
