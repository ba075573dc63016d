"""The camera visibility model: every reason code, the Markov chain's statistics, the noise laws,
the reference-point correction and the frame clock."""

from __future__ import annotations

import math

import numpy as np
import pydantic
import pytest

from snakeform.physics import PhysicsSession
from snakeform.robots.pioneer3at import DriveMode, Pioneer3AT
from snakeform.sensors.camera import Camera, CameraConfig, observe_many
from snakeform.sensors.dropout import GilbertElliott
from snakeform.types import DetectionReason, Pose2D, RobotState, Twist

R = DetectionReason
QUIET = CameraConfig(noise=False)
# Frame by frame independent light and blur misses, the light factor holding at every range.
IID = {"failure_process": "memoryless", "light_range_exponent": 0.0}


@pytest.fixture
def session():
    with PhysicsSession() as s:
        b, pb = s.bullet, s.pb
        b.createMultiBody(0, b.createCollisionShape(pb.GEOM_PLANE))
        yield s


class Pair:
    """A follower and its target, placed in a session, with their true states."""

    def __init__(self, s: PhysicsSession, f: Pose2D, t: Pose2D):
        self.f = Pioneer3AT(s, f, DriveMode.KINEMATIC)
        self.t = Pioneer3AT(s, t, DriveMode.KINEMATIC)
        s.bullet.performCollisionDetection()
        self.fs, self.ts = self.f.state(), self.t.state()

    def camera(self, s, cfg=QUIET, seed=0) -> Camera:
        return Camera(s, cfg, self.f.geometry.camera, np.random.default_rng(seed))

    def frame(self, cam: Camera, factor=1.0, follower: RobotState | None = None, **kw):
        return cam.frame(
            follower or self.fs, self.ts, self.t.body_id, self.t.geometry, factor, **kw
        )


def add_box(s: PhysicsSession, center, half) -> int:
    b, pb = s.bullet, s.pb
    col = b.createCollisionShape(pb.GEOM_BOX, halfExtents=list(half))
    return b.createMultiBody(0, col, basePosition=[center[0], center[1], half[2]])


def test_visible_detection_is_between_reference_points(session):
    f, t = Pose2D(0.2, -0.1, 0.2), Pose2D(1.6, 0.5, 0.9)
    pair = Pair(session, f, t)
    d = pair.frame(pair.camera(session))
    assert d.visible and d.reason is R.OK
    rel = f.relative(t)
    rho, alpha = math.hypot(rel.x, rel.y), math.atan2(rel.y, rel.x)
    assert d.rho == pytest.approx(rho, abs=1e-6)
    assert d.alpha == pytest.approx(alpha, abs=1e-6)
    assert d.heading == pytest.approx(0.7, abs=1e-9)
    assert (d.true_rho, d.true_alpha, d.true_heading) == pytest.approx((rho, alpha, 0.7))
    # The camera sits 0.1165 m ahead of the reference point: uncorrected values differ a lot.
    cx = pair.f.geometry.camera[0]
    assert abs(math.hypot(rel.x - cx, rel.y) - rho) > 0.05
    assert abs(math.atan2(rel.y, rel.x - cx) - alpha) > 0.01


@pytest.mark.parametrize(
    "target, reason",
    [
        (Pose2D(0.6, 0.0, 0.0), R.OUT_OF_RANGE),  # 0.48 m from the camera: too near
        (Pose2D(3.3, 0.0, 0.0), R.OUT_OF_RANGE),  # 3.18 m: too far
        (Pose2D(1.2, 1.1, 0.0), R.OUT_OF_FOV),  # 45 deg off the axis
        (Pose2D(2.0, 0.0, 2.0), R.OK),
    ],
)
def test_range_and_field_of_view(session, target, reason):
    pair = Pair(session, Pose2D(0, 0, 0), target)
    d = pair.frame(pair.camera(session))
    assert d.reason is reason
    assert d.visible == (reason is R.OK)
    if not d.visible:
        assert d.rho is None and d.alpha is None and d.heading is None
        assert d.true_rho == pytest.approx(math.hypot(target.x, target.y))


def test_range_limits_are_measured_from_the_camera(session):
    cx = 0.1165  # the camera frame's x in base_link (urdf/pioneer3at.urdf)
    inside = Pair(session, Pose2D(0, 0, 0), Pose2D(cx + 0.52, 0, 0))
    assert inside.frame(inside.camera(session)).reason is R.OK
    near = Pair(session, Pose2D(0, 5, 0), Pose2D(cx + 0.48, 5, 0))
    assert near.frame(near.camera(session)).reason is R.OUT_OF_RANGE


def test_a_wall_between_occludes(session):
    add_box(session, (0.8, 0.0), (0.05, 0.6, 0.6))
    pair = Pair(session, Pose2D(0, 0, 0), Pose2D(1.6, 0.0, 0.0))
    assert pair.frame(pair.camera(session)).reason is R.OCCLUDED


def test_another_robot_between_occludes(session):
    pair = Pair(session, Pose2D(0, 0, 0), Pose2D(2.5, 0.0, 0.0))
    Pioneer3AT(session, Pose2D(1.25, 0.0, 0.0), DriveMode.KINEMATIC)
    session.bullet.performCollisionDetection()
    assert pair.frame(pair.camera(session)).reason is R.OCCLUDED


def test_visible_fraction_threshold(session):
    # A thin pole on the camera's axis hides the target's centre point only: 4 of 5 rays clear.
    add_box(session, (0.8, 0.0), (0.01, 0.01, 0.6))
    pair = Pair(session, Pose2D(0, 0, 0), Pose2D(1.6, 0.0, 0.0))
    assert pair.frame(pair.camera(session, CameraConfig(noise=False))).reason is R.OK
    strict = CameraConfig(noise=False, los_min_fraction=0.9)
    assert pair.frame(pair.camera(session, strict)).reason is R.OCCLUDED
    one = CameraConfig(noise=False, los_samples=1)
    assert pair.frame(pair.camera(session, one)).reason is R.OCCLUDED


def test_dropout_state_and_rate_one(session):
    pair = Pair(session, Pose2D(0, 0, 0), Pose2D(1.5, 0.0, 0.0))
    always = pair.camera(session, CameraConfig(noise=False, dropout_rate=1.0))
    assert all(pair.frame(always).reason is R.DROPOUT for _ in range(20))
    cam = pair.camera(session)
    assert pair.frame(cam, chain_bad=True).reason is R.DROPOUT
    assert pair.frame(cam, chain_bad=False).reason is R.OK
    # Geometry comes first: an occluded or out-of-range target is reported as such.
    far = Pair(session, Pose2D(0, 8, 0), Pose2D(4.0, 8, 0))
    assert far.frame(always).reason is R.OUT_OF_RANGE


def test_blur_from_the_followers_turn_rate(session):
    pair = Pair(session, Pose2D(0, 0, 0), Pose2D(1.5, 0.0, 0.0))
    cfg = CameraConfig(noise=False, blur_omega_gain=1.0, blur_max=1.0, **IID)
    cam = pair.camera(session, cfg)
    spinning = RobotState(pair.fs.pose, Twist(0.0, 5.0))
    assert all(pair.frame(cam, follower=spinning).reason is R.BLUR for _ in range(20))
    assert pair.frame(cam).reason is R.OK  # at rest
    # blur_max caps the probability: half the frames are lost.
    half = pair.camera(session, CameraConfig(noise=False, blur_omega_gain=1.0, blur_max=0.5, **IID))
    lost = sum(pair.frame(half, follower=spinning).reason is R.BLUR for _ in range(2000))
    assert abs(lost / 2000 - 0.5) < 3 * math.sqrt(0.25 / 2000)


def test_blur_from_the_targets_relative_motion(session):
    pair = Pair(session, Pose2D(0, 0, 0), Pose2D(1.5, 0.0, 0.0))
    cfg = CameraConfig(noise=False, blur_relative_gain=0.5, blur_max=1.0, **IID)
    cam = pair.camera(session, cfg)
    # The target crosses at 1 m/s, heading +90 deg: d alpha/dt = v_L / rho = 2/3 rad/s.
    crossing = RobotState(Pose2D(1.5, 0.0, math.pi / 2), Twist(1.0, 0.0))
    n = 3000
    lost = sum(
        cam.frame(pair.fs, crossing, pair.t.body_id, pair.t.geometry, 1.0).reason is R.BLUR
        for _ in range(n)
    )
    p = 0.5 * (1.0 / 1.5)
    assert abs(lost / n - p) < 3 * math.sqrt(p * (1 - p) / n)


def test_light_zone_scales_detection_and_reports_light(session):
    pair = Pair(session, Pose2D(0, 0, 0), Pose2D(1.5, 0.0, 0.0))
    cam = pair.camera(session, CameraConfig(noise=False, **IID))
    n, f = 3000, 0.3
    reasons = [pair.frame(cam, factor=f).reason for _ in range(n)]
    ok = reasons.count(R.OK) / n
    assert set(reasons) == {R.OK, R.LIGHT}
    assert abs(ok - f) < 3 * math.sqrt(f * (1 - f) / n)
    assert pair.frame(cam, factor=0.0).reason is R.LIGHT
    with pytest.raises(ValueError, match="detection_factor"):
        pair.frame(cam, factor=1.5)


def test_light_and_blur_combine_as_documented(session):
    pair = Pair(session, Pose2D(0, 0, 0), Pose2D(1.5, 0.0, 0.0))
    cfg = CameraConfig(noise=False, blur_omega_gain=0.2, blur_max=1.0, **IID)
    cam = pair.camera(session, cfg)
    turning = RobotState(pair.fs.pose, Twist(0.0, 1.0))  # p_blur = 0.2
    n, f = 4000, 0.5
    ok = sum(pair.frame(cam, factor=f, follower=turning).reason is R.OK for _ in range(n)) / n
    p_ok = f * (1 - 0.2)  # P(miss) = 1 - f (1 - p)
    assert abs(ok - p_ok) < 3 * math.sqrt(p_ok * (1 - p_ok) / n)


def _bursts(states: np.ndarray) -> list[int]:
    out, run = [], 0
    for s in states:
        if s:
            run += 1
        elif run:
            out.append(run)
            run = 0
    return out


@pytest.mark.parametrize("loss, burst", [(0.2, 5.0), (0.05, 2.0)])
def test_gilbert_elliott_statistics(session, loss, burst):
    """Over 10,000 frames of a camera with its target in plain view, the dropout fraction and the
    mean burst length match the configuration within 3 sigma.

    The frames are correlated: for a two-state chain with second eigenvalue
    lam = 1 - p_gb - p_bg, the variance of the fraction of bad frames over n frames is about
    pi (1 - pi) / n * (1 + lam) / (1 - lam). Burst lengths are independent geometric variables
    with mean L and variance L (L - 1); their mean over the m bursts seen has variance
    L (L - 1) / m.
    """
    pair = Pair(session, Pose2D(0, 0, 0), Pose2D(1.5, 0.0, 0.0))
    cam = pair.camera(session, CameraConfig(noise=False, dropout_rate=loss, burst_length=burst))
    n = 10_000
    bad = np.array([pair.frame(cam).reason is R.DROPOUT for _ in range(n)])
    lam = cam.chain.eigenvalue
    sigma = math.sqrt(loss * (1 - loss) / n * (1 + lam) / (1 - lam))
    assert abs(bad.mean() - loss) < 3 * sigma
    bursts = _bursts(bad)
    m = len(bursts)
    assert m > 100
    assert abs(np.mean(bursts) - burst) < 3 * math.sqrt(burst * (burst - 1) / m) + 1e-9


def test_gilbert_elliott_transitions():
    ge = GilbertElliott(0.2, 5.0)
    assert ge.p_bg == pytest.approx(0.2)
    assert ge.p_gb == pytest.approx(0.05)
    assert ge.p_gb / (ge.p_gb + ge.p_bg) == pytest.approx(0.2)
    assert not GilbertElliott(0.0, 5.0).step(np.random.default_rng(0))
    always = GilbertElliott(1.0, 5.0)
    assert all(always.step(np.random.default_rng(k)) for k in range(50))
    with pytest.raises(ValueError, match="dropout_rate"):
        GilbertElliott(0.9, 5.0)  # a 5-frame mean burst cannot give 90 % losses
    with pytest.raises(ValueError, match="burst_length"):
        GilbertElliott(0.1, 0.5)


def test_chain_advances_every_frame_whatever_the_geometry(session):
    cfg = CameraConfig(dropout_rate=0.3, burst_length=4.0)
    seen = Pair(session, Pose2D(0, 0, 0), Pose2D(1.5, 0.0, 0.0))
    unseen = Pair(session, Pose2D(0, 10, 0), Pose2D(5.0, 10.0, 0.0))
    a, b = seen.camera(session, cfg, seed=5), unseen.camera(session, cfg, seed=5)
    sa, sb = [], []
    for _ in range(300):
        assert seen.frame(a).reason in (R.OK, R.DROPOUT)
        assert unseen.frame(b).reason is R.OUT_OF_RANGE
        sa.append(a.chain.bad)
        sb.append(b.chain.bad)
    assert sa == sb and 30 < sum(sa) < 270
    assert a.rng.random() == b.rng.random()  # the same draws, whatever the outcome


@pytest.mark.parametrize("d1, d2", [(1.0, 2.0), (1.5, 2.8)])
def test_depth_noise_follows_the_square_law(session, d1, d2):
    cfg = CameraConfig(bearing_sigma=0.0, heading_sigma=0.0)
    cx = 0.1165
    stds = []
    for k, d in enumerate((d1, d2)):
        pair = Pair(session, Pose2D(0, 4 * k, 0), Pose2D(cx + d, 4 * k, 0))
        cam = pair.camera(session, cfg, seed=k)
        err = np.array([pair.frame(cam).rho - (cx + d) for _ in range(4000)])
        stds.append(err.std())
        # sigma = d^2 sigma_disparity / (focal baseline): 1.19 mm at 1 m for the ZED figures.
        assert err.std() == pytest.approx(d * d * 0.1 / (700 * 0.12), rel=0.06)
        assert abs(err.mean()) < 4 * err.std() / math.sqrt(4000)
    assert stds[1] / stds[0] == pytest.approx((d2 / d1) ** 2, rel=0.08)


def test_bearing_and_heading_noise(session):
    cfg = CameraConfig(sigma_disparity=0.0)
    pair = Pair(session, Pose2D(0, 0, 0), Pose2D(1.6, 0.0, 0.3))
    cam = pair.camera(session, cfg, seed=2)
    dets = [pair.frame(cam) for _ in range(4000)]
    alpha = np.array([d.alpha for d in dets])
    heading = np.array([d.heading for d in dets])
    # The bearing is measured from the camera, 1.4835 m from the target: at the reference
    # point, 1.6 m away, the same lateral error subtends a smaller angle.
    expect = cfg.bearing_sigma * (1.6 - 0.1165) / 1.6
    assert alpha.std() == pytest.approx(expect, rel=0.06)
    assert (heading - 0.3).std() == pytest.approx(cfg.heading_sigma, rel=0.06)


def test_frame_clock_against_the_control_tick(session):
    pair = Pair(session, Pose2D(0, 0, 0), Pose2D(1.5, 0.0, 0.0))
    cam = pair.camera(session)
    out = [
        cam.observe(k * 0.03, pair.fs, pair.ts, pair.t.body_id, pair.t.geometry, 1.0)
        for k in range(34)
    ]
    # 30 Hz frames against 0.03 s ticks: the ticks that reach no new frame instant k / 30 s
    # are 0.03, 0.33, 0.63 and 0.93 s.
    assert [k for k, d in enumerate(out) if d is None] == [1, 11, 21, 31]
    assert sum(d is not None for d in out) == 30


def test_observe_many_equals_one_by_one(session):
    cfg = CameraConfig(dropout_rate=0.2, burst_length=3.0)
    pairs = [
        Pair(session, Pose2D(0, 5 * k, 0), Pose2D(1.2 + 0.5 * k, 5 * k + 0.2, 0.1 * k))
        for k in range(4)
    ]
    add_box(session, (1.0, 10.0), (0.05, 0.6, 0.6))  # occludes pair 2
    session.bullet.performCollisionDetection()
    one = [p.camera(session, cfg, seed=k) for k, p in enumerate(pairs)]
    many = [p.camera(session, cfg, seed=k) for k, p in enumerate(pairs)]
    reasons_2 = set()
    for tick in range(40):
        t = tick * 0.03
        a = [
            c.observe(t, p.fs, p.ts, p.t.body_id, p.t.geometry, 1.0)
            for c, p in zip(one, pairs, strict=True)
        ]
        b = observe_many(
            many,
            t,
            [p.fs for p in pairs],
            [p.ts for p in pairs],
            [p.t.body_id for p in pairs],
            [p.t.geometry for p in pairs],
            [1.0] * 4,
        )
        assert a == b
        if a[2] is not None:
            reasons_2.add(a[2].reason)
    assert reasons_2 == {R.OCCLUDED}


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"d_min": -0.5}, "d_min"),
        ({"d_min": 3.0, "d_max": 2.0}, "d_min"),
        ({"half_fov": math.radians(181)}, "half_fov"),  # a field of view over 360 deg
        ({"dropout_rate": 1.2}, "dropout_rate"),
        ({"dropout_rate": -0.1}, "dropout_rate"),
        ({"dropout_rate": 0.95, "burst_length": 5.0}, "dropout_rate"),
        ({"burst_length": 0.5}, "burst_length"),
        ({"los_min_fraction": 1.5}, "los_min_fraction"),
        ({"los_samples": 0}, "los_samples"),
        ({"los_samples": 10}, "los_samples"),
        ({"blur_max": 2.0}, "blur_max"),
        ({"focal_px": 0.0}, "focal_px"),
        ({"bearing_sigma": -0.1}, "bearing_sigma"),
    ],
)
def test_bad_camera_params_are_refused(kwargs, field):
    with pytest.raises(ValueError, match=field):
        CameraConfig(**kwargs)
    with pytest.raises((pydantic.ValidationError, ValueError), match=field):
        pydantic.TypeAdapter(CameraConfig).validate_python(kwargs)


def test_camera_config_declares_its_angles():
    assert CameraConfig.ANGLE_FIELDS == frozenset({"half_fov", "bearing_sigma", "heading_sigma"})
    assert CameraConfig().half_fov == pytest.approx(math.radians(35))
