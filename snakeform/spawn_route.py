"""A chain spawned along a line: ``formation.spawn: along_route`` (see snakeform.spawn).

The chain stands on a polyline in ``world`` (m) that starts at the leader and runs backwards:
by default the leader's route extended backwards from its start (the ray behind the leader's
start heading), or the scenario's ``formation.spawn_path``. Each follower stands where the line
first crosses the circle of radius rho_d around its predecessor beyond the predecessor's own
place on it, facing the predecessor (alpha = alpha_d = 0, rho = rho_d: the constraints (4)
hold at t = 0). A place must pass the spawn's checks (``is_free``, the sight check, robots 2
robot radii apart) and must not coil the chain (:func:`coils`); otherwise the next crossing
further back is tried. Also the refusal of spirals for the ``behind`` search (:func:`coils`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

from snakeform.config import Scenario
from snakeform.errors import InputError
from snakeform.formation import Setpoint
from snakeform.types import Pose2D, segment_distance
from snakeform.world.obstacles import Point2

# Accept(placed poses by robot, k, pose) -> whether robot k may stand at pose (the spawn's
# sight check); FreeCheck(x, y) -> whether the spot is free.
Accept = Callable[[dict[int, Pose2D], int, Pose2D], bool]
FreeCheck = Callable[[float, float], bool]


def default_line(leader: Pose2D, length: float) -> tuple[Point2, ...]:
    """The leader's route extended backwards from its start: the ray of this length (m) behind
    the start pose (``world``)."""
    return (
        (leader.x, leader.y),
        (leader.x - length * math.cos(leader.theta), leader.y - length * math.sin(leader.theta)),
    )


def coils(line: Sequence[Point2], q: Point2) -> bool:
    """Would a follower at q be ahead of its predecessor along the chain's line? line: the
    chain so far, from the leader to the predecessor (``world``, m). True when q is as near
    to the line before its last link as to the predecessor itself: the chain then curls back
    alongside itself (a spiral), however far apart its robots stand."""
    if len(line) < 3:
        return False
    # The margin (far below a millimetre) keeps a tie a coil whatever the rounding.
    to_predecessor = math.dist(q, line[-1]) + 1e-9
    return any(
        segment_distance(q, line[i], line[i + 1]) <= to_predecessor for i in range(len(line) - 2)
    )


def _crossings(line: Sequence[Point2], after: float, centre: Point2, radius: float) -> list:
    """Arc lengths (m, increasing) beyond ``after`` where the polyline crosses the circle."""
    out = []
    arc = 0.0
    cx, cy = centre
    for a, b in zip(line, line[1:], strict=False):
        dx, dy = b[0] - a[0], b[1] - a[1]
        seg = math.hypot(dx, dy)
        if seg > 0.0:
            # |a + u d - c|^2 = r^2 in the segment's arc length u in [0, seg].
            ux, uy = dx / seg, dy / seg
            fx, fy = a[0] - cx, a[1] - cy
            half_b = fx * ux + fy * uy
            disc = half_b * half_b - (fx * fx + fy * fy - radius * radius)
            if disc >= 0.0:
                root = math.sqrt(disc)
                for u in (-half_b - root, -half_b + root):
                    if 0.0 <= u <= seg and arc + u > after + 1e-9:
                        out.append(arc + u)
        arc += seg
    return sorted(set(out))


def _point_at(line: Sequence[Point2], s: float) -> Point2:
    for a, b in zip(line, line[1:], strict=False):
        seg = math.dist(a, b)
        if s <= seg and seg > 0.0:
            u = s / seg
            return (a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1]))
        s -= seg
    return line[-1]


def along_line_poses(
    line: Sequence[Point2],
    leader: Pose2D,
    rho_d: Sequence[float],
    is_free: FreeCheck,
    robot_radius: float,
    accept: Accept,
    source: str,
    field: str,
) -> tuple[Pose2D, ...]:
    """The poses (``world``) of a chain of len(rho_d) followers on the polyline line (``world``,
    m, from the leader's position backwards); rho_d[k - 1]: robot k's spacing (m). Raises
    InputError(source, field, ...) naming the first follower without a place."""
    poses: dict[int, Pose2D] = {0: leader}
    arcs = [0.0]
    for k in range(1, len(rho_d) + 1):
        p = poses[k - 1]
        chain_so_far = [(poses[j].x, poses[j].y) for j in range(k)]
        why: list[str] = []
        for s in _crossings(line, arcs[-1], (p.x, p.y), rho_d[k - 1]):
            x, y = _point_at(line, s)
            pose = Pose2D(x, y, math.atan2(p.y - y, p.x - x))
            if not is_free(x, y):
                why.append(
                    f"({x:.2f}, {y:.2f}) is blocked (an obstacle inside rho_o_safe, the "
                    "route ahead or the floor's edge)"
                )
            elif coils(chain_so_far, (x, y)):
                why.append(
                    f"({x:.2f}, {y:.2f}) would stand ahead of its predecessor along the "
                    "chain (a spiral)"
                )
            elif any(math.hypot(q.x - x, q.y - y) < 2 * robot_radius for q in poses.values()):
                why.append(f"({x:.2f}, {y:.2f}) is taken by another robot")
            elif not accept(poses, k, pose):
                why.append(f"from ({x:.2f}, {y:.2f}) its camera would not see robot_{k - 1}")
            else:
                poses[k] = pose
                arcs.append(s)
                break
        else:
            where = f"at {rho_d[k - 1]:.2f} m from robot_{k - 1} ({p.x:.2f}, {p.y:.2f})"
            reason = "; ".join(why) if why else "the line ends first"
            raise InputError(
                source,
                field,
                f"no place on the chain's line for robot_{k} {where}: {reason}; give a longer "
                "formation.spawn_path, move leader.start or use fewer followers",
            )
    return tuple(poses[k] for k in range(len(rho_d) + 1))


def along_route(
    scenario: Scenario,
    targets: Sequence[Setpoint | None],
    is_free: FreeCheck,
    robot_radius: float,
    accept: Accept,
    source: str,
) -> tuple[Pose2D, ...]:
    """``formation.spawn: along_route`` for a scenario's chain: :func:`along_line_poses` on its
    ``formation.spawn_path`` (after the leader's start), or on the route extended backwards
    from the start (:func:`default_line`). targets: each robot's setpoint (None for robot_0)."""
    lead, path = scenario.leader.start, scenario.formation.spawn_path
    spacing = [sp.rho_d for sp in targets[1:]]
    if path:
        line, field = ((lead.x, lead.y), *path), "formation.spawn_path"
    else:
        line = default_line(lead, len(targets) * max(spacing, default=0.0))
        field = "formation.spawn"
    return along_line_poses(line, lead, spacing, is_free, robot_radius, accept, source, field)
