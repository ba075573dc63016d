"""The camera's light and blur failure processes (snakeform.sensors.detection_faults): bursts
with the configured rate and mean length, the memoryless option, the light miss growing with
range, and the camera reporting each miss with its own reason."""

from __future__ import annotations

import math

import numpy as np
import pytest

from snakeform.robots.pioneer3at import DriveMode, Pioneer3AT
from snakeform.sensors.camera import Camera, CameraConfig
from snakeform.sensors.detection_faults import BurstProcess, light_miss_probability
from snakeform.types import DetectionReason, Pose2D, RobotState, Twist
from tests.test_camera import _bursts as _runs
from tests.test_camera import session  # noqa: F401 (the fixture)

R = DetectionReason


@pytest.mark.parametrize("p, burst", [(0.3, 5.0), (0.08, 6.0)])
def test_bursty_process_has_the_rate_and_the_mean_burst(p, burst):
    """Miss fraction and mean burst length within 3 sigma (the frames are correlated: see
    tests/test_camera.py's Gilbert-Elliott test for the variances)."""
    proc, rng = BurstProcess("bursty", burst), np.random.default_rng(3)
    n = 20_000
    misses = np.array([proc.step_u(u, p) for u in rng.random(n)])
    p_bg = 1.0 / burst
    lam = 1.0 - p * p_bg / (1.0 - p) - p_bg
    assert abs(misses.mean() - p) < 3 * math.sqrt(p * (1 - p) / n * (1 + lam) / (1 - lam))
    runs = _runs(misses)
    assert len(runs) > 200
    assert abs(np.mean(runs) - burst) < 3 * math.sqrt(burst * (burst - 1) / len(runs))


def test_memoryless_process_misses_frames_independently():
    proc, rng = BurstProcess("memoryless", 5.0), np.random.default_rng(4)
    n, p = 20_000, 0.3
    misses = np.array([proc.step_u(u, p) for u in rng.random(n)])
    assert abs(misses.mean() - p) < 3 * math.sqrt(p * (1 - p) / n)
    # Independent frames: a burst lasts 1 / (1 - p) frames on average, not 5.
    runs = _runs(misses)
    assert abs(np.mean(runs) - 1 / (1 - p)) < 0.05


def test_bursts_outlast_the_condition_and_p_one_holds_them():
    proc = BurstProcess("bursty", 4.0)
    assert proc.step_u(0.99, 1.0)  # p = 1: a miss whatever the draw
    assert proc.step_u(0.0, 1.0)
    # The condition is gone (p = 0), the burst ends at rate 1 / 4 per frame: u < 0.25 ends it.
    assert proc.step_u(0.5, 0.0)
    assert not proc.step_u(0.1, 0.0)
    assert not proc.step_u(0.0, 0.0)  # from good at p = 0 no burst starts
    with pytest.raises(ValueError, match="failure_process"):
        BurstProcess("sometimes", 4.0)  # type: ignore[arg-type]


def test_light_miss_grows_with_the_square_of_the_range():
    assert light_miss_probability(1.0, 2.0, 3.0, 2.0) == 0.0
    assert light_miss_probability(0.7, 3.0, 3.0, 2.0) == pytest.approx(0.3)
    assert light_miss_probability(0.7, 1.5, 3.0, 2.0) == pytest.approx(0.075)
    assert light_miss_probability(0.7, 1.5, 3.0, 0.0) == pytest.approx(0.3)
    assert light_miss_probability(0.1, 6.0, 3.0, 2.0) == 1.0


def test_camera_reports_dim_misses_as_light_in_bursts_by_range(session):  # noqa: F811
    """Two targets, near and far, in the same dim zone (f = 0.5): the far one is missed more, as
    (1 - f) (r / 3 m)^2 says, in bursts of the default 5 frames, with reason ``light``."""
    f, n = 0.5, 6000
    fractions = []
    for k, d in enumerate((1.2, 2.7)):
        follower = Pioneer3AT(session, Pose2D(0, 5 * k, 0), DriveMode.KINEMATIC)
        target = Pioneer3AT(session, Pose2D(d, 5 * k, 0), DriveMode.KINEMATIC)
        session.bullet.performCollisionDetection()
        cam = Camera(
            session,
            CameraConfig(noise=False),
            follower.geometry.camera,
            np.random.default_rng(11 + k),
        )
        fs, ts = follower.state(), target.state()
        reasons = [cam.frame(fs, ts, target.body_id, target.geometry, f).reason for _ in range(n)]
        assert set(reasons) == {R.OK, R.LIGHT}
        misses = np.array([r is R.LIGHT for r in reasons])
        p = (1 - f) * ((d - follower.geometry.camera[0]) / 3.0) ** 2
        lam = 1.0 - p * 0.2 / (1.0 - p) - 0.2
        assert abs(misses.mean() - p) < 3 * math.sqrt(p * (1 - p) / n * (1 + lam) / (1 - lam))
        runs = _runs(misses)
        assert abs(np.mean(runs) - 5.0) < 3 * math.sqrt(20.0 / len(runs))
        fractions.append(misses.mean())
    assert fractions[1] > 3 * fractions[0]


def test_blur_comes_in_bursts_while_turning(session):  # noqa: F811
    follower = Pioneer3AT(session, Pose2D(0, 0, 0), DriveMode.KINEMATIC)
    target = Pioneer3AT(session, Pose2D(1.5, 0, 0), DriveMode.KINEMATIC)
    session.bullet.performCollisionDetection()
    cfg = CameraConfig(noise=False, blur_omega_gain=0.2, blur_max=1.0, blur_burst_length=8.0)
    cam = Camera(session, cfg, follower.geometry.camera, np.random.default_rng(2))
    turning = RobotState(follower.state().pose, Twist(0.0, 1.0))  # p_blur = 0.2
    ts = target.state()
    misses = np.array(
        [
            cam.frame(turning, ts, target.body_id, target.geometry).reason is R.BLUR
            for _ in range(6000)
        ]
    )
    runs = _runs(misses)
    assert abs(misses.mean() - 0.2) < 0.05
    assert abs(np.mean(runs) - 8.0) < 3 * math.sqrt(56.0 / len(runs))
