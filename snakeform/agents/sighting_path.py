"""The ``catch_up`` loss path: along the remembered sightings of the predecessor, driven at the
fastest speed (13) allows (paper note 72). Not the paper's straight segment (note 13).

While the follower sees its predecessor it remembers where it saw it (a
:class:`snakeform.agents.trail.Trail` in ``robot_K/odom``, the memory of trail tracking, note 50).
At a loss the path runs from the follower to its nearest point of that trail, then along the
trail to the last sighting (ended rho_d short of it with ``standoff``), so it goes round a corner
the predecessor went round instead of through it. Everything is a pure function; poses and points
are in metres and radians, the path in the loss frame {T}.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import shapely
import shapely.ops

from snakeform.agents.params import FollowerParams
from snakeform.agents.trail import TRAIL_REJOIN, Point, Trail
from snakeform.types import Pose2D, wrap_angle

CURVATURE_WINDOW = 0.5
"""m: the path's curvature at l is its heading change from l - this to l + this, over the span."""


def catch_up_speed(p: FollowerParams) -> float:
    """The path-following speed of the ``catch_up`` fix, m/s: the largest v for which (13),
    k2 + theta_delta beta_delta v + (2 sqrt 3 / 9) gamma v <= omega_F_bar and v <= v_F_bar,
    still holds, and never below v_follow. 0.511 m/s with the paper's values."""
    slope = p.theta_delta * p.beta_delta + 2.0 * math.sqrt(3.0) / 9.0 * p.gamma
    bound = (p.omega_max - p.k2) / slope if slope > 0.0 else p.v_max
    return max(p.v_follow, min(p.v_max, bound))


@dataclass(frozen=True, slots=True)
class PolylinePath:
    """A polyline in {T} parameterised by arc length l in [0, length] (m), with the interface of
    :class:`snakeform.agents.path_following.StraightPath` (goal_x, goal_y, heading of the last
    segment, length, clamp, point_at, progress) and a curvature for note 51's term.

    points: the vertices (x, y), m, at least two, no two consecutive equal. cum: their
    cumulative arc lengths, m.
    """

    points: tuple[tuple[float, float], ...]
    cum: tuple[float, ...]

    @classmethod
    def through(cls, points: list[tuple[float, float]]) -> PolylinePath:
        """The polyline through points (m, {T}), repeated points dropped; a single point gives
        a path of length 0 (its two vertices equal)."""
        kept = [points[0]]
        for q in points[1:]:
            if math.dist(q, kept[-1]) > 1e-9:
                kept.append(q)
        if len(kept) == 1:
            kept.append(kept[0])
        cum = [0.0]
        for a, b in zip(kept, kept[1:], strict=False):
            cum.append(cum[-1] + math.dist(a, b))
        return cls(tuple(kept), tuple(cum))

    @property
    def length(self) -> float:
        return self.cum[-1]

    @property
    def goal_x(self) -> float:
        return self.points[-1][0]

    @property
    def goal_y(self) -> float:
        return self.points[-1][1]

    @property
    def heading(self) -> float:
        """The last segment's heading, rad (0 for a path of length 0)."""
        return self._heading(len(self.points) - 2)

    def _heading(self, i: int) -> float:
        (ax, ay), (bx, by) = self.points[i], self.points[i + 1]
        return math.atan2(by - ay, bx - ax) if (ax, ay) != (bx, by) else 0.0

    def _segment(self, l: float) -> int:  # noqa: E741
        return max(0, min(bisect.bisect_right(self.cum, l) - 1, len(self.points) - 2))

    def clamp(self, l: float) -> float:  # noqa: E741
        """l (m) clamped to [0, length]."""
        return 0.0 if l < 0.0 else (self.length if l > self.length else l)

    def point_at(self, l: float) -> Pose2D:  # noqa: E741
        """The virtual target at arc length l (m, clamped): its position and its segment's
        heading."""
        l = self.clamp(l)  # noqa: E741
        i = self._segment(l)
        seg = self.cum[i + 1] - self.cum[i]
        u = 0.0 if seg == 0.0 else (l - self.cum[i]) / seg
        (ax, ay), (bx, by) = self.points[i], self.points[i + 1]
        return Pose2D(ax + u * (bx - ax), ay + u * (by - ay), self._heading(i))

    def progress(self, x: float, y: float) -> float:
        """The arc length of the path's point nearest (x, y) (m, {T}); past the end it grows on
        along the last segment's heading (> length), as a straight path's projection does."""
        line = shapely.LineString(self.points)
        s = line.project(shapely.Point(x, y))
        if s >= self.length:
            h = self.heading
            s = self.length + max(
                0.0, (x - self.goal_x) * math.cos(h) + (y - self.goal_y) * math.sin(h)
            )
        return s

    def curvature(self, l: float) -> float:  # noqa: E741
        """The path's signed curvature at l, 1/m (left positive): the heading change across
        CURVATURE_WINDOW either side, over the arc between."""
        lo, hi = self.clamp(l - CURVATURE_WINDOW), self.clamp(l + CURVATURE_WINDOW)
        if hi - lo <= 0.0:
            return 0.0
        turn = wrap_angle(self._heading(self._segment(hi)) - self._heading(self._segment(lo)))
        return turn / (hi - lo)


def remember(
    trail: Trail | None, seen: Point, new_frame: bool, pose: Pose2D, rejoining: bool
) -> Trail:
    """The sightings remembered after one tick of seeing the predecessor, kept as trail
    tracking keeps them (note 50). seen: where the latest frame puts the predecessor (odom, m);
    new_frame: that frame arrived this tick; pose: the follower's odometry pose now; rejoining:
    the follower has just (re)gained sight of its predecessor, and starts a new trail unless it
    stands within TRAIL_REJOIN of the old one."""
    if trail is None or (rejoining and trail.distance(pose.x, pose.y) > TRAIL_REJOIN):
        return Trail.start(pose, seen)
    return trail.extended(seen) if new_frame else trail


def sighting_path(trail: Trail, last: Point, frame: Pose2D, standoff: float) -> PolylinePath:
    """The ``catch_up`` loss path in {T}, whose origin is the follower's odometry pose ``frame``
    at the loss: from the origin to the nearest point of the trail (odom, m) extended to the last
    sighting ``last`` (odom, m), then along it to its end, ended standoff (m) of arc short of it
    (0: at it). A trail end nearer than standoff along the path gives a path of length 0."""
    line = shapely.LineString(trail.points + (last,))
    start = line.project(shapely.Point(frame.x, frame.y))
    end = line.length - standoff
    if end > start:
        odom = list(shapely.ops.substring(line, start, end).coords)
    else:
        odom = [(frame.x, frame.y)]
    in_t = [frame.relative(Pose2D(x, y, 0.0)) for x, y in odom]
    return PolylinePath.through([(q.x, q.y) for q in in_t])
