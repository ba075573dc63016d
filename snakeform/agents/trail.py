"""Trail tracking: the follower drives where its predecessor drove (paper note 50).

An extension, not the paper. Under law (9) a follower heads for its predecessor's current
position, so a chain cuts every corner and, on a circle of radius R, follower k settles on the
ring r_k^2 = R^2 - k rho_d^2. In trail mode the follower instead remembers where it saw its
predecessor (a :class:`Trail`, in its odometry frame ``robot_K/odom``, m) and follows that
polyline with the path-following law (12); its speed is law (9)'s distance term evaluated at
the distance *along the trail* from the follower to its predecessor, so it keeps rho_d along
the route its predecessor ran.

Near the camera's field-of-view bounds the command is blended into law (9)'s (see
:func:`trail_command`), so a sharp corner of the trail cannot put the predecessor out of sight.
Pure: no state, no I/O.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

from snakeform.agents.barrier import barrier_grad
from snakeform.agents.params import FollowerParams
from snakeform.agents.path_following import path_following_terms
from snakeform.agents.tracking import distance_speed, tracking_command
from snakeform.fastinit import fast_init
from snakeform.types import Pose2D, Twist

# The trail keeps a point, the mean of the frames since the last, each time the predecessor has
# moved this far (m): some ten frames a point at 0.3 m/s and 30 Hz, which divides the camera's
# noise by about three.
TRAIL_SPACING = 0.1
# At most this many points are kept (oldest dropped): 100 x 0.1 m = 10 m of trail, far more
# than rho_max, so only a follower left far behind loses the oldest part.
TRAIL_MAX_POINTS = 100
# Trail kept behind the follower's nearest point, m: the curvature window's rear half.
KEEP_BEHIND = 0.5
# The trail's curvature at the target is that of the circle through the points this far (m)
# behind and ahead of it along the trail.
CURVATURE_WINDOW = 0.5
# A follower back in TRACKING after a loss rejoins its old trail when it stands within this
# distance (m) of it, and starts a new one otherwise: a camera dropout does not cost the trail.
TRAIL_REJOIN = 0.5
# A predecessor nearer in a straight line than this fraction of the way from rho_d down to
# rho_min (1.25 m with the paper's values) caps the speed with law (9)'s term at that distance.
TOO_CLOSE = 0.5
# Over this fraction of the bearing bounds [alpha_min, alpha_max], the command blends linearly
# from the trail's (at the fraction) into law (9)'s (at the bound).
CAMERA_GUARD = 0.75

Point = tuple[float, float]


@fast_init
@dataclass(frozen=True, slots=True)
class Trail:
    """Where the follower saw its predecessor, oldest first: points (x, y) in ``robot_K/odom``,
    m; the first is the follower's own position when the trail began. anchor: the frame that
    closed the last point (odom, m); pending: the sum of x, the sum of y (m) and the count of
    the frames since."""

    points: tuple[Point, ...]
    anchor: Point
    pending: tuple[float, float, int] = (0.0, 0.0, 0)

    @classmethod
    def start(cls, own: Pose2D, predecessor: Point) -> Trail:
        """A new trail: the straight segment from the follower (odom pose) to its predecessor."""
        return cls(((own.x, own.y), predecessor), predecessor)

    def extended(self, predecessor: Point) -> Trail:
        """The trail with one more frame's predecessor position (odom, m). Once a frame lies
        TRAIL_SPACING from the anchor, the mean of the frames since becomes a point and that
        frame the anchor."""
        sx, sy, n = self.pending
        sx, sy, n = sx + predecessor[0], sy + predecessor[1], n + 1
        if math.dist(predecessor, self.anchor) < TRAIL_SPACING:
            return Trail(self.points, self.anchor, (sx, sy, n))
        new = (sx / n, sy / n)
        points = list(self.points)
        # A predecessor that backs up takes its trail back with it: a point the new one lies
        # behind (against the direction of the last segment) goes, so the trail never folds
        # over itself and its length never counts the same ground twice.
        while len(points) > 2:
            (ax, ay), (bx, by) = points[-2], points[-1]
            if (new[0] - bx) * (bx - ax) + (new[1] - by) * (by - ay) >= 0.0:
                break
            points.pop()
        return Trail(tuple(points + [new])[-TRAIL_MAX_POINTS:], predecessor)

    def distance(self, x: float, y: float) -> float:
        """The distance (m) from (x, y) (odom) to the trail's polyline."""
        if len(self.points) < 2:
            return math.dist(self.points[0], (x, y))
        i, u, _ = _nearest(self.points, x, y)
        (ax, ay), (bx, by) = self.points[i], self.points[i + 1]
        return math.hypot(ax + u * (bx - ax) - x, ay + u * (by - ay) - y)


@fast_init
@dataclass(frozen=True, slots=True)
class TrailTerms:
    """One tick of trail tracking. command: Twist in ``base_link`` (m/s, rad/s) before
    Algorithm 1 and saturation. trail: the trail to remember (points more than KEEP_BEHIND
    behind the follower dropped). s: the distance along the trail from the follower's nearest
    point to its predecessor, m. offset: the follower's signed distance from the trail, m (left
    positive). curvature: the trail's at that point, 1/m (left turns positive). blend: the
    weight of law (9)'s command, 0 inside the camera guard, 1 at the bearing bound. target:
    the virtual target of (12), the trail's point nearest the follower (``robot_K/odom``, m).
    """

    command: Twist
    trail: Trail
    s: float
    offset: float
    curvature: float
    blend: float
    target: Point


def _nearest(points: tuple[Point, ...], x: float, y: float) -> tuple[int, float, list[float]]:
    """(i, u, cum): the point of segment i (points[i] -> points[i + 1]) at fraction u in [0, 1]
    nearest to (x, y), the first of equals; cum: the polyline's cumulative lengths (m)."""
    best, bi, bu = math.inf, 0, 0.0
    cum = [0.0]
    for i in range(len(points) - 1):
        (ax, ay), (bx, by) = points[i], points[i + 1]
        dx, dy = bx - ax, by - ay
        ll = dx * dx + dy * dy
        cum.append(cum[-1] + math.sqrt(ll))
        if ll == 0.0:
            u = 0.0
        else:
            u = ((x - ax) * dx + (y - ay) * dy) / ll
            u = 0.0 if u < 0.0 else (1.0 if u > 1.0 else u)
        ex, ey = ax + u * dx - x, ay + u * dy - y
        d2 = ex * ex + ey * ey
        if d2 < best:
            best, bi, bu = d2, i, u
    return bi, bu, cum


def _at(points: tuple[Point, ...], cum: list[float], s: float) -> Point:
    """The point at arc length s (m, clamped to the polyline) of points, whose cumulative
    lengths are cum."""
    s = min(max(s, 0.0), cum[-1])
    i = max(0, min(bisect.bisect_right(cum, s) - 1, len(points) - 2))
    seg = cum[i + 1] - cum[i]
    u = 0.0 if seg == 0.0 else (s - cum[i]) / seg
    (ax, ay), (bx, by) = points[i], points[i + 1]
    return (ax + u * (bx - ax), ay + u * (by - ay))


def _curvature(a: Point, b: Point, c: Point) -> float:
    """The signed curvature (1/m, left positive) of the circle through a, b, c (Menger's
    4 area / product of the sides); 0 for coincident or collinear points."""
    cross = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
    sides = math.dist(a, b) * math.dist(b, c) * math.dist(a, c)
    return 0.0 if sides == 0.0 else 2.0 * cross / sides


def predecessor_in_odom(odom: Pose2D, rho: float, alpha: float) -> Point:
    """The predecessor's position in ``robot_K/odom`` (m) from a detection (rho in m, alpha in
    rad, ``base_link``) taken at the follower's odometry pose odom."""
    q = odom.compose(Pose2D(rho * math.cos(alpha), rho * math.sin(alpha), 0.0))
    return (q.x, q.y)


def trail_command(
    trail: Trail, predecessor: Point, pose: Pose2D, rho: float, alpha: float, p: FollowerParams
) -> TrailTerms:
    """The trail-tracking command of a follower at odometry pose ``pose`` (``robot_K/odom``).

    trail: the remembered trail (odom, m); predecessor: where the latest frame puts the
    predecessor (odom, m), the trail's live end; rho (m), alpha (rad): that frame's (2).

    The virtual target of (12) is the trail's point nearest the follower, with the heading of
    its segment, so the follower's offset along the path is 0 and (11)'s k1 term has nothing to
    correct. The speed is law (9)'s distance term at s, the arc length from that point to the
    predecessor: v = k_rho gB_rho(s) + v_L_bar tanh(v_L_bar gB_rho(s) / delta_rho), negative
    (backing off) when s < rho_d, as law (9) backs off (paper note 6). With rho below TOO_CLOSE
    of the way from rho_d to rho_min, v is at most the same term at rho: a trail that winds
    (an avoidance detour) does not drive the follower into a predecessor close by.
    |v| <= k_rho G_rho + v_L_bar <= v_F_bar under (10); omega is (12)'s and may exceed (13)'s
    bound when v > v_follow, which the drive's saturation settles.

    With |alpha| beyond CAMERA_GUARD of its bound the command is (1 - w) trail + w law (9),
    w rising linearly to 1 at the bound: the trail's corner would otherwise carry the
    predecessor out of the camera's field of view.
    """
    points = trail.points + (predecessor,)
    i, u, cum = _nearest(points, pose.x, pose.y)
    (ax, ay), (bx, by) = points[i], points[i + 1]
    seg = cum[i + 1] - cum[i]
    heading = math.atan2(by - ay, bx - ax) if seg > 0.0 else pose.theta
    here = cum[i] + u * seg
    s = cum[-1] - here
    speed = distance_speed(barrier_grad(s, p.rho_d, p.rho_min, p.rho_max, p.beta_rho), p)
    if rho < TOO_CLOSE * p.rho_min + (1.0 - TOO_CLOSE) * p.rho_d:
        # The camera masks the predecessor from Algorithm 1 (paper note 9): near it, the
        # straight-line distance caps the speed as law (9) would, whatever the trail's length.
        g_line = barrier_grad(rho, p.rho_d, p.rho_min, p.rho_max, p.beta_rho)
        speed = min(speed, distance_speed(g_line, p))
    target = Pose2D(ax + u * (bx - ax), ay + u * (by - ay), heading)
    terms = path_following_terms(pose, target, p, speed)
    # (12) is the law for a straight path. On a curved one {V} turns at kappa l_dot: feeding it
    # forward leaves the error dynamics of the straight case, whose convergence (12) proves.
    back, ahead = min(CURVATURE_WINDOW, here), min(CURVATURE_WINDOW, s)
    kappa = 0.0
    if min(back, ahead) > 0.0:
        kappa = _curvature(
            _at(points, cum, here - back), (target.x, target.y), _at(points, cum, here + ahead)
        )
    command = Twist(terms.command.v, terms.command.omega + kappa * terms.l_dot)
    bound = p.alpha_max if alpha > p.alpha_d else p.alpha_min
    guard = p.alpha_d + CAMERA_GUARD * (bound - p.alpha_d)
    w = min(1.0, max(0.0, (alpha - guard) / (bound - guard)))
    if w > 0.0:
        paper = tracking_command(rho, alpha, p)
        command = Twist(
            (1.0 - w) * command.v + w * paper.v, (1.0 - w) * command.omega + w * paper.omega
        )
    first = bisect.bisect_right(cum, here - KEEP_BEHIND) - 1
    first = max(0, min(first, len(trail.points) - 1))
    kept = Trail(trail.points[first:], trail.anchor, trail.pending)
    return TrailTerms(command, kept, s, terms.vy, kappa, w, (target.x, target.y))


def trail_step(
    trail: Trail | None,
    seen_at: Pose2D,
    rho: float,
    alpha: float,
    new_frame: bool,
    pose: Pose2D,
    p: FollowerParams,
) -> TrailTerms:
    """One TRACKING tick of trail tracking: its :class:`TrailTerms` (the command, the trail to
    remember, the target).

    trail: the remembered one (None before the first). A follower farther than TRAIL_REJOIN
    from it (back in TRACKING after a loss) starts a new one from where it stands. seen_at:
    the odometry pose (``robot_K/odom``) of the latest frame, which gave rho (m) and alpha
    (rad); new_frame: that frame arrived this tick, and extends the trail. pose: the
    follower's odometry pose now.
    """
    seen = predecessor_in_odom(seen_at, rho, alpha)
    return trail_command(remembered(trail, seen, new_frame, pose), seen, pose, rho, alpha, p)


def remembered(
    trail: Trail | None, seen: Point, new_frame: bool, pose: Pose2D, may_restart: bool = True
) -> Trail:
    """The trail after one tick of seeing the predecessor at ``seen`` (odom, m): a new one from
    the follower's odometry pose ``pose`` when there is none, or when ``may_restart`` and the
    follower stands farther than TRAIL_REJOIN from it; else ``trail``, extended by ``seen``
    when that frame arrived this tick (``new_frame``)."""
    if trail is None or (may_restart and trail.distance(pose.x, pose.y) > TRAIL_REJOIN):
        return Trail.start(pose, seen)
    return trail.extended(seen) if new_frame else trail
