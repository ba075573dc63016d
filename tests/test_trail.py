"""Trail tracking (snakeform.agents.trail, paper note 50) against the paper's law (9) on a
circle: chains of unicycles, the leader driving a circle of radius R at v_L_bar, each follower
running follower_step on exact detections of its predecessor with perfect odometry."""

import math

import pytest
from test_follower import unicycle

from snakeform.agents.follower import (
    FollowerConfig,
    FollowerMemory,
    FollowerState,
    follower_step,
)
from snakeform.agents.params import FollowerParams
from snakeform.agents.tracking import tracking_command
from snakeform.agents.trail import (
    TRAIL_MAX_POINTS,
    TRAIL_SPACING,
    Trail,
    trail_command,
)
from snakeform.types import NO_OBSTACLE, Detection, DetectionReason, Measurement, Pose2D, Twist

P = FollowerParams.paper()
DT = 0.03


def circle_chain(n: int, radius: float, tracking: str, duration: float, settle: float):
    """Run a chain of n followers behind a leader on the circle of this radius (m), centred on
    the origin, counter-clockwise at v_L_bar; the followers start on the circle, rho_d apart
    along it, facing along it. Returns (the largest |r - R| of each robot after settle s,
    each robot's mean radius over the last fifth of the run, the final poses, the states seen)."""
    cfg = FollowerConfig(tracking=tracking)
    poses = []
    for k in range(n + 1):
        phi = -k * P.rho_d / radius
        poses.append(Pose2D(radius * math.cos(phi), radius * math.sin(phi), phi + 0.5 * math.pi))
    memories = [FollowerMemory.initial() for _ in range(n + 1)]
    worst = [0.0] * (n + 1)
    sums = [0.0] * (n + 1)
    count = 0
    states = set()
    steps = round(duration / DT)
    lead = Twist(P.v_leader_max, P.v_leader_max / radius)
    for i in range(steps):
        t = i * DT
        new = [unicycle(poses[0], lead)]
        for k in range(1, n + 1):
            q = poses[k].relative(poses[k - 1])
            rho, alpha = math.hypot(q.x, q.y), math.atan2(q.y, q.x)
            seen = Detection(True, DetectionReason.OK, rho, alpha, q.theta, rho, alpha, q.theta)
            meas = Measurement(t, seen, NO_OBSTACLE, poses[k])
            out = follower_step(meas, memories[k], P, cfg, DT)
            memories[k] = out.memory
            states.add(out.memory.state)
            new.append(unicycle(poses[k], out.command))
        poses = new
        radii = [math.hypot(q.x, q.y) for q in poses]
        if t >= settle:
            worst = [max(w, abs(r - radius)) for w, r in zip(worst, radii, strict=True)]
        if i >= 0.8 * steps:
            sums = [a + r for a, r in zip(sums, radii, strict=True)]
            count += 1
    return worst, [a / count for a in sums], poses, states


@pytest.mark.parametrize(("n", "radius"), [(3, 3.0), (5, 3.0), (10, 5.0)])
def test_trail_chain_stays_on_the_leaders_circle(n, radius):
    # After 30 s every follower has driven off the straight start of its trail (the chord to
    # its predecessor at t = 0, 0.09 m inside a 3 m circle) onto its predecessor's track.
    worst, mean_r, _, states = circle_chain(n, radius, "trail", 120.0, settle=30.0)
    assert states == {FollowerState.TRACKING}
    for k in range(1, n + 1):
        assert worst[k] < 0.1, (k, worst[k])
        assert abs(mean_r[k] - radius) < 0.02, (k, mean_r[k])


def test_paper_chain_collapses_onto_the_rings():
    """Law (9) points each follower at its predecessor, so (alpha near 0) its velocity is
    tangent to its ring and its predecessor lies on the tangent: r_k^2 = r_(k-1)^2 - rho_k^2,
    and with rho_k near rho_d, r_k^2 = R^2 - k rho_d^2 (R >= sqrt(N) rho_d keeps the tail off
    the centre)."""
    n, radius = 10, 5.0
    worst, mean_r, poses, states = circle_chain(n, radius, "paper", 300.0, settle=0.0)
    assert states == {FollowerState.TRACKING}
    r = [math.hypot(q.x, q.y) for q in poses]
    for k in range(1, n + 1):
        rho = math.hypot(poses[k].x - poses[k - 1].x, poses[k].y - poses[k - 1].y)
        # The tangent relation holds within the small bearing law (9) needs to turn.
        assert abs(r[k - 1] ** 2 - rho**2 - r[k] ** 2) < 0.3, k
        # The spacing lags behind rho_d by at most 0.25 m (law (9)'s tanh term), so the ring
        # lies between R^2 - k rho_d^2 and R^2 - k (rho_d + 0.25)^2.
        shrink = radius**2 - mean_r[k] ** 2
        assert k * P.rho_d**2 <= shrink <= k * (P.rho_d + 0.25) ** 2, (k, shrink)
        assert worst[k] > 0.25 * k, k
    # The trail chain of the same size on the same circle does not shrink (see above): 0.86 m
    # here against 4.998 m there for the tail.
    assert mean_r[n] < 0.25 * radius


def test_trail_points_are_averaged_spaced_and_bounded():
    trail = Trail.start(Pose2D(0.0, 0.0, 0.0), (1.5, 0.0))
    # Frames 0.01 m apart along x, zig-zagging +/- 0.02 m: a point each TRAIL_SPACING.
    for i in range(1, 2001):
        trail = trail.extended((1.5 + 0.01 * i, 0.02 * (-1) ** i))
    gaps = [math.dist(a, b) for a, b in zip(trail.points, trail.points[1:], strict=False)]
    assert len(trail.points) == TRAIL_MAX_POINTS
    assert trail.points[-1][0] == pytest.approx(1.5 + 20.0 - 0.5 * TRAIL_SPACING, abs=0.01)
    # A frame 0.01 m on at most closes a point: ten or eleven frames a point.
    assert TRAIL_SPACING - 1e-9 <= min(gaps) and max(gaps) <= TRAIL_SPACING + 0.0101
    # The zig-zag is averaged out of every point: 0.02 m / 10 at most.
    assert max(abs(y) for _, y in trail.points) <= 0.002 + 1e-12


def test_trail_command_keeps_spacing_along_the_trail_not_across():
    # An L-shaped trail: the predecessor is 1.41 m away in a straight line, under rho_d, but
    # 2.0 m along the trail: law (9) backs off, trail tracking drives on.
    far = Trail(((0.0, 0.0), (1.0, 0.0), (1.0, 1.0)), (1.0, 1.0))
    pose = Pose2D(0.0, 0.0, 0.0)
    # alpha = 45 deg is past the camera's bound: the command is law (9)'s alone.
    terms = trail_command(far, (1.0, 1.0), pose, math.sqrt(2.0), math.pi / 4, P)
    assert terms.s == pytest.approx(2.0)
    assert terms.blend == 1.0
    assert terms.command == tracking_command(math.sqrt(2.0), math.pi / 4, P)
    # The same geometry seen inside the guard (alpha = 0): pure trail tracking.
    inside = trail_command(far, (1.0, 1.0), pose, math.sqrt(2.0), 0.0, P)
    assert inside.blend == 0.0
    assert inside.command.v > 0.29
    assert tracking_command(math.sqrt(2.0), 0.0, P).v < -0.29
    ahead = trail_command(far, (1.0, 1.0), Pose2D(0.1, 0.0, 0.0), math.hypot(0.9, 1.0), 0.0, P)
    assert ahead.s == pytest.approx(1.9)
    assert ahead.command.v > 0.15  # 0.4 m behind its spacing along the trail: it drives
    assert ahead.curvature == 0.0  # the corner lies beyond the window, 0.5 m each way
    bend = trail_command(far, (1.0, 1.0), Pose2D(0.8, 0.0, 0.0), 0.8, 0.0, P)
    # The circle through (0.3, 0), (0.8, 0) and (1, 0.3): a left turn of radius 0.458 m.
    assert bend.curvature == pytest.approx(1 / 0.4577, rel=1e-3)


def test_the_trail_outlives_a_loss_near_it_and_restarts_far_from_it():
    cfg = FollowerConfig(tracking="trail", loss_debounce=1)  # lost on the first missed frame
    odom = Pose2D(1.0, 2.0, 0.5)
    seen = Detection(True, DetectionReason.OK, 1.5, 0.1, 0.0, 1.5, 0.1, 0.0)
    out = follower_step(
        Measurement(0.0, seen, NO_OBSTACLE, odom), FollowerMemory.initial(), P, cfg, DT
    )
    assert out.memory.state is FollowerState.TRACKING
    ahead = odom.compose(Pose2D(1.5 * math.cos(0.1), 1.5 * math.sin(0.1), 0.0))
    assert out.memory.trail.points == ((1.0, 2.0), (ahead.x, ahead.y))
    # Law (9)'s command is not what trail tracking sends.
    assert (
        out.command
        != follower_step(
            Measurement(0.0, seen, NO_OBSTACLE, odom),
            FollowerMemory.initial(),
            P,
            FollowerConfig(),
            DT,
        ).command
    )
    miss = Detection(False, DetectionReason.OCCLUDED, None, None, None, 2.0, 0.0, 0.0)
    lost = follower_step(Measurement(DT, miss, NO_OBSTACLE, odom), out.memory, P, cfg, DT)
    assert lost.memory.state is FollowerState.LOST
    assert lost.memory.trail == out.memory.trail
    # Seen again 0.13 m off the trail: the follower rejoins it (TRAIL_REJOIN = 0.5 m).
    near = Pose2D(1.1, 1.9, 0.5)
    back = follower_step(Measurement(2 * DT, seen, NO_OBSTACLE, near), lost.memory, P, cfg, DT)
    assert back.memory.state is FollowerState.TRACKING
    assert back.memory.trail.points[0] == (1.0, 2.0)
    # Seen again 1 m off it: a new trail from where the follower stands.
    far = Pose2D(1.0, 3.0, 0.5)
    anew = follower_step(Measurement(2 * DT, seen, NO_OBSTACLE, far), lost.memory, P, cfg, DT)
    assert anew.memory.trail.points[0] == (1.0, 3.0)


def test_a_predecessor_backing_up_takes_its_trail_back():
    trail = Trail.start(Pose2D(0.0, 0.0, 0.0), (1.5, 0.0))
    for i in range(1, 11):  # 1 m forward, a point each 0.1 m
        trail = trail.extended((1.5 + 0.1 * i, 0.0))
    assert max(x for x, _ in trail.points) > 2.4
    for i in range(1, 6):  # then 0.5 m back, to x = 2.0
        trail = trail.extended((2.5 - 0.1 * i, 0.0))
    # Nothing of the trail is left beyond where the predecessor backed to, and it runs one way.
    assert max(x for x, _ in trail.points) <= 2.0 + 1e-9
    assert all(b[0] > a[0] for a, b in zip(trail.points, trail.points[1:], strict=False))


def test_a_winding_trail_does_not_drive_into_a_close_predecessor():
    # A U-shaped detour: 3.1 m along the trail from the follower, 1.1 m in a straight line.
    u_trail = Trail(((0.0, 0.0), (0.0, 1.0), (1.1, 1.0), (1.1, 0.0)), (1.1, 0.0))
    terms = trail_command(u_trail, (1.1, 0.0), Pose2D(0.0, 0.1, 1.5708), 1.1, 0.0, P)
    assert terms.s == pytest.approx(3.0)
    assert terms.command.v < 0.0  # law (9)'s back-off at 1.1 m, not the trail's full speed
    far = trail_command(u_trail, (1.1, 0.0), Pose2D(0.0, 0.1, 1.5708), 1.3, 0.0, P)
    assert far.command.v > 0.29  # at 1.3 m the trail's length rules again


def test_the_trail_keeps_half_a_metre_behind_the_follower():
    # paper note 50: the points more than 0.5 m behind the follower are dropped
    trail = Trail(tuple((0.1 * i, 0.0) for i in range(41)), (4.0, 0.0))
    for x in (1.0, 2.35, 3.0):
        kept = trail_command(trail, (5.5, 0.0), Pose2D(x, 0.0, 0.0), 5.5 - x, 0.0, P).trail
        first = kept.points[0][0]
        assert x - 0.5 - 0.1 < first <= x - 0.5 + 1e-9, x  # the last point 0.5 m behind or more
        assert kept.points[-1] == trail.points[-1]
