"""The leader's own autonomy: pure-pursuit route following with its own lidar-based avoidance.

The leader localises in ``world`` (it stands for the paper's leader, which ran SLAM; paper note 29,
the paper does not say how its leader drove); its route is
a polyline of waypoints in ``world``. Commands are bounded by v_max = v_L_bar = 0.3 m/s and
omega_max = omega_L_bar = 2 rad/s. Pure functions only: no PyBullet here.

Avoidance uses the leader's own scan, summarised as the nearest return in the front sector and
on each side (:class:`LeaderSight`): it slows down as an obstacle nears the front, steers away
from the nearer side, and waits (v = 0) when the way ahead is blocked.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from snakeform.ranges import (
    AngularSpeed,
    HalfTurn,
    NonNegativeGain,
    NonNegativeMetres,
    PositiveMetres,
    Speed,
)
from snakeform.types import Pose2D, Twist, segment_distance, wrap_angle


@dataclass(frozen=True, slots=True)
class LeaderParams:
    """Route following and avoidance settings (SI units).

    v_max (m/s), omega_max (rad/s): the paper's v_L_bar, omega_L_bar. lookahead (m): pure-pursuit
    look-ahead distance. turn_in_place (rad): heading error beyond which the leader turns on the
    spot. waypoint_tolerance (m): distance at which the last waypoint counts as reached. loop:
    drive the route again from its first waypoint when the end is reached (the scenario closes
    a looping route back to its start). slow_distance (m):
    a front return nearer than this scales the speed down; stop_distance (m): a front return
    nearer than this makes the leader wait; steer_gain (rad/s per m): steering away from side
    returns nearer than slow_distance. All distances are from the robot centre.
    """

    v_max: Speed = 0.3
    omega_max: AngularSpeed = 2.0
    lookahead: PositiveMetres = 0.8
    turn_in_place: HalfTurn = math.radians(60.0)
    waypoint_tolerance: PositiveMetres = 0.25
    loop: bool = False
    slow_distance: NonNegativeMetres = 0.9
    stop_distance: NonNegativeMetres = 0.5
    steer_gain: NonNegativeGain = 1.5


@dataclass(frozen=True, slots=True)
class LeaderSight:
    """Nearest lidar returns in the leader's ``base_link`` (m from the centre; inf when none).

    front: within +/-30 degrees of x; left: 30..100 degrees; right: -100..-30 degrees.
    """

    front: float = math.inf
    left: float = math.inf
    right: float = math.inf


CLEAR = LeaderSight()
# A route turning sharper than this (rad) at a waypoint makes the leader drive to it.
HAIRPIN_TURN = math.radians(160.0)


@dataclass(frozen=True, slots=True)
class LeaderMemory:
    """Progress along the route: index of the segment being driven and whether it is done."""

    segment: int = 0
    done: bool = False
    waiting: bool = False


@dataclass(frozen=True, slots=True)
class LeaderOutput:
    """One control tick of the leader: its command (m/s, rad/s in ``robot_0/base_link``), its
    memory for the next tick, and the look-ahead point it steers to ((x, y), m, ``world``)."""

    command: Twist
    memory: LeaderMemory
    target: tuple[float, float]


def _project(px: float, py: float, a: tuple[float, float], b: tuple[float, float]) -> float:
    ax, ay = a
    dx, dy = b[0] - ax, b[1] - ay
    den = dx * dx + dy * dy
    if den == 0.0:
        return 1.0
    return ((px - ax) * dx + (py - ay) * dy) / den


def _lookahead_point(
    route: tuple[tuple[float, float], ...], seg: int, pose: Pose2D, dist: float
) -> tuple[float, float]:
    """The look-ahead target: the first point of the route ahead of the pose's projection on
    segment seg that is at least ``dist`` metres along the route from that projection *and* at
    least ``dist`` metres from the robot (the route's end when there is none).

    The second condition matters at corners: a robot that has cut inside a corner can be
    within ``dist`` of the point ``dist`` along the route, and a target on (or next to) the
    robot has no defined bearing, so the robot would turn in place forever.

    A hairpin (a turn sharper than HAIRPIN_TURN) is not cut: the target stops at its waypoint
    until the robot reaches it. Beyond a hairpin the route comes back past the robot, and the
    target flipped between the two legs, ahead and behind, as the robot crept while turning.
    """
    a, b = route[seg], route[seg + 1]
    t = min(max(_project(pose.x, pose.y, a, b), 0.0), 1.0)
    x, y = a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])
    remaining = dist  # arc length still to go before the first condition holds
    r2 = dist * dist
    i = seg
    while True:
        nx, ny = route[i + 1]
        dx, dy = nx - x, ny - y
        d = math.hypot(dx, dy)
        if d > 0.0:
            # Earliest f in [f_arc, 1] on (x, y) + f (dx, dy) outside the circle of radius
            # dist about the robot: |p + f u - c|^2 >= r^2, a quadratic in f.
            f_arc = min(remaining / d, 1.0)
            ox, oy = x - pose.x, y - pose.y
            qa = d * d
            qb = 2.0 * (ox * dx + oy * dy)
            qc = ox * ox + oy * oy - r2
            disc = qb * qb - 4.0 * qa * qc
            f = f_arc
            if disc > 0.0:
                root = math.sqrt(disc)
                f1, f2 = (-qb - root) / (2.0 * qa), (-qb + root) / (2.0 * qa)
                if f1 < f < f2:
                    f = f2
            if remaining <= d and f <= 1.0:
                return x + f * dx, y + f * dy
            remaining = max(remaining - d, 0.0)
        if i + 2 >= len(route) or _turn_at(route, i + 1) > HAIRPIN_TURN:
            return nx, ny
        x, y = nx, ny
        i += 1


def _turn_at(route: tuple[tuple[float, float], ...], k: int) -> float:
    """|Change of heading| (rad) of the route at its inner waypoint k."""
    (ax, ay), (bx, by), (cx, cy) = route[k - 1], route[k], route[k + 1]
    return abs(wrap_angle(math.atan2(cy - by, cx - bx) - math.atan2(by - ay, bx - ax)))


def _segment_at(pose: Pose2D, route: tuple[tuple[float, float], ...], seg: int, tol: float) -> int:
    """The segment the leader drives, from segment ``seg`` on: past those whose end the robot
    has reached (within tol, m) or passed, or whose successor is nearer (a robot cutting a
    sharp corner may never reach the corner nor project past it)."""
    xy = (pose.x, pose.y)
    while seg + 1 < len(route) - 1:
        if (
            _project(pose.x, pose.y, route[seg], route[seg + 1]) < 1.0
            and math.hypot(route[seg + 1][0] - pose.x, route[seg + 1][1] - pose.y) > tol
            and segment_distance(xy, route[seg + 1], route[seg + 2])
            >= segment_distance(xy, route[seg], route[seg + 1])
        ):
            break
        seg += 1
    return seg


def _at_end(pose: Pose2D, route: tuple[tuple[float, float], ...], seg: int, tol: float) -> bool:
    """Whether the leader, on segment seg, has reached the route's last point (within tol, m)."""
    end = route[-1]
    return math.hypot(end[0] - pose.x, end[1] - pose.y) < tol and seg >= len(route) - 2


def leader_step(
    pose: Pose2D,
    route: tuple[tuple[float, float], ...],
    memory: LeaderMemory,
    p: LeaderParams,
    sight: LeaderSight = CLEAR,
) -> LeaderOutput:
    """One control tick of the leader: pose in ``world``, route of >= 2 waypoints in ``world``.
    A looping route starts again from its first segment at its end; one whose every point
    lies within the waypoint tolerance of the robot is done instead (it would restart for
    ever)."""
    if memory.done:
        return LeaderOutput(Twist(0.0, 0.0), memory, route[-1])
    tol = p.waypoint_tolerance
    seg = _segment_at(pose, route, memory.segment, tol)
    if _at_end(pose, route, seg, tol):
        if p.loop:
            seg = _segment_at(pose, route, 0, tol)
        if not p.loop or _at_end(pose, route, seg, tol):
            return LeaderOutput(Twist(0.0, 0.0), LeaderMemory(seg, True, False), route[-1])
    tx, ty = _lookahead_point(route, seg, pose, p.lookahead)
    c, s = math.cos(pose.theta), math.sin(pose.theta)
    dx, dy = tx - pose.x, ty - pose.y
    lx, ly = c * dx + s * dy, -s * dx + c * dy
    heading_err = math.atan2(ly, lx)
    if abs(heading_err) > p.turn_in_place:
        v = 0.0
        omega = math.copysign(p.omega_max * 0.5, heading_err)
    else:
        l2 = max(lx * lx + ly * ly, 1e-6)
        v = p.v_max * max(math.cos(heading_err), 0.0)
        omega = 2.0 * v * ly / l2
    waiting = False
    if sight.front < p.slow_distance:
        scale = (sight.front - p.stop_distance) / (p.slow_distance - p.stop_distance)
        v *= min(max(scale, 0.0), 1.0)
        waiting = v == 0.0
    side = 0.0
    if sight.left < p.slow_distance:
        side -= p.steer_gain * (p.slow_distance - sight.left)
    if sight.right < p.slow_distance:
        side += p.steer_gain * (p.slow_distance - sight.right)
    if not waiting:
        omega += side
    omega = min(max(omega, -p.omega_max), p.omega_max)
    v = min(max(v, -p.v_max), p.v_max)
    return LeaderOutput(Twist(v, omega), LeaderMemory(seg, False, waiting), (tx, ty))
