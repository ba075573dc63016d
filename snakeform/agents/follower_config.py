"""The follower's settings that are not in the paper: loss debounce, recovery, and the
switchable departures from the paper's loss handling (paper notes 45-49, 72).

Units are SI and angles radians, as everywhere in :mod:`snakeform.agents`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated, Any

import annotated_types as at

from snakeform.agents.recovery import policy_names
from snakeform.errors import cut
from snakeform.ranges import (
    AngularSpeed,
    Count,
    Gain,
    HalfTurn,
    NonNegativeMetres,
    PositiveCount,
    PositiveMetres,
    Timeout,
)

TRACKING_LAWS = ("paper", "trail")
"""TRACKING's laws: the paper's law (9), or the trail of :mod:`snakeform.agents.trail`."""

ELSEWHERE = {"tracking": "controller.tracking", "recovery": "the top-level recovery"}
"""The fields of FollowerConfig a scenario sets under other keys, and where: a ``follower``
section that gives them is refused, and its unknown-key errors do not list them."""

FIXES = ("standoff", "look_back", "too_close", "sb_front", "hysteresis", "corner_trail")
"""The departures from the paper's loss handling, Algorithm 1 and law (9) at walls (paper notes
45-49, 72), each switchable in ``follower.fixes``; all on by default, none for the paper's
controller."""


@dataclass(frozen=True, slots=True)
class FollowerConfig:
    """Knobs of the follower that are not in the paper, with their units.

    loss_debounce: consecutive missed camera frames that declare a loss (paper notes 16, 60;
        1 is the paper's behaviour, 3 frames, 0.1 s at 30 Hz, the default). Frames, not ticks:
        a tick without a frame does not count.
    recovery: the registered name of the recovery policy (see snakeform.agents.recovery).
    goal_tolerance: m; the leader-loss path (and the extrapolation segment) ends within this
        distance of its end point.
    align_tolerance: rad; a recovery turn has reached its heading within this error.
    sweep_amplitude: rad, in (0, pi/2]; the sweep turns the body to the leader's last heading
        +/- this. The default, the camera's half field of view (35 deg), makes the camera cover
        +/- one full field of view (70 deg) about the leader's last heading.
    sweep_rate: rad/s; the largest yaw rate of a recovery turn.
    sweep_cycles: how many left-right sweeps (>= 0; 0 only aligns).
    extrapolate_distance: m; how far the ``extrapolate`` policy drives along the leader's last
        heading from the goal.
    turn_gain: 1/s; recovery turns command omega = clip(turn_gain * error, +/- sweep_rate).
    recovery_timeout_s: s; a moving policy gives up after this long in recovery (math.inf:
        never), so an obstacle that blocks a turn cannot hold it forever (paper note 24).
    tracking: TRACKING's law: ``paper`` (law (9)) or ``trail`` (snakeform.agents.trail, paper
        note 50). A scenario sets it as ``controller.tracking``.
    fixes: the departures of :data:`FIXES` that are on (``()``: the paper's behaviour):
        ``standoff`` ends the loss path rho_d short of the last seen position (note 45);
        ``look_back`` turns to that position first in recovery (note 46); ``too_close`` makes a
        predecessor seen nearer than rho_min state TOO_CLOSE, not a miss (note 47);
        ``sb_front`` makes region SB check its lane ahead (note 48); ``hysteresis`` bands the
        region boundaries (note 49); ``corner_trail`` makes TRACKING under law (9) steer along
        the remembered sightings of the predecessor while the last tick's region was TF or SF
        (note 72).
    hysteresis_bearing: rad, in [0, pi/6]; the band about |alpha_o| = pi/2 (note 49).
    hysteresis_distance: m, in [0, 0.2]; the band beyond rho_o_safe and rho_o_sen (note 49),
        and beyond rho_min for leaving TOO_CLOSE.
    too_close_backoff: m/s, in [0, 0.3]; the largest reverse speed in TOO_CLOSE (0: hold).

    The recovery policy reads the fields its settings dataclass names (see
    snakeform.agents.recovery.policy_settings); the rest are the state machine's.
    """

    loss_debounce: PositiveCount = 3
    recovery: str = "align_and_sweep"
    goal_tolerance: PositiveMetres = 0.1
    align_tolerance: HalfTurn = math.radians(3.0)
    sweep_amplitude: HalfTurn = math.radians(35.0)
    sweep_rate: AngularSpeed = 0.5
    sweep_cycles: Count = 1
    extrapolate_distance: NonNegativeMetres = 1.5
    turn_gain: Gain = 2.0
    recovery_timeout_s: Timeout = 60.0
    tracking: str = "paper"
    fixes: tuple[str, ...] = FIXES
    hysteresis_bearing: Annotated[float, at.Interval(ge=0, le=math.pi / 6)] = math.radians(10.0)
    hysteresis_distance: Annotated[float, at.Interval(ge=0, le=0.2)] = 0.05
    too_close_backoff: Annotated[float, at.Interval(ge=0, le=0.3)] = 0.1

    @property
    def standoff(self) -> bool:
        """Whether the loss path stops rho_d short (the ``standoff`` fix)."""
        return "standoff" in self.fixes

    @property
    def look_back(self) -> bool:
        """Whether the recovery first faces the last seen position (the ``look_back`` fix)."""
        return "look_back" in self.fixes

    def bands(self) -> tuple[float, float]:
        """The region hysteresis (bearing rad, distance m); (0, 0) without the fix."""
        if "hysteresis" not in self.fixes:
            return (0.0, 0.0)
        return (self.hysteresis_bearing, self.hysteresis_distance)

    def __post_init__(self) -> None:
        def bad(field: str, reason: str) -> ValueError:
            return ValueError(f"FollowerConfig.{field}: {reason}, got {cut(getattr(self, field))}")

        def is_int(x: Any) -> bool:
            return isinstance(x, int) and not isinstance(x, bool)

        def is_real(x: Any) -> bool:
            return isinstance(x, int | float) and not isinstance(x, bool) and not math.isnan(x)

        if not is_int(self.loss_debounce) or self.loss_debounce < 1:
            raise bad("loss_debounce", "must be an integer >= 1")
        if not is_int(self.sweep_cycles) or self.sweep_cycles < 0:
            raise bad("sweep_cycles", "must be an integer >= 0")
        for name in ("goal_tolerance", "align_tolerance", "sweep_rate", "turn_gain"):
            value = getattr(self, name)
            if not is_real(value) or not (0.0 < value < math.inf):
                raise bad(name, "must be a finite number > 0")
        if not is_real(self.sweep_amplitude) or not 0.0 < self.sweep_amplitude <= 0.5 * math.pi:
            raise bad("sweep_amplitude", "must be in (0, pi/2] rad")
        if self.align_tolerance >= self.sweep_amplitude:
            raise bad("align_tolerance", "must be smaller than sweep_amplitude")
        if (
            not is_real(self.extrapolate_distance)
            or not 0.0 <= self.extrapolate_distance < math.inf
        ):
            raise bad("extrapolate_distance", "must be a finite number >= 0")
        if not is_real(self.recovery_timeout_s) or not self.recovery_timeout_s > 0.0:
            raise bad("recovery_timeout_s", "must be > 0 (math.inf for never)")
        if self.recovery not in policy_names():
            raise bad("recovery", f"must be one of {', '.join(policy_names())}")
        if self.tracking not in TRACKING_LAWS:
            raise bad("tracking", f"must be one of {', '.join(TRACKING_LAWS)}")
        unknown = [f for f in self.fixes if f not in FIXES]
        if unknown or len(set(self.fixes)) != len(self.fixes):
            raise bad("fixes", f"must be distinct names among {', '.join(FIXES)}")
        for name, hi, unit in (
            ("hysteresis_bearing", math.pi / 6.0, "rad (30 degrees)"),
            ("hysteresis_distance", 0.2, "m"),
            ("too_close_backoff", 0.3, "m/s"),
        ):
            value = getattr(self, name)
            if not is_real(value) or not 0.0 <= value <= hi:
                raise bad(name, f"must be in [0, {hi:.4g}] {unit}")
