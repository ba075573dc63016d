"""Where each robot starts: the spawn search and the checks it asks of the world.

The leader starts where its scenario puts it. Each follower is placed at its setpoint from its
predecessor (:func:`spawn_poses`), clear of obstacles beyond rho_o_safe, off the route the head
of the chain is about to drive, and with its camera seeing its predecessor
(:func:`sight_check`). :func:`place_followers` asks all this of a scenario's world.

The search asks thousands of such questions. They are answered from certain bounds on the
world's clearance and the distance off the route (:func:`clearance_grid`, a
:class:`~snakeform.world.grid.LipschitzGrid`), the exact geometry only near the margins, and
each answer is remembered: the poses are the ones the exact geometry alone would give.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import shapely
import shapely.ops

from snakeform.config import Scenario
from snakeform.errors import InputError
from snakeform.formation import Formation, Setpoint
from snakeform.robots.pioneer3at import RobotGeometry
from snakeform.sensors.camera import CameraConfig, los_points_local
from snakeform.sensors.planar import PlanarScene
from snakeform.spawn_route import along_route, coils
from snakeform.types import Pose2D, segment_distance, wrap_angle
from snakeform.world import WorldGeometry
from snakeform.world.geometry import CLEARANCE_TOL, point_segment_distances
from snakeform.world.grid import LipschitzGrid
from snakeform.world.obstacles import Point2

# A follower spawns with every obstacle farther than rho_o_safe plus this margin (m), so that
# lidar noise does not put it in Algorithm 1's safe region at t = 0.
SPAWN_CLEARANCE_MARGIN = 0.05
# Spawn tries these swings of a follower around its predecessor, in this order (rad).
SPAWN_SWINGS = (0.0,) + tuple(s * math.radians(d) for d in range(10, 91, 10) for s in (1, -1))
# Candidate poses the spawn's search may examine, for each bound on the swings, before it
# tries the next bound.
SPAWN_BUDGET = 5_000
# The segment from a camera to its target is checked on the clearance grid at samples at
# most this far apart (m).
SIGHT_STEP = 0.1

_NO_SEGMENTS, _NO_CIRCLES = np.empty((0, 2, 2)), np.empty((0, 3))

SightCheck = Callable[[Pose2D, Pose2D, Sequence[Pose2D]], bool]
FreeCheck = Callable[[float, float], bool]


@dataclass(frozen=True, slots=True)
class _Problem:
    """What the search places and against what (see :func:`spawn_poses`). candidates:
    (predecessor's pose, robot) -> the robot's poses (x, y, heading) at the first swings of
    SPAWN_SWINGS and whether ``is_free`` holds there, extended as the search reaches further:
    backtracking and the rising bound on the swings bring the same predecessor poses back
    again and again."""

    formation: Formation
    targets: tuple[Setpoint | None, ...]
    is_free: FreeCheck
    robot_radius: float
    sees: SightCheck | None
    candidates: dict[tuple[Pose2D, int], list[tuple[float, float, float, bool]]] = field(
        default_factory=dict
    )

    def extend(self, known: list[tuple[float, float, float, bool]], pp: Pose2D, k: int) -> None:
        """Append to robot k's candidates around its predecessor at pp the next swing's pose
        (x, y, heading) and whether it is free."""
        sp = self.targets[k]
        heading = wrap_angle(pp.theta + SPAWN_SWINGS[len(known)])
        # The predecessor must be seen at bearing alpha_d from (x, y) with this heading.
        x = pp.x - sp.rho_d * math.cos(heading + sp.alpha_d)
        y = pp.y - sp.rho_d * math.sin(heading + sp.alpha_d)
        known.append((x, y, heading, self.is_free(x, y)))


def spawn_poses(
    formation: Formation,
    leader: Pose2D,
    targets: tuple[Setpoint | None, ...],
    is_free: FreeCheck,
    robot_radius: float,
    source: str = "<scenario>",
    sees: SightCheck | None = None,
) -> tuple[Pose2D, ...]:
    """Place each follower at its setpoint from its predecessor, so the constraints (4) hold at
    t = 0 (rho = rho_d, alpha = alpha_d), with its camera seeing its predecessor.

    A follower goes where its setpoint puts it, with its predecessor's heading, when that spot
    is free. Otherwise (a chain curling around clutter) it swings around its predecessor in
    10 degree steps, alternately left and right, up to 90 degrees, and faces the predecessor
    (alpha = alpha_d again). Every pose is checked with ``is_free`` (the simulation asks for
    obstacles beyond rho_o_safe, the footprint on the floor and the leader's route ahead beyond
    rho_o_sen) and against the robots already placed (centres 2 robot_radius apart, and rho_d
    from every ancestor above the predecessor, so that a chain never coils on itself). With
    ``sees(viewer, target, others)`` (poses in ``world``; others: the robots that may stand in
    between), the pose must also give the follower a line of sight to its predecessor, and
    must not block the sight of a follower already placed. ``is_free`` must be pure: the
    search asks about each point once and remembers.

    The search backtracks: when a follower has no place, the one placed before it takes its
    next swing, and so on, so a chain cornered by a wall bends earlier instead of failing. It
    runs with the swings bounded by 0, 10, ..., 90 degrees in turn and keeps the first
    placement found: the one whose sharpest bend is the least, since a sharp bend makes a
    predecessor's first move sweep across its follower's field of view. A chain with room to
    stand straight is placed straight. When there is no placement (or after SPAWN_BUDGET
    candidates at 90 degrees) the error names the deepest follower that could not be placed
    and says whether it lacked room or a line of sight.
    """
    problem = _Problem(formation, targets, is_free, robot_radius, sees)
    failure = ""
    for n in range(1, len(SPAWN_SWINGS) + 1, 2):
        poses, failure = _search(problem, leader, SPAWN_SWINGS[:n])
        if poses is not None:
            return tuple(poses[k] for k in range(formation.size))
    raise InputError(source, "formation", failure + "move leader.start or use fewer followers")


def _search(
    problem: _Problem, leader: Pose2D, swings: tuple[float, ...]
) -> tuple[dict[int, Pose2D] | None, str]:
    """The backtracking search with these swings: (poses, "") or (None, why the deepest
    follower reached had no place)."""
    formation, targets = problem.formation, problem.targets
    order = formation.order[1:]
    poses: dict[int, Pose2D] = {0: leader}
    next_swing = [0] * len(order)
    failure: tuple[int, str] = (-1, "")
    budget = SPAWN_BUDGET
    i = 0
    while i < len(order):
        k = order[i]
        pose, next_swing[i], unseen, examined = _place(problem, poses, k, swings, next_swing[i])
        budget -= examined
        if pose is not None:
            poses[k] = pose
            i += 1
            if i < len(order):
                next_swing[i] = 0
            continue
        if i >= failure[0]:
            failure = (i, _no_place(k, formation.predecessor[k], poses, targets[k], unseen))
        if i == 0 or budget <= 0:
            return None, failure[1]
        i -= 1
        del poses[order[i]]
    return poses, ""


def _place(
    problem: _Problem, poses: dict[int, Pose2D], k: int, swings: tuple[float, ...], first: int
) -> tuple[Pose2D | None, int, int, int]:
    """The first acceptable pose of robot k from swing index first on: (pose or None, the
    swing index to resume from, candidates that were free but unseen, candidates examined)."""
    formation, sp, sees = problem.formation, problem.targets[k], problem.sees
    robot_radius = problem.robot_radius
    pp = poses[formation.predecessor[k]]
    upper = _upper_line(formation, poses, k)
    unseen = 0
    known = problem.candidates.setdefault((pp, k), [])
    for j in range(first, len(swings)):
        while len(known) <= j:
            problem.extend(known, pp, k)
        x, y, heading, free = known[j]
        if not free:
            continue
        if any(math.hypot(q.x - x, q.y - y) < 2 * robot_radius for q in poses.values()):
            continue
        if any(math.hypot(q.x - x, q.y - y) < sp.rho_d for q in upper):
            continue
        if coils([(q.x, q.y) for q in reversed(upper)] + [(pp.x, pp.y)], (x, y)):
            continue  # a spiral: it would stand ahead of its predecessor along the chain
        pose = Pose2D(x, y, heading)
        if sees is not None and not _sight_kept(formation, poses, k, pose, sees):
            unseen += 1
            continue
        return pose, j + 1, unseen, j + 1 - first
    return None, len(swings), unseen, len(swings) - first


def _upper_line(formation: Formation, poses: dict[int, Pose2D], k: int) -> list[Pose2D]:
    """The poses of robot k's ancestors above its predecessor: a follower nearer than rho_d to
    one of them would coil the chain, each robot inside the avoidance range of another."""
    out = []
    a = formation.predecessor[formation.predecessor[k]]
    while a is not None:
        out.append(poses[a])
        a = formation.predecessor[a]
    return out


def _no_place(k: int, p: int, poses: dict[int, Pose2D], sp: Setpoint, unseen: int) -> str:
    pp = poses[p]
    where = f"at {sp.rho_d:.2f} m from robot_{p} ({pp.x:.2f}, {pp.y:.2f})"
    if unseen:
        return (
            f"no spot for robot_{k} {where} from which its camera sees robot_{p}: {unseen} "
            "free direction(s) within 90 degrees, each with the line of sight blocked by an "
            "obstacle or another robot; "
        )
    return (
        f"no room to spawn robot_{k} {where}: every direction within 90 degrees of its place "
        "is blocked by an obstacle (closer than the safe distance rho_o_safe), the leader's "
        "route ahead, the floor's edge or another robot, or would coil the chain (nearer than "
        "rho_d to a robot ahead in its own line); "
    )


def _sight_kept(
    formation: Formation, poses: dict[int, Pose2D], k: int, pose: Pose2D, sees: SightCheck
) -> bool:
    """Would robot k at pose see its predecessor, with every follower already placed still
    seeing its own?"""
    p = formation.predecessor[k]
    if not sees(pose, poses[p], [q for j, q in poses.items() if j != p]):
        return False
    # The others' sight was checked when they were placed: only the new robot can block it now.
    return all(sees(q, poses[formation.predecessor[j]], [pose]) for j, q in poses.items() if j)


def route_ahead(route: Sequence[tuple[float, float]], length: float) -> shapely.Geometry:
    """The first ``length`` metres of the leader's route (its start first; ``world``, m)."""
    if len(route) < 2:
        return shapely.Point(route[0])
    line = shapely.LineString(route)
    return line if line.length <= length else shapely.ops.substring(line, 0.0, length)


def clearance_grid(geo: WorldGeometry, reach: float = 1.0) -> LipschitzGrid:
    """Certain bounds of the world's obstacle clearance (m), exact where below reach (m)."""
    return LipschitzGrid(
        lambda xy: geo.clearance_bound_many(xy, reach), reach=reach, tol=CLEARANCE_TOL
    )


def sight_check(
    geo: WorldGeometry,
    geometry: RobotGeometry,
    camera: CameraConfig,
    clearance: LipschitzGrid | None = None,
) -> SightCheck:
    """The camera's line-of-sight test for planning, in the plane (for the spawn).

    sees(viewer, target, others) (poses in ``world``, m and rad) is True when at least
    los_min_fraction of the camera's sight lines, from the viewer's camera mount to the
    target's line-of-sight sample points (as :class:`~snakeform.sensors.camera.Camera` casts
    them), cross neither an obstacle's outline nor the footprint of a robot in others. The
    lines are cast on the planar scene the lidar and the camera use
    (:meth:`~snakeform.sensors.planar.PlanarScene.first_hits`, cylinders as the 64-gons the
    robots collide with). Heights are ignored, which is exact for obstacles taller than the
    camera (all shipped ones are) and cautious for lower ones. clearance
    (:func:`clearance_grid` of geo) spares the cast of the lines it shows clear of every
    obstacle.
    """
    grid = clearance_grid(geo) if clearance is None else clearance
    mx, my, _ = geometry.camera
    length, width = geometry.footprint
    local = los_points_local(length, width, geometry.height, camera.los_samples)
    lx, ly = np.array([q[0] for q in local]), np.array([q[1] for q in local])
    need = camera.los_min_fraction * len(local) - 1e-12
    # Every sight line lies within the sample points' spread of the segment from the camera to
    # the target's centre, and a robot's rectangle within its half diagonal of its centre: a
    # robot farther than both (plus a margin far above rounding) from that segment blocks none.
    spread = float(np.hypot(lx, ly).max()) + 1e-9
    reach = 0.5 * math.hypot(length, width) + spread + 1e-3
    n = len(local)
    scene = PlanarScene.of_world(geo)
    hx, hy = length / 2, width / 2
    corners = np.array([(hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy)])
    body = np.stack([corners, np.roll(corners, -1, axis=0)], axis=1)  # counter-clockwise
    no_skip = np.full(n, -1)
    # (viewer, target) -> (camera point, which lines obstacles block or None for none, how
    # many are clear): the search asks about the same pair again and again.
    pairs: dict[tuple[Pose2D, Pose2D], tuple[Point2, np.ndarray | None, int]] = {}

    def lines(cam: Point2, target: Pose2D) -> tuple[np.ndarray, np.ndarray]:
        # Pose2D.compose's arithmetic, to the last bit.
        c, s = math.cos(target.theta), math.sin(target.theta)
        ends = np.stack([target.x + c * lx - s * ly, target.y + s * lx + c * ly], axis=1)
        return np.tile(cam, (n, 1)), ends

    def sees(viewer: Pose2D, target: Pose2D, others: Sequence[Pose2D]) -> bool:
        pair = pairs.get((viewer, target))
        if pair is None:
            c, s = math.cos(viewer.theta), math.sin(viewer.theta)
            cam = (viewer.x + c * mx - s * my, viewer.y + s * mx + c * my)
            if _clear(grid, cam, (target.x, target.y), spread):
                pair = (cam, None, n)
            else:
                blocked = scene.first_hits(*lines(cam, target), no_skip) >= 0
                pair = (cam, blocked, n - int(blocked.sum()))
            pairs[viewer, target] = pair
        cam, blocked, clear = pair
        end = (target.x, target.y)
        near = [q for q in others if segment_distance((q.x, q.y), cam, end) <= reach]
        if near:
            near_ids = list(range(len(near)))
            starts, ends = lines(cam, target)
            if blocked is None:
                blocked = np.zeros(n, dtype=bool)
            robots = PlanarScene(_NO_SEGMENTS, [], _NO_CIRCLES, [], [body] * len(near), near_ids)
            robots.update(near)
            blocked = blocked | (robots.first_hits(starts, ends, no_skip) >= 0)
            clear = int((~blocked).sum())
        return clear >= need

    return sees


def _clear(grid: LipschitzGrid, a: Point2, b: Point2, spread: float) -> bool:
    """Does the grid show every point within spread (m) of the segment a -> b clear of the
    obstacles? Yes when the clearance exceeds spread plus half their spacing at samples along
    it, SIGHT_STEP or less apart."""
    length = math.hypot(b[0] - a[0], b[1] - a[1])
    n = max(1, math.ceil(length / SIGHT_STEP))
    need = spread + 0.5 * length / n
    for m in range(n + 1):
        u = m / n
        if grid.bound(a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1]))[0] <= need:
            return False
    return True


def place_followers(
    scenario: Scenario,
    formation: Formation,
    targets: tuple[Setpoint | None, ...],
    geometry: RobotGeometry,
) -> tuple[Pose2D, ...]:
    """The start pose (``world``) of every robot of a scenario, the leader's first; raises
    InputError when a follower has no place (see :func:`spawn_poses`). geometry: the robots'
    (every robot is a Pioneer 3-AT)."""
    geo = scenario.world.geometry
    src = str(scenario.path) if scenario.path else "<scenario>"
    # A follower spawned with an obstacle inside rho_o_safe would start in Algorithm 1's
    # safe region, stopped and turning away from the predecessor it is meant to track.
    clear_of = max(
        geometry.footprint_radius, scenario.controller.rho_o_safe + SPAWN_CLEARANCE_MARGIN
    )
    # Nor may a follower stand in the way the head of the chain is about to drive.
    ahead = route_ahead(scenario.leader.route, formation.size * scenario.controller.rho_d)
    keep_off = scenario.controller.rho_o_sen

    route = shapely.get_coordinates(ahead)
    legs = (route[:-1], route[1:]) if len(route) > 1 else (route, route)
    hx, hy = geo.spec.floor_size[0] / 2, geo.spec.floor_size[1] / 2
    clearance = clearance_grid(geo, clear_of + 0.5)
    off_route = LipschitzGrid(
        lambda xy: point_segment_distances(xy, *legs).min(axis=1), tol=CLEARANCE_TOL
    )

    def free(x: float, y: float) -> bool:
        if not (abs(x) + clear_of <= hx and abs(y) + clear_of <= hy):
            return False  # off the floor, as is_free tests it
        c_lo, c_hi = clearance.bound(x, y)
        if c_hi <= clear_of:
            return False
        r_lo, r_hi = off_route.bound(x, y)
        if r_hi <= keep_off:
            return False
        if c_lo > clear_of and r_lo > keep_off:
            return True
        # Near the margin the bounds do not settle it; the exact geometry does.
        return geo.is_free(x, y, clear_of) and ahead.distance(shapely.Point(x, y)) > keep_off

    sees = sight_check(geo, geometry, scenario.sensors.camera, clearance)
    if scenario.formation.spawn == "along_route":

        def accept(poses: dict[int, Pose2D], k: int, pose: Pose2D) -> bool:
            return _sight_kept(formation, poses, k, pose, sees)

        return along_route(scenario, targets, free, geometry.footprint_radius, accept, src)
    return spawn_poses(
        formation,
        scenario.leader.start,
        targets,
        free,
        geometry.footprint_radius,
        src,
        sees=sees,
    )
