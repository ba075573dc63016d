"""The decision phase of a tick: every robot's controller and its memory.

The loop's :class:`~snakeform.sim.loop.Simulation` owns the bodies and the sensors; a
:class:`Team` owns what the robots decide with (the leader's and the followers' memories, and
the last camera frame each follower received), and turns one tick's sensing into commands
through the pure controllers of :mod:`snakeform.agents`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from snakeform.agents.follower import FollowerMemory, FollowerOutput, follower_step
from snakeform.agents.leader import LeaderMemory, LeaderOutput, leader_step
from snakeform.agents.params import FollowerParams
from snakeform.config import Scenario
from snakeform.measurement import follower_measurement, leader_sight
from snakeform.types import Detection, LidarScan, Pose2D, RobotState, Twist

HOLD = Twist(0.0, 0.0)  # the command of a follower whose controller is off


class Team:
    """The controllers of a scenario's robots (robot_0 leads; 1..N follow) and their memories.

    params: each follower's controller parameters. laser_xy: the laser's (x, y) in base_link
    (m); mask_radius (m): around the detected predecessor (see :mod:`snakeform.measurement`).
    controllers: False holds every follower still (its camera frames are still remembered).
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
        lane_half_width: float | None = None,
    ):
        self.scenario = scenario
        self.params = params
        self.laser_xy = laser_xy
        self.mask_radius = mask_radius
        self.controllers = controllers
        self.lane = lane_half_width if "sb_front" in scenario.follower.fixes else None
        self.leader_memory = LeaderMemory()
        self.memories = {k: FollowerMemory.initial() for k in params}
        self.last_detection: dict[int, Detection | None] = {k: None for k in params}

    def decide(
        self,
        t: float,
        states: Sequence[RobotState],
        scans: Sequence[LidarScan] | None,
        detections: Mapping[int, Detection | None],
        odoms: Sequence[Pose2D],
    ) -> tuple[list[Twist], dict[int, FollowerOutput], LeaderOutput]:
        """Commands for every robot at time t (s): (raw commands, follower outputs, the
        leader's output). states: true (``world``; the leader's pose drives its route)."""
        sc = self.scenario
        dt = sc.timing.control_period_s
        sight = leader_sight(None if scans is None else scans[0], self.laser_xy)
        lout = leader_step(
            states[0].pose, sc.leader.route, self.leader_memory, sc.leader.params, sight
        )
        self.leader_memory = lout.memory
        raw = [lout.command]
        outputs: dict[int, FollowerOutput] = {}
        for k in range(1, len(states)):
            det = detections.get(k)
            if det is not None:
                self.last_detection[k] = det
            if not self.controllers:
                raw.append(HOLD)
                continue
            held = det if det is not None else self.last_detection[k]
            meas = follower_measurement(
                t,
                det,
                held,
                None if scans is None else scans[k],
                odoms[k],
                self.laser_xy,
                self.mask_radius,
                self.params[k].rho_o_safe,
                self.lane,
            )
            out = follower_step(meas, self.memories[k], self.params[k], sc.follower, dt)
            self.memories[k] = out.memory
            outputs[k] = out
            raw.append(out.command)
        return raw, outputs, lout
