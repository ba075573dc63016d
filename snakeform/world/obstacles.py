"""The obstacles of a world: frozen dataclasses in ``world`` (x, y in the floor plane, m), radians.

Every obstacle stands on the floor, from z = 0 to its height; its ``label`` is its place in the
world file, e.g. ``"boxes[3]"`` (``"random_obstacles[k]"`` for generated clutter).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

Point2 = tuple[float, float]


@dataclass(frozen=True, slots=True)
class Wall:
    """A straight wall from ``start`` to ``end`` (m, ``world``): a box of length |end - start|
    (flat ends, no caps), ``thickness`` (m) centred on the segment, ``height`` (m)."""

    start: Point2
    end: Point2
    thickness: float
    height: float
    label: str

    @property
    def length(self) -> float:
        return math.dist(self.start, self.end)

    @property
    def yaw(self) -> float:
        """Direction of start -> end, rad."""
        return math.atan2(self.end[1] - self.start[1], self.end[0] - self.start[0])

    @property
    def center(self) -> Point2:
        return ((self.start[0] + self.end[0]) / 2, (self.start[1] + self.end[1]) / 2)


@dataclass(frozen=True, slots=True)
class Box:
    """A box centred at ``center`` (m) with side lengths ``size`` = (sx, sy, sz) (m) along its own
    axes, rotated by ``yaw`` (rad, counter-clockwise) about z; it stands on the floor."""

    center: Point2
    size: tuple[float, float, float]
    yaw: float
    label: str

    @property
    def height(self) -> float:
        return self.size[2]


@dataclass(frozen=True, slots=True)
class Cylinder:
    """An upright cylinder: ``center`` (m), ``radius`` (m), ``height`` (m)."""

    center: Point2
    radius: float
    height: float
    label: str


@dataclass(frozen=True, slots=True)
class PolygonObstacle:
    """A simple polygon (convex or not) extruded from the floor to ``height`` (m). ``points``
    (m) are counter-clockwise, without the closing repeat of the first point."""

    points: tuple[Point2, ...]
    height: float
    label: str


@dataclass(frozen=True, slots=True)
class LightZone:
    """A region of dim (or bright) lighting read by the camera model.

    Inside ``polygon`` (boundary included) the camera detects its target with probability
    ``detection_factor`` f in (0, 1] at its reference range, and misses with a probability
    that grows with the range (:mod:`snakeform.sensors.detection_faults`). Overlapping zones
    multiply their factors.
    """

    polygon: tuple[Point2, ...]
    detection_factor: float
    label: str


@dataclass(frozen=True, slots=True)
class KeepClear:
    """A disc (``center`` and ``radius`` in m) that random obstacles must not intrude into."""

    center: Point2
    radius: float


@dataclass(frozen=True, slots=True)
class RandomObstacles:
    """The seeded clutter generator's parameters (see docs/worlds.md, "random_obstacles").

    density: target obstacles per square metre of ``region`` ((xmin, ymin), (xmax, ymax), m).
    size_range (m): box side lengths and cylinder diameters are drawn uniformly from it.
    height (m) of every generated obstacle. min_gap (m): least surface-to-surface distance to
    any other obstacle or wall. ``placed`` is how many the generator managed to place.
    """

    seed: int
    density: float
    region: tuple[Point2, Point2]
    kinds: tuple[str, ...]
    size_range: tuple[float, float]
    height: float
    keep_clear: tuple[KeepClear, ...]
    min_gap: float
    placed: int

    @property
    def area(self) -> float:
        (x0, y0), (x1, y1) = self.region
        return (x1 - x0) * (y1 - y0)

    @property
    def target(self) -> int:
        """The number of obstacles asked for: round(density * area)."""
        return round(self.density * self.area)


Obstacle = Wall | Box | Cylinder | PolygonObstacle


def category(label: str) -> str:
    """The section of the world file an obstacle label comes from: ``"boxes[3]"`` -> boxes."""
    return label.split("[", 1)[0]
