"""Path following along a straight segment, (11)-(12) of the paper with paper notes 10-12.

Every pose here is in the loss frame {T} (the follower's ``base_link`` frozen at the loss
instant, paper note 13): metres and radians. The virtual target moves along the segment; {V} is
the frame attached to it (x along the path, y to its left).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from snakeform.agents.params import FollowerParams
from snakeform.types import Pose2D, Twist, wrap_angle


def _sinc(x: float) -> float:
    """sin(x)/x with sinc(0) = 1; the series keeps full precision near 0."""
    if abs(x) < 1e-4:
        return 1.0 - x * x / 6.0
    return math.sin(x) / x


@dataclass(frozen=True, slots=True)
class PathFollowingTerms:
    """Everything (11)-(12) computes at one instant, for the command and the log.

    vx, vy: the follower's position in the target frame {V}, m. vtheta: its heading in {V},
    wrapped to (-pi, pi], rad. delta: the approach angle -theta_delta tanh(beta_delta vy), rad.
    delta_dot: its rate, rad/s. ratio: (sin vtheta - sin delta)/(vtheta - delta) (paper note 12).
    command: Twist(v_follow, omega_F,p), m/s and rad/s, ``base_link``. l_dot: the virtual
    target's speed along the path (11) with paper note 10, m/s.
    """

    vx: float
    vy: float
    vtheta: float
    delta: float
    delta_dot: float
    ratio: float
    command: Twist
    l_dot: float


def path_following_terms(
    pose: Pose2D, target: Pose2D, p: FollowerParams, speed: float | None = None
) -> PathFollowingTerms:
    """The path-following law (12) and the target rate (11), with all intermediate terms.

    pose: the follower in {T}; target: the virtual target in {T}, its theta the path heading.
    speed: v, m/s; None for the paper's constant v_follow (paper note 14); the trail mode
    (snakeform.agents.trail) gives its own. With e = wrap(vtheta - delta):

        v      = v_follow (or speed)
        omega  = delta_dot - gamma tanh(vy)(1 - tanh^2(vy)) v ratio - k2 tanh(e)
        l_dot  = v cos(vtheta) + k1 vx                                      (paper note 10)

    delta_dot = -theta_delta beta_delta (1 - tanh^2(beta_delta vy)) v sin(vtheta) uses the error
    dynamics vy_dot = v sin(vtheta). ratio = cos(delta + e/2) sinc(e/2) (paper note 12): it equals
    cos((vtheta + delta)/2) sinc((vtheta - delta)/2) when |vtheta - delta| <= pi, is 1-bounded,
    has no 0/0 at vtheta = delta, and for any wrap satisfies ratio * e = sin(vtheta) -
    sin(delta) exactly, which is what the Lyapunov argument of Theorem 2 needs. (Using the
    unwrapped mean (vtheta + delta)/2 with a wrapped difference would flip the sign of the cosine
    whenever vtheta - delta crosses +/-pi.)
    """
    in_v = target.relative(pose)
    vx, vy, vtheta = in_v.x, in_v.y, in_v.theta
    v = p.v_follow if speed is None else speed
    tb = math.tanh(p.beta_delta * vy)
    delta = -p.theta_delta * tb
    delta_dot = -p.theta_delta * p.beta_delta * (1.0 - tb * tb) * v * math.sin(vtheta)
    e = wrap_angle(vtheta - delta)
    ratio = math.cos(delta + 0.5 * e) * _sinc(0.5 * e)
    ty = math.tanh(vy)
    omega = delta_dot - p.gamma * ty * (1.0 - ty * ty) * v * ratio - p.k2 * math.tanh(e)
    l_dot = v * math.cos(vtheta) + p.k1 * vx
    return PathFollowingTerms(vx, vy, vtheta, delta, delta_dot, ratio, Twist(v, omega), l_dot)


def path_following_command(pose: Pose2D, target: Pose2D, p: FollowerParams) -> tuple[Twist, float]:
    """(command, l_dot) of :func:`path_following_terms`: Twist in ``base_link`` (m/s, rad/s)
    before saturation, and the virtual target's rate along the path, m/s.

    With parameters satisfying (13), |omega| <= k2 + theta_delta beta_delta v_follow +
    2 sqrt(3)/9 gamma v_follow <= omega_max.
    """
    t = path_following_terms(pose, target, p)
    return t.command, t.l_dot


@dataclass(frozen=True, slots=True)
class StraightPath:
    """A straight segment in {T}, parameterised by arc length l in [0, length] (m).

    start_x, start_y: the start point, m. goal_x, goal_y: the end point, m. heading: the
    segment's direction, rad (the goal bearing seen from the start). length: m. Build it with
    :meth:`between`, which keeps the four consistent.
    """

    start_x: float
    start_y: float
    goal_x: float
    goal_y: float
    heading: float
    length: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.length) and self.length >= 0.0):
            raise ValueError(f"StraightPath.length must be finite and >= 0, got {self.length}")

    @classmethod
    def between(
        cls,
        start_x: float,
        start_y: float,
        goal_x: float,
        goal_y: float,
        degenerate_heading: float = 0.0,
    ) -> StraightPath:
        """The segment from (start_x, start_y) to (goal_x, goal_y), m, in {T}.

        Its heading is atan2 of the difference; when the points coincide the length is 0 and
        the heading is degenerate_heading (rad).
        """
        dx = goal_x - start_x
        dy = goal_y - start_y
        length = math.hypot(dx, dy)
        heading = math.atan2(dy, dx) if length > 0.0 else wrap_angle(degenerate_heading)
        return cls(start_x, start_y, goal_x, goal_y, heading, length)

    def clamp(self, l: float) -> float:  # noqa: E741
        """l (m) clamped to [0, length]."""
        return 0.0 if l < 0.0 else (self.length if l > self.length else l)

    def point_at(self, l: float) -> Pose2D:  # noqa: E741
        """The virtual target at arc length l (m, clamped to [0, length]): position on the
        segment and theta = the segment's heading."""
        l = self.clamp(l)  # noqa: E741
        return Pose2D(
            self.start_x + l * math.cos(self.heading),
            self.start_y + l * math.sin(self.heading),
            self.heading,
        )

    def progress(self, x: float, y: float) -> float:
        """The projection of the point (x, y) (m, {T}) on the segment's line, measured from the
        start along the heading, m (negative behind the start, > length past the goal)."""
        return (x - self.start_x) * math.cos(self.heading) + (y - self.start_y) * math.sin(
            self.heading
        )
