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
    within :data:`OUTLINE_TOLERANCE`, as counter-clockwise edges (none, shape (0, 2, 2), for a
    plane that misses the body: the rings then see no robot). The wheels' 128-gon prisms cut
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
    return np.concatenate(edges) if edges else np.empty((0, 2, 2))


def echo_grid(
    ranges: np.ndarray,
    hit: np.ndarray,
    cone: float,
    mounts: Sequence[tuple[float, float, float]] = SONAR_MOUNTS,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Where the echoes of R readings (ranges, hit: (R, transducers)) may lie, as points of
    ``base_link`` (m): for each transducer, three points at its range, on the cone's axis and
    on its two edges (an echo's bearing inside the cone is unknown). Returns x, y, the points'
    hit flags and their transducer indices, each (R, transducers * 3), transducer-major."""
    mx, my, c, s = echo_trig(cone, mounts)
    r = np.asarray(ranges)[:, :, None]
    x = (mx + r * c).reshape(len(r), -1)
    y = (my + r * s).reshape(len(r), -1)
    flags = np.repeat(np.asarray(hit, bool), 3, axis=1)
    transducer = np.broadcast_to(np.repeat(np.arange(len(mx)), 3), x.shape)
    return x, y, flags, transducer


def echo_trig(
    cone: float, mounts: Sequence[tuple[float, float, float]] = SONAR_MOUNTS
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The transducers' positions (x, y: (transducers, 1), m, ``base_link``) and the cosines
    and sines of each one's three echo bearings ((transducers, 3): the cone's right edge, its
    axis, its left edge), as :func:`echo_grid` spreads an echo."""
    m = _MOUNTS if mounts is SONAR_MOUNTS else np.asarray(mounts)
    a = m[:, 2:3] + np.array([-0.5 * cone, 0.0, 0.5 * cone])[None, :]
    return m[:, 0:1], m[:, 1:2], np.cos(a), np.sin(a)


def reading_points(
    reading: SonarReading, cone: float, mounts: Sequence[tuple[float, float, float]] = SONAR_MOUNTS
) -> tuple[np.ndarray, np.ndarray]:
    """Where each echo of one reading may lie, as points of ``base_link`` (m): the hits of
    :func:`echo_grid`. Returns (points (P, 2), the transducer index of each point)."""
    x, y, flags, transducer = echo_grid(reading.ranges[None], reading.hit[None], cone, mounts)
    f = flags[0]
    return np.stack([x[0][f], y[0][f]], axis=1), transducer[0][f]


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
        self._mx, self._my, self._mb = (m[:, i].copy() for i in range(3))
        self._fan_robot = np.repeat([index.get(int(b), -1) for b in body_ids], len(m))
        self._offsets = cfg.ray_offsets()
        self._start = np.zeros((self.n * len(m), len(self._offsets)))
        self._clock = SensorClock(cfg.rate_hz)
        self._last: list[SonarReading] | None = None
        # Each cone's apex and its outer and middle beams' ends in base_link, (transducers, 4):
        # turned with the robot, they bound the cone's box (the arc bulges by at most
        # range_max (1 - cos(cone / 2)) beyond them, added all round).
        a = self._mb[:, None] + np.array([self._offsets[0], 0.0, self._offsets[-1]])[None, :]
        self._box_x = np.concatenate(
            [self._mx[:, None], self._mx[:, None] + cfg.range_max * np.cos(a)], 1
        )
        self._box_y = np.concatenate(
            [self._my[:, None], self._my[:, None] + cfg.range_max * np.sin(a)], 1
        )
        self._bulge = cfg.range_max * (1.0 - math.cos(0.5 * cfg.cone))
        self._z = np.empty((self.n, len(m)))

    def _fans(self, pose: np.ndarray) -> tuple[np.ndarray, ...]:
        """The fans of robots at pose ((n, 3): x, y m, theta rad, ``world``): each cone's
        origin (its apex turned with the robot) and heading, and its pre-cull box (the box of
        the apex and the beams' ends, widened by the bulge)."""
        px, py, th = pose[:, 0:1], pose[:, 1:2], pose[:, 2:3]
        c, s = np.cos(th), np.sin(th)
        bx = px[:, :, None] + c[:, :, None] * self._box_x - s[:, :, None] * self._box_y
        by = py[:, :, None] + s[:, :, None] * self._box_x + c[:, :, None] * self._box_y
        origins = np.stack([bx[:, :, 0].ravel(), by[:, :, 0].ravel()], axis=1)
        corners = np.stack([bx.reshape(-1, 4), by.reshape(-1, 4)], axis=2)
        lo = corners.min(axis=1) - self._bulge
        hi = corners.max(axis=1) + self._bulge
        return origins, (th + self._mb).ravel(), lo, hi

    def ping(
        self, poses: Sequence[Pose2D], t_s: float, rngs: Sequence[np.random.Generator]
    ) -> list[SonarReading]:
        """Every robot's readings at ``poses`` (``world``) at time t_s (s): new ones when the
        rings' clock has reached a new instant, else the last ones unchanged. rngs: one
        generator per robot (noise)."""
        if self._last is not None and not self._clock.due(t_s):
            return self._last
        cfg, nt = self.cfg, len(self._mx)
        pose = np.array([(p.x, p.y, p.theta) for p in poses], float).reshape(self.n, 3)
        kernel = self.scene.kernel()
        if kernel is not None:
            origins, headings, lo, hi = kernel.cone_fans(
                pose, self._box_x, self._box_y, self._mb, self._bulge
            )
        else:
            origins, headings, lo, hi = self._fans(pose)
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
        if cfg.noise:
            for k in range(self.n):
                rngs[k].standard_normal(out=self._z[k])
        if kernel is not None:
            r, hit = kernel.finish_pings(
                ranges, self._z, cfg.range_min, cfg.range_max, cfg.sigma, cfg.noise
            )
        else:
            r = ranges.min(axis=1).reshape(self.n, nt)
            hit = (r >= cfg.range_min) & (r <= cfg.range_max)
            if cfg.noise:
                r = np.where(hit, r + cfg.sigma * self._z, r)
            r = np.where(hit, np.clip(r, cfg.range_min, cfg.range_max), cfg.range_max)
        for a in (r, hit):
            a.flags.writeable = False
        self._last = [SonarReading(t_s, r[k], hit[k]) for k in range(self.n)]
        self._clock.advance(t_s)
        return self._last
