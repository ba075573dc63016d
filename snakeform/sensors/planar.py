"""The planar scene: the world and the robots cut by the lidar's scan plane, and ray casts on it.

The ``planar`` lidar backend (``sensors.lidar.backend``, the default) casts every robot's scan
here, in one call per tick, instead of with PyBullet's ``rayTestBatch``; the camera's
line-of-sight check casts its sight lines here too. One :class:`PlanarScene` serves both: the
loop moves its robots once per tick (:meth:`PlanarScene.update`), then the lidar and the cameras
read it.

What the scene holds, in ``world`` (m):

- the static world's exact outlines (:meth:`~snakeform.world.geometry.WorldGeometry.outlines`):
  every edge of each wall's, box's and polygon's footprint as a segment, and each cylinder as
  the 64-gon the robots collide with in PyBullet (``CYLINDER_MESH_SEGMENTS``; up to
  r (1 - cos(pi/64)) inside the circle, 0.36 mm at r = 0.3 m, but several millimetres along a
  slanting beam), so that the lidar sees what the robots bump into. The caster also takes
  exact circles (:class:`PlanarScene`'s ``circles``);
- each robot's cross-section at the scan height (:func:`body_section`: the collision shapes the
  plane cuts, measured once with the robot at rest), placed at the robot's true pose this tick.

Assumptions, and what is checked. The floor is flat (z = 0); beams are horizontal, at the laser's
height above the floor (a robot's tilt in dynamic mode is ignored); every obstacle stands on the
floor and is taller than the scan plane, so that its footprint is its cross-section.
:func:`check_world` enforces the last when a world is loaded for a run: an obstacle that is not
taller than the scan plane makes the planar backend refuse the run with a one-line
:class:`~snakeform.errors.InputError` naming the obstacle (``sensors.lidar.backend: pybullet``
casts such worlds in 3D). The camera's sight lines are cast in the same plane: every obstacle
and every other robot's scan-height cross-section blocks them whatever their height, and the
follower's own body never does.

Culling. A beam fan (one robot's scan) tests an element only on the beams inside the angle the
element subtends from the laser, only where it faces the laser (a segment seen from inside its
obstacle is never the first thing a ray from outside meets), and only within range_max. The
work grows with the number of (beam, facing element) pairs, not with beams x elements. Before
that, a pre-cull by bounding boxes keeps only the segments of groups (runs of
``GROUP_SEGMENTS`` consecutive segments of the static world or of one robot's section) whose box
meets the fan's square of half-side range_max, or a sight line's box: in a long world a fan's
work grows with what lies within its reach, not with the whole world and every other robot. A
narrow fan (a sonar cone) also drops the groups whose bounding circle lies outside its angle,
and a robot's cones are matched to the groups together first (``cluster``), then one by one.
The pre-cull drops only pairs the exact tests reject, so results are the same as without it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import shapely
from shapely.geometry.polygon import orient

from snakeform.errors import InputError
from snakeform.physics import PhysicsSession
from snakeform.robots.shapes import body_shapes
from snakeform.sensors.kernels import kernel_module, wants_kernel
from snakeform.types import Pose2D
from snakeform.world.build import CYLINDER_MESH_SEGMENTS

TWO_PI = 2.0 * math.pi
INDEX_MARGIN = 1e-6  # beams (in index units) added to each side of an element's angular interval
SECTION_SEGMENTS = 128  # a cylindrical collision shape is cut as a 128-gon prism
GROUP_SEGMENTS = 8  # consecutive static segments (adjacent edges of one outline) boxed together
# Added to each side of a pre-cull box (m): the boxes only drop pairs that the exact tests would
# reject anyway, with this much to spare over any rounding.
BOX_MARGIN = 0.01
# Query-group box tests beyond which clustered queries are matched per cluster first.
CLUSTER_FROM = 100_000
SECTOR_MARGIN = 1e-3  # rad added to each side of a group's angular interval in the sector cull


def body_section(session: PhysicsSession, body_id: int, z: float) -> np.ndarray:
    """The edges (P, 2, 2), m, in the body's base frame (as in ``body_footprint``), of the cut of
    its collision shapes by the horizontal plane at height z (m above the floor): one convex
    polygon per shape the plane cuts, each counter-clockwise. Boxes are cut exactly, cylinders
    as 128-gon prisms, capsules and spheres as their bounding boxes."""
    shapes, base_z = body_shapes(session, body_id, SECTION_SEGMENTS)
    h = z - base_z
    edges = []
    for verts in shapes:
        dz = verts[:, 2] - h
        pts = [verts[dz == 0, :2]]
        i, j = np.nonzero(
            (dz[:, None] * dz[None, :] < 0) & np.triu(np.ones((len(dz),) * 2, bool), 1)
        )
        f = (dz[i] / (dz[i] - dz[j]))[:, None]
        pts.append(verts[i, :2] + f * (verts[j, :2] - verts[i, :2]))
        hull = shapely.MultiPoint(np.concatenate(pts)).convex_hull
        if isinstance(hull, shapely.Polygon) and hull.area > 1e-12:
            ring = np.asarray(orient(hull).exterior.coords)
            edges.append(np.stack([ring[:-1], ring[1:]], axis=1))
    return np.concatenate(edges) if edges else np.empty((0, 2, 2))


def check_world(spec, scan_z: float) -> None:
    """Refuse (InputError naming the obstacle) a world with an obstacle not taller than the scan
    plane at scan_z (m above the floor): the planar backend would see it as a wall."""
    for obs in spec.obstacles:
        if obs.height <= scan_z:
            raise InputError(
                spec.source,
                obs.label,
                f"height {obs.height:g} m is not above the lidar's scan plane ({scan_z:g} m): "
                "the planar lidar needs every obstacle taller; use sensors.lidar.backend: pybullet",
            )


def _cross(ax, ay, bx, by):
    return ax * by - ay * bx


def _fan_pairs(fans, start, width, headings, angle_min, inc, beams):
    """(candidate, beam) index pairs: every beam of fan fans[c] inside candidate c's angular
    interval [start[c], start[c] + width[c]] (rad, ``world``)."""
    rel = np.mod(start - headings[fans] - angle_min, TWO_PI)
    f0, f1 = rel / inc, (rel + width) / inc
    turn = TWO_PI / inc
    cand = np.arange(len(fans))
    # An interval that runs past the last beam's angle may reach the first beams, a turn on.
    wrap = f1 - turn + INDEX_MARGIN >= 0
    cand = np.concatenate([cand, cand[wrap]])
    lo = np.concatenate([np.ceil(f0 - INDEX_MARGIN), np.ceil(f0[wrap] - turn - INDEX_MARGIN)])
    hi = np.concatenate([np.floor(f1 + INDEX_MARGIN), np.floor(f1[wrap] - turn + INDEX_MARGIN)])
    lo = np.maximum(lo, 0).astype(np.int64)
    count = np.maximum(np.minimum(hi, beams - 1).astype(np.int64) - lo + 1, 0)
    rep, beam = _runs(lo, count)
    return cand[rep], beam


def _boxes_meet(lo, hi, glo, ghi):
    """(Q, G) bool: whether query box j (corners lo[j], hi[j]) meets group box g."""
    meet = (glo[None, :, 0] <= hi[:, None, 0]) & (ghi[None, :, 0] >= lo[:, None, 0])
    meet &= (glo[None, :, 1] <= hi[:, None, 1]) & (ghi[None, :, 1] >= lo[:, None, 1])
    return meet


def _sector_meets(q, cx, cy, r, origins, first, width, range_max):
    """Whether the circle j (centre cx[j], cy[j], radius r[j], m) may meet query q[j]'s sector:
    beams from origins[q[j]] at bearings first[q[j]] to + width (rad), reaching range_max (m).
    A margin keeps every circle a beam of the sector could touch."""
    dx, dy = cx - origins[q, 0], cy - origins[q, 1]
    d = np.hypot(dx, dy)
    inside = d <= r
    with np.errstate(invalid="ignore", divide="ignore"):
        half_angle = np.where(inside, math.pi, np.arcsin(np.minimum(r / d, 1.0)))
    a0 = np.arctan2(dy, dx) - half_angle - SECTOR_MARGIN
    wb = 2 * half_angle + 2 * SECTOR_MARGIN
    f0 = first[q]
    overlap = (np.mod(a0 - f0, TWO_PI) <= width) | (np.mod(f0 - a0, TWO_PI) <= wb)
    return inside | ((d - r <= range_max) & overlap)


def _runs(first, count):
    """The members of runs of consecutive integers, run j being count[j] of them from first[j]:
    (j, member) per member, in order."""
    rep = np.repeat(np.arange(len(count)), count)
    return rep, np.arange(len(rep)) + (first - (np.cumsum(count) - count))[rep]


class PlanarScene:
    """The scan-plane outlines of a world and its robots, and ray casts on them (``world``, m).

    segments (S, 2, 2) and circles (M, 3: x, y, radius): the static outlines, segments
    counter-clockwise around their obstacle; segment_ids, circle_ids: the body id each reports.
    sections: per robot, its cross-section's edges in its base_link (:func:`body_section`);
    section_ids: each robot's body id. Robots stand at the origin until :meth:`update`. ticks:
    its run's control ticks (None: not known), for :func:`~snakeform.sensors.kernels.wants_kernel`.
    """

    def __init__(
        self,
        segments: np.ndarray,
        segment_ids: Sequence[int],
        circles: np.ndarray,
        circle_ids: Sequence[int],
        sections: Sequence[np.ndarray],
        section_ids: Sequence[int],
        ticks: int | None = None,
    ):
        static = np.asarray(segments, float).reshape(-1, 2, 2)
        self._n_static = len(static)
        local = [np.asarray(s, float).reshape(-1, 2, 2) for s in sections]
        self._local = np.concatenate([np.empty((0, 2, 2)), *local])
        counts = [len(s) for s in local]
        self._robot_of_edge = np.repeat(np.arange(len(sections)), counts)
        self._placing = (self._robot_of_edge, self._local)
        self.robot_ids = np.asarray(section_ids, np.int64)
        self.segments = np.concatenate([static, self._local])
        self.segment_ids = np.concatenate(
            [np.asarray(segment_ids, np.int64), self.robot_ids[self._robot_of_edge]]
        )
        # The robot each segment belongs to (-1: the static world): a robot never sees itself.
        self.segment_robot = np.concatenate(
            [np.full(self._n_static, -1, np.int64), self._robot_of_edge]
        )
        self.circles = np.array(circles, float).reshape(-1, 3)
        self.circle_ids = np.array(circle_ids, np.int64)
        # The pre-cull's groups of segments: runs of GROUP_SEGMENTS static ones, and of each
        # robot's section's.
        static_starts = np.arange(0, self._n_static, GROUP_SEGMENTS)
        first = self._n_static + np.cumsum([0, *counts], dtype=np.int64)
        ends = zip(first[:-1], first[1:], strict=True)
        within = [np.arange(a, b, GROUP_SEGMENTS) for a, b in ends]
        starts = np.unique(np.concatenate([static_starts, first, *within]))
        self._group_bounds = np.append(starts[starts < len(self.segments)], len(self.segments))
        self._n_robots, self._ticks = len(sections), ticks
        if wants_kernel(self._n_robots, ticks):
            kernel_module()  # loaded at set-up, not during the first tick

    def kernel(self):
        """The compiled kernels' module when this scene casts with them (``KERNEL_ENV``), else
        None."""
        return kernel_module() if wants_kernel(self._n_robots, self._ticks) else None

    def kernel_scene(self) -> tuple:
        """The scene's arrays as the kernels take them: segments as (S, 4) rows x0 y0 x1 y1."""
        return (
            self.segments.reshape(-1, 4),
            self.segment_ids,
            self.segment_robot,
            self._group_bounds,
            self.circles,
            self.circle_ids,
        )

    def _group_boxes(self) -> tuple[np.ndarray, np.ndarray]:
        """Each segment group's bounding box this tick: lower and upper corners, (G, 2) each, m."""
        pts = self.segments
        starts = self._group_bounds[:-1]
        lo = np.minimum.reduceat(np.minimum(pts[:, 0], pts[:, 1]), starts, axis=0)
        hi = np.maximum.reduceat(np.maximum(pts[:, 0], pts[:, 1]), starts, axis=0)
        return lo, hi

    def _near_segments(
        self, lo: np.ndarray, hi: np.ndarray, sector=None, cluster: int = 1
    ) -> tuple[np.ndarray, np.ndarray]:
        """(query, segment) pairs, sorted, of every segment in a group whose box meets query
        box j (corners lo[j], hi[j], (Q, 2) each, m, widened by BOX_MARGIN). sector: each
        query's (origins (Q, 2) m, first beam's bearing (Q,) rad, angular width rad, range m):
        groups whose bounding circle lies wholly outside that sector are dropped too.
        cluster: queries come in runs of this many close together (one robot's sonar cones):
        the groups are first matched against each run's box, then each query's."""
        glo, ghi = self._group_boxes()
        lo, hi = lo - BOX_MARGIN, hi + BOX_MARGIN
        if cluster > 1 and len(lo) % cluster == 0 and len(lo) * len(glo) > CLUSTER_FROM:
            clo = lo.reshape(-1, cluster, 2).min(axis=1)
            chi = hi.reshape(-1, cluster, 2).max(axis=1)
            c, gc = np.nonzero(_boxes_meet(clo, chi, glo, ghi))
            # Each query of a cluster gets the cluster's groups: (query, group) in sorted order.
            n_c = np.bincount(c, minlength=len(clo))
            q, member = _runs(np.repeat(np.cumsum(n_c) - n_c, cluster), np.repeat(n_c, cluster))
            g = gc[member]
            meet = (glo[g, 0] <= hi[q, 0]) & (ghi[g, 0] >= lo[q, 0])
            meet &= (glo[g, 1] <= hi[q, 1]) & (ghi[g, 1] >= lo[q, 1])
            q, g = q[meet], g[meet]
        else:
            q, g = np.nonzero(_boxes_meet(lo, hi, glo, ghi))
        if sector is not None:
            centre, half = 0.5 * (glo + ghi), 0.5 * (ghi - glo)
            radius = np.hypot(half[:, 0], half[:, 1]) + BOX_MARGIN
            keep = _sector_meets(q, centre[g, 0], centre[g, 1], radius[g], *sector)
            q, g = q[keep], g[keep]
        bounds = self._group_bounds
        rep, elems = _runs(bounds[g], bounds[g + 1] - bounds[g])
        return q[rep], elems

    @classmethod
    def build(
        cls,
        session: PhysicsSession,
        world,
        robots: Sequence,
        z: float,
        section: np.ndarray | None = None,
        ticks: int | None = None,
    ) -> PlanarScene:
        """The scene of a built world (:class:`~snakeform.world.build.BuiltWorld`) and its
        robots (anything with ``body_id``) at scan height z (m above the floor). section: one
        cross-section (edges in base_link, counter-clockwise) for every robot, when they share
        a body model; None: each robot's own :func:`body_section`. ticks: the run's control
        ticks (None: not known)."""
        outlines = world.spec.geometry.outlines(CYLINDER_MESH_SEGMENTS)
        segs, seg_owner, circles, circle_owner = outlines
        body = np.asarray(world.obstacle_ids, np.int64)
        if section is not None:
            sections = [section] * len(robots)
        else:
            sections = [body_section(session, r.body_id, z) for r in robots]
        ids = [r.body_id for r in robots]
        return cls(segs, body[seg_owner], circles, body[circle_owner], sections, ids, ticks)

    @classmethod
    def of_world(cls, geometry, robots: Sequence[np.ndarray] = ()) -> PlanarScene:
        """The scene of a world's geometry (:class:`~snakeform.world.geometry.WorldGeometry`)
        before its bodies exist, outlined as :meth:`build` outlines it: each obstacle reports
        its index in ``spec.obstacles``, and robot k (edges in its base_link, m) that count
        plus k."""
        segs, seg_owner, circles, circle_owner = geometry.outlines(CYLINDER_MESH_SEGMENTS)
        ids = [len(geometry.spec.obstacles) + k for k in range(len(robots))]
        return cls(segs, seg_owner, circles, circle_owner, list(robots), ids)

    def update(self, poses: Sequence[Pose2D]) -> None:
        """Place every robot's cross-section at its pose (``world``), robots in build order."""
        if (kernel := self.kernel()) is not None:
            pose = np.array([(p.x, p.y, p.theta) for p in poses], float).reshape(-1, 3)
            return kernel.place_sections(self.segments, self._n_static, *self._placing, pose)
        k = self._robot_of_edge
        th = np.fromiter((p.theta for p in poses), float, len(poses))[k]
        x = np.fromiter((p.x for p in poses), float, len(poses))[k, None]
        y = np.fromiter((p.y for p in poses), float, len(poses))[k, None]
        c, s = np.cos(th)[:, None], np.sin(th)[:, None]
        lx, ly = self._local[..., 0], self._local[..., 1]
        out = self.segments[self._n_static :]
        out[..., 0] = x + c * lx - s * ly
        out[..., 1] = y + s * lx + c * ly

    # -- lidar fans -------------------------------------------------------------------------

    def cast_fans(
        self,
        origins: np.ndarray,
        headings: np.ndarray,
        angles: np.ndarray,
        start: np.ndarray,
        range_max: float,
        robots: np.ndarray,
        boxes: tuple[np.ndarray, np.ndarray] | None = None,
        cluster: int = 1,
    ) -> tuple[np.ndarray, np.ndarray]:
        """First hits of N beam fans. Fan k starts at origins[k] ((N, 2), m, ``world``); its beam
        i points along headings[k] + angles[i] (rad; angles evenly spaced, increasing) and
        sees from start[k, i] to range_max (m from the origin). robots[k]: the robot whose
        outline fan k ignores (-1: none). boxes: each fan's (lower, upper) corners ((N, 2)
        each, m) of a box holding every beam's reach, for the pre-cull (None: the square of
        half-side range_max about the origin); a narrow fan's box is far smaller. cluster:
        fans come in runs of this many with nearby origins (a robot's sonar cones), pre-culled
        together first; the results do not depend on it.

        Returns (ids, ranges), shape (N, beams): the body id first met (-1: none) and its
        distance from the origin (m; inf: none)."""
        n, nb = len(origins), len(angles)
        kernel = self.kernel()
        if kernel is not None:
            lo, hi = boxes if boxes is not None else (origins - range_max, origins + range_max)
            return kernel.cast_fans(
                *self.kernel_scene(),
                *(kernel.arg(v, float) for v in (origins, headings, angles)),
                kernel.arg(
                    start if np.shape(start) == (n, nb) else np.broadcast_to(start, (n, nb)), float
                ),
                float(range_max),
                kernel.arg(robots, np.int64),
                *(kernel.arg(v, float) for v in (lo, hi)),
                cluster if cluster > 0 and n % cluster == 0 else 1,
                INDEX_MARGIN,
                BOX_MARGIN,
            )
        args = (origins, headings, angles, start, range_max, robots, boxes, cluster)
        return self._cast_fans_numpy(*args)

    def _cast_fans_numpy(self, origins, headings, angles, start, range_max, robots, boxes, cluster):
        """:meth:`cast_fans` in numpy: the reference for the compiled kernel."""
        n, nb = len(origins), len(angles)
        a_min, inc = float(angles[0]), float(angles[1] - angles[0])
        beam_th = (headings[:, None] + angles[None, :]).ravel()
        ux, uy = np.cos(beam_th), np.sin(beam_th)  # flat: fan k's beam i at k * nb + i
        start = start.ravel()
        ox, oy = origins[:, 0:1], origins[:, 1:2]
        ts, ids, flat = [], [], []
        seg = self.segments
        if len(seg):
            lo, hi = boxes if boxes is not None else (origins - range_max, origins + range_max)
            sector = None
            if (nb - 1) * inc < math.pi:  # a narrow fan: cull groups by its angle too
                sector = (origins, headings + a_min, (nb - 1) * inc, range_max)
            fans, elems = self._near_segments(lo, hi, sector, cluster)
            x0, y0, x1, y1 = seg.reshape(-1, 4).T.copy()  # 1-D: cheaper to gather from
            fx, fy = origins[:, 0][fans], origins[:, 1][fans]
            ax, ay, bx, by = x0[elems] - fx, y0[elems] - fy, x1[elems] - fx, y1[elems] - fy
            cr = _cross(ax, ay, bx, by)
            keep = np.flatnonzero((cr < 0) & (self.segment_robot[elems] != robots[fans]))
            fans, elems, ax, ay, bx, by, cr = (v[keep] for v in (fans, elems, ax, ay, bx, by, cr))
            ex, ey = bx - ax, by - ay
            u = np.clip(-(ax * ex + ay * ey) / np.maximum(ex * ex + ey * ey, 1e-300), 0, 1)
            near = np.flatnonzero(np.hypot(ax + u * ex, ay + u * ey) <= range_max)
            fans, elems, ax, ay, bx, by, ex, ey, cr = (
                v[near] for v in (fans, elems, ax, ay, bx, by, ex, ey, cr)
            )
            width = np.arctan2(-cr, ax * bx + ay * by)
            c, i = _fan_pairs(fans, np.arctan2(by, bx), width, headings, a_min, inc, nb)
            g = fans[c] * nb + i
            dx, dy, sx, sy = ax[c], ay[c], ex[c], ey[c]
            vx, vy = ux[g], uy[g]
            with np.errstate(divide="ignore", invalid="ignore"):
                den = _cross(vx, vy, sx, sy)
                t = _cross(ax, ay, ex, ey)[c] / den  # the beam-independent part, per candidate
                s = _cross(dx, dy, vx, vy) / den
            good = (s >= 0) & (s <= 1) & (t >= start[g]) & (t <= range_max)
            ts.append(t[good])
            ids.append(self.segment_ids[elems[c[good]]])
            flat.append(g[good])
        if len(self.circles):
            cx, cy = self.circles[None, :, 0] - ox, self.circles[None, :, 1] - oy
            r = np.broadcast_to(self.circles[None, :, 2], cx.shape)
            d = np.hypot(cx, cy)
            fans, elems = np.nonzero((d > r) & (d - r <= range_max))
            cx, cy, r, d = cx[fans, elems], cy[fans, elems], r[fans, elems], d[fans, elems]
            half = np.arcsin(np.minimum(r / d, 1.0))
            c, i = _fan_pairs(fans, np.arctan2(cy, cx) - half, 2 * half, headings, a_min, inc, nb)
            g, px, py, rr = fans[c] * nb + i, cx[c], cy[c], r[c]
            b = ux[g] * px + uy[g] * py
            disc = b * b - (px * px + py * py - rr * rr)
            with np.errstate(invalid="ignore"):
                t = b - np.sqrt(disc)
            good = (disc >= 0) & (t >= start[g]) & (t <= range_max)
            ts.append(t[good])
            ids.append(self.circle_ids[elems[c[good]]])
            flat.append(g[good])
        ranges = np.full(n * nb, np.inf)
        out_ids = np.full(n * nb, -1, np.int64)
        if ts:
            t, hit_ids, g = np.concatenate(ts), np.concatenate(ids), np.concatenate(flat)
            np.minimum.at(ranges, g, t)
            win = t == ranges[g]
            out_ids[g[win]] = hit_ids[win]
        return out_ids.reshape(n, nb), ranges.reshape(n, nb)

    # -- sight lines ------------------------------------------------------------------------

    def first_hits(
        self, a: np.ndarray, b: np.ndarray, skip_ids: np.ndarray, cluster: int = 1
    ) -> np.ndarray:
        """For each plane segment a[j] -> b[j] ((R, 2) each, m, ``world``): the body id of the
        first outline it meets (-1: none), ignoring the robot whose body id is skip_ids[j]
        (-1: none). A segment starting inside an outline meets it at its start. cluster: the
        segments come in runs of this many close together (one camera's sight lines), for the
        pre-cull; the results do not depend on it."""
        a, b = np.asarray(a, float).reshape(-1, 2), np.asarray(b, float).reshape(-1, 2)
        kernel = self.kernel()
        if kernel is not None:
            seg, seg_ids, _, bounds, circles, circle_ids = self.kernel_scene()
            return kernel.first_hits(
                seg,
                seg_ids,
                bounds,
                circles,
                circle_ids,
                kernel.arg(a, float),
                kernel.arg(b, float),
                kernel.arg(np.broadcast_to(skip_ids, len(a)), np.int64),
                cluster if cluster > 0 and len(a) % cluster == 0 else 1,
                BOX_MARGIN,
            )
        return self._first_hits_numpy(a, b, skip_ids, cluster)

    def _first_hits_numpy(self, a, b, skip_ids, cluster: int = 1) -> np.ndarray:
        """:meth:`first_hits` in numpy: the reference for the compiled kernel."""
        dx, dy = (b - a)[:, 0:1], (b - a)[:, 1:2]
        best = np.full(len(a), np.inf)
        out = np.full(len(a), -1, np.int64)
        skip = np.asarray(skip_ids, np.int64)[:, None]
        seg = self.segments
        if len(seg):
            rays, elems = self._near_segments(np.minimum(a, b), np.maximum(a, b), None, cluster)
            px, py = seg[elems, 0, 0] - a[rays, 0], seg[elems, 0, 1] - a[rays, 1]
            ex, ey = seg[elems, 1, 0] - seg[elems, 0, 0], seg[elems, 1, 1] - seg[elems, 0, 1]
            rx, ry = dx[rays, 0], dy[rays, 0]
            with np.errstate(divide="ignore", invalid="ignore"):
                den = _cross(rx, ry, ex, ey)
                t = _cross(px, py, ex, ey) / den
                s = _cross(px, py, rx, ry) / den
            good = (t >= 0) & (t <= 1) & (s >= 0) & (s <= 1)
            good &= self.segment_ids[elems] != skip[rays, 0]
            rays, elems, t = rays[good], elems[good], t[good]
            # Per ray, its nearest hit, the lowest segment index among equals (as argmin).
            np.minimum.at(best, rays, t)
            win = np.flatnonzero(t == best[rays])
            first = win[np.unique(rays[win], return_index=True)[1]]
            out[rays[first]] = self.segment_ids[elems[first]]
        if len(self.circles):
            px, py = self.circles[None, :, 0] - a[:, 0:1], self.circles[None, :, 1] - a[:, 1:2]
            r = self.circles[None, :, 2]
            ll = np.maximum(dx * dx + dy * dy, 1e-300)
            m = (px * dx + py * dy) / ll
            disc = m * m - (px * px + py * py - r * r) / ll
            with np.errstate(invalid="ignore"):
                root = np.sqrt(disc)
            t0, t1 = np.maximum(m - root, 0.0), m + root
            good = (disc >= 0) & (t1 >= 0) & (t0 <= 1)
            self._keep_first(np.where(good, t0, np.inf), self.circle_ids, best, out)
        return out

    @staticmethod
    def _keep_first(t: np.ndarray, ids: np.ndarray, best: np.ndarray, out: np.ndarray) -> None:
        j = np.argmin(t, axis=1)
        tj = t[np.arange(len(t)), j]
        closer = tj < best
        best[closer] = tj[closer]
        out[closer] = ids[j[closer]]
