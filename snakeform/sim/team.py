"""The decision phase of a tick: every robot's controller and its memory.

The loop's :class:`~snakeform.sim.loop.Simulation` owns the bodies and the sensors; a
:class:`Team` owns what the robots decide with (the leader's and the followers' memories, and
the last camera frame each follower received), and turns one tick's sensing into commands
through the pure controllers of :mod:`snakeform.agents`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import NamedTuple

from snakeform.agents.follower import FollowerMemory, FollowerOutput, follower_step
from snakeform.agents.leader import LeaderMemory, LeaderOutput, leader_step
from snakeform.agents.params import FollowerParams
from snakeform.config import Scenario
from snakeform.measurement import BeamGrid, beam_grid, follower_measurements, leader_sight
from snakeform.sim.guard import SafetyLayer
from snakeform.tick import MonitorEvent
from snakeform.types import (
    Detection,
    LidarScan,
    Measurement,
    Pose2D,
    RobotState,
    SonarReading,
    Twist,
)

HOLD = Twist(0.0, 0.0)  # the command of a follower whose controller is off


class Decision(NamedTuple):
    """One tick's decisions: every robot's raw command (m/s, rad/s in its ``base_link``; the
    leader's first), each follower's controller output by robot index, the leader's output."""

    commands: list[Twist]
    followers: dict[int, FollowerOutput]
    leader: LeaderOutput


class Guarded(NamedTuple):
    """The collision monitor's tick: the commands the drives get (m/s, rad/s in each
    ``base_link``) and its events."""

    commands: list[Twist]
    events: list[MonitorEvent]


class Team:
    """The controllers of a scenario's robots (robot_0 leads; 1..N follow) and their memories.

    params: each follower's controller parameters. laser_xy: the laser's (x, y) in base_link
    (m); mask_radius (m): around the detected predecessor (see :mod:`snakeform.measurement`).
    controllers: False holds every follower still (its camera frames are still remembered).
    safety: the collision monitor under every controller (None: none, commands pass as they are).
    lane_half_width (m): the lane ahead whose clearance region SB checks (the footprint radius;
    used only with the follower's ``sb_front`` fix).
    """

    def __init__(
        self,
        scenario: Scenario,
        params: Mapping[int, FollowerParams],
        laser_xy: tuple[float, float],
        mask_radius: float,
        controllers: bool = True,
        safety: SafetyLayer | None = None,
        lane_half_width: float | None = None,
    ):
        self.scenario = scenario
        self.params = params
        self.laser_xy = laser_xy
        self.mask_radius = mask_radius
        self.controllers = controllers
        self.safety = safety
        self.lane = lane_half_width if "sb_front" in scenario.follower.fixes else None
        self.leader_memory = LeaderMemory()
        self.memories = {k: FollowerMemory.initial() for k in params}
        self.last_detection: dict[int, Detection | None] = {k: None for k in params}
        self.measurements: dict[int, Measurement] = {}  # the last decide's, by follower
        # The last decide's scans and their beam grid: the guard reads the same grid.
        self._grid: tuple[Sequence[LidarScan] | None, BeamGrid | None] = (None, None)

    def grid(self, scans: Sequence[LidarScan] | None) -> BeamGrid | None:
        """The :func:`~snakeform.measurement.beam_grid` of this tick's scans (every robot's,
        robot_0 first), built once a tick for the measurements, the leader and the guard."""
        if scans is None:
            return None
        if self._grid[0] is not scans:
            self._grid = (scans, beam_grid(scans, self.laser_xy))
        return self._grid[1]

    def decide(
        self,
        t: float,
        states: Sequence[RobotState],
        scans: Sequence[LidarScan] | None,
        detections: Mapping[int, Detection | None],
        odoms: Sequence[Pose2D],
    ) -> Decision:
        """Commands for every robot at time t (s), as a :class:`Decision`. states: true
        (``world``; the leader's pose drives its route)."""
        sc = self.scenario
        dt = sc.timing.control_period_s
        grid = self.grid(scans)
        sight = leader_sight(None if scans is None else scans[0], self.laser_xy, grid)
        lout = leader_step(
            states[0].pose, sc.leader.route, self.leader_memory, sc.leader.params, sight
        )
        self.leader_memory = lout.memory
        raw = [lout.command]
        outputs: dict[int, FollowerOutput] = {}
        followers = range(1, len(states))
        dets = [detections.get(k) for k in followers]
        for k, det in zip(followers, dets, strict=True):
            if det is not None:
                self.last_detection[k] = det
        self.measurements = {}
        if not self.controllers:
            return Decision(raw + [HOLD] * len(dets), outputs, lout)
        measurements = follower_measurements(
            t,
            dets,
            [self.last_detection[k] for k in followers],
            None if scans is None else scans[1:],
            odoms[1:],
            self.laser_xy,
            self.mask_radius,
            [self.params[k].rho_o_safe for k in followers],
            self.lane,
            None if grid is None else grid.rows(1),
        )
        for k, meas in zip(followers, measurements, strict=True):
            self.measurements[k] = meas
            out = follower_step(meas, self.memories[k], self.params[k], sc.follower, dt)
            self.memories[k] = out.memory
            outputs[k] = out
            raw.append(out.command)
        return Decision(raw, outputs, lout)

    def guard(
        self,
        t: float,
        raw: Sequence[Twist],
        scans: Sequence[LidarScan] | None,
        sonar: Sequence[SonarReading] | None,
    ) -> Guarded:
        """The commands the drives get at time t (s): the controllers' raw commands through the
        collision monitor (:mod:`snakeform.sim.guard`), and its events this tick."""
        if self.safety is None:
            return Guarded(list(raw), [])
        return Guarded(*self.safety.guard(t, raw, scans, sonar, self.grid(scans)))
