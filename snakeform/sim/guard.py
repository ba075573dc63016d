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
from snakeform.measurement import BeamGrid, scan_points
from snakeform.sensors import kernels
from snakeform.sensors.sonar import SONAR_MOUNTS, echo_grid, echo_trig
from snakeform.tick import MonitorEvent
from snakeform.types import LidarScan, SonarReading, Twist

# m: the farthest a sonar transducer sits from the robot's centre.
SONAR_OFFSET = max(math.hypot(x, y) for x, y, _ in SONAR_MOUNTS)
_EMPTY_POINTS = np.empty((0, 2))
_NO_TRANSDUCERS = np.empty(0, np.int64)
SAFETY_START = "safety_intervened"
SAFETY_END = "safety_released"


def _split(n, rows, px, py, hit, within, tags=None):
    """Per robot k of n, its points (P, 2) among (px[j], py[j]) (row j for robot rows[j]) that
    hit and lie within within[k] (m) of the centre (by np.hypot, as the monitor tests them),
    in row order; with tags (same shape as px), (points, their tags) instead."""
    w = within[rows][:, None]
    # A cheap squared test first, a hair wide, then the monitor's own on the few left.
    j, i = np.nonzero(hit & (px * px + py * py <= w * w * (1.0 + 1e-9)))
    x, y = px[j, i], py[j, i]
    keep = np.hypot(x, y) <= within[rows[j]]
    j, i, x, y = j[keep], i[keep], x[keep], y[keep]
    bounds = np.searchsorted(j, np.arange(len(rows) + 1)).tolist()
    pts = np.stack([x, y], axis=1)
    if tags is None:
        out: list = [_EMPTY_POINTS] * n
        for r, k in enumerate(rows.tolist()):
            out[k] = pts[bounds[r] : bounds[r + 1]]
        return out
    tag = tags[j, i]
    out = [(_EMPTY_POINTS, _NO_TRANSDUCERS)] * n
    for r, k in enumerate(rows.tolist()):
        out[k] = (pts[bounds[r] : bounds[r + 1]], tag[bounds[r] : bounds[r + 1]])
    return out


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
        mx, my, c, s = echo_trig(sonar_cone)
        self._echo_trig = (mx.ravel().copy(), my.ravel().copy(), c, s)
        self.memories = [SafetyMemory() for _ in range(n_robots)]
        self._first: list[dict] = [{} for _ in range(n_robots)]

    def _points(
        self,
        scans: Sequence[LidarScan] | None,
        sonar: Sequence[SonarReading] | None,
        within: np.ndarray,
        grid: BeamGrid | None,
    ) -> list[tuple[np.ndarray, int, np.ndarray]]:
        """Per robot k, (points (P, 2) in base_link, how many of them come first from the lidar,
        the sonar transducer of each of the rest): its returns that lie within within[k] (m)
        of its centre, the monitor's reach, in the order the monitor would meet them among all
        its returns (the lidar's in beam order, then the sonar's echoes by transducer, each as
        :func:`~snakeform.sensors.sonar.echo_grid` spreads it). The monitor drops every
        farther point itself, by the same test, so it decides the same on these."""
        n = len(within)
        kernel = kernels.loaded()
        if kernel is not None and (scans is None or grid is not None):
            return self._points_compiled(kernel, scans, sonar, within, grid)
        lidar = self._lidar_near(scans, within, grid) if scans is not None else None
        echoes = self._sonar_near(sonar, within) if sonar is not None else None
        out = []
        for k in range(n):
            lp = _EMPTY_POINTS if lidar is None else lidar[k]
            if echoes is None or not len(echoes[k][0]):
                out.append((lp, len(lp), _NO_TRANSDUCERS))
            else:
                sp, transducers = echoes[k]
                pts = np.concatenate([lp, sp]) if len(lp) else sp
                out.append((pts, len(lp), transducers))
        return out

    def _points_compiled(self, kernel, scans, sonar, within, grid):
        """:meth:`_points` in one compiled pass (the same points, in the same order)."""
        n = len(within)
        if scans is None:
            px = py = np.zeros((n, 0))
            hit = np.zeros((n, 0), bool)
        else:
            px, py, hit = grid.px, grid.py, grid.hit
        if sonar is None:
            sr, shit = np.zeros((n, 0)), np.zeros((n, 0), bool)
        else:
            sr = np.array([r.ranges for r in sonar], float)
            shit = np.array([r.hit for r in sonar], bool)
        mx, my, c, s = self._echo_trig
        pts, bounds, lidar, idx = kernel.near_returns(px, py, hit, sr, shit, mx, my, c, s, within)
        bounds, lidar = bounds.tolist(), lidar.tolist()
        return [
            (pts[lo:hi], nl, idx[lo + nl : hi]) if hi > lo else (_EMPTY_POINTS, 0, _NO_TRANSDUCERS)
            for lo, hi, nl in zip(bounds[:-1], bounds[1:], lidar, strict=True)
        ]

    def _lidar_near(
        self, scans: Sequence[LidarScan], within: np.ndarray, grid: BeamGrid | None
    ) -> list[np.ndarray]:
        """Each scan's hit returns within within[k] (m) of the centre, base_link, beam order."""
        gate = within + self._laser_offset  # nearer returns than this cannot lie within reach
        if grid is None:  # scans of different beams: one by one
            out = []
            for scan, w, g in zip(scans, within, gate, strict=True):
                if scan.ranges.min() > g:
                    out.append(_EMPTY_POINTS)
                    continue
                x, y = scan_points(scan, self.laser_xy)
                out.append(np.stack([x, y], axis=1)[np.hypot(x, y) <= w])
            return out
        rows = np.flatnonzero(np.array([s.ranges.min() for s in scans]) <= gate)
        return _split(len(scans), rows, grid.px[rows], grid.py[rows], grid.hit[rows], within)

    def _sonar_near(
        self, sonar: Sequence[SonarReading], within: np.ndarray
    ) -> list[tuple[np.ndarray, np.ndarray]]:
        """Each reading's echo points within within[k] (m) of the centre and their transducers
        (:func:`~snakeform.sensors.sonar.echo_grid`'s points and order)."""
        gate = within + SONAR_OFFSET
        rows = np.flatnonzero(np.array([r.ranges.min() for r in sonar]) <= gate)
        if not len(rows):
            return [(_EMPTY_POINTS, _NO_TRANSDUCERS)] * len(sonar)
        ranges = np.array([sonar[k].ranges for k in rows])
        hit = np.array([sonar[k].hit for k in rows])
        x, y, flags, transducer = echo_grid(ranges, hit, self.sonar_cone)
        return _split(len(sonar), rows, x, y, flags, within, transducer)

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
        grid: BeamGrid | None = None,
    ) -> tuple[list[Twist], list[MonitorEvent]]:
        """Every robot's command limited by its own sensing at t_s (s), and the interventions
        that started or ended this tick. commands, scans, sonar: per robot, robot_0 first.
        grid: :func:`~snakeform.measurement.beam_grid` of the scans, when the caller has it."""
        p = self.params
        out: list[Twist] = []
        events: list[MonitorEvent] = []
        within = np.array([reach(cmd, self.footprint, p) for cmd in commands])
        sensed = self._points(scans, sonar, within, grid)
        for k, (cmd, sense) in enumerate(zip(commands, sensed, strict=True)):
            points, n_lidar, transducers = sense
            d = limit_command(cmd, points, self.footprint, p)
            out.append(d.command)
            self.memories[k], change = intervention_step(self.memories[k], d, t_s, p.release_s)
            if change == "start":
                cause = self._cause(points, n_lidar, transducers, d)
                details = {
                    **cause,
                    "scale": d.scale,
                    "command_before": cmd.as_dict(),
                    "command_after": d.command.as_dict(),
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
