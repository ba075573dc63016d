"""Wheel odometry: exact integration without noise, and error growth as configured."""

from __future__ import annotations

import math

import numpy as np
import pydantic
import pytest

from snakeform.physics import PhysicsSession
from snakeform.robots.pioneer3at import DriveMode, DriveParams, Pioneer3AT, unicycle_step
from snakeform.sensors.odometry import OdometryConfig, WheelOdometry
from snakeform.types import Pose2D, Twist

R, B = 0.11, 0.675  # wheel radius and effective track, m
EXACT = OdometryConfig(noise=False)


def wheels(v: float, omega: float) -> tuple[float, float]:
    half = 0.5 * B * omega
    return (v - half) / R, (v + half) / R


def drive(odo: WheelOdometry, v: float, omega: float, dt: float, steps: int) -> Pose2D:
    wl, wr = wheels(v, omega)
    for _ in range(steps):
        pose = odo.update(wl, wr, dt)
    return pose


def test_noise_free_odometry_integrates_the_unicycle_exactly():
    odo = WheelOdometry(EXACT, R, B, np.random.default_rng(0))
    truth = Pose2D(0.0, 0.0, 0.0)
    for v, w in [(0.5, 0.4), (0.3, -1.2), (-0.2, 0.0), (0.0, 2.0)]:
        pose = drive(odo, v, w, 0.03, 50)
        for _ in range(50):
            truth = unicycle_step(truth, Twist(v, w), 0.03)
        assert (pose.x, pose.y) == pytest.approx((truth.x, truth.y), abs=1e-9)
        assert math.remainder(pose.theta - truth.theta, math.tau) == pytest.approx(0, abs=1e-9)
    assert odo.distance_travelled == pytest.approx((0.5 + 0.3 + 0.2) * 1.5)


def test_odometry_of_a_kinematic_robot_is_exact_in_its_odom_frame():
    start = Pose2D(2.0, -1.0, 0.8)
    with PhysicsSession() as s:
        robot = Pioneer3AT(s, start, DriveMode.KINEMATIC)
        p = DriveParams()
        odo = WheelOdometry(EXACT, robot.geometry.wheel_radius, p.effective_track, None)
        for k in range(120):
            robot.apply(Twist(0.4, 0.6 if k < 60 else -0.9))
            robot.advance_kinematic()
            pose = odo.update(*robot.wheel_speeds(), s.timing.control_period_s)
        truth = start.relative(robot.state().pose)
    assert (pose.x, pose.y, pose.theta) == pytest.approx((truth.x, truth.y, truth.theta), abs=1e-9)


def test_initial_pose_and_wrapping():
    odo = WheelOdometry(EXACT, R, B, None, initial=Pose2D(1.0, 2.0, 3.0))
    pose = drive(odo, 0.0, 1.0, 0.1, 10)  # 1 rad on the spot
    assert (pose.x, pose.y) == pytest.approx((1.0, 2.0))
    assert pose.theta == pytest.approx(4.0 - math.tau)


def _errors(cfg: OdometryConfig, distance: float, dt: float, seeds: int, v: float = 1.0):
    steps = round(distance / (v * dt))
    out = []
    for seed in range(seeds):
        odo = WheelOdometry(cfg, R, B, np.random.default_rng(seed))
        pose = drive(odo, v, 0.0, dt, steps)
        out.append((pose.x - v * dt * steps, pose.y, pose.theta))
    return np.array(out)


def test_distance_error_grows_like_the_square_root_of_distance():
    cfg = OdometryConfig(slip_sigma=0.02, heading_sigma=0.0, heading_drift=0.0)
    n = 400
    mse = {}
    for d, dt in ((2.0, 0.03), (8.0, 0.03), (8.0, 0.2)):
        e = _errors(cfg, d, dt, n)
        assert np.all(e[:, 1:] == 0.0)  # no heading error, so no lateral error either
        mse[d, dt] = float(np.mean(e[:, 0] ** 2))
        # MSE of n normals: relative standard error sqrt(2 / n) = 7 %; 3 sigma below.
        assert mse[d, dt] == pytest.approx(cfg.slip_sigma**2 * d, rel=0.22)
    # The error depends on the distance, not on how finely it is integrated.
    assert mse[8.0, 0.2] == pytest.approx(mse[8.0, 0.03], rel=0.3)
    assert mse[8.0, 0.03] / mse[2.0, 0.03] == pytest.approx(4.0, rel=0.3)


def test_heading_random_walk_and_systematic_drift():
    cfg = OdometryConfig(slip_sigma=0.0, heading_sigma=math.radians(1.0), heading_drift=0.0)
    for d in (2.0, 8.0):
        e = _errors(cfg, d, 0.05, 400)
        assert np.mean(e[:, 2] ** 2) == pytest.approx(cfg.heading_sigma**2 * d, rel=0.22)
    drift = OdometryConfig(slip_sigma=0.0, heading_sigma=0.0, heading_drift=math.radians(0.5))
    for v in (0.5, -0.5):  # driving backwards drifts the same way: the drift is per metre
        odo = WheelOdometry(drift, R, B, np.random.default_rng(0))
        pose = drive(odo, v, 0.0, 0.03, 400)  # 6 m
        assert pose.theta == pytest.approx(math.radians(0.5) * 6.0, rel=1e-9)
        # A constant heading rate error bends the straight path into an arc: lateral error.
        assert pose.y * math.copysign(1, v) == pytest.approx(0.5 * math.radians(0.5) * 36, rel=0.01)


def test_yaw_rate_bias_accrues_at_rest():
    cfg = OdometryConfig(
        slip_sigma=0.0, heading_sigma=0.0, heading_drift=0.0, yaw_rate_bias=math.radians(0.1)
    )
    odo = WheelOdometry(cfg, R, B, np.random.default_rng(0))
    pose = drive(odo, 0.0, 0.0, 0.1, 100)  # 10 s
    assert pose.theta == pytest.approx(math.radians(1.0))
    assert odo.distance_travelled == 0.0


def test_same_seed_same_estimate_and_defaults_are_noisy():
    a = drive(WheelOdometry(OdometryConfig(), R, B, np.random.default_rng(4)), 0.5, 0.3, 0.03, 200)
    b = drive(WheelOdometry(OdometryConfig(), R, B, np.random.default_rng(4)), 0.5, 0.3, 0.03, 200)
    c = drive(WheelOdometry(EXACT, R, B, None), 0.5, 0.3, 0.03, 200)
    assert a == b
    assert math.hypot(a.x - c.x, a.y - c.y) > 1e-4


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"slip_sigma": -0.01}, "slip_sigma"),
        ({"heading_sigma": -1.0}, "heading_sigma"),
        ({"heading_drift": math.nan}, "heading_drift"),
    ],
)
def test_bad_odometry_params_are_refused(kwargs, field):
    with pytest.raises(ValueError, match=field):
        OdometryConfig(**kwargs)
    with pytest.raises((pydantic.ValidationError, ValueError), match=field):
        pydantic.TypeAdapter(OdometryConfig).validate_python(kwargs)


def test_bad_drive_geometry_is_refused():
    with pytest.raises(ValueError, match="wheel_radius"):
        WheelOdometry(EXACT, 0.0, B, None)
    with pytest.raises(ValueError, match="effective_track"):
        WheelOdometry(EXACT, R, -1.0, None)


def test_odometry_config_declares_its_angles():
    assert OdometryConfig.ANGLE_FIELDS == frozenset(
        {"heading_sigma", "heading_drift", "yaw_rate_bias"}
    )


def _weave_heading_errors(gyro: bool) -> np.ndarray:
    """|odometry heading - true heading| (rad) per tick of a dynamic robot that weaves at
    0.3 m/s, turning +-1 rad/s in turns of 0.6 s, as a follower on a wiggly trail did."""
    from snakeform.world import build_world, world_from_mapping

    start = Pose2D(0.0, 0.0, 0.3)
    with PhysicsSession() as s:
        build_world(s, world_from_mapping({"name": "flat", "floor": {"size": [60, 60]}}, "flat"))
        p = DriveParams(gyro_odometry=gyro)
        robot = Pioneer3AT(s, start, DriveMode.DYNAMIC, p)
        odo = WheelOdometry(EXACT, robot.geometry.wheel_radius, p.effective_track, None)
        out = []
        for k in range(200):
            state = robot.state()
            robot.apply(Twist(0.3, 1.0 if (k // 20) % 2 == 0 else -1.0), state.twist)
            s.step()
            pose = odo.update(*robot.wheel_speeds(), s.timing.control_period_s)
            truth = start.relative(robot.state().pose)
            out.append(abs(math.remainder(pose.theta - truth.theta, math.tau)))
    return np.array(out)


def test_dynamic_odometry_takes_its_heading_from_the_gyro():
    # From the wheels through B_eff the heading misreads the turns of Bullet's skid steer by up
    # to a third of a radian within seconds; trail tracking drew its trail with it (note 76).
    wheels_only = _weave_heading_errors(gyro=False)
    assert wheels_only.max() > 0.15
    # The gyro's residual is the sampling of a rate that ramps within the tick (6 rad/s^2 over
    # 0.03 s): bounded, not growing with the turns.
    gyro = _weave_heading_errors(gyro=True)
    assert gyro.max() < 0.04 and gyro.max() < wheels_only.max() / 5
