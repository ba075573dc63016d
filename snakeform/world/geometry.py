"""2D geometry of a world with shapely: obstacle footprints and the queries on them.

Distances are in metres in ``world``, to obstacle *surfaces* in the plane (heights ignored).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Protocol

import numpy as np
import shapely
from shapely.geometry.polygon import orient

from snakeform.world.obstacles import (
    Box,
    Cylinder,
    LightZone,
    Obstacle,
    Point2,
    PolygonObstacle,
    Wall,
    category,
)

CIRCLE_QUAD_SEGS = 32  # a cylinder's footprint polygon is a 128-gon (radial error < 0.03 %)
# clearance_bound_many's error bound (m): far above the rounding of its numpy distances.
CLEARANCE_TOL = 1e-9


class WorldLayout(Protocol):
    """What the geometry reads of a world (a :class:`~snakeform.world.spec.WorldSpec`)."""

    floor_size: Point2
    cylinders: tuple[Cylinder, ...]
    light_zones: tuple[LightZone, ...]

    @property
    def obstacles(self) -> tuple[Obstacle, ...]: ...


def rectangle(center: Point2, sx: float, sy: float, yaw: float) -> shapely.Polygon:
    """The sx by sy rectangle (m) centred at center (``world``), turned by yaw (rad)."""
    c, s = math.cos(yaw), math.sin(yaw)
    hx, hy = sx / 2, sy / 2
    corners = [(hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy)]
    return shapely.Polygon(
        [(center[0] + c * x - s * y, center[1] + s * x + c * y) for x, y in corners]
    )


def point_segment_distances(xy: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance (m) from each point of xy ((N, 2)) to each segment a[j] -> b[j] ((E, 2) each):
    an (N, E) array. A segment of zero length is its point."""
    pts = np.asarray(xy, dtype=float).reshape(-1, 2)
    px, py = pts[:, :1], pts[:, 1:]
    ax, ay = a[:, 0], a[:, 1]
    dx, dy = b[:, 0] - ax, b[:, 1] - ay
    ll = np.maximum(dx * dx + dy * dy, 1e-18)
    rx, ry = px - ax, py - ay
    u = np.clip((rx * dx + ry * dy) / ll, 0.0, 1.0)
    return np.hypot(u * dx - rx, u * dy - ry)


def cylinder_ring(center: Point2, radius: float, sides: int) -> list[Point2]:
    """The polygon of ``sides`` vertices inscribed in a circle (m, ``world``), counter-clockwise
    from angle 0: the outline PyBullet collides with for a cylinder."""
    return [
        (center[0] + radius * math.cos(a), center[1] + radius * math.sin(a))
        for a in np.linspace(0, 2 * math.pi, sides, endpoint=False)
    ]


def footprint(obstacle: Obstacle) -> shapely.Polygon:
    """The obstacle's 2D footprint in ``world`` (m). A cylinder's is a 128-gon inscribed in its
    circle; :class:`WorldGeometry` measures distances to cylinders exactly instead."""
    if isinstance(obstacle, Wall):
        return rectangle(obstacle.center, obstacle.length, obstacle.thickness, obstacle.yaw)
    if isinstance(obstacle, Box):
        return rectangle(obstacle.center, obstacle.size[0], obstacle.size[1], obstacle.yaw)
    if isinstance(obstacle, Cylinder):
        return shapely.Point(obstacle.center).buffer(obstacle.radius, quad_segs=CIRCLE_QUAD_SEGS)
    if isinstance(obstacle, PolygonObstacle):
        return shapely.Polygon(obstacle.points)
    raise TypeError(f"not an obstacle: {obstacle!r}")


class WorldGeometry:
    """2D queries on a world's obstacles (walls included) and light zones, in ``world`` (m).

    Polygonal footprints (walls, boxes, polygons) sit in a shapely STRtree; cylinders are kept as
    exact circles. All queries are vectorised underneath; the scalar forms cost a few tens of
    microseconds. Distances are to obstacle *surfaces* in the plane: 0 inside an obstacle.
    """

    def __init__(self, spec: WorldLayout):
        self.spec = spec
        polys = [o for o in spec.obstacles if not isinstance(o, Cylinder)]
        self._poly_labels = tuple(o.label for o in polys)
        self._poly_geoms = np.array([footprint(o) for o in polys], dtype=object)
        self._tree = shapely.STRtree(self._poly_geoms) if polys else None
        self._cyl_labels = tuple(c.label for c in spec.cylinders)
        self._cyl_xy = np.array([c.center for c in spec.cylinders], dtype=float).reshape(-1, 2)
        self._cyl_r = np.array([c.radius for c in spec.cylinders], dtype=float)
        self._zones = [shapely.Polygon(z.polygon) for z in spec.light_zones]
        for z in self._zones:
            shapely.prepare(z)
        self._zone_factors = np.array([z.detection_factor for z in spec.light_zones], dtype=float)
        self._union: shapely.Geometry | None = None
        self._edges: list[tuple[np.ndarray, np.ndarray]] | None = None

    def __reduce__(self):
        return (WorldGeometry, (self.spec,))

    # -- shapes ---------------------------------------------------------------------------

    def footprints(self) -> dict[str, shapely.Polygon]:
        """Label -> footprint of every obstacle (cylinders as inscribed 128-gons)."""
        out = dict(zip(self._poly_labels, self._poly_geoms, strict=True))
        out.update({c.label: footprint(c) for c in self.spec.cylinders})
        return out

    def obstacle_union(self) -> shapely.Geometry:
        """The union of all obstacle footprints (an empty polygon when there are none)."""
        if self._union is None:
            geoms = list(self.footprints().values())
            self._union = shapely.union_all(geoms) if geoms else shapely.Polygon()
            shapely.prepare(self._union)
        return self._union

    def outlines(
        self, cylinder_sides: int = 0
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The static world as plane outlines in ``world`` (m), for the planar scene.

        Returns (segments, segment_owner, circles, circle_owner): segments (S, 2, 2), every edge
        (start, end) of each wall's, box's and polygon's footprint, counter-clockwise (the
        obstacle on the left of start -> end); circles (M, 3) as (x, y, radius), one per
        cylinder; each owner array gives the index into ``spec.obstacles`` of the obstacle.
        cylinder_sides > 0: each cylinder as the inscribed polygon of that many sides instead
        (its first vertex at angle 0, the ring PyBullet collides with), among the segments.
        """
        segs: list[np.ndarray] = []
        seg_owner: list[int] = []
        circles: list[tuple[float, float, float]] = []
        circle_owner: list[int] = []
        for i, obs in enumerate(self.spec.obstacles):
            if isinstance(obs, Cylinder) and not cylinder_sides:
                circles.append((obs.center[0], obs.center[1], obs.radius))
                circle_owner.append(i)
                continue
            if isinstance(obs, Cylinder):
                ring = cylinder_ring(obs.center, obs.radius, cylinder_sides)
                ring = np.asarray(ring + ring[:1])
            else:
                ring = np.asarray(orient(footprint(obs)).exterior.coords)
            segs.append(np.stack([ring[:-1], ring[1:]], axis=1))
            seg_owner += [i] * (len(ring) - 1)
        return (
            np.concatenate(segs) if segs else np.empty((0, 2, 2)),
            np.array(seg_owner, dtype=np.int64),
            np.array(circles, dtype=float).reshape(-1, 3),
            np.array(circle_owner, dtype=np.int64),
        )

    # -- point queries --------------------------------------------------------------------

    def inside_floor(self, x: float, y: float) -> bool:
        """True when (x, y) (m) lies on the floor rectangle (its edge included)."""
        hx, hy = self.spec.floor_size[0] / 2, self.spec.floor_size[1] / 2
        return abs(x) <= hx and abs(y) <= hy

    def clearance_many(self, xy: np.ndarray) -> np.ndarray:
        """Distance (m) from each point of ``xy`` (shape (N, 2), m) to the nearest obstacle or
        wall surface; 0 inside an obstacle, ``inf`` in a world without obstacles."""
        pts = np.asarray(xy, dtype=float).reshape(-1, 2)
        best = np.full(len(pts), np.inf)
        if self._tree is not None and len(pts):
            (idx_in, _), dist = self._tree.query_nearest(
                shapely.points(pts), return_distance=True, all_matches=False
            )
            best[idx_in] = dist
        if len(self._cyl_r) and len(pts):
            d = np.hypot(
                pts[:, None, 0] - self._cyl_xy[None, :, 0],
                pts[:, None, 1] - self._cyl_xy[None, :, 1],
            )
            best = np.minimum(best, np.maximum(d - self._cyl_r[None, :], 0.0).min(axis=1))
        return best

    def clearance(self, x: float, y: float) -> float:
        """Distance (m) from (x, y) to the nearest obstacle or wall surface (see clearance_many)."""
        return float(self.clearance_many(np.array([[x, y]]))[0])

    def nearest_obstacle(self, x: float, y: float) -> tuple[str, float]:
        """(label, distance in m) of the obstacle nearest to (x, y); ("", inf) when none."""
        label, best = "", math.inf
        if self._tree is not None:
            (_, idx), dist = self._tree.query_nearest(
                shapely.points(np.array([[x, y]], dtype=float)),
                return_distance=True,
                all_matches=False,
            )
            label, best = self._poly_labels[int(idx[0])], float(dist[0])
        if len(self._cyl_r):
            d = np.maximum(
                np.hypot(self._cyl_xy[:, 0] - x, self._cyl_xy[:, 1] - y) - self._cyl_r, 0
            )
            k = int(np.argmin(d))
            if d[k] < best:
                label, best = self._cyl_labels[k], float(d[k])
        return label, best

    def is_free_many(self, xy: np.ndarray, radius: float) -> np.ndarray:
        """For each point of ``xy`` ((N, 2), m): does the disc of ``radius`` (m) around it lie on
        the floor and stay clear of every obstacle (touching counts as a collision)?"""
        pts = np.asarray(xy, dtype=float).reshape(-1, 2)
        hx, hy = self.spec.floor_size[0] / 2, self.spec.floor_size[1] / 2
        on_floor = (np.abs(pts[:, 0]) + radius <= hx) & (np.abs(pts[:, 1]) + radius <= hy)
        return on_floor & (self.clearance_many(pts) > radius)

    def clearance_bound_many(self, xy: np.ndarray, reach: float = math.inf) -> np.ndarray:
        """clearance_many to within CLEARANCE_TOL, in numpy, where it is below ``reach`` (m;
        beyond, only a value >= reach is promised): the distance to the nearest edge of the
        polygonal footprints (0 inside the obstacle union) and to the exact circles, of the
        obstacles within reach of the points' bounding box. Cheaper than one GEOS distance
        per point: for tests that decide by a margin."""
        pts = np.asarray(xy, dtype=float).reshape(-1, 2)
        best = np.full(len(pts), np.inf)
        if not len(pts):
            return best
        lo, hi = pts.min(axis=0) - reach, pts.max(axis=0) + reach
        if self._tree is not None:
            if math.isinf(reach):
                hits = np.arange(len(self._poly_geoms))
            else:
                hits = self._tree.query(shapely.box(lo[0], lo[1], hi[0], hi[1]))
            if len(hits):
                edges = self._polygon_edges()
                a = np.concatenate([edges[i][0] for i in hits])
                b = np.concatenate([edges[i][1] for i in hits])
                best = point_segment_distances(pts, a, b).min(axis=1)
                best[shapely.contains_xy(self.obstacle_union(), pts[:, 0], pts[:, 1])] = 0.0
        near = self._cylinders_near(lo, hi)
        if near.any():
            rel = pts[:, None, :] - self._cyl_xy[None, near, :]
            d = np.hypot(rel[..., 0], rel[..., 1]) - self._cyl_r[None, near]
            best = np.minimum(best, np.maximum(d, 0.0).min(axis=1))
        return best

    def _cylinders_near(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Which cylinders' circles reach into the box lo..hi ((2,) each, m): a mask."""
        r, c = self._cyl_r, self._cyl_xy
        return (
            (c[:, 0] + r >= lo[0])
            & (c[:, 0] - r <= hi[0])
            & (c[:, 1] + r >= lo[1])
            & (c[:, 1] - r <= hi[1])
        )

    def is_free(self, x: float, y: float, radius: float) -> bool:
        """Does the disc of ``radius`` (m) at (x, y) (m) lie on the floor, clear of obstacles?"""
        return bool(self.is_free_many(np.array([[x, y]]), radius)[0])

    def detection_factor_many(self, xy: np.ndarray) -> np.ndarray:
        """The light-zone factor at each point ((N, 2), m): the product of the detection_factor of
        every zone containing the point (boundary included), 1.0 outside all zones."""
        pts = np.asarray(xy, dtype=float).reshape(-1, 2)
        out = np.ones(len(pts))
        for zone, f in zip(self._zones, self._zone_factors, strict=True):
            out[shapely.intersects_xy(zone, pts[:, 0], pts[:, 1])] *= f
        return out

    def detection_factor(self, x: float, y: float) -> float:
        """The light-zone factor at (x, y) (m); see :meth:`detection_factor_many`."""
        return float(self.detection_factor_many(np.array([[x, y]]))[0])

    # -- sight lines ----------------------------------------------------------------------

    def segments_blocked(self, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
        """For each plane segment starts[i] -> ends[i] ((N, 2) each, m, ``world``): does it
        touch an obstacle footprint? Heights are ignored: every obstacle counts as tall enough
        to block the segment."""
        a = np.asarray(starts, dtype=float).reshape(-1, 2)
        b = np.asarray(ends, dtype=float).reshape(-1, 2)
        out = np.zeros(len(a), dtype=bool)
        if not len(a):
            return out
        if self._tree is not None:
            lines = shapely.linestrings(np.stack([a, b], axis=1))
            hit, _ = self._tree.query(lines, predicate="intersects")
            out[hit] = True
        if len(self._cyl_r):
            d = b - a
            ll = np.maximum((d * d).sum(axis=1), 1e-18)
            rel = self._cyl_xy[None, :, :] - a[:, None, :]
            u = np.clip((rel * d[:, None, :]).sum(axis=2) / ll[:, None], 0.0, 1.0)
            near = a[:, None, :] + u[..., None] * d[:, None, :] - self._cyl_xy[None, :, :]
            out |= (np.hypot(near[..., 0], near[..., 1]) <= self._cyl_r[None, :]).any(axis=1)
        return out

    def _polygon_edges(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """The edges of each polygonal footprint: (starts, ends), (E, 2) each (m)."""
        if self._edges is None:
            self._edges = []
            for g in self._poly_geoms:
                rings = [shapely.get_coordinates(r) for r in shapely.get_rings(g)]
                starts = np.concatenate([r[:-1] for r in rings])
                self._edges.append((starts, np.concatenate([r[1:] for r in rings])))
        return self._edges

    # -- paths ----------------------------------------------------------------------------

    def path_clearance(self, points: Sequence[Point2], include_walls: bool = True) -> float:
        """Least distance (m) from the polyline through ``points`` to any obstacle surface (only
        non-wall obstacles when ``include_walls`` is False); inf when there are none."""
        line = shapely.LineString(points) if len(points) > 1 else shapely.Point(points[0])
        fps = self.footprints()
        if not include_walls:
            fps = {k: v for k, v in fps.items() if category(k) != "walls"}
        if not fps:
            return math.inf
        d = shapely.distance(line, np.array(list(fps.values()), dtype=object))
        return float(np.min(d))
