"""The paper's law at a corridor's corner (paper notes 71-72), without the simulator: a chain of
unicycles behind a leader that turns a 90-degree corner of a 2.2 m corridor, each follower
sensing the walls' nearest point and seeing its predecessor through a 35-degree, 3 m camera.
``corner_trail`` keeps law (9) off the inner wall by steering along the remembered sightings."""

import math
from dataclasses import replace

import pytest

from snakeform.agents.avoidance import Region
from snakeform.agents.follower import FollowerMemory, FollowerState, follower_step
from snakeform.agents.follower_config import FIXES, FollowerConfig
from snakeform.agents.tracking import tracking_command
from snakeform.types import NO_OBSTACLE, Measurement, Obstacle, Pose2D, Twist, wrap_angle
from tests.test_follower import DT, MISS, P, det, unicycle

HALF_FOV = math.radians(35.0)
WITHOUT = {f: FollowerConfig(fixes=tuple(x for x in FIXES if x != f)) for f in FIXES}

# An L-shaped corridor 2.2 m wide: east along y = 0, then north along x = 6 (walls as segments).
HALF = 1.1
WALLS = (
    ((-9.0, -HALF), (6.0 + HALF, -HALF)),  # south wall of the east leg
    ((6.0 + HALF, -HALF), (6.0 + HALF, 12.0)),  # east wall of the north leg (outer)
    ((-9.0, HALF), (6.0 - HALF, HALF)),  # north wall of the east leg (to the inner corner)
    ((6.0 - HALF, HALF), (6.0 - HALF, 12.0)),  # west wall of the north leg
)


def nearest_wall(pose: Pose2D) -> Obstacle:
    """The walls' nearest point in the robot's base_link (what the lidar's nearest return is)."""
    best = (math.inf, 0.0, 0.0)
    for (ax, ay), (bx, by) in WALLS:
        dx, dy = bx - ax, by - ay
        u = max(0.0, min(1.0, ((pose.x - ax) * dx + (pose.y - ay) * dy) / (dx * dx + dy * dy)))
        qx, qy = ax + u * dx, ay + u * dy
        d = math.hypot(qx - pose.x, qy - pose.y)
        if d < best[0]:
            best = (d, qx, qy)
    d, qx, qy = best
    return Obstacle(d, math.atan2(qy - pose.y, qx - pose.x) - pose.theta)


def leader_command(pose: Pose2D) -> Twist:
    """Pure pursuit at v_L_bar of the corridor's centre line, 0.6 m ahead: the head robot."""
    gx, gy = (pose.x + 0.6, 0.0) if pose.x < 6.0 - 0.6 else (6.0, max(pose.y, 0.0) + 0.6)
    err = wrap_angle(math.atan2(gy - pose.y, gx - pose.x) - pose.theta)
    return Twist(P.v_leader_max, max(-1.0, min(1.0, 2.0 * err)))


def corner_chain(cfg: FollowerConfig, n: int = 5, duration: float = 60.0):
    """Run the chain round the corner: per follower, the least wall distance (m), the frames its
    predecessor was outside the camera's field of view or range, and whether it gave up."""
    poses = [Pose2D(-k * P.rho_d, 0.0, 0.0) for k in range(n + 1)]
    memories = [FollowerMemory.initial() for _ in range(n + 1)]
    clearance = [math.inf] * (n + 1)
    unseen = [0] * (n + 1)
    gave_up = [False] * (n + 1)
    for i in range(round(duration / DT)):
        new = [unicycle(poses[0], leader_command(poses[0]))]
        for k in range(1, n + 1):
            q = poses[k].relative(poses[k - 1])
            rho, alpha = math.hypot(q.x, q.y), math.atan2(q.y, q.x)
            if abs(alpha) <= HALF_FOV and rho <= 3.0:
                seen = det(rho, alpha, q.theta)
            else:
                seen, unseen[k] = MISS, unseen[k] + 1
            obstacle = nearest_wall(poses[k])
            clearance[k] = min(clearance[k], obstacle.rho_o)
            out = follower_step(
                Measurement(i * DT, seen, obstacle, poses[k]), memories[k], P, cfg, DT
            )
            memories[k] = out.memory
            gave_up[k] |= out.memory.state is FollowerState.GAVE_UP
            new.append(unicycle(poses[k], out.command))
        poses = new
    return clearance[1:], unseen[1:], gave_up[1:], poses


@pytest.fixture(scope="module")
def chains():
    return {
        name: corner_chain(cfg, n=3, duration=45.0)
        for name, cfg in (("on", FollowerConfig()), ("off", WITHOUT["corner_trail"]))
    }


def test_law_9_alone_cuts_into_the_inner_wall_and_loses_its_predecessor(chains):
    clearance, unseen, _, _ = chains["off"]
    # Region SF (inside rho_o_safe = 0.5 m) stops followers 2 and 3 at the inner corner, turned
    # away from their predecessors, which leave the camera's view for seconds.
    assert min(clearance[1:]) < P.rho_o_safe
    assert min(unseen[1:]) * DT > 3.0


def test_corner_trail_keeps_the_chain_off_the_inner_wall_and_in_view(chains):
    clearance, unseen, gave_up, poses = chains["on"]
    assert min(clearance) > P.rho_o_safe
    assert unseen == [0, 0, 0] and not any(gave_up)
    # The tail is further up the north leg than without the fix.
    assert poses[-1].y > chains["off"][3][-1].y + 1.0


def tracking_round_a_corner(cfg):
    """The memory of a follower standing at the origin facing east that saw its predecessor
    drive east to (2, 0), then turn north to (2, 0.9) (m)."""
    memory = FollowerMemory.initial()
    here = Pose2D(0.0, 0.0, 0.0)
    track = [(1.5 + 0.01 * i, 0.0) for i in range(51)] + [(2.0, 0.01 * i) for i in range(1, 91)]
    for i, (x, y) in enumerate(track):
        seen = det(math.hypot(x, y), math.atan2(y, x), 0.0 if y == 0.0 else 0.5 * math.pi)
        memory = follower_step(Measurement(i * DT, seen, NO_OBSTACLE, here), memory, P, cfg, DT)
        memory = memory.memory
    return memory


def test_corner_trail_steers_by_the_trail_only_near_a_wall():
    # The predecessor at (2, 0.9), inside the camera guard where trail tracking blends into (9).
    tracking = tracking_round_a_corner(FollowerConfig())
    assert tracking.state is FollowerState.TRACKING
    rho, alpha = math.hypot(2.0, 0.9), math.atan2(0.9, 2.0)
    seen = Measurement(10.0, det(rho, alpha), Obstacle(0.7, 0.9), Pose2D(0.0, 0.0, 0.0))
    law_9 = tracking_command(rho, alpha, P)
    clear = follower_step(seen, replace(tracking, region=Region.NONE), P, FollowerConfig(), DT)
    assert clear.debug.nominal == law_9
    # Near a wall (region TF last tick) it steers along the sightings, round the corner at
    # (2, 0), not straight at the predecessor across it: a far smaller left turn.
    near = follower_step(seen, replace(tracking, region=Region.TF), P, FollowerConfig(), DT)
    assert near.debug.nominal.omega < 0.5 * law_9.omega
    off = follower_step(seen, replace(tracking, region=Region.TF), P, WITHOUT["corner_trail"], DT)
    assert off.debug.nominal == law_9
