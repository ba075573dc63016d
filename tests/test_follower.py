"""The follower's state machine: loss, goal in {T}, path following, reacquisition, recovery
policies, Algorithm 1 in every state, and the policy registry."""

import ast
import dataclasses
import functools
import inspect
import math

import pytest

from snakeform.agents import recovery
from snakeform.agents.avoidance import Region, arbitrate, avoidance_turn
from snakeform.agents.barrier import barrier, barrier_grad
from snakeform.agents.follower import (
    EventKind,
    FollowerEvent,
    FollowerMemory,
    FollowerState,
    follower_step,
)
from snakeform.agents.follower_config import FollowerConfig as _FollowerConfig
from snakeform.agents.params import FollowerParams, ultimate_bounds, within_constraints
from snakeform.agents.path_following import path_following_command
from snakeform.agents.recovery import (
    ExtrapolateSettings,
    NoSettings,
    PolicyRegistry,
    RecoveryState,
    SweepSettings,
    get_policy,
    policy_names,
    policy_settings,
    register_policy,
)
from snakeform.agents.tracking import tracking_command
from snakeform.types import (
    NO_OBSTACLE,
    Detection,
    DetectionReason,
    Measurement,
    Obstacle,
    Pose2D,
    Twist,
    wrap_angle,
)

P = FollowerParams.paper()
DT = 0.03
S = FollowerState
K = EventKind
# These state-machine tests step frame by frame through the paper's loss, declared on the first
# missed frame (paper note 16); the default debounce (3 frames, paper note 60) has its own test.
FollowerConfig = functools.partial(_FollowerConfig, loss_debounce=1)
PAPER_LOSS = FollowerConfig(fixes=())  # the paper's loss handling and Algorithm 1 (notes 45-49 off)


def det(rho, alpha, heading=0.0):
    return Detection(True, DetectionReason.OK, rho, alpha, heading, rho, alpha, heading)


MISS = Detection(False, DetectionReason.OCCLUDED, None, None, None, 2.0, 0.0, 0.0)


def unicycle(pose, cmd, dt=DT):
    """Exact integration of (1), with the command saturated to (6) as the drive does."""
    v = max(-P.v_max, min(P.v_max, cmd.v))
    w = max(-P.omega_max, min(P.omega_max, cmd.omega))
    if abs(w) < 1e-12:
        return Pose2D(
            pose.x + v * dt * math.cos(pose.theta),
            pose.y + v * dt * math.sin(pose.theta),
            pose.theta,
        )
    th = pose.theta + w * dt
    return Pose2D(
        pose.x + v / w * (math.sin(th) - math.sin(pose.theta)),
        pose.y - v / w * (math.cos(th) - math.cos(pose.theta)),
        wrap_angle(th),
    )


class Sim:
    """A follower on the unicycle model with perfect odometry (odom frame = world)."""

    def __init__(self, cfg=None, pose=None):
        self.cfg = cfg or FollowerConfig()
        self.pose = pose or Pose2D(0.0, 0.0, 0.0)
        self.memory = FollowerMemory.initial()
        self.t = 0.0
        self.events = []
        self.out = None

    def tick(self, detection, obstacle=NO_OBSTACLE, move=True):
        meas = Measurement(self.t, detection, obstacle, self.pose)
        self.out = follower_step(meas, self.memory, P, self.cfg, DT)
        self.memory = self.out.memory
        self.events.extend(self.out.events)
        if move:
            self.pose = unicycle(self.pose, self.out.command)
        self.t = round(self.t + DT, 9)
        return self.out

    @property
    def state(self):
        return self.memory.state

    def kinds(self):
        return [e.kind for e in self.events]


def lose_leader(sim, rho=2.0, alpha=0.0, heading=0.0):
    """One detection, then one miss: the loss (debounce 1)."""
    sim.tick(det(rho, alpha, heading))
    sim.tick(MISS)
    assert sim.state is S.LOST


def run_until(sim, predicate, detection=MISS, max_ticks=5000, on_tick=None):
    for _ in range(max_ticks):
        out = sim.tick(detection)
        if on_tick:
            on_tick(sim, out)
        if predicate(sim):
            return
    raise AssertionError("condition not reached")


# --- basics ---------------------------------------------------------------------------------


def test_enum_values_and_initial_memory():
    assert [s.value for s in FollowerState] == [
        "acquiring", "tracking", "lost", "path_following", "recovery", "gave_up", "too_close",
    ]  # fmt: skip
    m = FollowerMemory.initial()
    assert m.state is S.ACQUIRING and m.hold is None and m.loss is None and m.missed_frames == 0
    assert [f.name for f in dataclasses.fields(FollowerEvent)][:5] == [
        "t_s", "kind", "from_state", "to_state", "reason",
    ]  # fmt: skip


def test_before_any_detection_the_follower_holds_still():
    sim = Sim()
    for _ in range(5):
        out = sim.tick(MISS)
        assert out.command == Twist(0.0, 0.0) and out.events == ()
    assert sim.state is S.ACQUIRING and sim.memory.missed_frames == 5
    assert out.debug.state is S.ACQUIRING and out.debug.rho is None


def test_the_first_detection_acquires_the_leader():
    sim = Sim()
    sim.tick(MISS)
    sim.tick(None)
    t_first = sim.t
    out = sim.tick(det(1.6, 0.02))
    assert sim.state is S.TRACKING and sim.memory.missed_frames == 0
    (event,) = out.events
    assert event.kind is K.LEADER_ACQUIRED
    assert (event.from_state, event.to_state) == (S.ACQUIRING, S.TRACKING)
    assert event.t_s == event.duration_s == t_first
    assert out.command == tracking_command(1.6, 0.02, P)
    # Acquired once: a later loss is a loss, not a second acquisition.
    out = sim.tick(MISS)
    assert sim.state is S.LOST and [e.kind for e in out.events] == [K.LEADER_LOST]


def test_a_leader_never_seen_is_never_tracked_nor_lost():
    """Misses from the start (an occluded predecessor) keep the follower ACQUIRING: it has
    nothing to track and no last position, so it holds still and declares no loss."""
    sim = Sim()
    for _ in range(int(120.0 / DT)):
        out = sim.tick(MISS)
        assert out.command == Twist(0.0, 0.0)
    assert sim.state is S.ACQUIRING and sim.events == []
    assert sim.pose == Pose2D(0.0, 0.0, 0.0)


def test_acquiring_takes_a_first_detection_outside_the_constraints():
    """The first sighting is all there is: unlike a reacquisition it need not lie in (4)."""
    sim = Sim()
    assert not within_constraints(3.2, 0.4, P)
    out = sim.tick(det(3.2, 0.4))
    assert sim.state is S.TRACKING and out.events[0].kind is K.LEADER_ACQUIRED


def test_tracking_uses_law_9_and_logs_barriers():
    sim = Sim()
    out = sim.tick(det(2.2, 0.3), move=False)
    assert out.command == tracking_command(2.2, 0.3, P)
    d = out.debug
    assert (d.state, d.rho, d.alpha) == (S.TRACKING, 2.2, 0.3)
    assert d.b_rho == barrier(2.2, 1.5, 1.0, 3.0, 10.0)
    assert d.grad_b_alpha == barrier_grad(0.3, 0.0, P.alpha_min, P.alpha_max, 1.0)
    assert d.path is None and d.region.value == "none" and d.rho_o == math.inf


def test_no_frame_holds_the_previous_frame():
    sim = Sim()
    first = sim.tick(det(2.2, 0.3), move=False)
    for _ in range(3):
        out = sim.tick(None, move=False)
        assert out.command == first.command
        assert out.debug.rho == 2.2 and out.memory.missed_frames == 0
    assert sim.state is S.TRACKING


def test_loss_after_debounce_counts_frames_not_ticks():
    assert _FollowerConfig().loss_debounce == 3  # the default (paper note 60)
    sim = Sim(_FollowerConfig())
    sim.tick(det(2.0, 0.1))
    for d in (MISS, None, MISS, None, None):
        sim.tick(d)
        assert sim.state is S.TRACKING
    # A hit resets the count.
    sim.tick(det(2.0, 0.1))
    sim.tick(MISS)
    sim.tick(MISS)
    assert sim.state is S.TRACKING and sim.memory.missed_frames == 2
    out = sim.tick(MISS)
    assert sim.state is S.LOST
    (event,) = out.events
    assert (event.kind, event.from_state, event.to_state) == (K.LEADER_LOST, S.TRACKING, S.LOST)
    assert event.t_s == pytest.approx(sim.t - DT)


def test_goal_in_T_by_hand():
    sim = Sim(PAPER_LOSS)
    d30, d10, d20, d40 = (math.radians(a) for a in (30, 10, 20, 40))
    sim.pose = Pose2D(1.0, 2.0, d30)
    sim.tick(det(2.0, d10, d20), move=False)
    sim.pose = Pose2D(1.5, 2.2, d40)  # the follower moved before the loss
    sim.tick(MISS, move=False)
    loss = sim.memory.loss
    # The leader in odom: at bearing 30 + 10 deg, 2 m from (1, 2), heading 30 + 20 deg.
    lx = 1.0 + 2.0 * math.cos(math.radians(40))
    ly = 2.0 + 2.0 * math.sin(math.radians(40))
    dx, dy = lx - 1.5, ly - 2.2
    gx = math.cos(d40) * dx + math.sin(d40) * dy
    gy = -math.sin(d40) * dx + math.cos(d40) * dy
    assert loss.frame == Pose2D(1.5, 2.2, d40)
    assert (loss.goal.x, loss.goal.y) == pytest.approx((gx, gy), abs=1e-12)
    assert loss.goal.theta == pytest.approx(math.radians(10), abs=1e-12)  # 50 - 40 deg
    assert loss.path.heading == pytest.approx(math.atan2(gy, gx), abs=1e-12)
    assert loss.path.length == pytest.approx(math.hypot(gx, gy), abs=1e-12)
    assert (loss.path.start_x, loss.path.start_y) == (0.0, 0.0)


def test_goal_without_motion_is_paper_note_13():
    sim = Sim(pose=Pose2D(-4.0, 7.0, 2.5))
    sim.tick(det(2.4, -0.2, 0.6), move=False)
    sim.tick(MISS, move=False)
    g = sim.memory.loss.goal
    assert (g.x, g.y, g.theta) == pytest.approx(
        (2.4 * math.cos(-0.2), 2.4 * math.sin(-0.2), 0.6), abs=1e-12
    )


def test_lost_tick_drives_then_path_following_starts():
    sim = Sim()
    sim.tick(det(2.0, 0.3), move=False)
    out = sim.tick(MISS, move=False)
    path = sim.memory.loss.path
    expected, l_dot = path_following_command(Pose2D(0.0, 0.0, 0.0), path.point_at(0.0), P)
    assert out.debug.state is S.LOST
    assert out.command == expected
    assert out.debug.path.l == 0.0 and out.debug.path.l_dot == l_dot
    assert sim.memory.l == pytest.approx(path.clamp(l_dot * DT))
    out = sim.tick(MISS)
    assert sim.state is S.PATH_FOLLOWING
    assert [e.kind for e in out.events] == [K.PATH_FOLLOWING_START]
    assert out.events[0].from_state is S.LOST


def test_path_following_reaches_the_goal_then_paper_gives_up():
    start = Pose2D(3.0, -1.0, 2.0)
    sim = Sim(FollowerConfig(recovery="paper", fixes=()), pose=start)
    rho, alpha, heading = 2.6, 0.45, -0.8
    leader = (
        start.x + rho * math.cos(start.theta + alpha),
        start.y + rho * math.sin(start.theta + alpha),
    )
    sim.tick(det(rho, alpha, heading))
    ls = []
    run_until(
        sim,
        lambda s: s.state is not S.PATH_FOLLOWING and s.state is not S.LOST,
        on_tick=lambda s, o: ls.append(o.memory.l),
    )
    assert all(
        0.0 <= a <= b <= sim.memory.loss.path.length for a, b in zip(ls, ls[1:], strict=False)
    )
    assert sim.state is S.GAVE_UP
    assert sim.kinds() == [
        K.LEADER_ACQUIRED,
        K.LEADER_LOST,
        K.PATH_FOLLOWING_START,
        K.PATH_FOLLOWING_END,
        K.RECOVERY_START,
        K.RECOVERY_END,
        K.GAVE_UP,
    ]
    # Perfect odometry: the true position is within goal_tolerance of the leader's last spot
    # (the GAVE_UP tick commanded a stop, so the pose is the one the end was judged at).
    end = sim.pose
    assert math.hypot(end.x - leader[0], end.y - leader[1]) <= 0.1 + 1e-9
    gave_up = sim.events[-1]
    assert gave_up.duration_s == pytest.approx(gave_up.t_s - sim.events[1].t_s)
    # 'paper' holds still at the goal, without turning.
    for _ in range(100):
        assert sim.tick(MISS).command == Twist(0.0, 0.0)
    assert sim.pose == end and sim.state is S.GAVE_UP


def test_path_following_end_when_passing_the_goal():
    sim = Sim(FollowerConfig(recovery="paper", goal_tolerance=0.01))
    lose_leader(sim, 2.0, 0.0)
    sim.tick(MISS)
    assert sim.state is S.PATH_FOLLOWING
    sim.pose = Pose2D(2.3, 0.5, 0.0)  # past the goal along the path, 0.5 m to its side
    sim.tick(MISS)
    assert sim.state is S.GAVE_UP
    assert K.PATH_FOLLOWING_END in sim.kinds()


def test_reacquire_only_inside_constraints():
    sim = Sim(PAPER_LOSS)
    lose_leader(sim)
    run_until(sim, lambda s: s.t > 1.0)
    t_loss = sim.memory.loss.t_s
    for d in (det(3.5, 0.0), det(2.0, 0.8), det(0.9, 0.0), det(2.0, -0.7)):
        sim.tick(d)
        assert sim.state is S.PATH_FOLLOWING
    missed = sim.memory.missed_frames
    out = sim.tick(det(2.0, 0.1))
    assert sim.state is S.TRACKING and sim.memory.loss is None and sim.memory.missed_frames == 0
    assert missed > 30
    (event,) = out.events
    assert (event.kind, event.from_state, event.to_state) == (
        K.LEADER_REACQUIRED,
        S.PATH_FOLLOWING,
        S.TRACKING,
    )
    assert event.duration_s == pytest.approx(event.t_s - t_loss)
    assert out.command == tracking_command(2.0, 0.1, P)


def test_outside_constraints_still_tracks_while_tracking():
    sim = Sim()
    sim.tick(det(2.0, 0.0))
    out = sim.tick(det(3.3, 0.0))
    assert sim.state is S.TRACKING and out.debug.rho == 3.3


@pytest.mark.parametrize("policy", ["paper", "align_and_sweep", "extrapolate", "stop"])
def test_reacquire_from_every_lost_state(policy):
    sim = Sim(FollowerConfig(recovery=policy))
    lose_leader(sim, 1.2, 0.0, 1.0)
    seen = set()
    for _ in range(3000):
        sim.tick(MISS)
        seen.add(sim.state)
        if sim.state is S.GAVE_UP:
            break
    out = sim.tick(det(1.8, 0.0))
    assert sim.state is S.TRACKING
    assert out.events[0].kind is K.LEADER_REACQUIRED
    assert out.events[0].from_state in seen


# --- recovery policies ----------------------------------------------------------------------


def record_recovery(cfg, heading, max_ticks=5000):
    """Lose the leader 2 m ahead with the given last heading; record (phase, pose) in RECOVERY."""
    sim = Sim(cfg)
    lose_leader(sim, 2.0, 0.0, heading)
    trace = []

    def on_tick(s, o):
        if o.debug.state is S.RECOVERY:
            trace.append((o.debug.recovery_phase, s.pose, o.command))

    run_until(sim, lambda s: s.state is S.GAVE_UP, on_tick=on_tick, max_ticks=max_ticks)
    return sim, trace


def test_align_and_sweep():
    cfg = PAPER_LOSS
    h = math.radians(100.0)
    sim, trace = record_recovery(cfg, h)
    phases = [ph for ph, _, _ in trace]
    first_sweep = phases.index("sweep")
    assert set(phases[:first_sweep]) == {"align"}
    assert set(phases[first_sweep:]) == {"sweep"}
    # It reached the leader's last heading before sweeping.
    assert abs(wrap_angle(trace[first_sweep][1].theta - h)) <= cfg.align_tolerance + 0.02
    offsets = [wrap_angle(pose.theta - h) for _, pose, _ in trace[first_sweep:]]
    a = cfg.sweep_amplitude
    assert max(offsets) >= a - cfg.align_tolerance and max(offsets) <= a + 0.02
    assert min(offsets) <= -a + cfg.align_tolerance and min(offsets) >= -a - 0.02
    assert abs(wrap_angle(sim.pose.theta - h)) <= cfg.align_tolerance + 0.02  # back to h
    # Turning in place: no translation during recovery, yaw rate within sweep_rate.
    start = trace[0][1]
    assert all(c.v == 0.0 and abs(c.omega) <= cfg.sweep_rate for _, _, c in trace)
    assert all(math.hypot(p.x - start.x, p.y - start.y) < 1e-9 for _, p, _ in trace)
    assert sim.kinds()[-2:] == [K.RECOVERY_END, K.GAVE_UP]
    assert sim.kinds().count(K.GAVE_UP) == 1
    for _ in range(50):
        assert sim.tick(MISS).command == Twist(0.0, 0.0)


def test_sweep_cycles_and_amplitude_are_knobs():
    cfg = FollowerConfig(sweep_amplitude=math.radians(20.0), sweep_cycles=2)
    h = -0.5
    _, trace = record_recovery(cfg, h)
    offsets = [wrap_angle(p.theta - h) for ph, p, _ in trace if ph == "sweep"]
    # Count the left and right extremes visited.
    lefts = rights = 0
    side = 0
    for o in offsets:
        if o >= cfg.sweep_amplitude - cfg.align_tolerance and side != 1:
            lefts, side = lefts + 1, 1
        elif o <= -cfg.sweep_amplitude + cfg.align_tolerance and side != -1:
            rights, side = rights + 1, -1
    assert (lefts, rights) == (2, 2)
    assert max(offsets) <= cfg.sweep_amplitude + 0.02


def test_extrapolate_drives_the_distance_along_the_heading():
    cfg = FollowerConfig(recovery="extrapolate", extrapolate_distance=1.5, fixes=())
    h = math.radians(70.0)
    sim, trace = record_recovery(cfg, h)
    goal = sim.memory.loss.goal
    phases = [ph for ph, _, _ in trace]
    assert phases[0] == "align" and "drive" in phases and phases[-1] in ("sweep", "done")
    last_drive = max(i for i, ph in enumerate(phases) if ph == "drive")
    end = trace[last_drive + 1][1]  # where the drive was judged finished
    along = (end.x - goal.x) * math.cos(h) + (end.y - goal.y) * math.sin(h)
    across = -(end.x - goal.x) * math.sin(h) + (end.y - goal.y) * math.cos(h)
    assert along == pytest.approx(1.5, abs=cfg.goal_tolerance)
    assert abs(across) < cfg.goal_tolerance
    # Before driving it aligned with the heading (turn in place).
    first_drive = phases.index("drive")
    assert abs(wrap_angle(trace[first_drive][1].theta - h)) <= cfg.align_tolerance + 0.02
    sweep = [wrap_angle(p.theta - h) for ph, p, _ in trace if ph == "sweep"]
    assert max(sweep) >= cfg.sweep_amplitude - cfg.align_tolerance
    assert min(sweep) <= -cfg.sweep_amplitude + cfg.align_tolerance
    assert sim.kinds()[-1] is K.GAVE_UP


def test_stop_never_moves_and_never_gives_up():
    sim = Sim(FollowerConfig(recovery="stop"))
    sim.tick(det(2.0, 0.2))
    out = sim.tick(MISS)
    assert out.command == Twist(0.0, 0.0) and sim.state is S.LOST
    here = sim.pose
    for _ in range(int(90.0 / DT)):  # longer than the recovery timeout
        out = sim.tick(MISS)
        assert out.command == Twist(0.0, 0.0)
    assert sim.pose == here
    assert sim.state is S.RECOVERY
    assert sim.kinds() == [K.LEADER_ACQUIRED, K.LEADER_LOST, K.RECOVERY_START]
    assert sim.events[2].from_state is S.LOST


def test_recovery_timeout_gives_up():
    cfg = FollowerConfig(recovery_timeout_s=1.0, fixes=())
    sim, trace = record_recovery(cfg, math.pi - 0.2)
    assert {ph for ph, _, _ in trace} == {"align"}  # a ~180 deg turn takes longer than 1 s
    assert len(trace) == pytest.approx(1.0 / DT, abs=2)
    assert sim.kinds()[-1] is K.GAVE_UP


def test_paper_and_align_and_sweep_differ():
    paper, trace_paper = record_recovery(FollowerConfig(recovery="paper"), 1.0)
    sweep, trace_sweep = record_recovery(FollowerConfig(), 1.0)
    # 'paper' goes from PATH_FOLLOWING through RECOVERY to GAVE_UP within one tick.
    assert trace_paper == [] and len(trace_sweep) > 50
    assert abs(wrap_angle(paper.pose.theta - 1.0)) > 0.5  # paper never turned to the heading
    assert abs(wrap_angle(sweep.pose.theta - 1.0)) < 0.1


# --- Algorithm 1 wraps every state ----------------------------------------------------------


def test_tracking_goes_through_algorithm_1():
    sim = Sim()
    obstacle = Obstacle(0.8, 0.3)
    out = sim.tick(det(2.2, 0.2), obstacle=obstacle, move=False)
    expected, region = arbitrate(tracking_command(2.2, 0.2, P), 0.8, 0.3, P)
    assert out.command == expected and out.debug.region is region and region.value == "tf"
    assert out.debug.nominal == tracking_command(2.2, 0.2, P)


def test_path_following_goes_through_algorithm_1():
    sim = Sim()
    lose_leader(sim)
    sim.tick(MISS)
    out = sim.tick(MISS, obstacle=Obstacle(0.4, -0.2))
    assert sim.state is S.PATH_FOLLOWING
    assert out.command == Twist(0.0, avoidance_turn(-0.2, P))
    assert out.debug.region.value == "sf" and out.debug.path is not None


WALL_Y = 0.7  # m: a wall along x, left of a follower at the origin, inside region TF


def wall_on_the_left(pose):
    """The nearest point of the wall y = WALL_Y, in the follower's base_link."""
    return Obstacle(WALL_Y - pose.y, wrap_angle(0.5 * math.pi - pose.theta))


def test_a_recovery_turn_in_place_is_not_cancelled_by_region_tf():
    """The leader is lost straight ahead with a wall 0.7 m to the left (region TF). The sweep
    first turns left, towards the wall, where Algorithm 1's TF turn pushes right. Turning in
    place keeps rho_o, so the turn passes unchanged and the sweep completes in a few seconds,
    long before recovery_timeout_s (it stalled there when TF's turn was added)."""
    cfg = PAPER_LOSS
    sim = Sim(cfg)
    sim.tick(det(1.5, 0.0, 0.0), obstacle=wall_on_the_left(sim.pose))
    trace = []
    for _ in range(int(cfg.recovery_timeout_s / DT)):
        pose = sim.pose
        out = sim.tick(MISS, obstacle=wall_on_the_left(pose))
        if out.debug.state is S.RECOVERY:
            trace.append((out.debug.region, pose, out.command, out.debug.nominal))
        if sim.state is S.GAVE_UP:
            break
    assert sim.state is S.GAVE_UP
    assert len(trace) * DT < 10.0
    # Facing the wall's side the obstacle lies in front (TF); past -35 deg it is behind (TB).
    assert all(r is Region.TF for r, p, _, _ in trace if p.theta >= 0.0)
    assert {r for r, _, _, _ in trace} == {Region.TF, Region.TB}
    assert all(c == n and c.v == 0.0 for _, _, c, n in trace)
    headings = [p.theta for _, p, _, _ in trace]
    assert max(headings) >= cfg.sweep_amplitude - cfg.align_tolerance
    assert min(headings) <= -cfg.sweep_amplitude + cfg.align_tolerance
    assert all(p.y == pytest.approx(trace[0][1].y, abs=1e-9) for _, p, _, _ in trace)


def test_tf_still_bends_a_recovery_drive_and_sf_still_stops_a_recovery_turn():
    """Only turns in place pass TF unchanged: extrapolate's drive (v > 0) gets the avoidance
    turn added, and in region SF a recovery turn is replaced by the stop-and-turn-away."""
    cfg = FollowerConfig(recovery="extrapolate")
    sim = Sim(cfg)
    lose_leader(sim, 0.3, 0.0, 0.0)
    run_until(sim, lambda s: s.memory.recovery is not None and s.memory.recovery.phase == "drive")
    tf = Obstacle(0.7, 0.6)
    out = sim.tick(MISS, obstacle=tf, move=False)
    assert out.debug.nominal.v > 0.0 and out.debug.region is Region.TF
    assert out.command == arbitrate(out.debug.nominal, 0.7, 0.6, P)[0] != out.debug.nominal
    sim = Sim(FollowerConfig())
    lose_leader(sim, 0.3, 0.0, math.radians(60.0))
    run_until(sim, lambda s: s.state is S.RECOVERY)
    out = sim.tick(MISS, obstacle=Obstacle(0.45, 0.6), move=False)
    assert out.debug.nominal.omega > 0.0 and out.debug.region is Region.SF
    assert out.command == Twist(0.0, avoidance_turn(0.6, P))


def test_backing_off_stops_short_of_an_obstacle_behind():
    """Law (9) backs off when the leader is too close (rho < rho_d). With an obstacle behind in
    region TB the follower keeps its turn but does not reverse onto it; with the obstacle in
    front (TF) it still backs away from the leader."""
    nominal = tracking_command(1.1, 0.1, P)
    assert nominal.v < 0.0
    out = Sim().tick(det(1.1, 0.1), obstacle=Obstacle(0.7, 2.8), move=False)
    assert out.debug.region is Region.TB
    assert out.command == Twist(0.0, nominal.omega)
    out = Sim().tick(det(1.1, 0.1), obstacle=Obstacle(0.7, 0.3), move=False)
    assert out.debug.region is Region.TF and out.command.v == nominal.v
    # Driving forward, TB passes the command unchanged, as Algorithm 1 says.
    forward = tracking_command(1.8, 0.1, P)
    out = Sim().tick(det(1.8, 0.1), obstacle=Obstacle(0.7, 2.8), move=False)
    assert forward.v > 0.0 and out.command == forward


def test_holding_still_yields_to_an_obstacle_behind():
    sim = Sim(FollowerConfig(recovery="stop"))
    lose_leader(sim)
    out = sim.tick(MISS, obstacle=Obstacle(0.3, 3.0))
    assert out.debug.nominal == Twist(0.0, 0.0)
    assert out.command == Twist(P.v_avoid, 0.0)


# --- a closed loop with a camera at 30 Hz ---------------------------------------------------


def test_closed_loop_with_dropout_and_reacquisition():
    """A leader driving a gentle curve at 0.3 m/s; the camera runs at 30 Hz (no frame on some
    ticks) and drops out between 20 s and 21.5 s. The follower loses the leader, drives to its
    last spot, sees it again inside (4) and ends inside the ultimate sets."""
    sim = Sim(pose=Pose2D(-2.0, 0.0, 0.0))
    leader = Pose2D(0.0, 0.0, 0.0)
    lo, hi, alo, ahi = ultimate_bounds(P)
    frame = -1
    late = []
    for k in range(int(70.0 / DT)):
        t = k * DT
        dx, dy = leader.x - sim.pose.x, leader.y - sim.pose.y
        rho = math.hypot(dx, dy)
        alpha = wrap_angle(math.atan2(dy, dx) - sim.pose.theta)
        heading = wrap_angle(leader.theta - sim.pose.theta)
        this_frame = math.floor(t * 30.0 + 1e-9)
        if this_frame == frame:
            d = None
        elif 20.0 <= t < 21.5 or not (1.0 <= rho <= 3.0 and abs(alpha) <= P.alpha_max):
            d = MISS
        else:
            d = det(rho, alpha, heading)
        frame = this_frame
        sim.tick(d)
        leader = unicycle(leader, Twist(0.3, 0.1 * math.sin(0.1 * t)))
        if t > 55.0:
            late.append((rho, alpha))
    kinds = sim.kinds()
    assert kinds[:2] == [K.LEADER_ACQUIRED, K.LEADER_LOST] and K.LEADER_REACQUIRED in kinds
    assert sim.events[0].t_s == 0.0 and 20.0 <= sim.events[1].t_s < 20.1
    assert sim.state is S.TRACKING
    assert all(lo < r < hi and alo < a < ahi for r, a in late)


# --- registry and configuration -------------------------------------------------------------


def test_builtin_policies_are_registered():
    assert set(policy_names()) >= {"paper", "align_and_sweep", "extrapolate", "stop"}
    assert get_policy("stop").skips_path_following is True
    assert get_policy("align_and_sweep").skips_path_following is False
    assert FollowerConfig().recovery == "align_and_sweep"


def test_duplicate_policy_name_raises():
    with pytest.raises(ValueError, match="already registered"):
        register_policy("paper")
    registry = PolicyRegistry()

    @registry.register("hover")
    @dataclasses.dataclass(frozen=True)
    class Hover:
        skips_path_following: bool = False

        def initial_state(self, pose, goal, p, cfg):
            return RecoveryState("hold")

        def step(self, pose, goal, state, p, cfg, dt):
            return Twist(0.0, 0.0), state, False

        def phase(self, state):
            return state.phase

    assert registry.names() == ("hover",)
    assert isinstance(registry.get("hover"), Hover)
    with pytest.raises(ValueError, match="hover"):
        registry.register("hover")(Hover)
    with pytest.raises(TypeError):
        registry.register("not_a_policy")(object())


def test_each_policy_reads_its_own_settings_from_the_config():
    cfg = FollowerConfig(sweep_rate=0.3, sweep_cycles=2, extrapolate_distance=2.0)
    sweep = policy_settings("align_and_sweep", cfg)
    assert type(sweep) is SweepSettings
    assert (sweep.sweep_rate, sweep.sweep_cycles) == (0.3, 2)
    assert not hasattr(sweep, "extrapolate_distance")
    extrapolate = policy_settings("extrapolate", cfg)
    assert type(extrapolate) is ExtrapolateSettings
    assert (extrapolate.extrapolate_distance, extrapolate.goal_tolerance) == (2.0, 0.1)
    assert policy_settings("paper", cfg) == NoSettings() == policy_settings("stop", cfg)
    for cls in (SweepSettings, ExtrapolateSettings):
        assert all(hasattr(cfg, f.name) for f in dataclasses.fields(cls))
    assert sweep.look_back and not policy_settings("align_and_sweep", PAPER_LOSS).look_back
    with pytest.raises(ValueError, match="sweep_and_pray"):
        policy_settings("sweep_and_pray", cfg)


@dataclasses.dataclass(frozen=True)
class HoverSettings:
    sweep_rate: float


def hover_registry() -> PolicyRegistry:
    """A registry holding one policy, ``hover``, that turns at its settings' sweep_rate."""
    registry = PolicyRegistry()

    @registry.register("hover", HoverSettings)
    class Hover:
        skips_path_following = False

        def initial_state(self, pose, goal, p, settings):
            return RecoveryState("hold")

        def step(self, pose, goal, state, p, settings, dt):
            return Twist(0.0, settings.sweep_rate), state, False

        def phase(self, state):
            return state.phase

    return registry


def test_a_policy_is_registered_with_its_settings():
    registry = hover_registry()
    assert registry.settings("hover", FollowerConfig(sweep_rate=0.25)) == HoverSettings(0.25)
    with pytest.raises(ValueError, match="already registered"):
        registry.register("hover", HoverSettings)


def test_settings_are_built_once_per_config_value_and_still_follow_it():
    registry = hover_registry()
    built = []
    real = registry._build_settings
    registry._build_settings = lambda name, source: built.append(name) or real(name, source)
    slow, fast = FollowerConfig(sweep_rate=0.25), FollowerConfig(sweep_rate=0.4)
    first = registry.settings("hover", slow)
    assert registry.settings("hover", FollowerConfig(sweep_rate=0.25)) is first
    assert registry.settings("hover", fast) == HoverSettings(0.4)
    assert built == ["hover", "hover"]

    class Mutable:  # unhashable: read again on every call
        __hash__ = None
        sweep_rate = 0.1

    source = Mutable()
    assert registry.settings("hover", source) == HoverSettings(0.1)
    source.sweep_rate = 0.2
    assert registry.settings("hover", source) == HoverSettings(0.2)
    assert len(built) == 4


def test_recovery_does_not_import_the_follower():
    imported = set()
    for node in ast.walk(ast.parse(inspect.getsource(recovery))):
        if isinstance(node, ast.ImportFrom):
            imported.add(node.module)
        elif isinstance(node, ast.Import):
            imported.update(a.name for a in node.names)
    assert "snakeform.agents.follower" not in imported


def test_unknown_policy_lists_the_names():
    with pytest.raises(ValueError) as info:
        get_policy("sweep_and_pray")
    message = str(info.value)
    assert "sweep_and_pray" in message
    for name in ("align_and_sweep", "extrapolate", "paper", "stop"):
        assert name in message
    with pytest.raises(ValueError, match="align_and_sweep"):
        FollowerConfig(recovery="sweep_and_pray")


@pytest.mark.parametrize(
    "change",
    [
        {"loss_debounce": 0},
        {"loss_debounce": 1.5},
        {"loss_debounce": True},
        {"goal_tolerance": 0.0},
        {"align_tolerance": -0.1},
        {"sweep_amplitude": 2.0},
        {"sweep_rate": math.nan},
        {"sweep_cycles": -1},
        {"extrapolate_distance": -1.0},
        {"turn_gain": math.inf},
        {"recovery_timeout_s": 0.0},
        {"align_tolerance": 0.7},
    ],
)
def test_config_rejects_bad_values(change):
    (field,) = change
    with pytest.raises(ValueError, match=f"FollowerConfig.{field}"):
        FollowerConfig(**change)


def test_dt_must_be_positive():
    meas = Measurement(0.0, None, NO_OBSTACLE, Pose2D(0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="dt"):
        follower_step(meas, FollowerMemory.initial(), P, FollowerConfig(), 0.0)
