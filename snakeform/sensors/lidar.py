"""Planar lidar scans (what the controllers read: snakeform.measurement).

Two backends (``LidarConfig.backend``): ``planar`` casts in the scan plane of a
:class:`~snakeform.sensors.planar.PlanarScene` (its assumptions are stated there);
``pybullet`` casts every beam with batched rayTestBatch in the 3D scene, the reference.

The model is a Hokuyo UTM-30LX (the paper's follower lidar): 1081 beams over 270 degrees
(0.25 degree steps), 0.1 to 30 m, 40 Hz, and a range noise of 10 mm (1 sigma) below 10 m and
30 mm beyond (the data sheet's accuracy figures).

Frames. A scan is expressed in ``robot_K/laser``: parallel to ``base_link``, with its origin at
the laser frame's origin (``RobotGeometry.laser``). Beam i points along
``angle_min + i * angle_increment`` in that frame and the scan plane is horizontal at the laser's
height above the floor. :mod:`snakeform.measurement` turns returns into points of ``base_link``
and measures from the robot's centre (its reference point).

Self-exclusion. Every beam starts where it leaves the robot's own footprint rectangle (plus
:data:`SELF_MARGIN`), so a robot never sees itself; the reported range is still measured from the
laser origin. The rectangle is measured from the body's collision shapes (:func:`body_footprint`:
chassis, deck, sensors and wheels, 0.508 x 0.489 m for the Pioneer 3-AT), so it bounds every part
of the robot at any height and the exclusion holds whatever the scan height or the robot's tilt.
The price: an object inside that rectangle at scan height (beside the deck, above the wheels)
is not seen; every obstacle of a world stands on the floor and would touch the wheels first.

Misses. A beam that meets nothing reads ``range_max`` with ``hit`` False and body id -1; so does
a return closer than ``range_min`` (the real sensor reports those as errors).

Noise. Gaussian on hits only, its sigma chosen by the true range, drawn from the robot's own
generator; the result is clipped to [range_min, range_max]. A full scan's worth of normals is
drawn whenever noise is on, so that a generator's stream never depends on the geometry.
"""

from __future__ import annotations

import math
import typing
from collections.abc import Sequence
from dataclasses import dataclass
from operator import itemgetter
from typing import ClassVar, Literal, Protocol

import numpy as np

from snakeform.physics import PhysicsSession
from snakeform.ranges import (
    Beams,
    FullTurn,
    Hz,
    NoiseMetres,
    NonNegativeMetres,
    PositiveMetres,
    Threads,
)
from snakeform.robots.shapes import body_footprint
from snakeform.sensors.clock import CheckedConfig, SensorClock, check_limits
from snakeform.types import LidarScan, Pose2D

MAX_RAYS_PER_BATCH = 16383  # pybullet's MAX_RAY_INTERSECTION_BATCH_SIZE
SELF_MARGIN = 0.005  # m beyond the own footprint where each beam starts


# --------------------------------------------------------------------------------------------
# Config and mounts.
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class LidarConfig(CheckedConfig):
    """A planar lidar (defaults: Hokuyo UTM-30LX).

    beams: number of beams, evenly spread over fov (rad; YAML ``fov_deg``), centred on the
    laser's x axis. range_min, range_max (m): returns outside are misses. rate_hz: scan rate.
    scan_every_tick: when True (default) every call of :meth:`LidarArray.scan` casts a new scan
    (one per control tick); when False scans follow their own clock at rate_hz: a call casts a
    new scan when the clock has reached an instant k / rate_hz since the last scan, and
    otherwise returns the last scans unchanged (same ``stamp_s``). sigma_near, sigma_far (m):
    range noise sigma below and from sigma_switch_range (m) on. num_threads: rayTestBatch's
    numThreads (0 = all cores; use 1 when one process per core is already running). noise:
    False turns all noise off. backend: ``planar`` (default) casts in the scan plane against
    exact 2D outlines (:mod:`snakeform.sensors.planar`, with its assumptions); ``pybullet``
    casts every beam with rayTestBatch in the 3D scene (the reference).
    """

    beams: Beams = 1081
    fov: FullTurn = math.radians(270.0)
    range_min: NonNegativeMetres = 0.1
    range_max: PositiveMetres = 30.0
    rate_hz: Hz = 40.0
    scan_every_tick: bool = True
    sigma_near: NoiseMetres = 0.010
    sigma_far: NoiseMetres = 0.030
    sigma_switch_range: PositiveMetres = 10.0
    num_threads: Threads = 0
    noise: bool = True
    backend: Literal["planar", "pybullet"] = "planar"

    ANGLE_FIELDS: ClassVar[frozenset[str]] = frozenset({"fov"})

    def validate(self) -> None:
        """Raise ValueError (naming the field) for out-of-range or inconsistent values."""
        check_limits(self)
        if self.fov > 2 * math.pi + 1e-12:
            raise ValueError(f"fov: must be <= 360 degrees, got {math.degrees(self.fov):g}")
        if not self.range_min < self.range_max:
            raise ValueError(
                f"range_min: must be < range_max ({self.range_max:g} m), got {self.range_min:g}"
            )

    @property
    def angle_min(self) -> float:
        """Angle of the first beam in the laser frame, rad."""
        return -0.5 * self.fov

    @property
    def angle_increment(self) -> float:
        """Angle between consecutive beams, rad."""
        return self.fov / (self.beams - 1)

    def angles(self) -> np.ndarray:
        """Beam angles in the laser frame, rad, shape (beams,)."""
        return self.angle_min + self.angle_increment * np.arange(self.beams)


class _RobotLike(Protocol):
    body_id: int
    geometry: typing.Any


@dataclass(frozen=True, slots=True)
class LidarMount:
    """Where a lidar sits on its robot.

    body_id: the robot's PyBullet body. laser: the laser frame's origin (x, y in base_link, m;
    z: height of the scan plane above the floor, m). footprint: (x_min, x_max, y_min, y_max) in
    base_link (m), a rectangle holding the whole robot; beams start outside it.
    """

    body_id: int
    laser: tuple[float, float, float]
    footprint: tuple[float, float, float, float]

    @staticmethod
    def from_robot(robot: _RobotLike, session: PhysicsSession) -> LidarMount:
        """The mount of a :class:`~snakeform.robots.pioneer3at.Pioneer3AT` (or anything with
        ``body_id`` and a ``geometry`` carrying ``laser``). The footprint is measured from the
        body's collision shapes (:func:`body_footprint`)."""
        return LidarMount(
            int(robot.body_id),
            tuple(float(v) for v in robot.geometry.laser),
            body_footprint(session, robot.body_id),
        )


def exit_distances(
    origin_xy: tuple[float, float],
    rect: tuple[float, float, float, float],
    ux: np.ndarray,
    uy: np.ndarray,
) -> np.ndarray:
    """Distance (m) along each unit direction (ux, uy) from origin_xy to where the ray leaves the
    rectangle rect = (x_min, x_max, y_min, y_max); 0 for a direction that never crosses it
    (slab method)."""
    x0, x1, y0, y1 = rect
    ox, oy = origin_xy
    with np.errstate(divide="ignore", invalid="ignore"):
        tx1, tx2 = (x0 - ox) / ux, (x1 - ox) / ux
        ty1, ty2 = (y0 - oy) / uy, (y1 - oy) / uy
    # A direction parallel to a slab: inside it the slab never limits the ray, outside never hit.
    in_x = x0 <= ox <= x1
    in_y = y0 <= oy <= y1
    px, py = ux == 0, uy == 0
    tx_near = np.where(px, -np.inf if in_x else np.inf, np.minimum(tx1, tx2))
    tx_far = np.where(px, np.inf if in_x else -np.inf, np.maximum(tx1, tx2))
    ty_near = np.where(py, -np.inf if in_y else np.inf, np.minimum(ty1, ty2))
    ty_far = np.where(py, np.inf if in_y else -np.inf, np.maximum(ty1, ty2))
    t_near = np.maximum(tx_near, ty_near)
    t_far = np.minimum(tx_far, ty_far)
    crosses = (t_near <= t_far) & (t_far > 0)
    return np.where(crosses, t_far, 0.0)


# --------------------------------------------------------------------------------------------
# Scanning.
# --------------------------------------------------------------------------------------------

_id_of = itemgetter(0)
_fraction_of = itemgetter(2)


class FanCaster(Protocol):
    """What the lidar asks of a planar scene (:class:`snakeform.sensors.planar.PlanarScene`)."""

    robot_ids: np.ndarray

    def cast_fans(self, origins, headings, angles, start, range_max, robots):
        """First hits of beam fans: origins (N, 2) m in ``world``, headings (N,) and angles
        (beams,) rad, start (N, beams) and range_max m; (ids, ranges) as
        :meth:`snakeform.sensors.planar.PlanarScene.cast_fans` returns them."""

    def kernel(self): ...


class LidarArray:
    """The lidars of all robots of a session, cast together: in one planar cast when ``scene``
    is given (the ``planar`` backend; the caller keeps the scene's robots at this tick's
    poses), else in as few rayTestBatch calls as possible (at most :data:`MAX_RAYS_PER_BATCH`
    rays each; the ``pybullet`` backend).

    robots: one :class:`LidarMount` per robot, or robots (anything :meth:`LidarMount.from_robot`
    accepts); scans come back in the same order.
    """

    def __init__(
        self,
        session: PhysicsSession,
        cfg: LidarConfig,
        robots: Sequence[LidarMount | _RobotLike],
        scene: FanCaster | None = None,
    ):
        self.session = session
        self.cfg = cfg
        self.scene = scene
        self.mounts = tuple(
            m if isinstance(m, LidarMount) else LidarMount.from_robot(m, session) for m in robots
        )
        n, nb = len(self.mounts), cfg.beams
        ang = cfg.angles()
        ux, uy = np.cos(ang), np.sin(ang)
        # Per robot and beam, in base_link: where the ray starts and ends, and the start's range.
        self._start = np.empty((n, nb))
        self._from_local = np.empty((n, nb, 2))
        self._to_local = np.empty((n, nb, 2))
        for k, m in enumerate(self.mounts):
            lx, ly = m.laser[0], m.laser[1]
            s = exit_distances((lx, ly), m.footprint, ux, uy) + SELF_MARGIN
            self._start[k] = s
            self._from_local[k, :, 0] = lx + s * ux
            self._from_local[k, :, 1] = ly + s * uy
            self._to_local[k, :, 0] = lx + cfg.range_max * ux
            self._to_local[k, :, 1] = ly + cfg.range_max * uy
        self._span = cfg.range_max - self._start
        self._from = np.empty((n * nb, 3))
        self._to = np.empty((n * nb, 3))
        z = np.repeat([m.laser[2] for m in self.mounts], nb)
        self._from[:, 2] = z
        self._to[:, 2] = z
        self._last: list[LidarScan] | None = None
        self._clock = SensorClock(cfg.rate_hz)
        self._angles = ang
        self._laser = np.array([m.laser[:2] for m in self.mounts], float).reshape(n, 2)
        self._no_noise = np.zeros((n, nb))
        if scene is not None:
            index = {int(b): i for i, b in enumerate(scene.robot_ids)}
            self._scene_robot = np.array([index.get(m.body_id, -1) for m in self.mounts])

    def due(self, t_s: float) -> bool:
        """Would :meth:`scan` at time t_s (s) cast a new scan?"""
        return self.cfg.scan_every_tick or self._clock.due(t_s)

    def rays(self, poses: Sequence[Pose2D]) -> tuple[np.ndarray, np.ndarray]:
        """The world-frame ray start and end points (shape (N * beams, 3), m) for robots at
        ``poses`` (``world``), robot-major. Views of internal buffers: copy to keep them."""
        n, nb = len(self.mounts), self.cfg.beams
        if len(poses) != n:
            raise ValueError(f"poses: expected {n} poses, got {len(poses)}")
        th = np.fromiter((p.theta for p in poses), float, n)
        x = np.fromiter((p.x for p in poses), float, n)[:, None]
        y = np.fromiter((p.y for p in poses), float, n)[:, None]
        c, s = np.cos(th)[:, None], np.sin(th)[:, None]
        for local, out in ((self._from_local, self._from), (self._to_local, self._to)):
            lx, ly = local[..., 0], local[..., 1]
            out[:, 0] = (x + c * lx - s * ly).reshape(n * nb)
            out[:, 1] = (y + s * lx + c * ly).reshape(n * nb)
        return self._from, self._to

    def cast(self, ray_from: np.ndarray, ray_to: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """rayTestBatch in chunks: (body ids int64, hit fractions float64), one per ray."""
        total = len(ray_from)
        ids = np.empty(total, dtype=np.int64)
        frac = np.empty(total)
        batch = self.session.bullet.rayTestBatch
        for lo in range(0, total, MAX_RAYS_PER_BATCH):
            hi = min(lo + MAX_RAYS_PER_BATCH, total)
            res = batch(
                rayFromPositions=ray_from[lo:hi],
                rayToPositions=ray_to[lo:hi],
                numThreads=self.cfg.num_threads,
            )
            ids[lo:hi] = np.fromiter(map(_id_of, res), np.int64, hi - lo)
            frac[lo:hi] = np.fromiter(map(_fraction_of, res), float, hi - lo)
        return ids, frac

    def cast_planar(self, poses: Sequence[Pose2D]) -> tuple[np.ndarray, np.ndarray]:
        """The scene's first hits of every beam for robots at ``poses`` (``world``): body ids
        (-1: none) and ranges from the laser (m; inf: none), shape (N, beams) each."""
        if len(poses) != len(self.mounts):
            raise ValueError(f"poses: expected {len(self.mounts)} poses, got {len(poses)}")
        th = np.fromiter((p.theta for p in poses), float, len(poses))
        c, s = np.cos(th), np.sin(th)
        lx, ly = self._laser[:, 0], self._laser[:, 1]
        origins = np.stack(
            [
                np.fromiter((p.x for p in poses), float, len(poses)) + c * lx - s * ly,
                np.fromiter((p.y for p in poses), float, len(poses)) + s * lx + c * ly,
            ],
            axis=1,
        )
        return self.scene.cast_fans(
            origins, th, self._angles, self._start, self.cfg.range_max, self._scene_robot
        )

    def scan(
        self, poses: Sequence[Pose2D], t_s: float, rngs: Sequence[np.random.Generator]
    ) -> list[LidarScan]:
        """Scans of every robot at ``poses`` (``world``; the bodies must already be there and
        the broadphase refreshed) at time t_s (s). rngs: one generator per robot (noise).

        When the config's scan clock has not advanced (``scan_every_tick`` False), returns the
        previous scans unchanged.
        """
        cfg = self.cfg
        if not self.due(t_s):
            return self._last
        n, nb = len(self.mounts), cfg.beams
        if self.scene is None:
            ids, frac = self.cast(*self.rays(poses))
            ids = ids.reshape(n, nb)
            ranges = self._start + frac.reshape(n, nb) * self._span
        else:
            ids, ranges = self.cast_planar(poses)
        z = None
        if cfg.noise:
            z = np.empty((n, nb))
            for k in range(n):
                rngs[k].standard_normal(out=z[k])
        kernel = self.scene.kernel() if self.scene is not None else None
        if kernel is not None:
            hit = kernel.finish_scans(
                ids,
                ranges,
                self._no_noise if z is None else z,
                cfg.range_min,
                cfg.range_max,
                cfg.sigma_switch_range,
                cfg.sigma_near,
                cfg.sigma_far,
                cfg.noise,
            )
        else:
            hit = (ids >= 0) & (ranges >= cfg.range_min)
            if cfg.noise:
                sigma = np.where(ranges < cfg.sigma_switch_range, cfg.sigma_near, cfg.sigma_far)
                ranges = np.where(hit, ranges + sigma * z, ranges)
                np.clip(ranges, cfg.range_min, cfg.range_max, out=ranges)
            ranges[~hit] = cfg.range_max
            ids[~hit] = -1
        for a in (ranges, hit, ids):
            a.flags.writeable = False
        a_min, a_inc = cfg.angle_min, cfg.angle_increment
        scans = [
            LidarScan(t_s, a_min, a_inc, cfg.range_min, cfg.range_max, ranges[k], hit[k], ids[k])
            for k in range(n)
        ]
        self._last = scans
        self._clock.advance(t_s)
        return scans
