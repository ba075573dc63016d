"""Recovery policies: what the follower does when it still does not see its leader at the end
of the leader-loss path (paper note 15; the paper is silent).

A policy is a stateless object registered by name together with its settings dataclass (the
knobs it reads, declared beside it). The follower builds a policy's settings from its own
configuration with :func:`policy_settings`, field by field from the attributes of the same
names, so this module needs nothing from the follower. The policy's own state is a frozen
value that the follower's memory carries from tick to tick. All poses are in the loss frame
{T} (m, rad): the follower's pose from odometry and the goal, i.e. the leader's last detected
pose, whose theta is the leader's last heading. Commands are Twists in ``base_link`` (m/s,
rad/s), before Algorithm 1 and saturation, which the follower applies to them.

Built-in policies:

* ``paper``: the paper's behaviour ends at the goal, so the follower gives up at once there
  (done on its first step) and holds still (state GAVE_UP, event gave_up).
* ``align_and_sweep`` (default): with ``look_back``, first turn in place to face the leader's
  last seen position (paper note 46); turn in place to the leader's last heading, then rotate to
  heading + sweep_amplitude, heading - sweep_amplitude (sweep_cycles times), back to the
  heading, then give up and hold still.
* ``extrapolate``: (look back, as above, then) turn to the leader's last heading, follow the
  straight segment of extrapolate_distance from the goal along that heading (with the
  path-following law (12)), then sweep as ``align_and_sweep`` does, then give up.
* ``stop``: the baseline without any leader-loss reaction. The follower skips path following
  (its ``skips_path_following`` is True: the state machine goes LOST -> RECOVERY), holds still
  and never gives up; only a reacquisition ends it.

Every moving policy also gives up after recovery_timeout_s of recovery, so that an obstacle
that keeps Algorithm 1 from completing a turn cannot hold it forever (paper note 24).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Any, Protocol, runtime_checkable

from snakeform.agents.params import FollowerParams
from snakeform.agents.path_following import StraightPath, path_following_command
from snakeform.types import Pose2D, Twist, wrap_angle

STOP = Twist(0.0, 0.0)
LOOK_BACK_MIN_DISTANCE = 0.3
"""m: nearer than this to the leader's last seen position the bearing to it says little (the
predecessor's own footprint radius is 0.353 m), so the look-back turn is skipped."""
SETTINGS_CACHE_SIZE = 256  # the (policy, config) pairs whose settings a registry keeps


def far_enough_to_look_back(pose: Pose2D, goal: Pose2D) -> bool:
    """Whether pose is farther than LOOK_BACK_MIN_DISTANCE from goal (both in {T}, m)."""
    return math.hypot(goal.x - pose.x, goal.y - pose.y) > LOOK_BACK_MIN_DISTANCE


@runtime_checkable
class RecoveryPolicy(Protocol):
    """The interface of a recovery policy (see the module docstring). ``settings`` is an
    instance of the settings dataclass the policy was registered with.

    skips_path_following: True when the follower should not drive to the goal on a loss but
    enter RECOVERY right away (the ``stop`` baseline).
    """

    skips_path_following: bool

    def initial_state(self, pose: Pose2D, goal: Pose2D, p: FollowerParams, settings: Any) -> Any:
        """The policy's frozen state when recovery starts (follower at pose, goal in {T})."""
        ...

    def step(
        self, pose: Pose2D, goal: Pose2D, state: Any, p: FollowerParams, settings: Any, dt: float
    ) -> tuple[Twist, Any, bool]:
        """One control period of dt seconds: (command, new state, done). done means the policy
        is exhausted: the follower gives up and holds still."""
        ...

    def phase(self, state: Any) -> str:
        """A short name of what the policy is doing, for the log."""
        ...


@dataclass(frozen=True, slots=True)
class RecoveryState:
    """The built-in policies' state.

    phase: ``"hold"``, ``"look_back"``, ``"align"``, ``"drive"``, ``"sweep"`` or ``"done"``.
    index: the position in the policy's list of heading targets. elapsed_s: time spent in
    recovery, s. l: arc length of the virtual target on the extrapolation segment, m
    (``drive`` only).
    """

    phase: str
    index: int = 0
    elapsed_s: float = 0.0
    l: float = 0.0  # noqa: E741 (the paper's arc length)


@dataclass(frozen=True, slots=True)
class NoSettings:
    """The settings of a policy that reads none (``paper``, ``stop``)."""


@dataclass(frozen=True, slots=True)
class SweepSettings:
    """The settings of ``align_and_sweep`` (the follower's keys of the same names).

    align_tolerance: rad; a turn has reached its heading within this error. sweep_amplitude:
    rad; the sweep turns to the leader's last heading +/- this. sweep_rate: rad/s; the largest
    yaw rate of a turn. sweep_cycles: how many left-right sweeps. turn_gain: 1/s; a turn
    commands omega = clip(turn_gain * error, +/- sweep_rate). recovery_timeout_s: s; give up
    after this long in recovery. look_back: first turn to face the leader's last seen position
    (phase ``look_back``, paper note 46). standoff: the loss path ended rho_d short of that
    position (paper note 45), so after looking back the follower drives the rest of the way
    (phase ``approach``, path following (12)) and looks again. goal_tolerance: m; the approach
    (and the extrapolation drive) ends within this distance of its end point.
    """

    align_tolerance: float
    sweep_amplitude: float
    sweep_rate: float
    sweep_cycles: int
    turn_gain: float
    recovery_timeout_s: float
    look_back: bool
    standoff: bool
    goal_tolerance: float


@dataclass(frozen=True, slots=True)
class ExtrapolateSettings(SweepSettings):
    """The settings of ``extrapolate``: those of the sweep, and extrapolate_distance (m), how
    far to drive along the leader's last heading from the goal."""

    extrapolate_distance: float


@dataclass(frozen=True, slots=True)
class _Entry:
    policy: RecoveryPolicy
    settings: type


class PolicyRegistry:
    """Recovery policies by name, each with its settings dataclass. Registering a name twice
    raises ValueError."""

    def __init__(self) -> None:
        self._entries: dict[str, _Entry] = {}
        # (name, source) -> settings: a follower asks every tick of a loss, with the same config.
        self._settings: dict[tuple[str, Any], Any] = {}

    def register(self, name: str, settings: type = NoSettings) -> Callable[[Any], Any]:
        """A decorator that registers a policy class (instantiated without arguments) or a
        policy instance under name, with the dataclass of its settings, and returns it
        unchanged."""
        if not isinstance(name, str) or not name:
            raise ValueError(f"a recovery policy name must be a non-empty string, got {name!r}")
        self._check_free(name)

        def decorator(obj: Any) -> Any:
            self._check_free(name)
            policy = obj() if isinstance(obj, type) else obj
            if not isinstance(policy, RecoveryPolicy):
                raise TypeError(f"{obj!r} does not implement RecoveryPolicy")
            self._entries[name] = _Entry(policy, settings)
            return obj

        return decorator

    def _check_free(self, name: str) -> None:
        if name in self._entries:
            raise ValueError(f"recovery policy {name!r} is already registered")

    def _entry(self, name: str) -> _Entry:
        try:
            return self._entries[name]
        except (KeyError, TypeError):
            raise ValueError(
                f"unknown recovery policy {name!r}; registered: {', '.join(self.names())}"
            ) from None

    def get(self, name: str) -> RecoveryPolicy:
        """The policy registered as name; ValueError listing the registered names otherwise."""
        return self._entry(name).policy

    def settings(self, name: str, source: Any) -> Any:
        """The settings of the policy registered as name, each field read from the attribute
        of the same name of source (the follower's FollowerConfig). Built once per name and
        source value when source is hashable (a frozen config)."""
        try:
            return self._settings[name, source]
        except KeyError:
            pass
        except TypeError:  # an unhashable source: built each time
            return self._build_settings(name, source)
        built = self._build_settings(name, source)
        if len(self._settings) >= SETTINGS_CACHE_SIZE:
            self._settings.clear()
        self._settings[name, source] = built
        return built

    def _build_settings(self, name: str, source: Any) -> Any:
        cls = self._entry(name).settings
        return cls(**{f.name: getattr(source, f.name) for f in fields(cls)})

    def names(self) -> tuple[str, ...]:
        """The registered names, sorted."""
        return tuple(sorted(self._entries))


_REGISTRY = PolicyRegistry()


def register_policy(name: str, settings: type = NoSettings) -> Callable[[Any], Any]:
    """Register a policy class or instance, with its settings dataclass, in the default
    registry (see PolicyRegistry)."""
    return _REGISTRY.register(name, settings)


def get_policy(name: str) -> RecoveryPolicy:
    """The policy registered as name; ValueError listing the registered names otherwise."""
    return _REGISTRY.get(name)


def policy_settings(name: str, source: Any) -> Any:
    """The settings of the policy registered as name, built from source's attributes (see
    PolicyRegistry.settings)."""
    return _REGISTRY.settings(name, source)


def policy_names() -> tuple[str, ...]:
    """The names of the registered recovery policies, sorted."""
    return _REGISTRY.names()


class TurnSettings(Protocol):
    """What a turn in place reads (SweepSettings, or the follower's own FollowerConfig):
    align_tolerance (rad), turn_gain (1/s), sweep_rate (rad/s)."""

    align_tolerance: float
    turn_gain: float
    sweep_rate: float


def turn_toward(theta: float, target: float, settings: TurnSettings) -> tuple[float, bool]:
    """Turn in place from heading theta to target (rad, {T}): (omega [rad/s], reached).

    omega = clip(turn_gain * wrap(target - theta), -sweep_rate, sweep_rate); reached when the
    wrapped error is within align_tolerance (then omega is 0).
    """
    err = wrap_angle(target - theta)
    if abs(err) <= settings.align_tolerance:
        return 0.0, True
    w = settings.turn_gain * err
    r = settings.sweep_rate
    return (r if w > r else (-r if w < -r else w)), False


def _sweep_offsets(settings: SweepSettings) -> tuple[float, ...]:
    a = settings.sweep_amplitude
    return (a, -a) * settings.sweep_cycles + (0.0,)


def _turn_sequence(
    pose: Pose2D, heading: float, offsets: tuple[float, ...], index: int, s: SweepSettings
) -> tuple[float, int]:
    """Advance through heading targets heading + offsets[i]: (omega, index); index ==
    len(offsets) once the last target is reached."""
    while index < len(offsets):
        w, reached = turn_toward(pose.theta, heading + offsets[index], s)
        if not reached:
            return w, index
        index += 1
    return 0.0, index


def bearing_to(pose: Pose2D, goal: Pose2D) -> float:
    """The bearing (rad, {T}) from the follower at pose to the goal's position."""
    return math.atan2(goal.y - pose.y, goal.x - pose.x)


def look_back_step(
    pose: Pose2D, goal: Pose2D, elapsed: float, settings: TurnSettings, index: int = 0
) -> tuple[Twist, RecoveryState] | None:
    """Phase ``look_back``: turn in place to face the leader's last seen position (paper note
    46). The command and state (index kept) while turning; None once faced."""
    w, reached = turn_toward(pose.theta, bearing_to(pose, goal), settings)
    return None if reached else (Twist(0.0, w), RecoveryState("look_back", index, elapsed))


class _Builtin:
    """What the built-in policies share: a RecoveryState that starts in ``first_phase`` (in
    ``look_back`` first when the settings ask for it and the follower is not at the goal) and
    whose phase is what the log shows."""

    __slots__ = ()
    skips_path_following = False
    first_phase = "align"

    def initial_state(
        self, pose: Pose2D, goal: Pose2D, p: FollowerParams, settings: Any
    ) -> RecoveryState:
        far = far_enough_to_look_back(pose, goal)
        if getattr(settings, "look_back", False) and far:
            return RecoveryState("look_back")
        return RecoveryState(self.first_phase)

    def phase(self, state: RecoveryState) -> str:
        return state.phase


@dataclass(frozen=True, slots=True)
class HoldPolicy(_Builtin):
    """Hold still in recovery. gives_up: done on the first step (the paper's behaviour, whose
    leader-loss reaction ends at the goal) or never (the ``stop`` baseline, which only a
    reacquisition ends). skips_path_following: see RecoveryPolicy."""

    gives_up: bool
    skips_path_following: bool
    first_phase = "hold"

    def step(
        self,
        pose: Pose2D,
        goal: Pose2D,
        state: RecoveryState,
        p: FollowerParams,
        settings: NoSettings,
        dt: float,
    ) -> tuple[Twist, RecoveryState, bool]:
        phase = "done" if self.gives_up else "hold"
        return STOP, RecoveryState(phase, elapsed_s=state.elapsed_s + dt), self.gives_up


register_policy("paper")(HoldPolicy(gives_up=True, skips_path_following=False))
register_policy("stop")(HoldPolicy(gives_up=False, skips_path_following=True))


@register_policy("align_and_sweep", SweepSettings)
@dataclass(frozen=True, slots=True)
class AlignAndSweepPolicy(_Builtin):
    """Turn to the leader's last heading (goal.theta), sweep +/- sweep_amplitude about it
    sweep_cycles times, return to it, then give up (see the module docstring)."""

    def step(
        self,
        pose: Pose2D,
        goal: Pose2D,
        state: RecoveryState,
        p: FollowerParams,
        settings: SweepSettings,
        dt: float,
    ) -> tuple[Twist, RecoveryState, bool]:
        elapsed = state.elapsed_s + dt
        if elapsed < settings.recovery_timeout_s:
            moving = _look_back_and_approach(pose, goal, state, p, settings, dt, elapsed)
            if moving is not None:
                return (*moving, False)
        offsets = (0.0,) + _sweep_offsets(settings)
        start = state.index if state.phase in ("align", "sweep") else 0
        w, index = _turn_sequence(pose, goal.theta, offsets, start, settings)
        if index >= len(offsets) or elapsed >= settings.recovery_timeout_s:
            return STOP, RecoveryState("done", index, elapsed), True
        return (
            Twist(0.0, w),
            RecoveryState("align" if index == 0 else "sweep", index, elapsed),
            False,
        )


def _look_back_and_approach(
    pose: Pose2D,
    goal: Pose2D,
    state: RecoveryState,
    p: FollowerParams,
    settings: SweepSettings,
    dt: float,
    elapsed: float,
) -> tuple[Twist, RecoveryState] | None:
    """The phases before the align of ``align_and_sweep`` (paper notes 45, 46): look back at
    the last seen position (index 0); with standoff, approach it along the loss path from {T}'s
    origin and look back again (index 1). None once they are over (or were never started)."""
    phase, l = state.phase, state.l  # noqa: E741
    if phase not in ("look_back", "approach"):
        return None
    path = StraightPath.between(0.0, 0.0, goal.x, goal.y, goal.theta)
    if phase == "look_back":
        turning = look_back_step(pose, goal, elapsed, settings, state.index)
        if turning is not None:
            return turning
        far = far_enough_to_look_back(pose, goal)
        if state.index > 0 or not (settings.standoff and far):
            return None
        l = path.clamp(path.progress(pose.x, pose.y))  # noqa: E741
    if not path_end_reached(pose, path, settings.goal_tolerance):
        cmd, l_dot = path_following_command(pose, path.point_at(l), p)
        return cmd, RecoveryState("approach", 0, elapsed, path.clamp(l + l_dot * dt))
    if not far_enough_to_look_back(pose, goal):
        return None
    return look_back_step(pose, goal, elapsed, settings, 1)


def _extrapolation_path(goal: Pose2D, settings: ExtrapolateSettings) -> StraightPath:
    d = settings.extrapolate_distance
    return StraightPath(
        goal.x,
        goal.y,
        goal.x + d * math.cos(goal.theta),
        goal.y + d * math.sin(goal.theta),
        goal.theta,
        d,
    )


@register_policy("extrapolate", ExtrapolateSettings)
@dataclass(frozen=True, slots=True)
class ExtrapolatePolicy(_Builtin):
    """Turn to the leader's last heading, drive extrapolate_distance from the goal along it
    (path following (12) on that segment, v = v_follow), then sweep like align_and_sweep, then
    give up. The drive ends within goal_tolerance of the segment's end or once past it."""

    def step(
        self,
        pose: Pose2D,
        goal: Pose2D,
        state: RecoveryState,
        p: FollowerParams,
        settings: ExtrapolateSettings,
        dt: float,
    ) -> tuple[Twist, RecoveryState, bool]:
        elapsed = state.elapsed_s + dt
        if elapsed >= settings.recovery_timeout_s:
            return STOP, RecoveryState("done", state.index, elapsed), True
        phase, index, l = state.phase, state.index, state.l  # noqa: E741
        if phase == "look_back":
            turning = look_back_step(pose, goal, elapsed, settings)
            if turning is not None:
                return (*turning, False)
            phase = "align"
        if phase == "align":
            w, reached = turn_toward(pose.theta, goal.theta, settings)
            if not reached:
                return Twist(0.0, w), RecoveryState("align", 0, elapsed), False
            path = _extrapolation_path(goal, settings)
            phase, l = "drive", path.clamp(path.progress(pose.x, pose.y))  # noqa: E741
        if phase == "drive":
            path = _extrapolation_path(goal, settings)
            if not path_end_reached(pose, path, settings.goal_tolerance):
                cmd, l_dot = path_following_command(pose, path.point_at(l), p)
                return cmd, RecoveryState("drive", 0, elapsed, path.clamp(l + l_dot * dt)), False
            phase, index = "sweep", 0
        offsets = _sweep_offsets(settings)
        w, index = _turn_sequence(pose, goal.theta, offsets, index, settings)
        if index >= len(offsets):
            return STOP, RecoveryState("done", index, elapsed), True
        return Twist(0.0, w), RecoveryState("sweep", index, elapsed), False


def path_end_reached(pose: Pose2D, path: StraightPath, tolerance: float) -> bool:
    """True when the follower at pose ({T}) is within tolerance (m) of the path's goal point or
    has passed it along the path's direction (projection >= length; paper note 26)."""
    dx = pose.x - path.goal_x
    dy = pose.y - path.goal_y
    if dx * dx + dy * dy <= tolerance * tolerance:
        return True
    return path.progress(pose.x, pose.y) >= path.length
