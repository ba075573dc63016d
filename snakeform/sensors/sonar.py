"""The Pioneer 3-AT's two sonar rings: 8 front and 8 rear transducers, cast on the planar scene.

Mounts. :data:`SONAR_MOUNTS` holds each transducer's (x, y) in ``base_link`` (m) and the bearing
of its disc (rad), from the ``SonarUnit`` lines of ARIA's ``p3at.p`` robot parameter file
(docs/sensors.md). Transducers 0-7 form the front ring (left to right), 8-15 the rear ring
(right to left). Together they see all round; the lidar has a 90 degree blind sector behind.

Model. A transducer's cone (``cone``, full width, rad) is sampled by ``rays`` beams spread evenly
across it; the reading is the nearest of their first hits, as a real sonar reports its first
echo. Beams start at the transducer and ignore the robot's own outline. A hit nearer than
range_min or beyond range_max is a miss: it reads range_max with ``hit`` False. Gaussian noise
of sigma (m) is added to hits and the result clipped to [range_min, range_max]; a full ring's
worth of normals is drawn at every ping when noise is on, so a generator's stream never
depends on the geometry.

Timing. Both rings ping together at the instants k / rate_hz of the one sensor clock
(:mod:`snakeform.sensors.clock`); between pings the last reading is held. A real ring fires
its transducers one after another; the model fires them at once.

Scene. The casts run on a :class:`~snakeform.sensors.planar.PlanarScene` of their own, all
robots' transducers in one call, at the rings' height (``height``, 0.18 m: the middle of the
chassis). There a Pioneer's cross-section is its whole footprint, chassis and wheels, where the
lidar's plane (0.33 m) cuts only the upper deck: the sonar hears the bodies the robots bump
into, the lidar sees their decks.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Annotated, ClassVar

import annotated_types as at
import numpy as np
import shapely
from shapely.geometry.polygon import orient

from snakeform.ranges import Hz, NoiseMetres
from snakeform.sensors.clock import CheckedConfig, SensorClock, check_limits
from snakeform.types import Pose2D, SonarReading

_MM = 1e-3
_P3AT_UNITS = (
    (147, 136, 90),
    (193, 119, 50),
    (227, 79, 30),
    (245, 27, 10),
    (245, -27, -10),
    (227, -79, -30),
    (193, -119, -50),
    (147, -136, -90),
    (-144, -136, -90),
    (-189, -119, -130),
    (-223, -79, -150),
    (-241, -27, -170),
    (-241, 27, 170),
    (-223, 79, 150),
    (-189, 119, 130),
    (-144, 136, 90),
)
SONAR_MOUNTS: tuple[tuple[float, float, float], ...] = tuple(
    (x * _MM, y * _MM, math.radians(b)) for x, y, b in _P3AT_UNITS
)
"""(x m, y m, bearing rad) of each transducer in ``base_link``: ARIA p3at.p SonarUnit 0-15."""
_MOUNTS = np.asarray(SONAR_MOUNTS)
_MOUNTS.flags.writeable = False
FRONT = tuple(range(8))
REAR = tuple(range(8, 16))


@dataclass(frozen=True, slots=True)
class SonarConfig(CheckedConfig):
    """The sonar rings (defaults: the Pioneer 3-AT's Polaroid-type transducers).

    enabled: simulate and log the rings. range_min, range_max (m): echoes outside are misses.
    cone (rad; YAML ``cone_deg``): the full width of each transducer's beam. rays: beams that
    sample a cone. sigma (m): range noise (1 sigma); noise: False turns it off. rate_hz: the
    rings' ping rate. height (m above the floor): the plane the rings cast in (the middle of
    the Pioneer 3-AT's chassis, where the robots' cross-sections are their whole footprints).
    """

    enabled: bool = True
    range_min: Annotated[float, at.Ge(0), at.Le(10.0)] = 0.1
    range_max: Annotated[float, at.Gt(0), at.Le(10.0)] = 5.0
    cone: Annotated[float, at.Gt(0), at.Lt(math.pi)] = math.radians(15.0)
    rays: Annotated[int, at.Ge(2), at.Le(15)] = 5
    sigma: NoiseMetres = 0.01
    noise: bool = True
    rate_hz: Hz = 25.0
    height: Annotated[float, at.Gt(0), at.Le(2.0)] = 0.18

    ANGLE_FIELDS: ClassVar[frozenset[str]] = frozenset({"cone"})

    def validate(self) -> None:
        """Raise ValueError (naming the field) for out-of-range or inconsistent values."""
        check_limits(self)
        if not self.range_min < self.range_max:
            raise ValueError(
                f"range_min: must be < range_max ({self.range_max:g} m), got {self.range_min:g}"
            )

    def ray_offsets(self) -> np.ndarray:
        """The beams' angles about a transducer's bearing, rad, increasing, shape (rays,)."""
        return np.linspace(-0.5 * self.cone, 0.5 * self.cone, self.rays)


OUTLINE_TOLERANCE = 0.001  # m: how far the simplified outline of a robot may stray


def body_outline(section: np.ndarray) -> np.ndarray:
    """One robot outline for the sonar's plane: the union of a cross-section's convex polygons
    (edges (P, 2, 2) as :func:`~snakeform.sensors.planar.body_section` gives them), simplified
    within :data:`OUTLINE_TOLERANCE`, as counter-clockwise edges. The wheels' 128-gon prisms cut
    into hundreds of nearly collinear edges; the outline keeps a few dozen."""
    rings, start = [], 0
    for i in range(len(section)):
        if np.allclose(section[i, 1], section[start, 0]):
            rings.append(shapely.Polygon(section[start : i + 1, 0]))
            start = i + 1
    merged = shapely.union_all(rings).simplify(OUTLINE_TOLERANCE)
    edges = []
    for poly in shapely.get_parts(merged):
        ring = np.asarray(orient(poly).exterior.coords)
        edges.append(np.stack([ring[:-1], ring[1:]], axis=1))
    return np.concatenate(edges)


def reading_points(
    reading: SonarReading, cone: float, mounts: Sequence[tuple[float, float, float]] = SONAR_MOUNTS
) -> tuple[np.ndarray, np.ndarray]:
    """Where each echo may lie, as points of ``base_link`` (m): for each hit, three points at its
    range, on the cone's axis and on its two edges (an echo's bearing inside the cone is
    unknown). Returns (points (P, 2), the transducer index of each point)."""
    idx = np.flatnonzero(reading.hit)
    if idx.size == 0:
        return np.empty((0, 2)), np.empty(0, np.int64)
    m = (_MOUNTS if mounts is SONAR_MOUNTS else np.asarray(mounts))[idx]
    r = reading.ranges[idx]
    offs = np.array([-0.5 * cone, 0.0, 0.5 * cone])
    a = m[:, 2:3] + offs[None, :]
    x = m[:, 0:1] + r[:, None] * np.cos(a)
    y = m[:, 1:2] + r[:, None] * np.sin(a)
    return np.stack([x.ravel(), y.ravel()], axis=1), np.repeat(idx, 3)


class SonarArray:
    """The sonar rings of all robots of a session, cast together on a planar scene.

    scene: the :class:`~snakeform.sensors.planar.PlanarScene` (the caller keeps its robots at
    this tick's poses); body_ids: each robot's body id, in the order of the poses given to
    :meth:`ping`.
    """

    def __init__(self, cfg: SonarConfig, scene, body_ids: Sequence[int]):
        self.cfg = cfg
        self.scene = scene
        self.n = len(body_ids)
        index = {int(b): i for i, b in enumerate(scene.robot_ids)}
        m = np.asarray(SONAR_MOUNTS)
        self._mx, self._my, self._mb = m[:, 0], m[:, 1], m[:, 2]
        self._fan_robot = np.repeat([index.get(int(b), -1) for b in body_ids], len(m))
        self._offsets = cfg.ray_offsets()
        self._start = np.zeros((self.n * len(m), len(self._offsets)))
        self._clock = SensorClock(cfg.rate_hz)
        self._last: list[SonarReading] | None = None

    def ping(
        self, poses: Sequence[Pose2D], t_s: float, rngs: Sequence[np.random.Generator]
    ) -> list[SonarReading]:
        """Every robot's readings at ``poses`` (``world``) at time t_s (s): new ones when the
        rings' clock has reached a new instant, else the last ones unchanged. rngs: one
        generator per robot (noise)."""
        if self._last is not None and not self._clock.due(t_s):
            return self._last
        cfg, nt = self.cfg, len(self._mx)
        th = np.fromiter((p.theta for p in poses), float, self.n)
        px = np.fromiter((p.x for p in poses), float, self.n)
        py = np.fromiter((p.y for p in poses), float, self.n)
        c, s = np.cos(th)[:, None], np.sin(th)[:, None]
        ox = (px[:, None] + c * self._mx - s * self._my).ravel()
        oy = (py[:, None] + s * self._mx + c * self._my).ravel()
        headings = (th[:, None] + self._mb).ravel()
        origins = np.stack([ox, oy], axis=1)
        # Each cone's box: its apex and its outer beams' ends (the arc bulges by at most
        # range_max (1 - cos(cone / 2)), added all round).
        ends = [
            origins + cfg.range_max * np.stack([np.cos(headings + a), np.sin(headings + a)], 1)
            for a in (self._offsets[0], 0.0, self._offsets[-1])
        ]
        bulge = cfg.range_max * (1.0 - math.cos(0.5 * cfg.cone))
        lo = np.minimum.reduce([origins, *ends]) - bulge
        hi = np.maximum.reduce([origins, *ends]) + bulge
        _, ranges = self.scene.cast_fans(
            origins,
            headings,
            self._offsets,
            self._start,
            cfg.range_max,
            self._fan_robot,
            boxes=(lo, hi),
            cluster=nt,
        )
        r = ranges.min(axis=1).reshape(self.n, nt)
        hit = (r >= cfg.range_min) & (r <= cfg.range_max)
        if cfg.noise:
            z = np.stack([rngs[k].standard_normal(nt) for k in range(self.n)])
            r = np.where(hit, r + cfg.sigma * z, r)
        r = np.where(hit, np.clip(r, cfg.range_min, cfg.range_max), cfg.range_max)
        for a in (r, hit):
            a.flags.writeable = False
        self._last = [SonarReading(t_s, r[k], hit[k]) for k in range(self.n)]
        self._clock.advance(t_s)
        return self._last
