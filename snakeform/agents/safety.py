"""The collision monitor: the last safety layer under every controller (docs/safety.md).

In the spirit of ROS 2 Nav2's collision_monitor, on a robot's own sensing only. Given the
command (v, omega) a controller chose, the robot's footprint rectangle and the points it sensed
this tick (lidar returns and sonar echoes, in ``base_link``, m), :func:`limit_command` predicts
the footprint's motion under the command, as the exact unicycle arc, over the horizon
``time_before_collision`` (s) in steps of ``simulation_time_step`` (s). The motion is
*blocked* at the first instant the least clearance between the moving footprint and the points
falls below ``stop_distance`` (m), or, when something is already nearer than that, below the
least clearance now: motion that keeps or increases the clearance of what is already close
stays allowed (a robot backs out of a tight spot, drives along a wall it is close to, and turns
in place when nothing lies in the swept footprint).

With t_c the time of the first block at the commanded speed, the command is scaled by
s = t_c / time_before_collision when s < 1 (Nav2's "approach": the robot arrives at the stop
distance no sooner than the horizon, and slows smoothly as it closes), and stopped (s = 0) when
the very first step blocks (Nav2's "stop"). Scaling v and omega together keeps the path: the
monitor slows a motion down, never steers it. Reversing is checked like driving forwards; what
the robot can see behind itself is what its sensors give (the lidar is blind in its rear 90
degrees; the rear sonar ring covers them).

Pure: plain numbers and numpy in, a frozen value out; no simulator import.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated

import annotated_types as at
import numpy as np

from snakeform.fastinit import fast_init
from snakeform.ranges import NonNegativeSeconds
from snakeform.types import Twist

# m: a point already nearer than stop_distance blocks only motion that brings it this much
# nearer; below the lidar's and the sonar's noise, so a still robot's jitter never blocks.
CLOSING_TOLERANCE = 0.002
MIN_MOTION = 1e-6  # m/s and rad/s: a command smaller than this is no motion to check


@dataclass(frozen=True, slots=True)
class SafetyParams:
    """The collision monitor's settings (YAML ``safety:``; ``safety: off`` turns it off).

    enabled: run the monitor (False: every command passes untouched, the paper's literal
    behaviour). stop_distance (m): the clearance between the footprint and anything sensed
    that no commanded motion may reduce it below. time_before_collision (s): the prediction
    horizon and the approach time: the command is scaled so that the stop distance is reached
    no sooner than this. simulation_time_step (s): the prediction's step. release_s (s): an
    intervention ends (its end event) once the command has passed untouched this long.
    """

    enabled: bool = True
    stop_distance: Annotated[float, at.Ge(0), at.Le(1.0)] = 0.12
    time_before_collision: Annotated[float, at.Gt(0), at.Le(5.0)] = 0.6
    simulation_time_step: Annotated[float, at.Gt(0), at.Le(0.5)] = 0.05
    release_s: NonNegativeSeconds = 0.3

    def validate(self) -> None:
        if self.simulation_time_step > self.time_before_collision:
            raise ValueError(
                "simulation_time_step: must be <= time_before_collision "
                f"({self.time_before_collision:g} s), got {self.simulation_time_step:g}"
            )


@fast_init
@dataclass(frozen=True, slots=True)
class SafetyDecision:
    """What the monitor made of one command.

    command: the command to drive (the input scaled by ``scale``, 0 <= scale <= 1; 1: passed
    untouched). time_to_collision (s): when the input command would first bring a point within
    its blocking clearance (inf: not within the horizon). cause: the index of that point in the
    points given (-1: none); cause_clearance (m): its clearance from the footprint now.
    """

    command: Twist
    scale: float
    time_to_collision: float
    cause: int
    cause_clearance: float

    @property
    def limited(self) -> bool:
        return self.scale < 1.0


def _pass(cmd: Twist) -> SafetyDecision:
    return SafetyDecision(cmd, 1.0, math.inf, -1, math.inf)


def clearance(x: np.ndarray, y: np.ndarray, rect: tuple[float, float, float, float]) -> np.ndarray:
    """Signed distance (m) of points (x, y) from the rectangle rect = (x_min, x_max, y_min,
    y_max), same frame: positive outside (Euclidean distance), negative inside."""
    x0, x1, y0, y1 = rect
    dx = np.maximum(x0 - x, x - x1)
    dy = np.maximum(y0 - y, y - y1)
    outside = np.hypot(np.maximum(dx, 0.0), np.maximum(dy, 0.0))
    return np.where((dx > 0) | (dy > 0), outside, np.maximum(dx, dy))


def arc_poses(v: float, omega: float, t: np.ndarray) -> tuple[np.ndarray, ...]:
    """The unicycle's poses (x, y m, theta rad; in its frame at t = 0) after times t (s) under
    the constant command (v m/s, omega rad/s)."""
    th = omega * t
    if abs(omega) < 1e-9:
        return v * t, np.zeros_like(t), th
    return v / omega * np.sin(th), v / omega * (1.0 - np.cos(th)), th


def reach(cmd: Twist, footprint: tuple[float, float, float, float], params: SafetyParams) -> float:
    """How far from the robot's centre (m) a point can matter to :func:`limit_command` for cmd:
    the footprint's farthest corner, the stop distance and the travel over the horizon."""
    x0, x1, y0, y1 = footprint
    corner = math.hypot(max(-x0, x1), max(-y0, y1))
    return corner + params.stop_distance + abs(cmd.v) * params.time_before_collision + 1e-9


def limit_command(
    cmd: Twist,
    points: np.ndarray,
    footprint: tuple[float, float, float, float],
    params: SafetyParams,
) -> SafetyDecision:
    """The command limited so that its motion keeps the footprint clear of the points.

    cmd: the controller's command (``base_link``: v m/s forward, omega rad/s left). points:
    (P, 2) what the robot sensed, in ``base_link`` (m). footprint: the body's rectangle
    (x_min, x_max, y_min, y_max) in ``base_link`` (m). See the module's docstring for the rule.
    """
    if not params.enabled or len(points) == 0:
        return _pass(cmd)
    v, w = cmd.v, cmd.omega
    if abs(v) < MIN_MOTION and abs(w) < MIN_MOTION:
        return _pass(cmd)
    horizon, dt = params.time_before_collision, params.simulation_time_step
    stop = params.stop_distance
    pts = np.asarray(points, float)
    near = np.flatnonzero(np.hypot(pts[:, 0], pts[:, 1]) <= reach(cmd, footprint, params))
    if near.size == 0:
        return _pass(cmd)
    px, py = pts[near, 0], pts[near, 1]
    d0 = clearance(px, py, footprint)
    threshold = min(stop, float(d0.min()) - CLOSING_TOLERANCE)
    steps = max(1, math.ceil(horizon / dt - 1e-9))
    t = dt * np.arange(1, steps + 1)
    fx, fy, fth = arc_poses(v, w, t)
    c, s = np.cos(fth)[:, None], np.sin(fth)[:, None]
    rx, ry = px[None, :] - fx[:, None], py[None, :] - fy[:, None]
    margin = clearance(c * rx + s * ry, -s * rx + c * ry, footprint) - threshold
    worst = margin.min(axis=1)
    blocked = np.flatnonzero(worst < 0)
    if blocked.size == 0:
        return _pass(cmd)
    j = int(blocked[0])
    cause = int(np.argmin(margin[j]))
    prev = float(d0.min()) - threshold if j == 0 else float(worst[j - 1])
    t_prev = 0.0 if j == 0 else float(t[j - 1])
    # Linear between the last clear step and the first blocked one.
    t_c = t_prev + dt * prev / (prev - float(worst[j])) if prev > 0 else t_prev
    scale = min(1.0, max(0.0, t_c / horizon))
    if d0[cause] < stop:  # already inside the stop band and closing on it: Nav2's "stop"
        scale = 0.0
    return SafetyDecision(
        Twist(v * scale, w * scale), scale, t_c, int(near[cause]), float(d0[cause])
    )


@dataclass(frozen=True, slots=True)
class SafetyMemory:
    """A robot's intervention state: active since since_s (s), last limited at last_s (s), the
    least scale applied since it began."""

    active: bool = False
    since_s: float = 0.0
    last_s: float = -math.inf
    min_scale: float = 1.0


def intervention_step(
    memory: SafetyMemory, decision: SafetyDecision, t_s: float, release_s: float
) -> tuple[SafetyMemory, str | None]:
    """Advance the intervention state by one tick at t_s (s): the new memory and the event that
    happened (``"start"``, ``"end"`` or None). An intervention starts with the first limited
    command and ends once commands have passed untouched for release_s (s)."""
    if decision.limited:
        if not memory.active:
            return SafetyMemory(True, t_s, t_s, decision.scale), "start"
        return SafetyMemory(True, memory.since_s, t_s, min(memory.min_scale, decision.scale)), None
    if memory.active and t_s - memory.last_s >= release_s - 1e-9:
        return SafetyMemory(False, memory.since_s, memory.last_s, memory.min_scale), "end"
    return memory, None
