"""The follower's controller: a pure step function over a small state machine.

``follower_step(measurement, memory, params, config, dt)`` returns the raw command (before
saturation), the new memory and the values worth logging. Nothing here keeps state between
calls; the caller carries the frozen memory.

States and transitions (each tick, in this order):

1. Camera. ``detection is None`` means no new camera frame this tick: everything is held and it is
   neither a hit nor a miss (paper note 25). A visible detection is a hit while ACQUIRING or
   TRACKING; in any other state it is a hit only when its (rho, alpha) satisfies (4), and then the
   follower returns to TRACKING (event leader_reacquired, with the time lost). Any other frame is a
   miss. The follower starts ACQUIRING (paper note 21): it has not seen its predecessor yet, so
   there is no loss to declare and nowhere to go; it holds still, counting misses, until its first
   hit takes it to TRACKING (event leader_acquired). A follower that never sees its predecessor
   stays ACQUIRING, and the log says so, rather than passing for one that tracks.
2. Loss. While TRACKING, loss_debounce consecutive missed frames declare the loss (paper note 16):
   TRACKING -> LOST (event leader_lost). The follower's odometry pose at that tick becomes the
   loss frame {T}; the goal is the last detection, kept with the odometry pose at which it was
   seen and moved exactly into {T} (see :func:`loss_goal`, paper note 23); the path is the
   straight segment from the {T} origin (the follower) to the goal point (paper note 13).
3. The tick after the loss: LOST -> PATH_FOLLOWING (event path_following_start), or, for a
   policy that skips path following (``stop``), LOST -> RECOVERY (event recovery_start).
4. PATH_FOLLOWING -> RECOVERY (events path_following_end, recovery_start) when the follower is
   within goal_tolerance of the goal or has passed it along the path (projection >= length;
   paper note 26).
5. RECOVERY -> GAVE_UP (events recovery_end, gave_up) when the policy says it is done.

Commands by state: ACQUIRING holds still; TRACKING uses law (9) on the latest hit (held across
ticks without a frame and across misses below the debounce; with ``corner_trail``, after a tick in
region TF or SF, the trail command along the sightings, paper note 72); LOST and PATH_FOLLOWING use
(12) towards the virtual target, whose arc length l is integrated with l_dot dt and clamped to [0,
length] (LOST already drives, from l = 0, so that losing the leader never stalls the robot for a
tick; with ``stop`` it holds still); RECOVERY uses the policy; GAVE_UP holds still (under trail
tracking it first turns in place to face the last sighting, paper note 80). The follower's pose in
{T} comes from odometry only. Every nominal command, whatever the state, then goes through
Algorithm 1 with the measured nearest obstacle, so avoidance keeps priority even when the follower
is holding still. One exception, paper note 19: a turn in place (v = 0) in region TF, in recovery
or by a trail follower that gave up, is passed unchanged. Turning about its centre the follower
keeps rho_o, which is measured from that centre, and with rho_o > rho_o_safe its footprint cannot
reach the obstacle; adding TF's avoidance turn would cancel a sweep towards a wall and stall it.
(Algorithm 1 also stops a follower from backing off in region TB, paper note 18: see
:func:`arbitrate`.)
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import Any

from snakeform.agents.avoidance import Region, arbitrate
from snakeform.agents.barrier import barrier, barrier_grad
from snakeform.agents.corner_trail import corner_command, remember
from snakeform.agents.follower_config import FollowerConfig
from snakeform.agents.params import FollowerParams, within_constraints
from snakeform.agents.path_following import StraightPath, path_following_terms
from snakeform.agents.recovery import (
    far_enough_to_look_back,
    get_policy,
    look_back_step,
    path_end_reached,
    policy_settings,
)
from snakeform.agents.tracking import tracking_command
from snakeform.agents.trail import Trail, predecessor_in_odom, trail_step
from snakeform.fastinit import fast_init
from snakeform.types import Measurement, Pose2D, Twist

_STOP = Twist(0.0, 0.0)


class FollowerState(enum.StrEnum):
    """The follower's mode; values are the log's strings. ACQUIRING: not yet seen its
    predecessor (the initial state). TOO_CLOSE: sees it nearer than rho_min (paper note 47)."""

    ACQUIRING = "acquiring"
    TRACKING = "tracking"
    LOST = "lost"
    PATH_FOLLOWING = "path_following"
    RECOVERY = "recovery"
    GAVE_UP = "gave_up"
    TOO_CLOSE = "too_close"


class EventKind(enum.StrEnum):
    """What a :class:`FollowerEvent` reports; values are the log's strings."""

    LEADER_ACQUIRED = "leader_acquired"
    LEADER_LOST = "leader_lost"
    LEADER_REACQUIRED = "leader_reacquired"
    PATH_FOLLOWING_START = "path_following_start"
    PATH_FOLLOWING_END = "path_following_end"
    RECOVERY_START = "recovery_start"
    RECOVERY_END = "recovery_end"
    GAVE_UP = "gave_up"
    TOO_CLOSE_START = "too_close_start"
    TOO_CLOSE_END = "too_close_end"


_SEEING = (FollowerState.TRACKING, FollowerState.TOO_CLOSE)


@fast_init
@dataclass(frozen=True, slots=True)
class DetectionHold:
    """The latest usable camera frame: t_s (s), rho (m), alpha (rad), heading (rad, the leader's
    heading relative to the follower's, or None if the camera gave none), and odom, the
    follower's odometry pose (``robot_K/odom``) when it was seen."""

    t_s: float
    rho: float
    alpha: float
    heading: float | None
    odom: Pose2D


@dataclass(frozen=True, slots=True)
class LossContext:
    """Fixed at the loss instant: t_s (s); frame, the follower's odometry pose then, which
    defines {T}; goal, the leader's last detected pose in {T}; path, the straight segment in
    {T} from the origin to the goal point."""

    t_s: float
    frame: Pose2D
    goal: Pose2D
    path: StraightPath


@fast_init
@dataclass(frozen=True, slots=True)
class FollowerMemory:
    """What the follower carries between ticks (frozen; each step returns a new one).

    state: the mode. hold: the latest usable frame (None before the first). missed_frames:
    consecutive missed frames since the last usable one. loss: the loss context (None while
    TRACKING). l: the virtual target's arc length on loss.path, m. recovery: the recovery
    policy's own state (None outside RECOVERY). region: Algorithm 1's region of the last tick
    (for the hysteresis of paper note 49).
    trail: the predecessor's trail, the remembered sightings (None before the first frame, and
    with law (9) unless ``corner_trail`` is on); kept through a loss.
    """

    state: FollowerState
    hold: DetectionHold | None
    missed_frames: int
    loss: LossContext | None
    l: float  # noqa: E741 (the paper's arc length)
    recovery: Any
    region: Region = Region.NONE
    trail: Trail | None = None

    @classmethod
    def initial(cls) -> FollowerMemory:
        """The memory at t = 0: ACQUIRING, nothing seen yet."""
        return cls(FollowerState.ACQUIRING, None, 0, None, 0.0, None)


@dataclass(frozen=True, slots=True)
class PathDebug:
    """Path-following errors of one tick: vx, vy (m) and vtheta (rad) of the follower in the
    target frame {V}; delta (rad); l (m) where the target was; l_dot (m/s)."""

    vx: float
    vy: float
    vtheta: float
    delta: float
    l: float  # noqa: E741 (the paper's arc length)
    l_dot: float


@fast_init
@dataclass(frozen=True, slots=True)
class FollowerDebug:
    """Values of one tick for the log.

    state: the state at the end of the tick. region: Algorithm 1's region. rho_o (m), alpha_o
    (rad): the obstacle used. rho (m), alpha (rad): the leader measurement fed to (9) (None
    unless tracking with a detection), with b_rho, b_alpha (dimensionless) and grad_b_rho
    (1/m), grad_b_alpha (1/rad) at it. nominal: the command before Algorithm 1 (m/s, rad/s).
    path: path-following errors (None unless LOST or PATH_FOLLOWING). missed_frames: see
    FollowerMemory. recovery_phase: the policy's phase (None outside RECOVERY). trail_target:
    the virtual target on the trail (``robot_K/odom``, m) when this tick's command followed the
    trail (trail tracking, or ``corner_trail`` near a wall), else None; the trail itself is the
    memory's.
    """

    state: FollowerState
    region: Region
    rho_o: float
    alpha_o: float
    rho: float | None
    alpha: float | None
    b_rho: float | None
    b_alpha: float | None
    grad_b_rho: float | None
    grad_b_alpha: float | None
    nominal: Twist
    path: PathDebug | None
    missed_frames: int
    recovery_phase: str | None
    trail_target: tuple[float, float] | None = None


@dataclass(frozen=True, slots=True)
class FollowerEvent:
    """A state transition: at t_s (s), kind, from_state -> to_state, with a human reason.
    duration_s: for leader_reacquired and gave_up, the time since the loss, s; for
    leader_acquired, the time since t = 0; else None."""

    t_s: float
    kind: EventKind
    from_state: FollowerState
    to_state: FollowerState
    reason: str
    duration_s: float | None = None


@fast_init
@dataclass(frozen=True, slots=True)
class FollowerOutput:
    """One tick's result. command: raw Twist in ``base_link`` (m/s, rad/s), after Algorithm 1
    but before saturation (the drive saturates and logs both). memory: the next memory.
    debug: values for the log. events: transitions of this tick, in order."""

    command: Twist
    memory: FollowerMemory
    debug: FollowerDebug
    events: tuple[FollowerEvent, ...]


def _face_sighting(pose_t: Pose2D, goal: Pose2D, cfg: FollowerConfig) -> Twist | None:
    """The turn in place (base_link, m/s and rad/s) that a follower which gave up makes, in
    place of holding still, to face its predecessor's last seen position (pose and goal in the
    loss frame {T}, m, rad); None for no turn. Only under trail tracking with ``look_back``
    (paper note 80): law (9) drives the bearing to zero, so its follower already faces the last
    sighting when it stops, but a trail follower on a curve holds its predecessor off axis,
    near the camera's field-of-view edge, and a still follower loses sight of a predecessor
    that moves on along the curve. None too when it already faces it (within align_tolerance)
    or is no farther than recovery.LOOK_BACK_MIN_DISTANCE."""
    if cfg.tracking != "trail" or not cfg.look_back:
        return None
    if not far_enough_to_look_back(pose_t, goal):
        return None
    turning = look_back_step(pose_t, goal, 0.0, cfg)
    return None if turning is None else turning[0]


def loss_goal(hold: DetectionHold, frame: Pose2D) -> Pose2D:
    """The leader's last detected pose in {T}, m and rad.

    The last frame puts the leader at (rho cos alpha, rho sin alpha) with heading ``heading``
    in the follower's body frame at the time of that frame; composed with the odometry pose of
    that time, this is the leader in ``odom``, then expressed in {T}, whose origin is the
    odometry pose ``frame`` at the loss:

        goal_T = frame.relative(hold.odom.compose(Pose2D(rho cos alpha, rho sin alpha, heading)))

    Paper note 23. When the loss tick is the tick of the last frame this is paper note 13's
    (rho cos alpha, rho sin alpha, heading); with later losses (debounce > 1, ticks without a
    frame) it accounts exactly for the follower's own motion since. A frame without heading
    uses alpha (the leader assumed to drive along the line of sight).
    """
    heading = hold.alpha if hold.heading is None else hold.heading
    in_body = Pose2D(hold.rho * math.cos(hold.alpha), hold.rho * math.sin(hold.alpha), heading)
    return frame.relative(hold.odom.compose(in_body))


def loss_path(goal: Pose2D, standoff: float) -> StraightPath:
    """The leader-loss path in {T}: the straight segment from the origin towards the goal's
    point, ended standoff (m) short of it (paper note 45; 0: at it, paper note 13). A goal
    nearer than standoff gives a path of length 0."""
    d = math.hypot(goal.x, goal.y)
    if standoff <= 0.0 or d == 0.0:
        return StraightPath.between(0.0, 0.0, goal.x, goal.y, goal.theta)
    k = max(0.0, d - standoff) / d
    return StraightPath.between(0.0, 0.0, k * goal.x, k * goal.y, math.atan2(goal.y, goal.x))


def follower_step(
    meas: Measurement,
    memory: FollowerMemory,
    p: FollowerParams,
    cfg: FollowerConfig,
    dt: float,
) -> FollowerOutput:
    """Advance the follower by one control period (see the module docstring).

    meas: this tick's measurement (t_s in s, detection in ``base_link``, obstacle in
    ``base_link``, odom in ``robot_K/odom``). memory: the previous tick's (or
    FollowerMemory.initial()). p: the paper's parameters; cfg: the other knobs. dt: the control
    period, s (> 0), used to integrate the virtual target and the recovery timers.
    """
    if not dt > 0.0:
        raise ValueError(f"follower_step: dt must be > 0 s, got {dt!r}")
    t = meas.t_s
    state = memory.state
    hold = memory.hold
    missed = memory.missed_frames
    loss = memory.loss
    l = memory.l  # noqa: E741
    rec = memory.recovery
    events: list[FollowerEvent] = []

    def emit(kind: EventKind, to_state: FollowerState, reason: str, duration_s=None) -> None:
        # from_state is read when called: the state before this transition.
        events.append(FollowerEvent(t, kind, state, to_state, reason, duration_s))

    det = meas.detection
    too_close = "too_close" in cfg.fixes
    corner_trail = "corner_trail" in cfg.fixes
    fresh = False
    if det is not None:
        seen = det.visible and det.rho is not None and det.alpha is not None
        near = too_close and seen and det.rho < p.rho_min
        usable = seen and (
            state in _SEEING
            or state is FollowerState.ACQUIRING
            or near
            or within_constraints(det.rho, det.alpha, p)
        )
        if usable:
            fresh = True
            hold = DetectionHold(t, det.rho, det.alpha, det.heading, meas.odom)
            missed = 0
            if state is FollowerState.ACQUIRING:
                emit(
                    EventKind.LEADER_ACQUIRED,
                    FollowerState.TRACKING,
                    f"first detection at rho={det.rho:.3f} m, alpha={det.alpha:.3f} rad",
                    t,
                )
                state = FollowerState.TRACKING
            elif state not in _SEEING:
                lost_for = t - loss.t_s
                where = "too close" if near else "inside (4)"
                emit(
                    EventKind.LEADER_REACQUIRED,
                    FollowerState.TRACKING,
                    f"leader seen {where} at rho={det.rho:.3f} m, "
                    f"alpha={det.alpha:.3f} rad after {lost_for:.3f} s",
                    lost_for,
                )
                state, loss, l, rec = FollowerState.TRACKING, None, 0.0, None  # noqa: E741
        else:
            missed += 1

    if too_close and fresh:
        # Paper note 47: nearer than rho_min is too close, not lost; leaving needs a band.
        if state is FollowerState.TRACKING and hold.rho < p.rho_min:
            reason = f"predecessor at rho={hold.rho:.3f} m < rho_min={p.rho_min:.3f} m"
            emit(EventKind.TOO_CLOSE_START, FollowerState.TOO_CLOSE, reason)
            state = FollowerState.TOO_CLOSE
        elif state is FollowerState.TOO_CLOSE and hold.rho >= p.rho_min + cfg.bands()[1]:
            reason = f"predecessor back at rho={hold.rho:.3f} m"
            emit(EventKind.TOO_CLOSE_END, FollowerState.TRACKING, reason)
            state = FollowerState.TRACKING

    policy = None
    pose_t = None
    if state in _SEEING:
        if missed >= cfg.loss_debounce:
            goal = loss_goal(hold, meas.odom)
            path = loss_path(goal, p.rho_d if cfg.standoff else 0.0)
            loss = LossContext(t, meas.odom, goal, path)
            l, rec = 0.0, None  # noqa: E741
            emit(
                EventKind.LEADER_LOST,
                FollowerState.LOST,
                f"{missed} consecutive missed frame(s); last seen at t={hold.t_s:.3f} s",
            )
            state = FollowerState.LOST
            policy = get_policy(cfg.recovery)
            pose_t = Pose2D(0.0, 0.0, 0.0)
    elif state is not FollowerState.ACQUIRING:
        policy = get_policy(cfg.recovery)
        settings = policy_settings(cfg.recovery, cfg)
        pose_t = loss.frame.relative(meas.odom)
        if state is FollowerState.LOST:
            if policy.skips_path_following:
                emit(
                    EventKind.RECOVERY_START,
                    FollowerState.RECOVERY,
                    f"policy {cfg.recovery!r} skips path following",
                )
                state = FollowerState.RECOVERY
                rec = policy.initial_state(pose_t, loss.goal, p, settings)
            else:
                emit(
                    EventKind.PATH_FOLLOWING_START,
                    FollowerState.PATH_FOLLOWING,
                    f"path of {loss.path.length:.3f} m to the last detection",
                )
                state = FollowerState.PATH_FOLLOWING
        if state is FollowerState.PATH_FOLLOWING and path_end_reached(
            pose_t, loss.path, cfg.goal_tolerance
        ):
            gx = pose_t.x - loss.goal.x
            gy = pose_t.y - loss.goal.y
            emit(
                EventKind.PATH_FOLLOWING_END,
                FollowerState.RECOVERY,
                f"end of path, {math.hypot(gx, gy):.3f} m from the goal",
            )
            emit(EventKind.RECOVERY_START, FollowerState.RECOVERY, f"policy {cfg.recovery!r}")
            state = FollowerState.RECOVERY
            rec = policy.initial_state(pose_t, loss.goal, p, settings)

    rho = alpha = b_rho = b_alpha = g_rho = g_alpha = None
    path_debug, trail, target = None, memory.trail, None
    phase = None
    if state in _SEEING:
        rho, alpha = hold.rho, hold.alpha
        if cfg.tracking == "trail":
            new = hold.t_s == t  # a frame this tick extends the trail
            terms = trail_step(memory.trail, hold.odom, hold.rho, hold.alpha, new, meas.odom, p)
            nominal, trail, target = terms.command, terms.trail, terms.target
        else:
            nominal = tracking_command(rho, alpha, p)
            if corner_trail:
                pred = predecessor_in_odom(hold.odom, rho, alpha)
                rejoining = memory.state not in _SEEING
                trail = remember(memory.trail, pred, hold.t_s == t, meas.odom, rejoining)
                nominal, trail, target = corner_command(
                    nominal, memory.region, trail, pred, meas.odom, rho, alpha, p
                )
        if state is FollowerState.TOO_CLOSE and nominal.v < -cfg.too_close_backoff:
            nominal = Twist(-cfg.too_close_backoff, nominal.omega)
        b_rho = barrier(rho, p.rho_d, p.rho_min, p.rho_max, p.beta_rho)
        b_alpha = barrier(alpha, p.alpha_d, p.alpha_min, p.alpha_max, p.beta_alpha)
        g_rho = barrier_grad(rho, p.rho_d, p.rho_min, p.rho_max, p.beta_rho)
        g_alpha = barrier_grad(alpha, p.alpha_d, p.alpha_min, p.alpha_max, p.beta_alpha)
    elif state is FollowerState.PATH_FOLLOWING or (
        state is FollowerState.LOST and not policy.skips_path_following
    ):
        terms = path_following_terms(pose_t, loss.path.point_at(l), p)
        nominal = terms.command
        path_debug = PathDebug(terms.vx, terms.vy, terms.vtheta, terms.delta, l, terms.l_dot)
        l = loss.path.clamp(l + terms.l_dot * dt)  # noqa: E741
    elif state is FollowerState.RECOVERY:
        nominal, rec, done = policy.step(pose_t, loss.goal, rec, p, settings, dt)
        phase = policy.phase(rec)
        if done:
            since = t - loss.t_s
            exhausted = f"policy {cfg.recovery!r} exhausted"
            emit(EventKind.RECOVERY_END, FollowerState.GAVE_UP, exhausted)
            emit(
                EventKind.GAVE_UP,
                FollowerState.GAVE_UP,
                f"leader not found {since:.3f} s after the loss; holding still",
                since,
            )
            state = FollowerState.GAVE_UP
            nominal = _STOP
    else:
        nominal = _STOP
    facing = False
    if state is FollowerState.GAVE_UP:
        turn = _face_sighting(pose_t, loss.goal, cfg)
        if turn is not None:
            nominal, phase, facing = turn, "look_back", True

    obstacle = meas.obstacle
    front = meas.front if "sb_front" in cfg.fixes else None
    command, region = arbitrate(
        nominal, obstacle.rho_o, obstacle.alpha_o, p, memory.region, cfg.bands(), front
    )
    if region is Region.TF and (state is FollowerState.RECOVERY or facing) and nominal.v == 0.0:
        # Paper note 19. TF's added turn bends a forward motion away from the obstacle. A turn in
        # place keeps rho_o (measured from the centre) and cannot close on it; adding the avoidance
        # turn would only cancel a sweep towards the obstacle and stall it until the timeout.
        command = nominal
    new_memory = FollowerMemory(state, hold, missed, loss, l, rec, region, trail)
    debug = FollowerDebug(
        state,
        region,
        obstacle.rho_o,
        obstacle.alpha_o,
        rho,
        alpha,
        b_rho,
        b_alpha,
        g_rho,
        g_alpha,
        nominal,
        path_debug,
        missed,
        phase,
        target,
    )
    return FollowerOutput(command, new_memory, debug, tuple(events))
