"""The collision monitor's place in a tick: each robot's own sensing -> points -> limited command.

:class:`SafetyLayer` gathers what a robot sensed this tick (its lidar returns and its sonar
echoes, in ``base_link``) into points for the pure monitor
(:func:`snakeform.agents.safety.limit_command`), applies it to every robot's command (the
leader's and the followers'), and turns the start and the end of each intervention into a
:class:`~snakeform.tick.MonitorEvent` carrying its cause. No ground truth is read.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from snakeform.agents.safety import (
    SafetyDecision,
    SafetyMemory,
    SafetyParams,
    intervention_step,
    limit_command,
    reach,
)
from snakeform.measurement import scan_points
from snakeform.sensors.sonar import SONAR_MOUNTS, reading_points
from snakeform.tick import MonitorEvent
from snakeform.types import LidarScan, SonarReading, Twist

# m: the farthest a sonar transducer sits from the robot's centre.
SONAR_OFFSET = max(math.hypot(x, y) for x, y, _ in SONAR_MOUNTS)
SAFETY_START = "safety_intervened"
SAFETY_END = "safety_released"


def _twist(t: Twist) -> dict[str, float]:
    return {"v": t.v, "omega": t.omega}


class SafetyLayer:
    """The collision monitor of every robot of a run, with each one's intervention state.

    params: the monitor's settings. footprint: a robot's rectangle (x_min, x_max, y_min, y_max)
    in ``base_link`` (m). laser_xy: the laser's (x, y) in ``base_link`` (m). sonar_cone (rad):
    the sonar's full cone width. n_robots: robots in the run. Built only when the monitor is on
    (``safety: off`` builds none, and commands pass untouched).
    """

    def __init__(
        self,
        params: SafetyParams,
        footprint: tuple[float, float, float, float],
        laser_xy: tuple[float, float],
        sonar_cone: float,
        n_robots: int,
    ):
        self.params = params
        self.footprint = footprint
        self.laser_xy = laser_xy
        self.sonar_cone = sonar_cone
        self._laser_offset = math.hypot(*laser_xy)
        self.memories = [SafetyMemory() for _ in range(n_robots)]
        self._first: list[dict] = [{} for _ in range(n_robots)]

    def _points(
        self, scan: LidarScan | None, sonar: SonarReading | None, within: float
    ) -> tuple[np.ndarray, int, np.ndarray]:
        """(points (P, 2) in base_link, how many of them come first from the lidar, the sonar
        transducer of each of the rest): the returns that may lie within ``within`` (m) of the
        centre (the lidar's, measured from the laser, and the sonar's, from the transducers,
        with the mounts' offsets added), the monitor's reach."""
        parts = []
        n_lidar = 0
        if scan is not None and scan.ranges.min() <= within + self._laser_offset:
            x, y = scan_points(scan, self.laser_xy)
            parts.append(np.stack([x, y], axis=1))
            n_lidar = len(x)
        transducers = np.empty(0, np.int64)
        if sonar is not None and sonar.ranges.min() <= within + SONAR_OFFSET:
            pts, transducers = reading_points(sonar, self.sonar_cone)
            parts.append(pts)
        points = np.concatenate(parts) if parts else np.empty((0, 2))
        return points, n_lidar, transducers

    def _cause(self, points, n_lidar, transducers, d: SafetyDecision) -> dict:
        x, y = points[d.cause]
        cause = {
            "sensor": "lidar" if d.cause < n_lidar else "sonar",
            "bearing_rad": math.atan2(y, x),
            "range_m": math.hypot(x, y),
            "clearance_m": d.cause_clearance,
            "time_to_collision_s": d.time_to_collision,
        }
        if d.cause >= n_lidar:
            cause["transducer"] = int(transducers[d.cause - n_lidar])
        return cause

    def guard(
        self,
        t_s: float,
        commands: Sequence[Twist],
        scans: Sequence[LidarScan] | None,
        sonar: Sequence[SonarReading] | None,
    ) -> tuple[list[Twist], list[MonitorEvent]]:
        """Every robot's command limited by its own sensing at t_s (s), and the interventions
        that started or ended this tick. commands, scans, sonar: per robot, robot_0 first."""
        p = self.params
        out: list[Twist] = []
        events: list[MonitorEvent] = []
        for k, cmd in enumerate(commands):
            points, n_lidar, transducers = self._points(
                None if scans is None else scans[k],
                None if sonar is None else sonar[k],
                reach(cmd, self.footprint, p),
            )
            d = limit_command(cmd, points, self.footprint, p)
            out.append(d.command)
            self.memories[k], change = intervention_step(self.memories[k], d, t_s, p.release_s)
            if change == "start":
                cause = self._cause(points, n_lidar, transducers, d)
                details = {
                    **cause,
                    "scale": d.scale,
                    "command_before": _twist(cmd),
                    "command_after": _twist(d.command),
                }
                self._first[k] = details
                what = "stopped" if d.scale == 0.0 else f"slowed to {d.scale:.0%}"
                reason = (
                    f"{what}: {cause['sensor']} return {cause['clearance_m']:.2f} m from the "
                    f"body at {math.degrees(cause['bearing_rad']):.0f} deg"
                )
                events.append(MonitorEvent(k, SAFETY_START, reason, details, "WARNING"))
            elif change == "end":
                m = self.memories[k]
                details = {
                    "duration_s": m.last_s - m.since_s,
                    "min_scale": m.min_scale,
                    "started_by": self._first[k].get("sensor"),
                }
                reason = f"released after {details['duration_s']:.2f} s"
                events.append(MonitorEvent(k, SAFETY_END, reason, details))
        return out, events
