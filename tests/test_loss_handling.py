"""Issue 13's loss handling, fixed at its roots (paper notes 45-49), with plain numbers: the
path stops rho_d short, the recovery looks back, too close is not lost, region SB checks its
front, and the region boundaries have hysteresis. Each fix is off with ``fixes: ()``, which
gives the paper's behaviour (the last test of each block checks that)."""

import math

import numpy as np
import pytest

from snakeform.agents.avoidance import Region, arbitrate, obstacle_region
from snakeform.agents.follower import EventKind, FollowerState, loss_path
from snakeform.agents.params import FollowerParams
from snakeform.agents.recovery import far_enough_to_look_back, get_policy, policy_settings
from snakeform.agents.tracking import tracking_command
from snakeform.measurement import front_clearance, nearest_obstacle
from snakeform.sensors.lidar import LidarConfig
from snakeform.types import LidarScan, Obstacle, Pose2D, Twist, wrap_angle
from tests.test_follower import (
    DT,
    MISS,
    PAPER_LOSS,
    FollowerConfig,
    P,
    Sim,
    det,
    lose_leader,
    run_until,
    unicycle,
)

S = FollowerState
K = EventKind
ON = FollowerConfig()
HALF_FOV = math.radians(35.0)  # the camera's half field of view (docs/sensors.md)


# --- 1. the loss path ends rho_d short of the last seen position (note 45) ------------------


def test_the_path_stops_rho_d_short_of_the_last_seen_position():
    sim = Sim(ON)
    sim.tick(det(2.6, 0.3, 1.2), move=False)
    run_until(sim, lambda s: s.state is S.RECOVERY)
    loss = sim.memory.loss
    assert loss.path.length == pytest.approx(2.6 - P.rho_d, abs=1e-12)
    assert loss.path.heading == pytest.approx(0.3, abs=1e-12)
    # The follower stopped at the spacing it should keep, not on the predecessor's spot.
    last_seen = (2.6 * math.cos(0.3), 2.6 * math.sin(0.3))
    gap = math.hypot(sim.pose.x - last_seen[0], sim.pose.y - last_seen[1])
    assert gap == pytest.approx(P.rho_d, abs=ON.goal_tolerance)
    # The recovery still knows where the predecessor was and where it was heading.
    assert (loss.goal.x, loss.goal.y, loss.goal.theta) == pytest.approx((*last_seen, 1.2))


def test_a_loss_nearer_than_rho_d_has_a_path_of_length_zero():
    assert loss_path(Pose2D(1.2, 0.0, 0.4), P.rho_d).length == 0.0
    paper = loss_path(Pose2D(1.2, 0.5, 0.4), 0.0)
    assert (paper.goal_x, paper.goal_y, paper.length) == (1.2, 0.5, math.hypot(1.2, 0.5))


def test_without_standoff_the_path_ends_on_the_last_seen_position():
    sim = Sim(PAPER_LOSS)
    sim.tick(det(2.6, 0.3, 1.2), move=False)
    run_until(sim, lambda s: s.state is S.RECOVERY)
    assert sim.memory.loss.path.length == pytest.approx(2.6, abs=1e-12)


# --- 2. the recovery turns back to the last seen position (note 46) -------------------------


def sees_predecessor_during_recovery(cfg, pose, goal):
    """Run the recovery policy on a follower turning in place; True when the predecessor,
    standing at the goal, comes inside the camera's field of view before the policy gives up."""
    policy = get_policy(cfg.recovery)
    settings = policy_settings(cfg.recovery, cfg)
    state = policy.initial_state(pose, goal, P, settings)
    bearing = math.atan2(goal.y - pose.y, goal.x - pose.x)
    for _ in range(int(cfg.recovery_timeout_s / DT) + 1):
        if abs(wrap_angle(bearing - pose.theta)) <= HALF_FOV:
            return True
        cmd, state, done = policy.step(pose, goal, state, P, settings, DT)
        if done:
            return False
        pose = Pose2D(pose.x, pose.y, wrap_angle(pose.theta + cmd.omega * DT))
    return False


def test_the_recovery_looks_back_at_a_predecessor_it_was_turned_away_from():
    # The predecessor stopped 1.5 m ahead after turning left in place (its heading +100 deg);
    # region SF turned the follower away, to the right (-100 deg), before the recovery began.
    goal = Pose2D(1.5, 0.0, math.radians(100.0))
    pose = Pose2D(0.0, 0.0, math.radians(-100.0))
    assert sees_predecessor_during_recovery(ON, pose, goal)
    # Aligning to the predecessor's heading and sweeping +/- 35 deg about it never faces it.
    assert not sees_predecessor_during_recovery(PAPER_LOSS, pose, goal)


def recovery_phases(cfg, pose, goal):
    """(phase, pose) of every tick of the recovery policy on the unicycle, until it is done."""
    policy = get_policy(cfg.recovery)
    settings = policy_settings(cfg.recovery, cfg)
    state = policy.initial_state(pose, goal, P, settings)
    trace = []
    for _ in range(int(cfg.recovery_timeout_s / DT)):
        trace.append((state.phase, pose))
        cmd, state, done = policy.step(pose, goal, state, P, settings, DT)
        if done:
            break
        pose = unicycle(pose, cmd)
    return trace


def test_after_looking_back_it_drives_on_to_the_last_seen_position_and_looks_again():
    # The loss path ended rho_d short (note 45); the predecessor had driven on out of sight.
    goal = Pose2D(1.5, 0.0, math.radians(100.0))
    trace = recovery_phases(ON, Pose2D(0.0, 0.0, math.radians(-100.0)), goal)
    phases = list(dict.fromkeys(ph for ph, _ in trace))
    assert phases == ["look_back", "approach", "align", "sweep"]
    first_approach = next(pose for ph, pose in trace if ph == "approach")
    assert abs(first_approach.theta) <= ON.align_tolerance + 0.02  # it faced the spot first
    at_align = next(pose for ph, pose in trace if ph == "align")
    assert math.hypot(at_align.x - goal.x, at_align.y - goal.y) <= ON.goal_tolerance
    # Without the fixes it only turns to the heading and sweeps, 1.5 m short.
    trace = recovery_phases(PAPER_LOSS, Pose2D(0.0, 0.0, math.radians(-100.0)), goal)
    assert list(dict.fromkeys(ph for ph, _ in trace)) == ["align", "sweep"]
    assert all(pose.x == 0.0 and pose.y == 0.0 for _, pose in trace)


def give_up_off_axis(cfg, alpha=0.5):
    """A follower (perfect odometry) that loses a predecessor seen at rho_d and bearing alpha
    (rad) and gives up at once (policy 'paper'): the commands of its first 200 ticks given up,
    and its pose then."""
    sim = Sim(cfg)
    lose_leader(sim, rho=P.rho_d, alpha=alpha)
    run_until(sim, lambda s: s.state is S.GAVE_UP)
    commands = [sim.tick(MISS).command for _ in range(200)]
    assert sim.state is S.GAVE_UP
    return commands, sim.pose


def test_a_trail_follower_that_gave_up_turns_to_face_the_last_sighting():
    # Trail tracking holds a predecessor on a curve off axis (paper note 80): given up, it turns
    # in place until it faces where the predecessor was last seen, then holds.
    trail = FollowerConfig(recovery="paper", tracking="trail")
    commands, pose = give_up_off_axis(trail)
    assert all(c.v == 0.0 for c in commands)
    assert commands[0].omega > 0.0 and commands[-1] == Twist(0.0, 0.0)
    sighting = (P.rho_d * math.cos(0.5), P.rho_d * math.sin(0.5))
    bearing = math.atan2(sighting[1] - pose.y, sighting[0] - pose.x)
    assert abs(wrap_angle(bearing - pose.theta)) <= trail.align_tolerance
    # Law (9), and trail tracking without look_back, hold still where they gave up.
    for cfg in (
        FollowerConfig(recovery="paper"),
        FollowerConfig(recovery="paper", tracking="trail", fixes=()),
    ):
        commands, _ = give_up_off_axis(cfg)
        assert all(c == Twist(0.0, 0.0) for c in commands)


def test_a_trail_follower_finds_its_predecessor_again_after_a_light_loss(tmp_path):
    # The two rooms' dim corner, a 1 s bad-light burst on seed 19 (docs/cascades.md, the light
    # leg): robot_1 loses robot_0 at 13.9 s on the circle, where trail tracking holds it at a
    # bearing of 0.51 rad, and gives up at once (policy 'paper'). Held still, it kept facing
    # along the trail while robot_0 drove on out of its field of view, and never saw it again;
    # turned to the last sighting it sees robot_0 inside (4) 1.8 s after the loss.
    from snakeform.analysis.events import events
    from snakeform.analysis.run import as_run
    from snakeform.config import load_scenario
    from snakeform.sim import RunOptions, run

    over = {
        "formation.followers": 1,
        "mode": "kinematic",
        "seed": 19,
        "duration_s": 20.0,
        "sensors.camera.light_burst_length": 30,
        "recovery": "paper",
        "controller.tracking": "trail",
    }
    sc = load_scenario("scenarios/paper_two_rooms.yaml", over)
    res = run(sc, RunOptions(out=tmp_path / "light.mcap"))
    assert res.collisions == ()
    evs = [e for e in events(as_run(res.log_path)) if e.robot == "robot_1"]
    kinds = [e.kind for e in evs]
    assert "gave_up" in kinds, kinds
    back = [e for e in evs if e.kind == "leader_reacquired" and e.from_state == "gave_up"]
    assert back, kinds
    assert back[0].details["duration_s"] < 3.0


# --- 3. nearer than rho_min is too close, not lost (note 47) --------------------------------


def test_a_predecessor_nearer_than_rho_min_is_too_close_and_bounds_the_reverse():
    sim = Sim(ON)
    sim.tick(det(1.5, 0.0))
    out = sim.tick(det(0.8, 0.1), move=False)
    assert sim.state is S.TOO_CLOSE
    assert [(e.kind, e.from_state, e.to_state) for e in out.events] == [
        (K.TOO_CLOSE_START, S.TRACKING, S.TOO_CLOSE)
    ]
    law = tracking_command(0.8, 0.1, P)
    assert law.v < -0.5  # law (9) at rho_min backs off fast ...
    assert out.command == Twist(-ON.too_close_backoff, law.omega)  # ... the state at 0.1 m/s
    # Leaving needs rho_min + the band; then tracking resumes with an event.
    sim.tick(det(1.02, 0.0), move=False)
    assert sim.state is S.TOO_CLOSE
    out = sim.tick(det(1.1, 0.0), move=False)
    assert sim.state is S.TRACKING and out.events[0].kind is K.TOO_CLOSE_END


def test_a_lost_follower_that_sees_its_predecessor_too_close_ends_the_loss():
    sim = Sim(ON)
    sim.tick(det(1.6, 0.0))
    sim.tick(MISS)
    assert sim.state is S.LOST
    run_until(sim, lambda s: s.t > 1.0)
    out = sim.tick(det(0.9, 0.05))
    assert sim.state is S.TOO_CLOSE and sim.memory.loss is None
    assert [e.kind for e in out.events] == [K.LEADER_REACQUIRED, K.TOO_CLOSE_START]
    # Too close and then unseen is a loss like any other.
    for _ in range(3):
        sim.tick(MISS)
    assert sim.state in (S.LOST, S.PATH_FOLLOWING, S.RECOVERY)


def test_the_paper_rejects_a_predecessor_nearer_than_rho_min():
    sim = Sim(PAPER_LOSS)
    sim.tick(det(1.6, 0.0))
    sim.tick(MISS)
    run_until(sim, lambda s: s.t > 1.0)
    for _ in range(20):
        sim.tick(det(0.9, 0.05))
        assert sim.state is S.PATH_FOLLOWING or sim.state is S.RECOVERY


# --- 4. region SB checks its front (note 48) ------------------------------------------------


def test_region_sb_does_not_drive_into_what_is_ahead():
    behind = (0.4, math.radians(170.0))
    nominal = Twist(0.0, 0.0)
    blind, region = arbitrate(nominal, *behind, P)
    assert region is Region.SB and blind == Twist(P.v_avoid, 0.0)  # the paper's escape
    blocked, _ = arbitrate(nominal, *behind, P, front=0.45)
    assert blocked == Twist(0.0, 0.0)
    half, _ = arbitrate(nominal, *behind, P, front=0.7)
    assert half.v == pytest.approx(0.5 * P.v_avoid) and half.omega == 0.0
    clear, _ = arbitrate(nominal, *behind, P, front=math.inf)
    assert clear == Twist(P.v_avoid, 0.0)


def test_the_follower_in_sb_holds_when_its_lane_is_blocked():
    sim = Sim(ON)
    sim.tick(det(1.5, 0.0))
    obstacle = Obstacle(0.4, math.pi)
    meas_front = 0.48  # a predecessor turning in place just ahead
    from snakeform.agents.follower import follower_step
    from snakeform.types import Measurement

    for cfg, v in ((ON, 0.0), (PAPER_LOSS, P.v_avoid)):
        meas = Measurement(sim.t, None, obstacle, sim.pose, meas_front)
        out = follower_step(meas, sim.memory, P, cfg, DT)
        assert out.debug.region is Region.SB and out.command.v == pytest.approx(v)


LIDAR = LidarConfig()


def wall_scan(x_hit=None, y_hit=None, cfg=LIDAR, rng=None):
    """A scan from a laser at the centre that sees a wall x = x_hit ahead or y = y_hit on the
    left (a box beside the robot, |x| <= 0.6 m)."""
    n = cfg.beams
    a = -0.5 * cfg.fov + cfg.fov / (n - 1) * np.arange(n)
    c, s = np.cos(a), np.sin(a)
    with np.errstate(divide="ignore", invalid="ignore"):
        if x_hit is not None:
            r = x_hit / c
            hit = c > 1e-9
        else:
            r = y_hit / s
            hit = (s > 1e-9) & (np.abs(r * c) <= 0.6)
    if rng is not None:
        r = r + rng.normal(0.0, cfg.sigma_near, n)
    r = np.where(hit, r, cfg.range_max)
    return LidarScan(0.0, a[0], a[1] - a[0], 0.1, cfg.range_max, r, hit, np.full(n, -1))


def test_front_clearance_reads_the_lane_ahead_only():
    assert front_clearance(wall_scan(x_hit=0.8), (0.0, 0.0), 0.353) == pytest.approx(0.8)
    # A box beside the robot is not in its lane.
    assert front_clearance(wall_scan(y_hit=0.7), (0.0, 0.0), 0.353) == math.inf


# --- 5. hysteresis on the region boundaries (note 49) ---------------------------------------


def parked_beside_a_box(cfg, seconds=20.0):
    """Region changes and yaw-rate jumps (> 0.15 rad/s between ticks) of a follower holding
    still beside a box 0.7 m to its left, with the lidar's range noise (sigma 0.01 m), one
    scan per 0.03 s tick."""
    rng = np.random.default_rng(13)
    prev, flips, jumps, last_w = Region.NONE, 0, 0, None
    for _ in range(int(seconds / DT)):
        o = nearest_obstacle(wall_scan(y_hit=0.7, rng=rng), (0.0, 0.0), None, 0.5)
        cmd, region = arbitrate(Twist(0.0, 0.0), o.rho_o, o.alpha_o, P, prev, cfg.bands())
        flips += prev is not Region.NONE and region is not prev
        # TF adds about -0.24 rad/s here and TB nothing: a jump that large is a region flip.
        jumps += last_w is not None and abs(cmd.omega - last_w) > 0.15
        prev, last_w = region, cmd.omega
    return flips, jumps


def test_parked_beside_a_box_the_region_no_longer_flips():
    flips, jumps = parked_beside_a_box(PAPER_LOSS)
    assert flips > 200 and jumps > 200  # the paper's partition: TF <-> TB every other tick
    flips, jumps = parked_beside_a_box(ON)
    assert flips <= 6 and jumps <= 6  # 5 with the default 10 degree band


def test_the_bands_shift_each_boundary_only_when_leaving():
    hb, hd = ON.bands()
    at = math.pi / 2 + 0.5 * hb
    assert obstacle_region(0.7, at, P) is Region.TB
    assert obstacle_region(0.7, at, P, Region.TF, hb, hd) is Region.TF
    assert obstacle_region(0.7, math.pi / 2 - 0.5 * hb, P, Region.TB, hb, hd) is Region.TB
    assert obstacle_region(P.rho_o_safe + 0.5 * hd, 0.0, P, Region.SF, hb, hd) is Region.SF
    assert obstacle_region(P.rho_o_safe + 0.5 * hd, 0.0, P, Region.TF, hb, hd) is Region.TF
    assert obstacle_region(P.rho_o_sen + 0.5 * hd, 0.0, P, Region.TF, hb, hd) is Region.TF
    assert obstacle_region(P.rho_o_sen + 0.5 * hd, 0.0, P, Region.NONE, hb, hd) is Region.NONE
    # Without the bands the partition is the paper's, whatever the previous region.
    for prev in Region:
        assert obstacle_region(0.7, at, P, prev) is Region.TB


@pytest.mark.parametrize(
    "field, value",
    [("fixes", ("standoff", "warp")), ("fixes", ("standoff", "standoff")),
     ("hysteresis_bearing", 1.0), ("hysteresis_distance", -0.1), ("too_close_backoff", 0.5)],
)  # fmt: skip
def test_the_settings_have_declared_ranges(field, value):
    with pytest.raises(ValueError, match=field):
        FollowerConfig(**{field: value})


def test_fixes_on_by_default_and_params_are_the_papers():
    assert ON.fixes == (
        "standoff",
        "look_back",
        "too_close",
        "sb_front",
        "hysteresis",
        "corner_trail",
    )
    assert PAPER_LOSS.bands() == (0.0, 0.0) and not PAPER_LOSS.look_back
    assert FollowerParams.paper() == P


# --- the analysis: too close is seeing, not lost (note 47) ----------------------------------


def test_the_analysis_counts_too_close_as_seeing_and_not_as_a_loss(tmp_path):
    from logfixtures import LogBuilder

    from snakeform import analysis as A

    b = LogBuilder([(0, 1)], period_s=0.5)
    b.event(10.0, "too_close_start", "robot_1", from_state="tracking", to_state="too_close")
    b.event(14.0, "too_close_end", "robot_1", from_state="too_close", to_state="tracking")
    b.event(20.0, "leader_lost", "robot_1", from_state="tracking", to_state="lost")
    b.event(22.0, "leader_reacquired", "robot_1", from_state="path_following",
            to_state="tracking")  # fmt: skip
    b.event(22.0, "too_close_start", "robot_1", from_state="tracking", to_state="too_close")
    for k in range(81):  # 0 .. 40 s
        t = 0.5 * k
        lost = 20.0 <= t < 22.0
        near = 10.0 <= t < 14.0 or t >= 22.0
        state = "path_following" if lost else ("too_close" if near else "tracking")
        b.controller(t, "robot_1", "robot_0", state)
    path = b.write(tmp_path / "too_close.mcap")
    m = A.cascade_metrics(path, 5.0)
    assert m.loss_events == 1 and m.recovered == 1 and m.gave_up == 0
    assert m.end_states == {"robot_1": "too_close"} and m.survived
    (iv,) = m.intervals["robot_1"]
    assert (iv.start_s, iv.end_s) == (20.0, 22.0)


def test_the_look_back_is_skipped_within_0_3_m_of_the_last_seen_position():
    # paper notes 46 and 80: nearer, the bearing to the goal says little
    goal = Pose2D(1.0, 2.0, 0.5)
    for distance, far in ((0.29, False), (0.3, False), (0.31, True), (2.0, True)):
        pose = Pose2D(goal.x - distance * math.cos(0.7), goal.y - distance * math.sin(0.7), 0.0)
        assert far_enough_to_look_back(pose, goal) is far, distance
