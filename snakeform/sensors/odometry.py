"""Wheel odometry with slip noise and heading drift, in ``robot_K/odom``.

``robot_K/odom`` is the robot's start pose frame: the odometry starts at ``initial`` (the origin
by default) and integrates the wheel speeds. It is the only pose the leader-loss strategy may use
(paper note 13). In dynamic mode the wheel speeds come from the joint states, so the real
skid-steer slip already shows, and by default their difference is the gyro's (the body's yaw
rate through B_eff, ``drive.gyro_odometry``, paper note 76); in kinematic mode they are the
commanded ones and the noise here stands for the slip.

Per step of length ds = r (w_l + w_r) / 2 dt and turn dtheta = r (w_r - w_l) / B_eff dt, the
odometry integrates

- ds' = ds + slip_sigma sqrt(|ds|) n1,
- dtheta' = dtheta + heading_drift |ds| + heading_sigma sqrt(|ds|) n2 + yaw_rate_bias dt,

with n1, n2 standard normals from the robot's generator, along the arc (midpoint heading). The
distance error's standard deviation therefore grows like slip_sigma sqrt(distance), the heading
error's random part like heading_sigma sqrt(distance), and its systematic part is
heading_drift per metre travelled (plus yaw_rate_bias per second).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated, ClassVar

import annotated_types as at
import numpy as np

from snakeform.ranges import MAX_RATE, NoiseAngle
from snakeform.sensors.clock import CheckedConfig
from snakeform.types import Pose2D, wrap_angle


@dataclass(frozen=True, slots=True)
class OdometryConfig(CheckedConfig):
    """Wheel odometry noise.

    slip_sigma (m / sqrt(m)): standard deviation of the distance error after 1 m travelled.
    heading_sigma (rad / sqrt(m); YAML ``heading_sigma_deg``, degrees per sqrt(m)): of the
    heading's random walk after 1 m. heading_drift (rad/m; YAML ``heading_drift_deg``, degrees
    per metre): the systematic heading error per metre travelled (signed, counter-clockwise
    positive). yaw_rate_bias (rad/s; YAML ``yaw_rate_bias_deg``): a constant heading rate error,
    accrued even at rest, as with a gyro-fused heading. noise: False gives exact integration.
    """

    slip_sigma: Annotated[float, at.Interval(ge=0, le=1)] = 0.01
    heading_sigma: NoiseAngle = math.radians(0.5)
    heading_drift: Annotated[float, at.Interval(ge=-1, le=1)] = math.radians(0.2)
    yaw_rate_bias: Annotated[float, at.Interval(ge=-MAX_RATE, le=MAX_RATE)] = 0.0
    noise: bool = True

    ANGLE_FIELDS: ClassVar[frozenset[str]] = frozenset(
        {"heading_sigma", "heading_drift", "yaw_rate_bias"}
    )


class WheelOdometry:
    """Dead reckoning from the wheel speeds of one skid-steer robot.

    wheel_radius (m), effective_track (m): the drive's geometry (the effective track of
    ``DriveParams``, the same that turned commands into wheel speeds). rng: the robot's odometry
    generator. initial: the starting pose in ``robot_K/odom``.
    """

    def __init__(
        self,
        cfg: OdometryConfig,
        wheel_radius: float,
        effective_track: float,
        rng: np.random.Generator,
        initial: Pose2D = Pose2D(0.0, 0.0, 0.0),  # noqa: B008 - Pose2D is frozen
    ):
        if not wheel_radius > 0:
            raise ValueError(f"wheel_radius: must be > 0, got {wheel_radius}")
        if not effective_track > 0:
            raise ValueError(f"effective_track: must be > 0, got {effective_track}")
        self.cfg = cfg
        self.wheel_radius = float(wheel_radius)
        self.effective_track = float(effective_track)
        self.rng = rng
        self._x, self._y, self._theta = initial.x, initial.y, initial.theta
        self._distance = 0.0

    @property
    def pose(self) -> Pose2D:
        """The current estimate in ``robot_K/odom``."""
        return Pose2D(self._x, self._y, wrap_angle(self._theta))

    @property
    def distance_travelled(self) -> float:
        """Path length (m) integrated so far, from the wheel speeds (noise-free)."""
        return self._distance

    def update(self, wheel_left_rad_s: float, wheel_right_rad_s: float, dt: float) -> Pose2D:
        """Integrate the mean left and right wheel speeds (rad/s) held over dt (s); return the
        new pose in ``robot_K/odom``."""
        cfg = self.cfg
        r = self.wheel_radius
        ds = 0.5 * r * (wheel_left_rad_s + wheel_right_rad_s) * dt
        dth = r * (wheel_right_rad_s - wheel_left_rad_s) / self.effective_track * dt
        step = abs(ds)
        self._distance += step
        if cfg.noise:
            n1, n2 = self.rng.standard_normal(2)
            root = math.sqrt(step)
            ds += cfg.slip_sigma * root * float(n1)
            dth += (
                cfg.heading_drift * step
                + cfg.heading_sigma * root * float(n2)
                + cfg.yaw_rate_bias * dt
            )
        mid = self._theta + 0.5 * dth
        if abs(dth) < 1e-9:
            chord = ds
        else:  # exact arc: chord = 2 R sin(dth / 2), R = ds / dth
            chord = ds * math.sin(0.5 * dth) / (0.5 * dth)
        self._x += chord * math.cos(mid)
        self._y += chord * math.sin(mid)
        self._theta = wrap_angle(self._theta + dth)
        return self.pose
