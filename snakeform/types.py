"""Typed values exchanged between snakeform's modules.

Units are SI throughout (metres, seconds, radians, kilograms). Frames follow REP-103 and REP-105:
x forward, y left, z up; ``world`` is the fixed frame, ``robot_K/odom`` is robot K's odometry
frame (its pose at t = 0) and ``robot_K/base_link`` is its body frame, centred on the chassis at
the wheel-axle midpoint, on the floor plane's projection.

Everything here is plain data: no PyBullet, no behaviour beyond trivial conversions.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np

from snakeform.fastinit import fast_init


def wrap_angle(a: float) -> float:
    """Wrap an angle in radians to (-pi, pi]."""
    w = math.remainder(a, math.tau)
    return math.pi if w == -math.pi else w


def segment_distance(
    p: tuple[float, float], a: tuple[float, float], b: tuple[float, float]
) -> float:
    """Distance (m) from the point p to the segment from a to b (points in one frame, m; a
    segment of zero length is its point)."""
    dx, dy = b[0] - a[0], b[1] - a[1]
    ll = dx * dx + dy * dy
    u = 0.0 if ll == 0.0 else min(1.0, max(0.0, ((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / ll))
    return math.hypot(a[0] + u * dx - p[0], a[1] + u * dy - p[1])


def quaternion_yaw(x: float, y: float, z: float, w: float) -> float:
    """The yaw (rad, about z; (-pi, pi]) of the unit quaternion (x, y, z, w)."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def yaw_quaternion(theta: float) -> tuple[float, float, float, float]:
    """The unit quaternion (x, y, z, w) of a rotation by ``theta`` rad about z."""
    half = 0.5 * theta
    return (0.0, 0.0, math.sin(half), math.cos(half))


@fast_init
@dataclass(frozen=True, slots=True)
class Twist:
    """A planar velocity command or measurement in the body frame ``robot_K/base_link``.

    v: forward speed, m/s (x of base_link). omega: yaw rate, rad/s (about z, counter-clockwise).
    """

    v: float
    omega: float

    def as_dict(self) -> dict[str, float]:
        """``{"v": m/s, "omega": rad/s}``, as the logs write a twist (snakeform.Twist)."""
        return {"v": float(self.v), "omega": float(self.omega)}


@fast_init
@dataclass(frozen=True, slots=True)
class Pose2D:
    """A planar pose: position (x, y) in metres and heading theta in radians, in a frame the
    caller names (``world``, ``robot_K/odom`` or the frozen loss frame {T})."""

    x: float
    y: float
    theta: float

    def compose(self, other: Pose2D) -> Pose2D:
        """self * other: ``other`` expressed in self's frame, returned in self's parent frame."""
        c, s = math.cos(self.theta), math.sin(self.theta)
        return Pose2D(
            self.x + c * other.x - s * other.y,
            self.y + s * other.x + c * other.y,
            wrap_angle(self.theta + other.theta),
        )

    def inverse(self) -> Pose2D:
        c, s = math.cos(self.theta), math.sin(self.theta)
        return Pose2D(-c * self.x - s * self.y, s * self.x - c * self.y, wrap_angle(-self.theta))

    def relative(self, other: Pose2D) -> Pose2D:
        """``other`` (in the same parent frame as self) expressed in self's frame: the offset
        rotated by -theta, which rounds better than composing the inverse."""
        c, s = math.cos(self.theta), math.sin(self.theta)
        dx, dy = other.x - self.x, other.y - self.y
        return Pose2D(c * dx + s * dy, -s * dx + c * dy, wrap_angle(other.theta - self.theta))


@fast_init
@dataclass(frozen=True, slots=True)
class RobotState:
    """Ground truth of one robot at one instant, read from the physics session.

    pose: in ``world``. twist: body-frame forward speed (m/s) and yaw rate (rad/s).
    Ground truth feeds the sensor models and the log, never a controller.
    """

    pose: Pose2D
    twist: Twist


class DetectionReason(enum.StrEnum):
    """Why the camera did or did not report its target."""

    OK = "ok"
    OUT_OF_RANGE = "out_of_range"
    OUT_OF_FOV = "out_of_fov"
    OCCLUDED = "occluded"
    DROPOUT = "dropout"
    BLUR = "blur"
    LIGHT = "light"


@fast_init
@dataclass(frozen=True, slots=True)
class Detection:
    """What the follower's camera reports about its predecessor at one frame.

    rho (m) and alpha (rad) are the paper's (2): distance between the robots' reference points
    and the predecessor's bearing in the follower's ``base_link``. heading (rad) is the
    predecessor's heading relative to the follower's, theta_L - theta_F, wrapped. When not
    visible, rho, alpha and heading are None. The ``true_*`` fields are the noise-free values,
    kept for the log only.
    """

    visible: bool
    reason: DetectionReason
    rho: float | None
    alpha: float | None
    heading: float | None
    true_rho: float
    true_alpha: float
    true_heading: float


@fast_init
@dataclass(frozen=True, slots=True)
class LidarScan:
    """One planar lidar scan in the lidar's frame (``robot_K/laser``, parallel to base_link).

    ranges[i] (m) is the range along angle_min + i * angle_increment (rad). A beam that met
    nothing inside [range_min, range_max] reads range_max and has hit[i] False. body_ids[i] is
    the PyBullet body struck (-1 for a miss): ground truth for evaluation and masking only.
    """

    stamp_s: float
    angle_min: float
    angle_increment: float
    range_min: float
    range_max: float
    ranges: np.ndarray
    hit: np.ndarray
    body_ids: np.ndarray = field(repr=False)


@fast_init
@dataclass(frozen=True, slots=True)
class SonarReading:
    """One ping of a robot's sonar rings (:mod:`snakeform.sensors.sonar`), per transducer.

    ranges[i] (m): transducer i's echo, measured from the transducer along its bearing; a
    transducer that heard nothing inside [range_min, range_max] reads range_max and has hit[i]
    False. stamp_s (s): when the rings pinged.
    """

    stamp_s: float
    ranges: np.ndarray
    hit: np.ndarray


@fast_init
@dataclass(frozen=True, slots=True)
class Obstacle:
    """The nearest obstacle return in the robot's ``base_link``, measured from its centre.

    rho_o (m) is math.inf when nothing is within range; alpha_o (rad) is then 0.
    """

    rho_o: float
    alpha_o: float


NO_OBSTACLE = Obstacle(math.inf, 0.0)


@fast_init
@dataclass(frozen=True, slots=True)
class Measurement:
    """Everything a follower's controller may know at one control tick, in its own frames.

    t_s: simulated time, s. detection: the camera's report of the predecessor (or None when no
    new frame arrived this tick). obstacle: the nearest lidar return after masking the detected
    predecessor. odom: the pose in ``robot_K/odom`` from wheel odometry. front: the least
    distance (m) from the centre to a return in the robot's lane ahead (x > 0, |y| within its
    footprint radius, ``base_link``), nothing masked; math.inf when there is none or no lidar.
    """

    t_s: float
    detection: Detection | None
    obstacle: Obstacle
    odom: Pose2D
    front: float = math.inf
