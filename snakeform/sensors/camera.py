"""The follower's stereo camera as a visibility model of the robot ahead.

No images are rendered: each frame decides whether the predecessor is detected, and if so what
the detector reports, from the true states and a few line-of-sight rays.

Defaults follow the paper's follower camera, a Stereolabs ZED at 720p: baseline 120 mm, focal
length about 700 px, 30 frames/s, depth used from 0.5 m, with the paper's limits on distance
(d_max = rho_max = 3 m) and bearing (+/-35 degrees, inside the ZED's 90 degree horizontal field
of view). Stereo depth error grows with the square of the depth:
sigma_Z = Z^2 * sigma_disparity / (focal_px * baseline), with a sub-pixel matching error
sigma_disparity = 0.1 px (2.7 mm at 1.5 m, 10.7 mm at 3 m).

Frames and reference points. The camera frame is parallel to ``base_link`` at the mount offset
``RobotGeometry.camera``. The camera measures range and bearing from itself to the target's
centre; noise is added there; the result is carried back to the follower's reference point, so
that the reported ``rho`` and ``alpha`` are the paper's (2) between the robots' reference points
(base_link origins) in the follower's ``base_link``. ``heading`` is theta_L - theta_F, wrapped.

Scheduling. The camera has its own clock: frame instants k / rate_hz, k = 0, 1, ... A call of
:meth:`Camera.observe` at time t returns a frame when the clock has reached a new instant since
the last frame (the first call always does) and None otherwise; with 30 Hz frames and a 0.03 s
control tick that is 30 frames in every 34 ticks, on a fixed, deterministic pattern. The frame
is taken at the tick's instant (the states passed in).

Order of the checks in one frame, and the reason reported for the first that fails:

1. ``out_of_range``: the true range from the camera to the target's centre outside
   [d_min, d_max];
2. ``out_of_fov``: the bearing from the camera outside [-half_fov, half_fov];
3. ``occluded``: rays from the camera to ``los_samples`` points of the target's body (its centre
   at deck height, then the corners of its chassis, then of its upper body); a ray counts as
   clear when the first body it meets is the target, or when nothing lies between the camera
   and the point. Fewer than ``los_min_fraction`` clear: occluded. Any other body, another
   robot or the follower's own sensor housing included, occludes. The rays start
   :data:`LOS_START` from the camera. With the ``planar`` lidar backend the same rays are cast
   in the planar scene instead (:mod:`snakeform.sensors.planar`): projected on the floor plane,
   against the world's outlines and the other robots' cross-sections at the scan height,
   every obstacle counting as tall enough to block them and the follower's own body never;
4. ``dropout``: a Gilbert-Elliott two-state Markov chain in its bad state;
5. ``blur``: the blur failure process misses (:mod:`snakeform.sensors.detection_faults`: bursts
   at the probability p_blur set by the follower's yaw rate and the target's bearing rate,
   d alpha / dt from the true states through the paper's (3));
6. ``light``: the light failure process misses (bursts at a probability set by the light-zone
   factor at the follower's position and the range to the target).

Blackouts. ``CameraConfig.blackouts`` lists scheduled windows [t_start_s, t_end_s) of
simulated time in which the camera is blinded (a fault injected by a scenario): every frame
whose instant falls inside a window misses with reason ``dropout``, whatever the geometry, and
casts no line-of-sight rays. Such frames still draw their random numbers and advance the
Markov chain, so a blackout changes no other frame. Frames taken with :meth:`Camera.frame`
(no clock) ignore blackouts.

The dropout chain, the blur process and the light process each advance once per camera
frame whatever the geometry (so their statistics are stationary), and every frame draws the
same random numbers whatever its outcome, so a camera's random stream never depends on the
geometry. ``failure_process: memoryless`` makes blur and light miss each frame independently.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Annotated, Any, ClassVar

import annotated_types as at
import numpy as np

from snakeform import ranges as r
from snakeform.physics import PhysicsSession
from snakeform.sensors.clock import CheckedConfig, SensorClock, check_limits
from snakeform.sensors.detection_faults import (
    BurstProcess,
    FailureProcess,
    blur_probability,
    light_miss_probability,
)
from snakeform.sensors.dropout import GilbertElliott
from snakeform.sensors.planar import PlanarScene
from snakeform.sensors.sightlines import (
    MAX_LOS_SAMPLES,
    cast_ids,
    clear_counts,
    los_points_local,
    planar_clear,
    sight_lines,
)
from snakeform.types import Detection, DetectionReason, RobotState, wrap_angle


@dataclass(frozen=True, slots=True)
class CameraConfig(CheckedConfig):
    """The stereo camera's visibility model (defaults: a ZED with the paper's limits).

    d_min, d_max (m): detection range from the camera. half_fov (rad; YAML ``half_fov_deg``):
    bearing limit. rate_hz: frame rate. los_samples: line-of-sight sample points (1..9);
    los_min_fraction: the least clear fraction. dropout_rate: the Gilbert-Elliott chain's
    stationary probability of the bad state; burst_length (frames, >= 1): its mean bad-state
    duration (independent losses: burst_length = 1 / (1 - dropout_rate)). blur_omega_gain
    (per rad/s of the follower's |omega|), blur_relative_gain (per rad/s of the target bearing's
    |d alpha/dt|), blur_max: the blur miss probability. failure_process: ``bursty`` or
    ``memoryless`` light and blur misses; light_burst_length, blur_burst_length (frames, >= 1):
    their mean burst lengths; light_ref_range (m): the range at which a light zone's factor is
    the detection probability; light_range_exponent: how the light miss grows with range (0:
    not at all; see :mod:`snakeform.sensors.detection_faults`). baseline (m), focal_px (px),
    sigma_disparity (px): the stereo depth noise. bearing_sigma, heading_sigma (rad; YAML
    ``*_deg``): bearing and relative heading noise. noise: False turns measurement noise off
    (dropout, blur and light still apply). blackouts: windows (t_start_s, t_end_s) of simulated
    time, s, with 0 <= t_start_s < t_end_s, in which every frame misses with reason
    ``dropout`` (YAML: a list of [start, end] pairs; see the module docstring).
    """

    d_min: r.PositiveMetres = 0.5
    d_max: r.PositiveMetres = 3.0
    half_fov: r.HalfTurn = math.radians(35.0)
    rate_hz: r.Hz = 30.0
    los_samples: Annotated[int, at.Interval(ge=1, le=MAX_LOS_SAMPLES)] = 5
    los_min_fraction: Annotated[float, at.Interval(ge=0, le=1)] = 0.4
    dropout_rate: Annotated[float, at.Interval(ge=0, le=1)] = 0.0
    burst_length: Annotated[float, at.Interval(ge=1, le=1e6)] = 5.0
    blur_omega_gain: r.NonNegativeGain = 0.0
    blur_relative_gain: r.NonNegativeGain = 0.0
    blur_max: Annotated[float, at.Interval(ge=0, le=1)] = 0.5
    failure_process: FailureProcess = "bursty"
    light_burst_length: Annotated[float, at.Interval(ge=1, le=1e6)] = 5.0
    blur_burst_length: Annotated[float, at.Interval(ge=1, le=1e6)] = 5.0
    light_ref_range: r.PositiveMetres = 3.0
    light_range_exponent: Annotated[float, at.Interval(ge=0, le=8)] = 2.0
    # From 1 px and 1 mm: below them the depth noise of a metre is astronomical.
    baseline: Annotated[float, at.Interval(ge=1e-3, le=10.0)] = 0.12
    focal_px: Annotated[float, at.Interval(ge=1.0, le=1e6)] = 700.0
    sigma_disparity: Annotated[float, at.Interval(ge=0, le=1e3)] = 0.1
    bearing_sigma: r.NoiseAngle = math.radians(0.3)
    heading_sigma: r.NoiseAngle = math.radians(3.0)
    noise: bool = True
    blackouts: tuple[tuple[r.NonNegativeSeconds, r.NonNegativeSeconds], ...] = ()

    ANGLE_FIELDS: ClassVar[frozenset[str]] = frozenset(
        {"half_fov", "bearing_sigma", "heading_sigma"}
    )

    def validate(self) -> None:
        """Raise ValueError (naming the field) for out-of-range or inconsistent values."""
        check_limits(self)
        if not self.d_min < self.d_max:
            raise ValueError(f"d_min: must be < d_max ({self.d_max:g} m), got {self.d_min:g}")
        GilbertElliott.check(self.dropout_rate, self.burst_length)
        for i, window in enumerate(self.blackouts):
            if len(window) != 2:
                raise ValueError(f"blackouts[{i}]: must be [t_start_s, t_end_s], got {window!r}")
            start, end = window
            if not (math.isfinite(start) and math.isfinite(end)):
                raise ValueError(f"blackouts[{i}]: times must be finite, got {window!r}")
            if start < 0.0:
                raise ValueError(f"blackouts[{i}]: t_start_s must be >= 0 s, got {start:g}")
            if not start < end:
                raise ValueError(
                    f"blackouts[{i}]: t_start_s must be < t_end_s, got [{start:g}, {end:g}]"
                )

    def blacked_out(self, t_s: float) -> bool:
        """True when time t_s (s) falls inside a blackout window [t_start_s, t_end_s)."""
        return any(start <= t_s < end for start, end in self.blackouts)

    def depth_sigma(self, depth: float) -> float:
        """Stereo depth noise sigma (m) at ``depth`` (m): depth^2 sigma_d / (focal baseline)."""
        return depth * depth * self.sigma_disparity / (self.focal_px * self.baseline)


def _target_points(geometry: Any, k: int) -> tuple[tuple[float, float, float], ...]:
    fp = geometry.footprint
    return los_points_local(float(fp[0]), float(fp[1]), float(geometry.height), k)


@dataclass(slots=True)
class _Frame:
    """One camera frame in progress (between the ray set-up and the ray results)."""

    true_rho: float
    true_alpha: float
    true_heading: float
    reason: DetectionReason | None
    r_cam: float
    b_cam: float
    bad: bool
    blurred: bool
    dim: bool
    z: np.ndarray
    target_body: int
    # The sight lines' set-up: (target x, y, cos and sin of its yaw, camera x, y, z), and the
    # target's sample points (base_link, m); None when no ray is cast.
    rays: tuple[tuple[float, ...], tuple[tuple[float, float, float], ...]] | None = None


class Camera:
    """One follower's camera. mount: the camera frame's origin in base_link (x, y m; z above
    the floor, m), e.g. ``RobotGeometry.camera``. rng: this camera's generator. scene: a
    :class:`~snakeform.sensors.planar.PlanarScene` (the ``planar`` lidar backend's, kept at
    this tick's poses by its owner) to cast the line-of-sight rays in, in its plane, instead of
    with rayTestBatch; body_id: the follower's body, which never blocks its own sight lines
    there.

    The chain starts in a state drawn from its stationary distribution.
    """

    def __init__(
        self,
        session: PhysicsSession,
        cfg: CameraConfig,
        mount: tuple[float, float, float],
        rng: np.random.Generator,
        scene: PlanarScene | None = None,
        body_id: int = -1,
    ):
        self.session = session
        self.scene = scene
        self.body_id = int(body_id)
        self.cfg = cfg
        self.mount = (float(mount[0]), float(mount[1]), float(mount[2]))
        self.rng = rng
        self.chain = GilbertElliott(
            cfg.dropout_rate, cfg.burst_length, bad=bool(rng.random() < cfg.dropout_rate)
        )
        self.blur = BurstProcess(cfg.failure_process, cfg.blur_burst_length)
        self.light = BurstProcess(cfg.failure_process, cfg.light_burst_length)
        self.clock = SensorClock(cfg.rate_hz)

    def due(self, t_s: float) -> bool:
        """Would :meth:`observe` at time t_s (s) produce a frame?"""
        return self.clock.due(t_s)

    # -- one frame --------------------------------------------------------------------------

    def _prepare(
        self,
        follower: RobotState,
        target: RobotState,
        target_body_id: int,
        target_geometry: Any,
        detection_factor: float,
        chain_steps: int,
        chain_bad: bool | None,
    ) -> _Frame:
        cfg = self.cfg
        if not 0.0 <= detection_factor <= 1.0:
            raise ValueError(f"detection_factor: must be in [0, 1], got {detection_factor}")
        # One draw per chain step, then blur and light; then the three noise normals.
        u = self.rng.random(chain_steps + 2)
        if chain_bad is None:
            step = self.chain.step_u
            for i in range(chain_steps):
                step(u[i])
            bad = self.chain.bad
        else:
            bad = bool(chain_bad)
        u_blur, u_light = u[-2], u[-1]
        z = self.rng.standard_normal(3)

        pf, pl = follower.pose, target.pose
        c, s = math.cos(pf.theta), math.sin(pf.theta)
        ex, ey = pl.x - pf.x, pl.y - pf.y
        xt, yt = c * ex + s * ey, -s * ex + c * ey
        true_rho, true_alpha = math.hypot(xt, yt), math.atan2(yt, xt)
        true_heading = wrap_angle(pl.theta - pf.theta)
        mx, my, mz = self.mount
        xc, yc = xt - mx, yt - my  # the target's centre in the camera frame
        r_cam, b_cam = math.hypot(xc, yc), math.atan2(yc, xc)

        rho = max(true_rho, 1e-9)
        alpha_dot = (  # the paper's (3)
            -follower.twist.omega
            + follower.twist.v / rho * math.sin(true_alpha)
            + target.twist.v / rho * math.sin(true_heading - true_alpha)
        )
        blur_p = blur_probability(
            cfg.blur_omega_gain,
            cfg.blur_relative_gain,
            cfg.blur_max,
            follower.twist.omega,
            alpha_dot,
        )
        light_p = light_miss_probability(
            detection_factor, r_cam, cfg.light_ref_range, cfg.light_range_exponent
        )
        if chain_bad is None:
            blurred = self.blur.step_u(float(u_blur), blur_p)
            dim = self.light.step_u(float(u_light), light_p)
        else:
            blurred = BurstProcess.peek(float(u_blur), blur_p)
            dim = BurstProcess.peek(float(u_light), light_p)
        frame = _Frame(
            true_rho,
            true_alpha,
            true_heading,
            None,
            r_cam,
            b_cam,
            bad,
            blurred,
            dim,
            z,
            int(target_body_id),
        )
        if not cfg.d_min <= r_cam <= cfg.d_max:
            frame.reason = DetectionReason.OUT_OF_RANGE
        elif abs(b_cam) > cfg.half_fov:
            frame.reason = DetectionReason.OUT_OF_FOV
        else:
            cl, sl = math.cos(pl.theta), math.sin(pl.theta)
            cx, cy = pf.x + c * mx - s * my, pf.y + s * mx + c * my
            frame.rays = (
                (pl.x, pl.y, cl, sl, cx, cy, mz),
                _target_points(target_geometry, cfg.los_samples),
            )
        return frame

    def _finish(self, frame: _Frame, sight: tuple[int, int] | None) -> Detection:
        """The frame's detection; sight: (clear, cast) counts of its sight lines (None: none)."""
        cfg = self.cfg
        reason = frame.reason
        if reason is None and sight is not None:
            clear, cast = sight
            if clear < cfg.los_min_fraction * cast - 1e-12:
                reason = DetectionReason.OCCLUDED
        if reason is None:
            if frame.bad:
                reason = DetectionReason.DROPOUT
            elif frame.blurred:
                reason = DetectionReason.BLUR
            elif frame.dim:
                reason = DetectionReason.LIGHT
            else:
                reason = DetectionReason.OK
        if reason is not DetectionReason.OK:
            return Detection(
                False,
                reason,
                None,
                None,
                None,
                frame.true_rho,
                frame.true_alpha,
                frame.true_heading,
            )
        r, b, heading = frame.r_cam, frame.b_cam, frame.true_heading
        if cfg.noise:
            z = frame.z
            r = r + cfg.depth_sigma(r) * float(z[0])
            b = b + cfg.bearing_sigma * float(z[1])
            heading = wrap_angle(heading + cfg.heading_sigma * float(z[2]))
        x = self.mount[0] + r * math.cos(b)
        y = self.mount[1] + r * math.sin(b)
        return Detection(
            True,
            reason,
            math.hypot(x, y),
            math.atan2(y, x),
            heading,
            frame.true_rho,
            frame.true_alpha,
            frame.true_heading,
        )

    def frame(
        self,
        follower: RobotState,
        target: RobotState,
        target_body_id: int,
        target_geometry: Any,
        detection_factor: float = 1.0,
        chain_bad: bool | None = None,
    ) -> Detection:
        """One frame now, ignoring the clock. chain_bad None: the chain and the blur and light
        processes advance one frame; True/False: that dropout state is used, blur and light
        miss at their probabilities independently, and every process is left as it is (the
        probe's single frame uses False)."""
        return observe_many(
            [self],
            None,
            [follower],
            [target],
            [target_body_id],
            [target_geometry],
            [detection_factor],
            chain_bad=chain_bad,
        )[0]

    def observe(
        self,
        t_s: float,
        follower: RobotState,
        target: RobotState,
        target_body_id: int,
        target_geometry: Any,
        detection_factor: float = 1.0,
    ) -> Detection | None:
        """The frame at time t_s (s) if one is due, else None.

        follower, target: true states in ``world``. target_body_id: the target's PyBullet body
        (for the line-of-sight rays). target_geometry: its RobotGeometry (footprint, height).
        detection_factor: the light-zone factor in [0, 1] at the follower's position.
        """
        return observe_many(
            [self],
            t_s,
            [follower],
            [target],
            [target_body_id],
            [target_geometry],
            [detection_factor],
        )[0]


def observe_many(
    cameras: Sequence[Camera],
    t_s: float | None,
    followers: Sequence[RobotState],
    targets: Sequence[RobotState],
    target_body_ids: Sequence[int],
    target_geometries: Sequence[Any],
    detection_factors: Sequence[float],
    chain_bad: bool | None = None,
) -> list[Detection | None]:
    """:meth:`Camera.observe` for many cameras of one session at time t_s (s), with all their
    line-of-sight rays in one rayTestBatch call (or one cast in the first camera's planar
    scene, when it has one). Same results as observing one by one.

    t_s None: a frame for every camera now, ignoring the clocks (see :meth:`Camera.frame`).
    """
    n = len(cameras)
    for name, seq in (
        ("followers", followers),
        ("targets", targets),
        ("target_body_ids", target_body_ids),
        ("target_geometries", target_geometries),
        ("detection_factors", detection_factors),
    ):
        if len(seq) != n:
            raise ValueError(f"{name}: expected {n} items, got {len(seq)}")
    frames: list[_Frame | None] = []
    for i, cam in enumerate(cameras):
        steps = 1 if t_s is None else cam.clock.advance(t_s)
        if steps == 0:
            frames.append(None)
            continue
        frame = cam._prepare(
            followers[i],
            targets[i],
            target_body_ids[i],
            target_geometries[i],
            float(detection_factors[i]),
            steps,
            chain_bad,
        )
        if t_s is not None and cam.cfg.blackouts and cam.cfg.blacked_out(t_s):
            frame.reason = DetectionReason.DROPOUT
            frame.rays = None
        frames.append(frame)
    ray_frames = [f for f in frames if f is not None and f.rays is not None]
    clear: dict[int, tuple[int, int]] = {}
    if ray_frames:
        scene = cameras[0].scene
        rays = [f.rays for f in ray_frames]
        counts = [len(r[1]) for r in rays]
        targets = [f.target_body for f in ray_frames]
        if scene is None:
            ids = cast_ids(cameras[0].session, *sight_lines(rays))
            n_clear = clear_counts(ids, counts, targets)
        else:
            own = [
                c.body_id
                for c, f in zip(cameras, frames, strict=True)
                if f is not None and f.rays is not None
            ]
            n_clear = planar_clear(scene, rays, own, targets)
        for f, c, k in zip(ray_frames, n_clear, counts, strict=True):
            clear[id(f)] = (c, k)
    out: list[Detection | None] = []
    for cam, f in zip(cameras, frames, strict=True):
        out.append(None if f is None else cam._finish(f, clear.get(id(f))))
    return out
