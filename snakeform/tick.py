"""One control tick's record: what the loop hands to the log and to its callers.

This is the contract between the simulator and the log (snakeform.sim builds the records,
snakeform.log.runlog writes them), so it imports neither of them.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from snakeform.agents.follower import FollowerOutput
from snakeform.agents.leader import LeaderOutput
from snakeform.types import (
    Detection,
    LidarScan,
    Measurement,
    Pose2D,
    RobotState,
    SonarReading,
    Twist,
)


@dataclass(frozen=True, slots=True)
class Contact:
    """A contact between a robot and something else at time t_s (s)."""

    t_s: float
    robot: int
    other: str


@dataclass(frozen=True, slots=True)
class MonitorEvent:
    """A change seen by a monitor: robot index, event kind (``constraint_4_violated``, ...),
    a human reason, machine details (SI units, rad) and the log level."""

    robot: int
    kind: str
    reason: str
    details: dict[str, Any] = field(default_factory=dict)
    level: str = "INFO"


@dataclass(frozen=True, slots=True)
class TickRecord:
    """Everything one tick sensed, decided and saw happen; per-robot tuples are indexed by robot
    (robot_0, the leader, first).

    tick: the tick's index; t_s (s) and t_ns (ns): its simulated time. states: the true states
    (``world``). scans: the lidar scans (``robot_K/laser``), None without sensors. detections:
    the camera frames of the followers that took one this tick (None: no camera). odometry: the
    odometry poses (``robot_K/odom``). followers: the followers' controller outputs (none when
    the controllers are off). leader: the leader's output. raw, saturated: the commands before
    and after the drives' limits. contacts: the contacts that began this tick. events: what the
    constraint monitors and the collision monitor reported this tick. raw is what the
    controllers commanded; saturated, what the drives got after the collision monitor and their
    limits. sonar: each robot's last sonar reading (None: no sonar). measurements: each
    follower's Measurement as its controller received it (none when the controllers are off).
    """

    tick: int
    t_s: float
    t_ns: int
    states: tuple[RobotState, ...]
    scans: tuple[LidarScan, ...] | None
    detections: Mapping[int, Detection | None]
    odometry: tuple[Pose2D, ...]
    followers: Mapping[int, FollowerOutput]
    leader: LeaderOutput
    raw: tuple[Twist, ...]
    saturated: tuple[Twist, ...]
    contacts: tuple[Contact, ...]
    events: tuple[MonitorEvent, ...]
    sonar: tuple[SonarReading, ...] | None = None
    measurements: Mapping[int, Measurement] = field(default_factory=dict)
