"""Scheduled camera blackouts (CameraConfig.blackouts): blinded frames miss with reason dropout,
the windows are half-open, the random stream and every other frame are unchanged, and bad
windows are refused naming the field."""

from __future__ import annotations

import numpy as np
import pytest

from snakeform.errors import InputError
from snakeform.physics import PhysicsSession
from snakeform.robots.pioneer3at import DriveMode, Pioneer3AT
from snakeform.sensors.camera import Camera, CameraConfig
from snakeform.types import DetectionReason, Pose2D

R = DetectionReason
DT = 0.03


@pytest.fixture
def pair():
    """A follower at the origin and its target 1.5 m straight ahead, in plain view."""
    with PhysicsSession() as s:
        b, pb = s.bullet, s.pb
        b.createMultiBody(0, b.createCollisionShape(pb.GEOM_PLANE))
        f = Pioneer3AT(s, Pose2D(0.0, 0.0, 0.0), DriveMode.KINEMATIC)
        t = Pioneer3AT(s, Pose2D(1.5, 0.0, 0.0), DriveMode.KINEMATIC)
        s.bullet.performCollisionDetection()
        yield s, f, t


def frames(pair, cfg: CameraConfig, ticks: int, seed: int = 3):
    s, f, t = pair
    cam = Camera(s, cfg, f.geometry.camera, np.random.default_rng(seed))
    fs, ts = f.state(), t.state()
    return [cam.observe(k * DT, fs, ts, t.body_id, t.geometry, 1.0) for k in range(ticks)]


def test_blinded_frames_miss_with_dropout_and_windows_are_half_open(pair):
    cfg = CameraConfig(noise=False, blackouts=((0.3, 0.6), (1.2, 1.5)))
    out = frames(pair, cfg, 60)
    for k, d in enumerate(out):
        if d is None:
            continue
        t = k * DT
        blind = 0.3 <= t < 0.6 or 1.2 <= t < 1.5
        assert d.reason is (R.DROPOUT if blind else R.OK), t
        assert d.visible is not blind
        assert d.true_rho == pytest.approx(1.5)  # the truth is still reported for the log
    # Tick 10 is t = 0.3 s (blinded, start included); tick 20 is t = 0.6 s (seen, end excluded).
    assert out[10].reason is R.DROPOUT and out[9].reason is R.OK
    assert out[20].reason is R.OK and out[19].reason is R.DROPOUT
    assert cfg.blacked_out(0.3) and not cfg.blacked_out(0.6) and not cfg.blacked_out(0.0)


def test_blackouts_change_no_other_frame(pair):
    """Blinded frames still draw their random numbers and step the Markov chain: outside the
    windows a camera with blackouts reports exactly what the same camera without them does."""
    kw = {"dropout_rate": 0.3, "burst_length": 4.0}
    plain = frames(pair, CameraConfig(**kw), 200)
    blind = frames(pair, CameraConfig(**kw, blackouts=((1.0, 2.0),)), 200)
    reasons = set()
    for k, (a, b) in enumerate(zip(plain, blind, strict=True)):
        assert (a is None) == (b is None)
        if a is None:
            continue
        if 1.0 <= k * DT < 2.0:
            assert b.reason is R.DROPOUT and not b.visible
        else:
            assert a == b
            reasons.add(a.reason)
    assert reasons == {R.OK, R.DROPOUT}  # the chain was active, so the check is not vacuous


def test_a_frame_without_clock_ignores_blackouts(pair):
    s, f, t = pair
    cam = Camera(
        s, CameraConfig(blackouts=((0.0, 100.0),)), f.geometry.camera, np.random.default_rng(0)
    )
    assert cam.frame(f.state(), t.state(), t.body_id, t.geometry).reason is R.OK


@pytest.mark.parametrize(
    "windows, match",
    [
        (((2.0, 1.0),), "t_start_s must be < t_end_s"),
        (((1.0, 1.0),), "t_start_s must be < t_end_s"),
        (((-1.0, 1.0),), "t_start_s must be >= 0"),
        (((0.0, 1.0), (float("inf"), 5.0)), r"blackouts\[1\]: times must be finite"),
        (((1.0,),), "must be"),
    ],
)
def test_bad_windows_are_refused(windows, match):
    with pytest.raises(ValueError, match=match):
        CameraConfig(blackouts=windows)


def test_scenario_reads_blackouts_in_seconds(make_scenario):
    s = make_scenario(sensors={"camera": {"blackouts": [[1, 4.5], [10.0, 12.0]]}})
    assert s.sensors.camera.blackouts == ((1.0, 4.5), (10.0, 12.0))
    assert s.raw["sensors"]["camera"]["blackouts"] == [[1.0, 4.5], [10.0, 12.0]]
    assert make_scenario().sensors.camera.blackouts == ()


@pytest.mark.parametrize(
    "value, where",
    [
        ([[4.0, 1.0]], "sensors.camera: blackouts[0]: t_start_s must be < t_end_s"),
        ([[-0.5, 1.0]], "sensors.camera.blackouts[0][0]: must be a number in [0, 86400], got -0.5"),
        ([[1.0]], "sensors.camera.blackouts[0]"),
        ([[1.0, "a"]], "sensors.camera.blackouts[0][1]"),
        ("soon", "sensors.camera.blackouts"),
    ],
)
def test_scenario_refuses_bad_blackouts(make_scenario, value, where):
    with pytest.raises(InputError) as e:
        make_scenario(sensors={"camera": {"blackouts": value}})
    assert where in str(e.value)
