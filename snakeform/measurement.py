"""What a robot's controller reads from its raw sensing: obstacle summaries of the lidar scan.

A follower's :class:`~snakeform.types.Measurement` carries the nearest return after masking its
detected predecessor (paper note 9); the leader reads the least distance in each of its
:data:`LEADER_SECTORS`. Returns are turned into points of ``base_link`` and measured from the
robot's centre (its reference point), not from the laser.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from snakeform.agents.leader import LeaderSight
from snakeform.sensors import kernels
from snakeform.types import NO_OBSTACLE, Detection, LidarScan, Measurement, Obstacle, Pose2D

MASK_MARGIN = 0.15
"""m added to the predecessor's footprint radius around its detected position when its returns
are masked (paper note 9): covers the camera's position noise and the scan's angular step."""
LEADER_SECTORS = (
    (math.radians(-30), math.radians(30)),
    (math.radians(30), math.radians(100)),
    (math.radians(-100), math.radians(-30)),
)
"""The leader's sectors (lo, hi), rad in base_link: ahead, left, right (LeaderSight's order)."""
_SECTORS = tuple(np.array(bounds) for bounds in zip(*LEADER_SECTORS, strict=True))  # lo, hi


@functools.lru_cache(maxsize=16)
def _beam_trig(angle_min: float, angle_increment: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    a = angle_min + angle_increment * np.arange(n)
    c, s = np.cos(a), np.sin(a)
    c.flags.writeable = False
    s.flags.writeable = False
    return c, s


@functools.lru_cache(maxsize=16)
def _kernel_trig(angle_min: float, angle_increment: float, n: int) -> tuple[np.ndarray, ...]:
    """Writeable copies of :func:`_beam_trig`'s arrays: the array type the kernels take."""
    return tuple(a.copy() for a in _beam_trig(angle_min, angle_increment, n))


def scan_points(scan: LidarScan, laser_xy: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """The hit returns of a scan as points (x, y) in ``base_link`` (m), laser at laser_xy."""
    c, s = _beam_trig(scan.angle_min, scan.angle_increment, len(scan.ranges))
    h = scan.hit
    r = scan.ranges[h]
    return laser_xy[0] + r * c[h], laser_xy[1] + r * s[h]


def mask_radius_for(footprint_radius: float) -> float:
    """The masking radius (m) around the detected predecessor: its footprint radius plus
    :data:`MASK_MARGIN`."""
    return footprint_radius + MASK_MARGIN


def nearest_obstacle(
    scan: LidarScan,
    laser_xy: tuple[float, float],
    mask_center: tuple[float, float] | None,
    mask_radius: float,
    unmask_within: float = 0.0,
) -> Obstacle:
    """The nearest return in ``base_link``, measured from the robot's centre (paper note 9).

    laser_xy: the laser's (x, y) in base_link (m). mask_center: the tracked predecessor's
    detected position in base_link, (rho cos alpha, rho sin alpha) (m), or None when it is not
    detected (nothing is masked). Returns within mask_radius (m) of it are dropped, except
    those nearer than unmask_within (m) to the robot's centre: a predecessor that close is a
    collision, not a target. Every other return, including other robots, is an obstacle. No
    return: :data:`NO_OBSTACLE`.
    """
    px, py = scan_points(scan, laser_xy)
    if mask_center is not None and len(px):
        mx, my = mask_center
        keep = (px - mx) ** 2 + (py - my) ** 2 > mask_radius * mask_radius
        keep |= px * px + py * py < unmask_within * unmask_within
        px, py = px[keep], py[keep]
    if not len(px):
        return NO_OBSTACLE
    d2 = px * px + py * py
    i = int(np.argmin(d2))
    return Obstacle(math.sqrt(float(d2[i])), math.atan2(float(py[i]), float(px[i])))


@dataclass(frozen=True, slots=True)
class BeamGrid:
    """Every beam of several scans that share their beams, as points of ``base_link`` (m): px,
    py (scans, beams), and the hit flags; the same elementwise arithmetic as
    :func:`scan_points`. Built once a tick (:func:`beam_grid`) for all the robots' scans, and
    read by the followers' measurements, the leader's sectors and the collision monitor."""

    px: np.ndarray
    py: np.ndarray
    hit: np.ndarray

    def rows(self, start: int) -> BeamGrid:
        """The grid of the scans from index start on (views)."""
        return BeamGrid(self.px[start:], self.py[start:], self.hit[start:])


def beam_grid(scans: Sequence[LidarScan], laser_xy: tuple[float, float]) -> BeamGrid | None:
    """The :class:`BeamGrid` of the scans, laser at laser_xy (m, ``base_link``); None when they
    do not share their beams (or there are none)."""
    if not len(scans) or len({(s.angle_min, s.angle_increment, len(s.ranges)) for s in scans}) != 1:
        return None
    first = scans[0]
    beams = (first.angle_min, first.angle_increment, len(first.ranges))
    r = np.array([sc.ranges for sc in scans], dtype=np.float64)
    hit = np.array([sc.hit for sc in scans], dtype=bool)
    kernel = kernels.loaded()
    if kernel is not None:
        return BeamGrid(*kernel.beam_points(r, *_kernel_trig(*beams), *laser_xy), hit)
    c, s = _beam_trig(*beams)
    return BeamGrid(laser_xy[0] + r * c, laser_xy[1] + r * s, hit)


def nearest_obstacles(
    scans: Sequence[LidarScan],
    laser_xy: tuple[float, float],
    mask_centers: Sequence[tuple[float, float] | None],
    mask_radius: float,
    unmask_within: Sequence[float],
    grid: BeamGrid | None = None,
) -> list[Obstacle]:
    """:func:`nearest_obstacle` of every scan (mask_centers[k] and unmask_within[k] for
    scans[k]; m, base_link), bit for bit, in one pass when the scans share their beams: the
    compiled kernel's where a scene has loaded it (:func:`~snakeform.sensors.kernels.loaded`),
    else numpy's. grid: :func:`beam_grid` of the scans, when the caller has it already."""
    if not len(scans):
        return []
    grid = grid if grid is not None else beam_grid(scans, laser_xy)
    if grid is None:
        return [
            nearest_obstacle(s, laser_xy, m, mask_radius, u)
            for s, m, u in zip(scans, mask_centers, unmask_within, strict=True)
        ]
    masked = np.array([m is not None for m in mask_centers])
    centers = np.array([(0.0, 0.0) if m is None else m for m in mask_centers], float)
    u = np.asarray(unmask_within, dtype=np.float64)
    kernel = kernels.loaded()
    if kernel is not None:
        best, bx, by = kernel.nearest_points(
            grid.px, grid.py, grid.hit, masked, centers[:, 0].copy(), centers[:, 1].copy(),
            mask_radius * mask_radius, u * u,
        )  # fmt: skip
        return [
            Obstacle(math.sqrt(x * x + y * y), math.atan2(y, x)) if i >= 0 else NO_OBSTACLE
            for i, x, y in zip(best.tolist(), bx.tolist(), by.tolist(), strict=True)
        ]
    px, py, keep = grid.px, grid.py, grid.hit
    d2 = px * px + py * py
    if masked.any():
        mx, my = centers[:, :1], centers[:, 1:]
        inside = (px - mx) ** 2 + (py - my) ** 2 <= mask_radius * mask_radius
        keep = keep & (~(inside & masked[:, None]) | (d2 < (u * u)[:, None]))
    best = np.argmin(np.where(keep, d2, np.inf), axis=1)
    found = keep[np.arange(len(scans)), best].tolist()
    rows = range(len(scans))
    return [
        Obstacle(math.sqrt(float(d2[k, i])), math.atan2(float(py[k, i]), float(px[k, i])))
        if ok
        else NO_OBSTACLE
        for k, i, ok in zip(rows, best.tolist(), found, strict=True)
    ]


def front_clearance(scan: LidarScan, laser_xy: tuple[float, float], half_width: float) -> float:
    """The least distance (m) from the robot's centre to a return ahead in its lane: x > 0 and
    |y| <= half_width (m), ``base_link``; nothing masked (a predecessor ahead is in the way
    too). math.inf when the lane is clear. Region SB reads it (paper note 48)."""
    px, py = scan_points(scan, laser_xy)
    lane = (px > 0.0) & (np.abs(py) <= half_width)
    if not lane.any():
        return math.inf
    return float(np.sqrt((px[lane] ** 2 + py[lane] ** 2).min()))


def front_clearances(
    scans: Sequence[LidarScan],
    laser_xy: tuple[float, float],
    half_width: float,
    grid: BeamGrid | None = None,
) -> list[float]:
    """:func:`front_clearance` of every scan, bit for bit, in one pass when the scans share
    their beams (compiled where a scene has loaded the kernels, else numpy; grid:
    :func:`beam_grid` of the scans, when the caller has it)."""
    grid = grid if grid is not None else beam_grid(scans, laser_xy)
    if grid is None:
        return [front_clearance(scan, laser_xy, half_width) for scan in scans]
    kernel = kernels.loaded()
    if kernel is not None:
        least = kernel.lane_least(grid.px, grid.py, grid.hit, float(half_width))
    else:
        px, py = grid.px, grid.py
        lane = grid.hit & (px > 0.0) & (np.abs(py) <= half_width)
        least = np.where(lane, px**2 + py**2, np.inf).min(axis=1)
    return [float(x) for x in np.sqrt(least)]


def sector_minima(
    scan: LidarScan,
    laser_xy: tuple[float, float],
    sectors: Sequence[tuple[float, float]],
    points: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[float, ...]:
    """The least distance (m) from the robot's centre to a return whose bearing from the centre
    (rad, base_link, in (-pi, pi]) lies in each sector [lo, hi] (edges included); inf when none.
    A sector with lo > hi wraps through pi. Nothing is masked. points: the scan's
    :func:`scan_points`, when the caller has them."""
    px, py = scan_points(scan, laser_xy) if points is None else points
    if not len(px):
        return tuple(math.inf for _ in sectors)
    bearing = np.arctan2(py, px)
    dist = np.hypot(px, py)
    out = []
    for lo, hi in sectors:
        sel = (bearing >= lo) & (bearing <= hi) if lo <= hi else (bearing >= lo) | (bearing <= hi)
        out.append(float(dist[sel].min()) if sel.any() else math.inf)
    return tuple(out)


def follower_measurements(
    t_s: float,
    detections: Sequence[Detection | None],
    held: Sequence[Detection | None],
    scans: Sequence[LidarScan] | None,
    odoms: Sequence[Pose2D],
    laser_xy: tuple[float, float],
    mask_radius: float,
    unmask_within: Sequence[float],
    lane_half_width: float | None = None,
    grid: BeamGrid | None = None,
) -> list[Measurement]:
    """The followers' measurements at time t_s (s), element k of each sequence for the k-th:
    this tick's camera frame (None: no new frame), the nearest obstacle of its scan (scans
    None: no lidar) with the returns around ``held`` masked (the last frame it received, this
    one or an earlier one; masked only when it saw the predecessor), and its odometry pose in
    ``robot_K/odom``. laser_xy (m, in ``base_link``), mask_radius (m), unmask_within (m, one
    per follower): as :func:`nearest_obstacle` takes them. lane_half_width (m): the lane of
    :func:`front_clearance`, or None to leave ``front`` at math.inf (the controller does not
    read it). The nearest obstacles come in one pass; grid: :func:`beam_grid` of the scans,
    when the caller has it."""
    if scans is None or not len(scans):
        return [Measurement(t_s, d, NO_OBSTACLE, o) for d, o in zip(detections, odoms, strict=True)]
    masks = [
        (h.rho * math.cos(h.alpha), h.rho * math.sin(h.alpha))
        if h is not None and h.visible
        else None
        for h in held
    ]
    grid = grid if grid is not None else beam_grid(scans, laser_xy)
    obstacles = nearest_obstacles(scans, laser_xy, masks, mask_radius, unmask_within, grid)
    if lane_half_width is None:
        fronts = [math.inf] * len(scans)
    else:
        fronts = front_clearances(scans, laser_xy, lane_half_width, grid)
    return [
        Measurement(t_s, d, ob, o, f)
        for d, ob, o, f in zip(detections, obstacles, odoms, fronts, strict=True)
    ]


def leader_sight(
    scan: LidarScan | None, laser_xy: tuple[float, float], grid: BeamGrid | None = None
) -> LeaderSight:
    """What the leader sees of its :data:`LEADER_SECTORS` (nothing without a lidar). laser_xy:
    the laser's (x, y) in ``base_link`` (m). grid: a :func:`beam_grid` whose first row is this
    scan, when the caller has one."""
    if scan is None:
        return LeaderSight()
    if grid is None:
        return LeaderSight(*sector_minima(scan, laser_xy, LEADER_SECTORS))
    kernel = kernels.loaded()
    if kernel is not None:
        return LeaderSight(*kernel.sector_least(grid.px[0], grid.py[0], grid.hit[0], *_SECTORS))
    points = (grid.px[0][grid.hit[0]], grid.py[0][grid.hit[0]])
    return LeaderSight(*sector_minima(scan, laser_xy, LEADER_SECTORS, points))
